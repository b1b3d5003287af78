<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-16T11:54:57.943894+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="arterial5.nod.xml"/>
        <edge-files value="arterial5.edg.xml"/>
    </input>

    <output>
        <output-file value="arterial5.net.xml"/>
        <output.street-names value="false"/>
    </output>

    <tls_building>
        <tls.default-type value="static"/>
    </tls_building>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <xml-validation value="never"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="250.00,200.00" convBoundary="0.00,0.00,1600.00,400.00" origBoundary="-250.00,-200.00,1350.00,200.00" projParameter="!"/>

    <edge id=":J0_0" function="internal">
        <lane id=":J0_0_0" index="0" speed="6.51" length="9.03" shape="248.40,210.40 248.05,207.95 247.00,206.20 245.25,205.15 242.80,204.80"/>
    </edge>
    <edge id=":J0_1" function="internal">
        <lane id=":J0_1_0" index="0" speed="13.89" length="20.80" shape="248.40,210.40 248.40,189.60"/>
    </edge>
    <edge id=":J0_2" function="internal">
        <lane id=":J0_2_0" index="0" speed="8.67" length="5.56" shape="248.40,210.40 248.95,205.15 249.06,204.89"/>
    </edge>
    <edge id=":J0_14" function="internal">
        <lane id=":J0_14_0" index="0" speed="8.67" length="11.29" shape="249.06,204.89 250.60,201.40 253.35,199.15 257.20,198.40"/>
    </edge>
    <edge id=":J0_3" function="internal">
        <lane id=":J0_3_0" index="0" speed="6.51" length="9.03" shape="257.20,204.80 254.75,205.15 253.00,206.20 251.95,207.95 251.60,210.40"/>
    </edge>
    <edge id=":J0_4" function="internal">
        <lane id=":J0_4_0" index="0" speed="13.89" length="14.40" shape="257.20,204.80 242.80,204.80"/>
        <lane id=":J0_4_1" index="1" speed="13.89" length="14.40" shape="257.20,201.60 242.80,201.60"/>
    </edge>
    <edge id=":J0_6" function="internal">
        <lane id=":J0_6_0" index="0" speed="8.67" length="3.71" shape="257.20,201.60 253.56,200.89"/>
    </edge>
    <edge id=":J0_15" function="internal">
        <lane id=":J0_15_0" index="0" speed="8.67" length="13.14" shape="253.56,200.89 253.35,200.85 250.60,198.60 248.95,194.85 248.40,189.60"/>
    </edge>
    <edge id=":J0_7" function="internal">
        <lane id=":J0_7_0" index="0" speed="6.51" length="9.03" shape="251.60,189.60 251.95,192.05 253.00,193.80 254.75,194.85 257.20,195.20"/>
    </edge>
    <edge id=":J0_8" function="internal">
        <lane id=":J0_8_0" index="0" speed="13.89" length="20.80" shape="251.60,189.60 251.60,210.40"/>
    </edge>
    <edge id=":J0_9" function="internal">
        <lane id=":J0_9_0" index="0" speed="8.67" length="5.56" shape="251.60,189.60 251.05,194.85 250.94,195.11"/>
    </edge>
    <edge id=":J0_16" function="internal">
        <lane id=":J0_16_0" index="0" speed="8.67" length="11.29" shape="250.94,195.11 249.40,198.60 246.65,200.85 242.80,201.60"/>
    </edge>
    <edge id=":J0_10" function="internal">
        <lane id=":J0_10_0" index="0" speed="6.51" length="9.03" shape="242.80,195.20 245.25,194.85 247.00,193.80 248.05,192.05 248.40,189.60"/>
    </edge>
    <edge id=":J0_11" function="internal">
        <lane id=":J0_11_0" index="0" speed="13.89" length="14.40" shape="242.80,195.20 257.20,195.20"/>
        <lane id=":J0_11_1" index="1" speed="13.89" length="14.40" shape="242.80,198.40 257.20,198.40"/>
    </edge>
    <edge id=":J0_13" function="internal">
        <lane id=":J0_13_0" index="0" speed="8.67" length="3.71" shape="242.80,198.40 246.44,199.11"/>
    </edge>
    <edge id=":J0_17" function="internal">
        <lane id=":J0_17_0" index="0" speed="8.67" length="13.14" shape="246.44,199.11 246.65,199.15 249.40,201.40 251.05,205.15 251.60,210.40"/>
    </edge>
    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="6.51" length="9.03" shape="523.40,210.40 523.05,207.95 522.00,206.20 520.25,205.15 517.80,204.80"/>
    </edge>
    <edge id=":J1_1" function="internal">
        <lane id=":J1_1_0" index="0" speed="13.89" length="20.80" shape="523.40,210.40 523.40,189.60"/>
    </edge>
    <edge id=":J1_2" function="internal">
        <lane id=":J1_2_0" index="0" speed="8.67" length="5.56" shape="523.40,210.40 523.95,205.15 524.06,204.89"/>
    </edge>
    <edge id=":J1_14" function="internal">
        <lane id=":J1_14_0" index="0" speed="8.67" length="11.29" shape="524.06,204.89 525.60,201.40 528.35,199.15 532.20,198.40"/>
    </edge>
    <edge id=":J1_3" function="internal">
        <lane id=":J1_3_0" index="0" speed="6.51" length="9.03" shape="532.20,204.80 529.75,205.15 528.00,206.20 526.95,207.95 526.60,210.40"/>
    </edge>
    <edge id=":J1_4" function="internal">
        <lane id=":J1_4_0" index="0" speed="13.89" length="14.40" shape="532.20,204.80 517.80,204.80"/>
        <lane id=":J1_4_1" index="1" speed="13.89" length="14.40" shape="532.20,201.60 517.80,201.60"/>
    </edge>
    <edge id=":J1_6" function="internal">
        <lane id=":J1_6_0" index="0" speed="8.67" length="3.71" shape="532.20,201.60 528.56,200.89"/>
    </edge>
    <edge id=":J1_15" function="internal">
        <lane id=":J1_15_0" index="0" speed="8.67" length="13.14" shape="528.56,200.89 528.35,200.85 525.60,198.60 523.95,194.85 523.40,189.60"/>
    </edge>
    <edge id=":J1_7" function="internal">
        <lane id=":J1_7_0" index="0" speed="6.51" length="9.03" shape="526.60,189.60 526.95,192.05 528.00,193.80 529.75,194.85 532.20,195.20"/>
    </edge>
    <edge id=":J1_8" function="internal">
        <lane id=":J1_8_0" index="0" speed="13.89" length="20.80" shape="526.60,189.60 526.60,210.40"/>
    </edge>
    <edge id=":J1_9" function="internal">
        <lane id=":J1_9_0" index="0" speed="8.67" length="5.56" shape="526.60,189.60 526.05,194.85 525.94,195.11"/>
    </edge>
    <edge id=":J1_16" function="internal">
        <lane id=":J1_16_0" index="0" speed="8.67" length="11.29" shape="525.94,195.11 524.40,198.60 521.65,200.85 517.80,201.60"/>
    </edge>
    <edge id=":J1_10" function="internal">
        <lane id=":J1_10_0" index="0" speed="6.51" length="9.03" shape="517.80,195.20 520.25,194.85 522.00,193.80 523.05,192.05 523.40,189.60"/>
    </edge>
    <edge id=":J1_11" function="internal">
        <lane id=":J1_11_0" index="0" speed="13.89" length="14.40" shape="517.80,195.20 532.20,195.20"/>
        <lane id=":J1_11_1" index="1" speed="13.89" length="14.40" shape="517.80,198.40 532.20,198.40"/>
    </edge>
    <edge id=":J1_13" function="internal">
        <lane id=":J1_13_0" index="0" speed="8.67" length="3.71" shape="517.80,198.40 521.44,199.11"/>
    </edge>
    <edge id=":J1_17" function="internal">
        <lane id=":J1_17_0" index="0" speed="8.67" length="13.14" shape="521.44,199.11 521.65,199.15 524.40,201.40 526.05,205.15 526.60,210.40"/>
    </edge>
    <edge id=":J2_0" function="internal">
        <lane id=":J2_0_0" index="0" speed="6.51" length="9.03" shape="798.40,210.40 798.05,207.95 797.00,206.20 795.25,205.15 792.80,204.80"/>
    </edge>
    <edge id=":J2_1" function="internal">
        <lane id=":J2_1_0" index="0" speed="13.89" length="20.80" shape="798.40,210.40 798.40,189.60"/>
    </edge>
    <edge id=":J2_2" function="internal">
        <lane id=":J2_2_0" index="0" speed="8.67" length="5.56" shape="798.40,210.40 798.95,205.15 799.06,204.89"/>
    </edge>
    <edge id=":J2_14" function="internal">
        <lane id=":J2_14_0" index="0" speed="8.67" length="11.29" shape="799.06,204.89 800.60,201.40 803.35,199.15 807.20,198.40"/>
    </edge>
    <edge id=":J2_3" function="internal">
        <lane id=":J2_3_0" index="0" speed="6.51" length="9.03" shape="807.20,204.80 804.75,205.15 803.00,206.20 801.95,207.95 801.60,210.40"/>
    </edge>
    <edge id=":J2_4" function="internal">
        <lane id=":J2_4_0" index="0" speed="13.89" length="14.40" shape="807.20,204.80 792.80,204.80"/>
        <lane id=":J2_4_1" index="1" speed="13.89" length="14.40" shape="807.20,201.60 792.80,201.60"/>
    </edge>
    <edge id=":J2_6" function="internal">
        <lane id=":J2_6_0" index="0" speed="8.67" length="3.71" shape="807.20,201.60 803.56,200.89"/>
    </edge>
    <edge id=":J2_15" function="internal">
        <lane id=":J2_15_0" index="0" speed="8.67" length="13.14" shape="803.56,200.89 803.35,200.85 800.60,198.60 798.95,194.85 798.40,189.60"/>
    </edge>
    <edge id=":J2_7" function="internal">
        <lane id=":J2_7_0" index="0" speed="6.51" length="9.03" shape="801.60,189.60 801.95,192.05 803.00,193.80 804.75,194.85 807.20,195.20"/>
    </edge>
    <edge id=":J2_8" function="internal">
        <lane id=":J2_8_0" index="0" speed="13.89" length="20.80" shape="801.60,189.60 801.60,210.40"/>
    </edge>
    <edge id=":J2_9" function="internal">
        <lane id=":J2_9_0" index="0" speed="8.67" length="5.56" shape="801.60,189.60 801.05,194.85 800.94,195.11"/>
    </edge>
    <edge id=":J2_16" function="internal">
        <lane id=":J2_16_0" index="0" speed="8.67" length="11.29" shape="800.94,195.11 799.40,198.60 796.65,200.85 792.80,201.60"/>
    </edge>
    <edge id=":J2_10" function="internal">
        <lane id=":J2_10_0" index="0" speed="6.51" length="9.03" shape="792.80,195.20 795.25,194.85 797.00,193.80 798.05,192.05 798.40,189.60"/>
    </edge>
    <edge id=":J2_11" function="internal">
        <lane id=":J2_11_0" index="0" speed="13.89" length="14.40" shape="792.80,195.20 807.20,195.20"/>
        <lane id=":J2_11_1" index="1" speed="13.89" length="14.40" shape="792.80,198.40 807.20,198.40"/>
    </edge>
    <edge id=":J2_13" function="internal">
        <lane id=":J2_13_0" index="0" speed="8.67" length="3.71" shape="792.80,198.40 796.44,199.11"/>
    </edge>
    <edge id=":J2_17" function="internal">
        <lane id=":J2_17_0" index="0" speed="8.67" length="13.14" shape="796.44,199.11 796.65,199.15 799.40,201.40 801.05,205.15 801.60,210.40"/>
    </edge>
    <edge id=":J3_0" function="internal">
        <lane id=":J3_0_0" index="0" speed="6.51" length="9.03" shape="1073.40,210.40 1073.05,207.95 1072.00,206.20 1070.25,205.15 1067.80,204.80"/>
    </edge>
    <edge id=":J3_1" function="internal">
        <lane id=":J3_1_0" index="0" speed="13.89" length="20.80" shape="1073.40,210.40 1073.40,189.60"/>
    </edge>
    <edge id=":J3_2" function="internal">
        <lane id=":J3_2_0" index="0" speed="8.67" length="5.56" shape="1073.40,210.40 1073.95,205.15 1074.06,204.89"/>
    </edge>
    <edge id=":J3_14" function="internal">
        <lane id=":J3_14_0" index="0" speed="8.67" length="11.29" shape="1074.06,204.89 1075.60,201.40 1078.35,199.15 1082.20,198.40"/>
    </edge>
    <edge id=":J3_3" function="internal">
        <lane id=":J3_3_0" index="0" speed="6.51" length="9.03" shape="1082.20,204.80 1079.75,205.15 1078.00,206.20 1076.95,207.95 1076.60,210.40"/>
    </edge>
    <edge id=":J3_4" function="internal">
        <lane id=":J3_4_0" index="0" speed="13.89" length="14.40" shape="1082.20,204.80 1067.80,204.80"/>
        <lane id=":J3_4_1" index="1" speed="13.89" length="14.40" shape="1082.20,201.60 1067.80,201.60"/>
    </edge>
    <edge id=":J3_6" function="internal">
        <lane id=":J3_6_0" index="0" speed="8.67" length="3.71" shape="1082.20,201.60 1078.56,200.89"/>
    </edge>
    <edge id=":J3_15" function="internal">
        <lane id=":J3_15_0" index="0" speed="8.67" length="13.14" shape="1078.56,200.89 1078.35,200.85 1075.60,198.60 1073.95,194.85 1073.40,189.60"/>
    </edge>
    <edge id=":J3_7" function="internal">
        <lane id=":J3_7_0" index="0" speed="6.51" length="9.03" shape="1076.60,189.60 1076.95,192.05 1078.00,193.80 1079.75,194.85 1082.20,195.20"/>
    </edge>
    <edge id=":J3_8" function="internal">
        <lane id=":J3_8_0" index="0" speed="13.89" length="20.80" shape="1076.60,189.60 1076.60,210.40"/>
    </edge>
    <edge id=":J3_9" function="internal">
        <lane id=":J3_9_0" index="0" speed="8.67" length="5.56" shape="1076.60,189.60 1076.05,194.85 1075.94,195.11"/>
    </edge>
    <edge id=":J3_16" function="internal">
        <lane id=":J3_16_0" index="0" speed="8.67" length="11.29" shape="1075.94,195.11 1074.40,198.60 1071.65,200.85 1067.80,201.60"/>
    </edge>
    <edge id=":J3_10" function="internal">
        <lane id=":J3_10_0" index="0" speed="6.51" length="9.03" shape="1067.80,195.20 1070.25,194.85 1072.00,193.80 1073.05,192.05 1073.40,189.60"/>
    </edge>
    <edge id=":J3_11" function="internal">
        <lane id=":J3_11_0" index="0" speed="13.89" length="14.40" shape="1067.80,195.20 1082.20,195.20"/>
        <lane id=":J3_11_1" index="1" speed="13.89" length="14.40" shape="1067.80,198.40 1082.20,198.40"/>
    </edge>
    <edge id=":J3_13" function="internal">
        <lane id=":J3_13_0" index="0" speed="8.67" length="3.71" shape="1067.80,198.40 1071.44,199.11"/>
    </edge>
    <edge id=":J3_17" function="internal">
        <lane id=":J3_17_0" index="0" speed="8.67" length="13.14" shape="1071.44,199.11 1071.65,199.15 1074.40,201.40 1076.05,205.15 1076.60,210.40"/>
    </edge>
    <edge id=":J4_0" function="internal">
        <lane id=":J4_0_0" index="0" speed="6.51" length="9.03" shape="1348.40,210.40 1348.05,207.95 1347.00,206.20 1345.25,205.15 1342.80,204.80"/>
    </edge>
    <edge id=":J4_1" function="internal">
        <lane id=":J4_1_0" index="0" speed="13.89" length="20.80" shape="1348.40,210.40 1348.40,189.60"/>
    </edge>
    <edge id=":J4_2" function="internal">
        <lane id=":J4_2_0" index="0" speed="8.67" length="5.56" shape="1348.40,210.40 1348.95,205.15 1349.06,204.89"/>
    </edge>
    <edge id=":J4_14" function="internal">
        <lane id=":J4_14_0" index="0" speed="8.67" length="11.29" shape="1349.06,204.89 1350.60,201.40 1353.35,199.15 1357.20,198.40"/>
    </edge>
    <edge id=":J4_3" function="internal">
        <lane id=":J4_3_0" index="0" speed="6.51" length="9.03" shape="1357.20,204.80 1354.75,205.15 1353.00,206.20 1351.95,207.95 1351.60,210.40"/>
    </edge>
    <edge id=":J4_4" function="internal">
        <lane id=":J4_4_0" index="0" speed="13.89" length="14.40" shape="1357.20,204.80 1342.80,204.80"/>
        <lane id=":J4_4_1" index="1" speed="13.89" length="14.40" shape="1357.20,201.60 1342.80,201.60"/>
    </edge>
    <edge id=":J4_6" function="internal">
        <lane id=":J4_6_0" index="0" speed="8.67" length="3.71" shape="1357.20,201.60 1353.56,200.89"/>
    </edge>
    <edge id=":J4_15" function="internal">
        <lane id=":J4_15_0" index="0" speed="8.67" length="13.14" shape="1353.56,200.89 1353.35,200.85 1350.60,198.60 1348.95,194.85 1348.40,189.60"/>
    </edge>
    <edge id=":J4_7" function="internal">
        <lane id=":J4_7_0" index="0" speed="6.51" length="9.03" shape="1351.60,189.60 1351.95,192.05 1353.00,193.80 1354.75,194.85 1357.20,195.20"/>
    </edge>
    <edge id=":J4_8" function="internal">
        <lane id=":J4_8_0" index="0" speed="13.89" length="20.80" shape="1351.60,189.60 1351.60,210.40"/>
    </edge>
    <edge id=":J4_9" function="internal">
        <lane id=":J4_9_0" index="0" speed="8.67" length="5.56" shape="1351.60,189.60 1351.05,194.85 1350.94,195.11"/>
    </edge>
    <edge id=":J4_16" function="internal">
        <lane id=":J4_16_0" index="0" speed="8.67" length="11.29" shape="1350.94,195.11 1349.40,198.60 1346.65,200.85 1342.80,201.60"/>
    </edge>
    <edge id=":J4_10" function="internal">
        <lane id=":J4_10_0" index="0" speed="6.51" length="9.03" shape="1342.80,195.20 1345.25,194.85 1347.00,193.80 1348.05,192.05 1348.40,189.60"/>
    </edge>
    <edge id=":J4_11" function="internal">
        <lane id=":J4_11_0" index="0" speed="13.89" length="14.40" shape="1342.80,195.20 1357.20,195.20"/>
        <lane id=":J4_11_1" index="1" speed="13.89" length="14.40" shape="1342.80,198.40 1357.20,198.40"/>
    </edge>
    <edge id=":J4_13" function="internal">
        <lane id=":J4_13_0" index="0" speed="8.67" length="3.71" shape="1342.80,198.40 1346.44,199.11"/>
    </edge>
    <edge id=":J4_17" function="internal">
        <lane id=":J4_17_0" index="0" speed="8.67" length="13.14" shape="1346.44,199.11 1346.65,199.15 1349.40,201.40 1351.05,205.15 1351.60,210.40"/>
    </edge>

    <edge id="EJ4" from="E" to="J4" priority="3">
        <lane id="EJ4_0" index="0" speed="13.89" length="242.80" shape="1600.00,204.80 1357.20,204.80"/>
        <lane id="EJ4_1" index="1" speed="13.89" length="242.80" shape="1600.00,201.60 1357.20,201.60"/>
    </edge>
    <edge id="J0J1" from="J0" to="J1" priority="3">
        <lane id="J0J1_0" index="0" speed="13.89" length="260.60" shape="257.20,195.20 517.80,195.20"/>
        <lane id="J0J1_1" index="1" speed="13.89" length="260.60" shape="257.20,198.40 517.80,198.40"/>
    </edge>
    <edge id="J0N0" from="J0" to="N0" priority="1">
        <lane id="J0N0_0" index="0" speed="13.89" length="189.60" shape="251.60,210.40 251.60,400.00"/>
    </edge>
    <edge id="J0S0" from="J0" to="S0" priority="1">
        <lane id="J0S0_0" index="0" speed="13.89" length="189.60" shape="248.40,189.60 248.40,0.00"/>
    </edge>
    <edge id="J0W" from="J0" to="W" priority="3">
        <lane id="J0W_0" index="0" speed="13.89" length="242.80" shape="242.80,204.80 0.00,204.80"/>
        <lane id="J0W_1" index="1" speed="13.89" length="242.80" shape="242.80,201.60 0.00,201.60"/>
    </edge>
    <edge id="J1J0" from="J1" to="J0" priority="3">
        <lane id="J1J0_0" index="0" speed="13.89" length="260.60" shape="517.80,204.80 257.20,204.80"/>
        <lane id="J1J0_1" index="1" speed="13.89" length="260.60" shape="517.80,201.60 257.20,201.60"/>
    </edge>
    <edge id="J1J2" from="J1" to="J2" priority="3">
        <lane id="J1J2_0" index="0" speed="13.89" length="260.60" shape="532.20,195.20 792.80,195.20"/>
        <lane id="J1J2_1" index="1" speed="13.89" length="260.60" shape="532.20,198.40 792.80,198.40"/>
    </edge>
    <edge id="J1N1" from="J1" to="N1" priority="1">
        <lane id="J1N1_0" index="0" speed="13.89" length="189.60" shape="526.60,210.40 526.60,400.00"/>
    </edge>
    <edge id="J1S1" from="J1" to="S1" priority="1">
        <lane id="J1S1_0" index="0" speed="13.89" length="189.60" shape="523.40,189.60 523.40,0.00"/>
    </edge>
    <edge id="J2J1" from="J2" to="J1" priority="3">
        <lane id="J2J1_0" index="0" speed="13.89" length="260.60" shape="792.80,204.80 532.20,204.80"/>
        <lane id="J2J1_1" index="1" speed="13.89" length="260.60" shape="792.80,201.60 532.20,201.60"/>
    </edge>
    <edge id="J2J3" from="J2" to="J3" priority="3">
        <lane id="J2J3_0" index="0" speed="13.89" length="260.60" shape="807.20,195.20 1067.80,195.20"/>
        <lane id="J2J3_1" index="1" speed="13.89" length="260.60" shape="807.20,198.40 1067.80,198.40"/>
    </edge>
    <edge id="J2N2" from="J2" to="N2" priority="1">
        <lane id="J2N2_0" index="0" speed="13.89" length="189.60" shape="801.60,210.40 801.60,400.00"/>
    </edge>
    <edge id="J2S2" from="J2" to="S2" priority="1">
        <lane id="J2S2_0" index="0" speed="13.89" length="189.60" shape="798.40,189.60 798.40,0.00"/>
    </edge>
    <edge id="J3J2" from="J3" to="J2" priority="3">
        <lane id="J3J2_0" index="0" speed="13.89" length="260.60" shape="1067.80,204.80 807.20,204.80"/>
        <lane id="J3J2_1" index="1" speed="13.89" length="260.60" shape="1067.80,201.60 807.20,201.60"/>
    </edge>
    <edge id="J3J4" from="J3" to="J4" priority="3">
        <lane id="J3J4_0" index="0" speed="13.89" length="260.60" shape="1082.20,195.20 1342.80,195.20"/>
        <lane id="J3J4_1" index="1" speed="13.89" length="260.60" shape="1082.20,198.40 1342.80,198.40"/>
    </edge>
    <edge id="J3N3" from="J3" to="N3" priority="1">
        <lane id="J3N3_0" index="0" speed="13.89" length="189.60" shape="1076.60,210.40 1076.60,400.00"/>
    </edge>
    <edge id="J3S3" from="J3" to="S3" priority="1">
        <lane id="J3S3_0" index="0" speed="13.89" length="189.60" shape="1073.40,189.60 1073.40,0.00"/>
    </edge>
    <edge id="J4E" from="J4" to="E" priority="3">
        <lane id="J4E_0" index="0" speed="13.89" length="242.80" shape="1357.20,195.20 1600.00,195.20"/>
        <lane id="J4E_1" index="1" speed="13.89" length="242.80" shape="1357.20,198.40 1600.00,198.40"/>
    </edge>
    <edge id="J4J3" from="J4" to="J3" priority="3">
        <lane id="J4J3_0" index="0" speed="13.89" length="260.60" shape="1342.80,204.80 1082.20,204.80"/>
        <lane id="J4J3_1" index="1" speed="13.89" length="260.60" shape="1342.80,201.60 1082.20,201.60"/>
    </edge>
    <edge id="J4N4" from="J4" to="N4" priority="1">
        <lane id="J4N4_0" index="0" speed="13.89" length="189.60" shape="1351.60,210.40 1351.60,400.00"/>
    </edge>
    <edge id="J4S4" from="J4" to="S4" priority="1">
        <lane id="J4S4_0" index="0" speed="13.89" length="189.60" shape="1348.40,189.60 1348.40,0.00"/>
    </edge>
    <edge id="N0J0" from="N0" to="J0" priority="1">
        <lane id="N0J0_0" index="0" speed="13.89" length="189.60" shape="248.40,400.00 248.40,210.40"/>
    </edge>
    <edge id="N1J1" from="N1" to="J1" priority="1">
        <lane id="N1J1_0" index="0" speed="13.89" length="189.60" shape="523.40,400.00 523.40,210.40"/>
    </edge>
    <edge id="N2J2" from="N2" to="J2" priority="1">
        <lane id="N2J2_0" index="0" speed="13.89" length="189.60" shape="798.40,400.00 798.40,210.40"/>
    </edge>
    <edge id="N3J3" from="N3" to="J3" priority="1">
        <lane id="N3J3_0" index="0" speed="13.89" length="189.60" shape="1073.40,400.00 1073.40,210.40"/>
    </edge>
    <edge id="N4J4" from="N4" to="J4" priority="1">
        <lane id="N4J4_0" index="0" speed="13.89" length="189.60" shape="1348.40,400.00 1348.40,210.40"/>
    </edge>
    <edge id="S0J0" from="S0" to="J0" priority="1">
        <lane id="S0J0_0" index="0" speed="13.89" length="189.60" shape="251.60,0.00 251.60,189.60"/>
    </edge>
    <edge id="S1J1" from="S1" to="J1" priority="1">
        <lane id="S1J1_0" index="0" speed="13.89" length="189.60" shape="526.60,0.00 526.60,189.60"/>
    </edge>
    <edge id="S2J2" from="S2" to="J2" priority="1">
        <lane id="S2J2_0" index="0" speed="13.89" length="189.60" shape="801.60,0.00 801.60,189.60"/>
    </edge>
    <edge id="S3J3" from="S3" to="J3" priority="1">
        <lane id="S3J3_0" index="0" speed="13.89" length="189.60" shape="1076.60,0.00 1076.60,189.60"/>
    </edge>
    <edge id="S4J4" from="S4" to="J4" priority="1">
        <lane id="S4J4_0" index="0" speed="13.89" length="189.60" shape="1351.60,0.00 1351.60,189.60"/>
    </edge>
    <edge id="WJ0" from="W" to="J0" priority="3">
        <lane id="WJ0_0" index="0" speed="13.89" length="242.80" shape="0.00,195.20 242.80,195.20"/>
        <lane id="WJ0_1" index="1" speed="13.89" length="242.80" shape="0.00,198.40 242.80,198.40"/>
    </edge>

    <tlLogic id="J0" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGGgrrrGGGg"/>
        <phase duration="3"  state="rrryyyyrrryyyy"/>
        <phase duration="42" state="GGgrrrrGGgrrrr"/>
        <phase duration="3"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J1" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGGgrrrGGGg"/>
        <phase duration="3"  state="rrryyyyrrryyyy"/>
        <phase duration="42" state="GGgrrrrGGgrrrr"/>
        <phase duration="3"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J2" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGGgrrrGGGg"/>
        <phase duration="3"  state="rrryyyyrrryyyy"/>
        <phase duration="42" state="GGgrrrrGGgrrrr"/>
        <phase duration="3"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J3" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGGgrrrGGGg"/>
        <phase duration="3"  state="rrryyyyrrryyyy"/>
        <phase duration="42" state="GGgrrrrGGgrrrr"/>
        <phase duration="3"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J4" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGGgrrrGGGg"/>
        <phase duration="3"  state="rrryyyyrrryyyy"/>
        <phase duration="42" state="GGgrrrrGGgrrrr"/>
        <phase duration="3"  state="yyyrrrryyyrrrr"/>
    </tlLogic>

    <junction id="E" type="dead_end" x="1600.00" y="200.00" incLanes="J4E_0 J4E_1" intLanes="" shape="1600.00,200.00 1600.00,193.60 1600.00,200.00"/>
    <junction id="J0" type="traffic_light" x="250.00" y="200.00" incLanes="N0J0_0 J1J0_0 J1J0_1 S0J0_0 WJ0_0 WJ0_1" intLanes=":J0_0_0 :J0_1_0 :J0_14_0 :J0_3_0 :J0_4_0 :J0_4_1 :J0_15_0 :J0_7_0 :J0_8_0 :J0_16_0 :J0_10_0 :J0_11_0 :J0_11_1 :J0_17_0" shape="246.80,210.40 253.20,210.40 253.64,208.18 254.20,207.40 254.98,206.84 255.98,206.51 257.20,206.40 257.20,193.60 254.98,193.16 254.20,192.60 253.64,191.82 253.31,190.82 253.20,189.60 246.80,189.60 246.36,191.82 245.80,192.60 245.02,193.16 244.02,193.49 242.80,193.60 242.80,206.40 245.02,206.84 245.80,207.40 246.36,208.18 246.69,209.18">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="1"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000100" foes="10001100000111" cont="0"/>
        <request index="5"  response="00001000000100" foes="10001100000111" cont="0"/>
        <request index="6"  response="01111000000100" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="1"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00001000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00001000000100" foes="00001111000110" cont="0"/>
        <request index="13" response="00001000111100" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="J1" type="traffic_light" x="525.00" y="200.00" incLanes="N1J1_0 J2J1_0 J2J1_1 S1J1_0 J0J1_0 J0J1_1" intLanes=":J1_0_0 :J1_1_0 :J1_14_0 :J1_3_0 :J1_4_0 :J1_4_1 :J1_15_0 :J1_7_0 :J1_8_0 :J1_16_0 :J1_10_0 :J1_11_0 :J1_11_1 :J1_17_0" shape="521.80,210.40 528.20,210.40 528.64,208.18 529.20,207.40 529.98,206.84 530.98,206.51 532.20,206.40 532.20,193.60 529.98,193.16 529.20,192.60 528.64,191.82 528.31,190.82 528.20,189.60 521.80,189.60 521.36,191.82 520.80,192.60 520.02,193.16 519.02,193.49 517.80,193.60 517.80,206.40 520.02,206.84 520.80,207.40 521.36,208.18 521.69,209.18">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="1"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000100" foes="10001100000111" cont="0"/>
        <request index="5"  response="00001000000100" foes="10001100000111" cont="0"/>
        <request index="6"  response="01111000000100" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="1"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00001000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00001000000100" foes="00001111000110" cont="0"/>
        <request index="13" response="00001000111100" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="J2" type="traffic_light" x="800.00" y="200.00" incLanes="N2J2_0 J3J2_0 J3J2_1 S2J2_0 J1J2_0 J1J2_1" intLanes=":J2_0_0 :J2_1_0 :J2_14_0 :J2_3_0 :J2_4_0 :J2_4_1 :J2_15_0 :J2_7_0 :J2_8_0 :J2_16_0 :J2_10_0 :J2_11_0 :J2_11_1 :J2_17_0" shape="796.80,210.40 803.20,210.40 803.64,208.18 804.20,207.40 804.98,206.84 805.98,206.51 807.20,206.40 807.20,193.60 804.98,193.16 804.20,192.60 803.64,191.82 803.31,190.82 803.20,189.60 796.80,189.60 796.36,191.82 795.80,192.60 795.02,193.16 794.02,193.49 792.80,193.60 792.80,206.40 795.02,206.84 795.80,207.40 796.36,208.18 796.69,209.18">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="1"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000100" foes="10001100000111" cont="0"/>
        <request index="5"  response="00001000000100" foes="10001100000111" cont="0"/>
        <request index="6"  response="01111000000100" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="1"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00001000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00001000000100" foes="00001111000110" cont="0"/>
        <request index="13" response="00001000111100" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="J3" type="traffic_light" x="1075.00" y="200.00" incLanes="N3J3_0 J4J3_0 J4J3_1 S3J3_0 J2J3_0 J2J3_1" intLanes=":J3_0_0 :J3_1_0 :J3_14_0 :J3_3_0 :J3_4_0 :J3_4_1 :J3_15_0 :J3_7_0 :J3_8_0 :J3_16_0 :J3_10_0 :J3_11_0 :J3_11_1 :J3_17_0" shape="1071.80,210.40 1078.20,210.40 1078.64,208.18 1079.20,207.40 1079.98,206.84 1080.98,206.51 1082.20,206.40 1082.20,193.60 1079.98,193.16 1079.20,192.60 1078.64,191.82 1078.31,190.82 1078.20,189.60 1071.80,189.60 1071.36,191.82 1070.80,192.60 1070.02,193.16 1069.02,193.49 1067.80,193.60 1067.80,206.40 1070.02,206.84 1070.80,207.40 1071.36,208.18 1071.69,209.18">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="1"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000100" foes="10001100000111" cont="0"/>
        <request index="5"  response="00001000000100" foes="10001100000111" cont="0"/>
        <request index="6"  response="01111000000100" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="1"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00001000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00001000000100" foes="00001111000110" cont="0"/>
        <request index="13" response="00001000111100" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="J4" type="traffic_light" x="1350.00" y="200.00" incLanes="N4J4_0 EJ4_0 EJ4_1 S4J4_0 J3J4_0 J3J4_1" intLanes=":J4_0_0 :J4_1_0 :J4_14_0 :J4_3_0 :J4_4_0 :J4_4_1 :J4_15_0 :J4_7_0 :J4_8_0 :J4_16_0 :J4_10_0 :J4_11_0 :J4_11_1 :J4_17_0" shape="1346.80,210.40 1353.20,210.40 1353.64,208.18 1354.20,207.40 1354.98,206.84 1355.98,206.51 1357.20,206.40 1357.20,193.60 1354.98,193.16 1354.20,192.60 1353.64,191.82 1353.31,190.82 1353.20,189.60 1346.80,189.60 1346.36,191.82 1345.80,192.60 1345.02,193.16 1344.02,193.49 1342.80,193.60 1342.80,206.40 1345.02,206.84 1345.80,207.40 1346.36,208.18 1346.69,209.18">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="1"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000100" foes="10001100000111" cont="0"/>
        <request index="5"  response="00001000000100" foes="10001100000111" cont="0"/>
        <request index="6"  response="01111000000100" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="1"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00001000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00001000000100" foes="00001111000110" cont="0"/>
        <request index="13" response="00001000111100" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="N0" type="dead_end" x="250.00" y="400.00" incLanes="J0N0_0" intLanes="" shape="250.00,400.00 253.20,400.00 250.00,400.00"/>
    <junction id="N1" type="dead_end" x="525.00" y="400.00" incLanes="J1N1_0" intLanes="" shape="525.00,400.00 528.20,400.00 525.00,400.00"/>
    <junction id="N2" type="dead_end" x="800.00" y="400.00" incLanes="J2N2_0" intLanes="" shape="800.00,400.00 803.20,400.00 800.00,400.00"/>
    <junction id="N3" type="dead_end" x="1075.00" y="400.00" incLanes="J3N3_0" intLanes="" shape="1075.00,400.00 1078.20,400.00 1075.00,400.00"/>
    <junction id="N4" type="dead_end" x="1350.00" y="400.00" incLanes="J4N4_0" intLanes="" shape="1350.00,400.00 1353.20,400.00 1350.00,400.00"/>
    <junction id="S0" type="dead_end" x="250.00" y="0.00" incLanes="J0S0_0" intLanes="" shape="250.00,0.00 246.80,0.00 250.00,0.00"/>
    <junction id="S1" type="dead_end" x="525.00" y="0.00" incLanes="J1S1_0" intLanes="" shape="525.00,0.00 521.80,0.00 525.00,0.00"/>
    <junction id="S2" type="dead_end" x="800.00" y="0.00" incLanes="J2S2_0" intLanes="" shape="800.00,0.00 796.80,0.00 800.00,0.00"/>
    <junction id="S3" type="dead_end" x="1075.00" y="0.00" incLanes="J3S3_0" intLanes="" shape="1075.00,0.00 1071.80,0.00 1075.00,0.00"/>
    <junction id="S4" type="dead_end" x="1350.00" y="0.00" incLanes="J4S4_0" intLanes="" shape="1350.00,0.00 1346.80,0.00 1350.00,0.00"/>
    <junction id="W" type="dead_end" x="0.00" y="200.00" incLanes="J0W_0 J0W_1" intLanes="" shape="0.00,200.00 0.00,206.40 0.00,200.00"/>

    <junction id=":J0_14_0" type="internal" x="249.06" y="204.89" incLanes=":J0_2_0 S0J0_0" intLanes=":J0_4_0 :J0_4_1 :J0_6_0 :J0_7_0 :J0_8_0 :J0_11_0 :J0_11_1 :J0_13_0"/>
    <junction id=":J0_15_0" type="internal" x="253.56" y="200.89" incLanes=":J0_6_0 WJ0_0 WJ0_1" intLanes=":J0_1_0 :J0_2_0 :J0_8_0 :J0_9_0 :J0_10_0 :J0_11_0 :J0_11_1"/>
    <junction id=":J0_16_0" type="internal" x="250.94" y="195.11" incLanes=":J0_9_0 N0J0_0" intLanes=":J0_0_0 :J0_1_0 :J0_4_0 :J0_4_1 :J0_6_0 :J0_11_0 :J0_11_1 :J0_13_0"/>
    <junction id=":J0_17_0" type="internal" x="246.44" y="199.11" incLanes=":J0_13_0 J1J0_0 J1J0_1" intLanes=":J0_1_0 :J0_2_0 :J0_3_0 :J0_4_0 :J0_4_1 :J0_8_0 :J0_9_0"/>
    <junction id=":J1_14_0" type="internal" x="524.06" y="204.89" incLanes=":J1_2_0 S1J1_0" intLanes=":J1_4_0 :J1_4_1 :J1_6_0 :J1_7_0 :J1_8_0 :J1_11_0 :J1_11_1 :J1_13_0"/>
    <junction id=":J1_15_0" type="internal" x="528.56" y="200.89" incLanes=":J1_6_0 J0J1_0 J0J1_1" intLanes=":J1_1_0 :J1_2_0 :J1_8_0 :J1_9_0 :J1_10_0 :J1_11_0 :J1_11_1"/>
    <junction id=":J1_16_0" type="internal" x="525.94" y="195.11" incLanes=":J1_9_0 N1J1_0" intLanes=":J1_0_0 :J1_1_0 :J1_4_0 :J1_4_1 :J1_6_0 :J1_11_0 :J1_11_1 :J1_13_0"/>
    <junction id=":J1_17_0" type="internal" x="521.44" y="199.11" incLanes=":J1_13_0 J2J1_0 J2J1_1" intLanes=":J1_1_0 :J1_2_0 :J1_3_0 :J1_4_0 :J1_4_1 :J1_8_0 :J1_9_0"/>
    <junction id=":J2_14_0" type="internal" x="799.06" y="204.89" incLanes=":J2_2_0 S2J2_0" intLanes=":J2_4_0 :J2_4_1 :J2_6_0 :J2_7_0 :J2_8_0 :J2_11_0 :J2_11_1 :J2_13_0"/>
    <junction id=":J2_15_0" type="internal" x="803.56" y="200.89" incLanes=":J2_6_0 J1J2_0 J1J2_1" intLanes=":J2_1_0 :J2_2_0 :J2_8_0 :J2_9_0 :J2_10_0 :J2_11_0 :J2_11_1"/>
    <junction id=":J2_16_0" type="internal" x="800.94" y="195.11" incLanes=":J2_9_0 N2J2_0" intLanes=":J2_0_0 :J2_1_0 :J2_4_0 :J2_4_1 :J2_6_0 :J2_11_0 :J2_11_1 :J2_13_0"/>
    <junction id=":J2_17_0" type="internal" x="796.44" y="199.11" incLanes=":J2_13_0 J3J2_0 J3J2_1" intLanes=":J2_1_0 :J2_2_0 :J2_3_0 :J2_4_0 :J2_4_1 :J2_8_0 :J2_9_0"/>
    <junction id=":J3_14_0" type="internal" x="1074.06" y="204.89" incLanes=":J3_2_0 S3J3_0" intLanes=":J3_4_0 :J3_4_1 :J3_6_0 :J3_7_0 :J3_8_0 :J3_11_0 :J3_11_1 :J3_13_0"/>
    <junction id=":J3_15_0" type="internal" x="1078.56" y="200.89" incLanes=":J3_6_0 J2J3_0 J2J3_1" intLanes=":J3_1_0 :J3_2_0 :J3_8_0 :J3_9_0 :J3_10_0 :J3_11_0 :J3_11_1"/>
    <junction id=":J3_16_0" type="internal" x="1075.94" y="195.11" incLanes=":J3_9_0 N3J3_0" intLanes=":J3_0_0 :J3_1_0 :J3_4_0 :J3_4_1 :J3_6_0 :J3_11_0 :J3_11_1 :J3_13_0"/>
    <junction id=":J3_17_0" type="internal" x="1071.44" y="199.11" incLanes=":J3_13_0 J4J3_0 J4J3_1" intLanes=":J3_1_0 :J3_2_0 :J3_3_0 :J3_4_0 :J3_4_1 :J3_8_0 :J3_9_0"/>
    <junction id=":J4_14_0" type="internal" x="1349.06" y="204.89" incLanes=":J4_2_0 S4J4_0" intLanes=":J4_4_0 :J4_4_1 :J4_6_0 :J4_7_0 :J4_8_0 :J4_11_0 :J4_11_1 :J4_13_0"/>
    <junction id=":J4_15_0" type="internal" x="1353.56" y="200.89" incLanes=":J4_6_0 J3J4_0 J3J4_1" intLanes=":J4_1_0 :J4_2_0 :J4_8_0 :J4_9_0 :J4_10_0 :J4_11_0 :J4_11_1"/>
    <junction id=":J4_16_0" type="internal" x="1350.94" y="195.11" incLanes=":J4_9_0 N4J4_0" intLanes=":J4_0_0 :J4_1_0 :J4_4_0 :J4_4_1 :J4_6_0 :J4_11_0 :J4_11_1 :J4_13_0"/>
    <junction id=":J4_17_0" type="internal" x="1346.44" y="199.11" incLanes=":J4_13_0 EJ4_0 EJ4_1" intLanes=":J4_1_0 :J4_2_0 :J4_3_0 :J4_4_0 :J4_4_1 :J4_8_0 :J4_9_0"/>

    <connection from="EJ4" to="J4N4" fromLane="0" toLane="0" via=":J4_3_0" tl="J4" linkIndex="3" dir="r" state="O"/>
    <connection from="EJ4" to="J4J3" fromLane="0" toLane="0" via=":J4_4_0" tl="J4" linkIndex="4" dir="s" state="O"/>
    <connection from="EJ4" to="J4J3" fromLane="1" toLane="1" via=":J4_4_1" tl="J4" linkIndex="5" dir="s" state="O"/>
    <connection from="EJ4" to="J4S4" fromLane="1" toLane="0" via=":J4_6_0" tl="J4" linkIndex="6" dir="l" state="o"/>
    <connection from="J0J1" to="J1S1" fromLane="0" toLane="0" via=":J1_10_0" tl="J1" linkIndex="10" dir="r" state="O"/>
    <connection from="J0J1" to="J1J2" fromLane="0" toLane="0" via=":J1_11_0" tl="J1" linkIndex="11" dir="s" state="O"/>
    <connection from="J0J1" to="J1J2" fromLane="1" toLane="1" via=":J1_11_1" tl="J1" linkIndex="12" dir="s" state="O"/>
    <connection from="J0J1" to="J1N1" fromLane="1" toLane="0" via=":J1_13_0" tl="J1" linkIndex="13" dir="l" state="o"/>
    <connection from="J1J0" to="J0N0" fromLane="0" toLane="0" via=":J0_3_0" tl="J0" linkIndex="3" dir="r" state="O"/>
    <connection from="J1J0" to="J0W" fromLane="0" toLane="0" via=":J0_4_0" tl="J0" linkIndex="4" dir="s" state="O"/>
    <connection from="J1J0" to="J0W" fromLane="1" toLane="1" via=":J0_4_1" tl="J0" linkIndex="5" dir="s" state="O"/>
    <connection from="J1J0" to="J0S0" fromLane="1" toLane="0" via=":J0_6_0" tl="J0" linkIndex="6" dir="l" state="o"/>
    <connection from="J1J2" to="J2S2" fromLane="0" toLane="0" via=":J2_10_0" tl="J2" linkIndex="10" dir="r" state="O"/>
    <connection from="J1J2" to="J2J3" fromLane="0" toLane="0" via=":J2_11_0" tl="J2" linkIndex="11" dir="s" state="O"/>
    <connection from="J1J2" to="J2J3" fromLane="1" toLane="1" via=":J2_11_1" tl="J2" linkIndex="12" dir="s" state="O"/>
    <connection from="J1J2" to="J2N2" fromLane="1" toLane="0" via=":J2_13_0" tl="J2" linkIndex="13" dir="l" state="o"/>
    <connection from="J2J1" to="J1N1" fromLane="0" toLane="0" via=":J1_3_0" tl="J1" linkIndex="3" dir="r" state="O"/>
    <connection from="J2J1" to="J1J0" fromLane="0" toLane="0" via=":J1_4_0" tl="J1" linkIndex="4" dir="s" state="O"/>
    <connection from="J2J1" to="J1J0" fromLane="1" toLane="1" via=":J1_4_1" tl="J1" linkIndex="5" dir="s" state="O"/>
    <connection from="J2J1" to="J1S1" fromLane="1" toLane="0" via=":J1_6_0" tl="J1" linkIndex="6" dir="l" state="o"/>
    <connection from="J2J3" to="J3S3" fromLane="0" toLane="0" via=":J3_10_0" tl="J3" linkIndex="10" dir="r" state="O"/>
    <connection from="J2J3" to="J3J4" fromLane="0" toLane="0" via=":J3_11_0" tl="J3" linkIndex="11" dir="s" state="O"/>
    <connection from="J2J3" to="J3J4" fromLane="1" toLane="1" via=":J3_11_1" tl="J3" linkIndex="12" dir="s" state="O"/>
    <connection from="J2J3" to="J3N3" fromLane="1" toLane="0" via=":J3_13_0" tl="J3" linkIndex="13" dir="l" state="o"/>
    <connection from="J3J2" to="J2N2" fromLane="0" toLane="0" via=":J2_3_0" tl="J2" linkIndex="3" dir="r" state="O"/>
    <connection from="J3J2" to="J2J1" fromLane="0" toLane="0" via=":J2_4_0" tl="J2" linkIndex="4" dir="s" state="O"/>
    <connection from="J3J2" to="J2J1" fromLane="1" toLane="1" via=":J2_4_1" tl="J2" linkIndex="5" dir="s" state="O"/>
    <connection from="J3J2" to="J2S2" fromLane="1" toLane="0" via=":J2_6_0" tl="J2" linkIndex="6" dir="l" state="o"/>
    <connection from="J3J4" to="J4S4" fromLane="0" toLane="0" via=":J4_10_0" tl="J4" linkIndex="10" dir="r" state="O"/>
    <connection from="J3J4" to="J4E" fromLane="0" toLane="0" via=":J4_11_0" tl="J4" linkIndex="11" dir="s" state="O"/>
    <connection from="J3J4" to="J4E" fromLane="1" toLane="1" via=":J4_11_1" tl="J4" linkIndex="12" dir="s" state="O"/>
    <connection from="J3J4" to="J4N4" fromLane="1" toLane="0" via=":J4_13_0" tl="J4" linkIndex="13" dir="l" state="o"/>
    <connection from="J4J3" to="J3N3" fromLane="0" toLane="0" via=":J3_3_0" tl="J3" linkIndex="3" dir="r" state="O"/>
    <connection from="J4J3" to="J3J2" fromLane="0" toLane="0" via=":J3_4_0" tl="J3" linkIndex="4" dir="s" state="O"/>
    <connection from="J4J3" to="J3J2" fromLane="1" toLane="1" via=":J3_4_1" tl="J3" linkIndex="5" dir="s" state="O"/>
    <connection from="J4J3" to="J3S3" fromLane="1" toLane="0" via=":J3_6_0" tl="J3" linkIndex="6" dir="l" state="o"/>
    <connection from="N0J0" to="J0W" fromLane="0" toLane="0" via=":J0_0_0" tl="J0" linkIndex="0" dir="r" state="o"/>
    <connection from="N0J0" to="J0S0" fromLane="0" toLane="0" via=":J0_1_0" tl="J0" linkIndex="1" dir="s" state="o"/>
    <connection from="N0J0" to="J0J1" fromLane="0" toLane="1" via=":J0_2_0" tl="J0" linkIndex="2" dir="l" state="o"/>
    <connection from="N1J1" to="J1J0" fromLane="0" toLane="0" via=":J1_0_0" tl="J1" linkIndex="0" dir="r" state="o"/>
    <connection from="N1J1" to="J1S1" fromLane="0" toLane="0" via=":J1_1_0" tl="J1" linkIndex="1" dir="s" state="o"/>
    <connection from="N1J1" to="J1J2" fromLane="0" toLane="1" via=":J1_2_0" tl="J1" linkIndex="2" dir="l" state="o"/>
    <connection from="N2J2" to="J2J1" fromLane="0" toLane="0" via=":J2_0_0" tl="J2" linkIndex="0" dir="r" state="o"/>
    <connection from="N2J2" to="J2S2" fromLane="0" toLane="0" via=":J2_1_0" tl="J2" linkIndex="1" dir="s" state="o"/>
    <connection from="N2J2" to="J2J3" fromLane="0" toLane="1" via=":J2_2_0" tl="J2" linkIndex="2" dir="l" state="o"/>
    <connection from="N3J3" to="J3J2" fromLane="0" toLane="0" via=":J3_0_0" tl="J3" linkIndex="0" dir="r" state="o"/>
    <connection from="N3J3" to="J3S3" fromLane="0" toLane="0" via=":J3_1_0" tl="J3" linkIndex="1" dir="s" state="o"/>
    <connection from="N3J3" to="J3J4" fromLane="0" toLane="1" via=":J3_2_0" tl="J3" linkIndex="2" dir="l" state="o"/>
    <connection from="N4J4" to="J4J3" fromLane="0" toLane="0" via=":J4_0_0" tl="J4" linkIndex="0" dir="r" state="o"/>
    <connection from="N4J4" to="J4S4" fromLane="0" toLane="0" via=":J4_1_0" tl="J4" linkIndex="1" dir="s" state="o"/>
    <connection from="N4J4" to="J4E" fromLane="0" toLane="1" via=":J4_2_0" tl="J4" linkIndex="2" dir="l" state="o"/>
    <connection from="S0J0" to="J0J1" fromLane="0" toLane="0" via=":J0_7_0" tl="J0" linkIndex="7" dir="r" state="o"/>
    <connection from="S0J0" to="J0N0" fromLane="0" toLane="0" via=":J0_8_0" tl="J0" linkIndex="8" dir="s" state="o"/>
    <connection from="S0J0" to="J0W" fromLane="0" toLane="1" via=":J0_9_0" tl="J0" linkIndex="9" dir="l" state="o"/>
    <connection from="S1J1" to="J1J2" fromLane="0" toLane="0" via=":J1_7_0" tl="J1" linkIndex="7" dir="r" state="o"/>
    <connection from="S1J1" to="J1N1" fromLane="0" toLane="0" via=":J1_8_0" tl="J1" linkIndex="8" dir="s" state="o"/>
    <connection from="S1J1" to="J1J0" fromLane="0" toLane="1" via=":J1_9_0" tl="J1" linkIndex="9" dir="l" state="o"/>
    <connection from="S2J2" to="J2J3" fromLane="0" toLane="0" via=":J2_7_0" tl="J2" linkIndex="7" dir="r" state="o"/>
    <connection from="S2J2" to="J2N2" fromLane="0" toLane="0" via=":J2_8_0" tl="J2" linkIndex="8" dir="s" state="o"/>
    <connection from="S2J2" to="J2J1" fromLane="0" toLane="1" via=":J2_9_0" tl="J2" linkIndex="9" dir="l" state="o"/>
    <connection from="S3J3" to="J3J4" fromLane="0" toLane="0" via=":J3_7_0" tl="J3" linkIndex="7" dir="r" state="o"/>
    <connection from="S3J3" to="J3N3" fromLane="0" toLane="0" via=":J3_8_0" tl="J3" linkIndex="8" dir="s" state="o"/>
    <connection from="S3J3" to="J3J2" fromLane="0" toLane="1" via=":J3_9_0" tl="J3" linkIndex="9" dir="l" state="o"/>
    <connection from="S4J4" to="J4E" fromLane="0" toLane="0" via=":J4_7_0" tl="J4" linkIndex="7" dir="r" state="o"/>
    <connection from="S4J4" to="J4N4" fromLane="0" toLane="0" via=":J4_8_0" tl="J4" linkIndex="8" dir="s" state="o"/>
    <connection from="S4J4" to="J4J3" fromLane="0" toLane="1" via=":J4_9_0" tl="J4" linkIndex="9" dir="l" state="o"/>
    <connection from="WJ0" to="J0S0" fromLane="0" toLane="0" via=":J0_10_0" tl="J0" linkIndex="10" dir="r" state="O"/>
    <connection from="WJ0" to="J0J1" fromLane="0" toLane="0" via=":J0_11_0" tl="J0" linkIndex="11" dir="s" state="O"/>
    <connection from="WJ0" to="J0J1" fromLane="1" toLane="1" via=":J0_11_1" tl="J0" linkIndex="12" dir="s" state="O"/>
    <connection from="WJ0" to="J0N0" fromLane="1" toLane="0" via=":J0_13_0" tl="J0" linkIndex="13" dir="l" state="o"/>

    <connection from=":J0_0" to="J0W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J0_1" to="J0S0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J0_2" to="J0J1" fromLane="0" toLane="1" via=":J0_14_0" dir="l" state="m"/>
    <connection from=":J0_14" to="J0J1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J0_3" to="J0N0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J0_4" to="J0W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J0_4" to="J0W" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J0_6" to="J0S0" fromLane="0" toLane="0" via=":J0_15_0" dir="l" state="m"/>
    <connection from=":J0_15" to="J0S0" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J0_7" to="J0J1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J0_8" to="J0N0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J0_9" to="J0W" fromLane="0" toLane="1" via=":J0_16_0" dir="l" state="m"/>
    <connection from=":J0_16" to="J0W" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J0_10" to="J0S0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J0_11" to="J0J1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J0_11" to="J0J1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J0_13" to="J0N0" fromLane="0" toLane="0" via=":J0_17_0" dir="l" state="m"/>
    <connection from=":J0_17" to="J0N0" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J1_0" to="J1J0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_1" to="J1S1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_2" to="J1J2" fromLane="0" toLane="1" via=":J1_14_0" dir="l" state="m"/>
    <connection from=":J1_14" to="J1J2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J1_3" to="J1N1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_4" to="J1J0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_4" to="J1J0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J1_6" to="J1S1" fromLane="0" toLane="0" via=":J1_15_0" dir="l" state="m"/>
    <connection from=":J1_15" to="J1S1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J1_7" to="J1J2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_8" to="J1N1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_9" to="J1J0" fromLane="0" toLane="1" via=":J1_16_0" dir="l" state="m"/>
    <connection from=":J1_16" to="J1J0" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J1_10" to="J1S1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_11" to="J1J2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_11" to="J1J2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J1_13" to="J1N1" fromLane="0" toLane="0" via=":J1_17_0" dir="l" state="m"/>
    <connection from=":J1_17" to="J1N1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_0" to="J2J1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_1" to="J2S2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_2" to="J2J3" fromLane="0" toLane="1" via=":J2_14_0" dir="l" state="m"/>
    <connection from=":J2_14" to="J2J3" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J2_3" to="J2N2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_4" to="J2J1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_4" to="J2J1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J2_6" to="J2S2" fromLane="0" toLane="0" via=":J2_15_0" dir="l" state="m"/>
    <connection from=":J2_15" to="J2S2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_7" to="J2J3" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_8" to="J2N2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_9" to="J2J1" fromLane="0" toLane="1" via=":J2_16_0" dir="l" state="m"/>
    <connection from=":J2_16" to="J2J1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J2_10" to="J2S2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_11" to="J2J3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_11" to="J2J3" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J2_13" to="J2N2" fromLane="0" toLane="0" via=":J2_17_0" dir="l" state="m"/>
    <connection from=":J2_17" to="J2N2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J3_0" to="J3J2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J3_1" to="J3S3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J3_2" to="J3J4" fromLane="0" toLane="1" via=":J3_14_0" dir="l" state="m"/>
    <connection from=":J3_14" to="J3J4" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J3_3" to="J3N3" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J3_4" to="J3J2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J3_4" to="J3J2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J3_6" to="J3S3" fromLane="0" toLane="0" via=":J3_15_0" dir="l" state="m"/>
    <connection from=":J3_15" to="J3S3" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J3_7" to="J3J4" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J3_8" to="J3N3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J3_9" to="J3J2" fromLane="0" toLane="1" via=":J3_16_0" dir="l" state="m"/>
    <connection from=":J3_16" to="J3J2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J3_10" to="J3S3" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J3_11" to="J3J4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J3_11" to="J3J4" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J3_13" to="J3N3" fromLane="0" toLane="0" via=":J3_17_0" dir="l" state="m"/>
    <connection from=":J3_17" to="J3N3" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J4_0" to="J4J3" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J4_1" to="J4S4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J4_2" to="J4E" fromLane="0" toLane="1" via=":J4_14_0" dir="l" state="m"/>
    <connection from=":J4_14" to="J4E" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J4_3" to="J4N4" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J4_4" to="J4J3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J4_4" to="J4J3" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J4_6" to="J4S4" fromLane="0" toLane="0" via=":J4_15_0" dir="l" state="m"/>
    <connection from=":J4_15" to="J4S4" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J4_7" to="J4E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J4_8" to="J4N4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J4_9" to="J4J3" fromLane="0" toLane="1" via=":J4_16_0" dir="l" state="m"/>
    <connection from=":J4_16" to="J4J3" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J4_10" to="J4S4" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J4_11" to="J4E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J4_11" to="J4E" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":J4_13" to="J4N4" fromLane="0" toLane="0" via=":J4_17_0" dir="l" state="m"/>
    <connection from=":J4_17" to="J4N4" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
