<!-- acc_sumo network source; regenerate with acc_sumo.sumo.networks -->
<connections>
    <connection from="hw_in" to="merge" fromLane="0" toLane="1"/>
    <connection from="hw_in" to="merge" fromLane="1" toLane="2"/>
    <connection from="ramp" to="merge" fromLane="0" toLane="0"/>
    <connection from="merge" to="hw_out" fromLane="1" toLane="0"/>
    <connection from="merge" to="hw_out" fromLane="2" toLane="1"/>
</connections>
