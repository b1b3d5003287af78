<routes>
  <!-- grid2x2.rou.xml: built by launch/build_networks.py; 24 origin-destination pairs drawn by randomTrips.py (seed 42), 600 veh/h in all -->
  <flow id="f0" begin="0" end="300" period="exp(0.00694444)" from="right1B1" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f1" begin="0" end="300" period="exp(0.00694444)" from="left0A0" to="A0left0" departLane="best" departSpeed="max"/>
  <flow id="f2" begin="0" end="300" period="exp(0.00694444)" from="right1B1" to="B0right0" departLane="best" departSpeed="max"/>
  <flow id="f3" begin="0" end="300" period="exp(0.00694444)" from="top1B1" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f4" begin="0" end="300" period="exp(0.00694444)" from="left1A1" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f5" begin="0" end="300" period="exp(0.00694444)" from="bottom1B0" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f6" begin="0" end="300" period="exp(0.00694444)" from="bottom0A0" to="A0left0" departLane="best" departSpeed="max"/>
  <flow id="f7" begin="0" end="300" period="exp(0.00694444)" from="right1B1" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f8" begin="0" end="300" period="exp(0.00694444)" from="bottom1B0" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f9" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f10" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="B0right0" departLane="best" departSpeed="max"/>
  <flow id="f11" begin="0" end="300" period="exp(0.00694444)" from="left0A0" to="A0left0" departLane="best" departSpeed="max"/>
  <flow id="f12" begin="0" end="300" period="exp(0.00694444)" from="top1B1" to="A1left1" departLane="best" departSpeed="max"/>
  <flow id="f13" begin="0" end="300" period="exp(0.00694444)" from="bottom0A0" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f14" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f15" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="B0right0" departLane="best" departSpeed="max"/>
  <flow id="f16" begin="0" end="300" period="exp(0.00694444)" from="right0B0" to="B1top1" departLane="best" departSpeed="max"/>
  <flow id="f17" begin="0" end="300" period="exp(0.00694444)" from="left1A1" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f18" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f19" begin="0" end="300" period="exp(0.00694444)" from="top0A1" to="B0bottom1" departLane="best" departSpeed="max"/>
  <flow id="f20" begin="0" end="300" period="exp(0.00694444)" from="right1B1" to="A0bottom0" departLane="best" departSpeed="max"/>
  <flow id="f21" begin="0" end="300" period="exp(0.00694444)" from="bottom1B0" to="A1left1" departLane="best" departSpeed="max"/>
  <flow id="f22" begin="0" end="300" period="exp(0.00694444)" from="bottom0A0" to="A0left0" departLane="best" departSpeed="max"/>
  <flow id="f23" begin="0" end="300" period="exp(0.00694444)" from="bottom0A0" to="A1left1" departLane="best" departSpeed="max"/>
</routes>
