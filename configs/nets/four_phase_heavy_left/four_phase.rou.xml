<routes>
  <flow id="NS" from="N2C" to="C2S" begin="0" end="100000" probability="0.035" departLane="best" departSpeed="max"/>
  <flow id="NW" from="N2C" to="C2W" begin="0" end="100000" probability="0.015" departLane="best" departSpeed="max"/>
  <flow id="NE" from="N2C" to="C2E" begin="0" end="100000" probability="0.02" departLane="best" departSpeed="max"/>
  <flow id="SN" from="S2C" to="C2N" begin="0" end="100000" probability="0.035" departLane="best" departSpeed="max"/>
  <flow id="SE" from="S2C" to="C2E" begin="0" end="100000" probability="0.015" departLane="best" departSpeed="max"/>
  <flow id="SW" from="S2C" to="C2W" begin="0" end="100000" probability="0.02" departLane="best" departSpeed="max"/>
  <flow id="EW" from="E2C" to="C2W" begin="0" end="100000" probability="0.0875" departLane="best" departSpeed="max"/>
  <flow id="EN" from="E2C" to="C2N" begin="0" end="100000" probability="0.02" departLane="best" departSpeed="max"/>
  <flow id="ES" from="E2C" to="C2S" begin="0" end="100000" probability="0.06" departLane="best" departSpeed="max"/>
  <flow id="WE" from="W2C" to="C2E" begin="0" end="100000" probability="0.0875" departLane="best" departSpeed="max"/>
  <flow id="WS" from="W2C" to="C2S" begin="0" end="100000" probability="0.02" departLane="best" departSpeed="max"/>
  <flow id="WN" from="W2C" to="C2N" begin="0" end="100000" probability="0.06" departLane="best" departSpeed="max"/>
</routes>
