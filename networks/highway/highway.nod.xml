<!-- acc_sumo network source; regenerate with acc_sumo.sumo.networks -->
<nodes>
    <node id="A" x="0.0" y="0.0" type="priority"/>
    <node id="B" x="2000.0" y="0.0" type="priority"/>
    <node id="C" x="2300.0" y="0.0" type="priority"/>
    <node id="D" x="6300.0" y="0.0" type="priority"/>
    <node id="R" x="1500.0" y="-120.0" type="priority"/>
</nodes>
