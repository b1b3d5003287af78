<nodes>
  <node id="C" x="0" y="0" type="traffic_light"/>
  <node id="N" x="0.0" y="200.0" type="priority"/>
  <node id="S" x="0.0" y="-200.0" type="priority"/>
  <node id="E" x="200.0" y="0.0" type="priority"/>
  <node id="W" x="-200.0" y="0.0" type="priority"/>
</nodes>
