<!-- acc_sumo network source; regenerate with acc_sumo.sumo.networks -->
<edges>
    <edge id="hw_in" from="A" to="B" numLanes="2" speed="33.0"/>
    <edge id="ramp" from="R" to="B" numLanes="1" speed="25.0"/>
    <edge id="merge" from="B" to="C" numLanes="3" speed="33.0"/>
    <edge id="hw_out" from="C" to="D" numLanes="2" speed="33.0"/>
</edges>
