<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-14T20:35:31.339859+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/networks/highway/highway.nod.xml"/>
        <edge-files value="/work/main/networks/highway/highway.edg.xml"/>
        <connection-files value="/work/main/networks/highway/highway.con.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/highway/highway.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

    <random_number>
        <seed value="0"/>
    </random_number>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,-120.00,6300.00,0.00" origBoundary="0.00,-120.00,6300.00,0.00" projParameter="!"/>

    <edge id=":B_0" function="internal">
        <lane id=":B_0_0" index="0" speed="29.00" length="3.37" shape="1971.88,-8.39 1972.85,-8.17 1973.53,-8.05 1974.21,-8.01 1975.21,-8.00"/>
    </edge>
    <edge id=":B_1" function="internal">
        <lane id=":B_1_0" index="0" speed="33.00" length="3.38" shape="1971.83,-4.80 1975.21,-4.80"/>
        <lane id=":B_1_1" index="1" speed="33.00" length="3.38" shape="1971.83,-1.60 1975.21,-1.60"/>
    </edge>
    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="33.00" length="8.00" shape="2296.00,-4.80 2304.00,-4.80"/>
        <lane id=":C_0_1" index="1" speed="33.00" length="8.00" shape="2296.00,-1.60 2304.00,-1.60"/>
    </edge>

    <edge id="hw_in" from="A" to="B" priority="-1">
        <lane id="hw_in_0" index="0" speed="33.00" length="1971.83" shape="0.00,-4.80 1971.83,-4.80"/>
        <lane id="hw_in_1" index="1" speed="33.00" length="1971.83" shape="0.00,-1.60 1971.83,-1.60"/>
    </edge>
    <edge id="hw_out" from="C" to="D" priority="-1">
        <lane id="hw_out_0" index="0" speed="33.00" length="3996.00" shape="2304.00,-4.80 6300.00,-4.80"/>
        <lane id="hw_out_1" index="1" speed="33.00" length="3996.00" shape="2304.00,-1.60 6300.00,-1.60"/>
    </edge>
    <edge id="merge" from="B" to="C" priority="-1">
        <lane id="merge_0" index="0" speed="33.00" length="320.79" acceleration="1" shape="1975.21,-8.00 2296.00,-8.00"/>
        <lane id="merge_1" index="1" speed="33.00" length="320.79" shape="1975.21,-4.80 2296.00,-4.80"/>
        <lane id="merge_2" index="2" speed="33.00" length="320.79" shape="1975.21,-1.60 2296.00,-1.60"/>
    </edge>
    <edge id="ramp" from="R" to="B" priority="-1">
        <lane id="ramp_0" index="0" speed="25.00" length="484.90" shape="1500.37,-121.56 1971.88,-8.39"/>
    </edge>

    <junction id="A" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-6.40"/>
    <junction id="B" type="priority" x="2000.00" y="0.00" incLanes="ramp_0 hw_in_0 hw_in_1" intLanes=":B_0_0 :B_1_0 :B_1_1" shape="1975.21,0.00 1975.21,-9.60 1974.10,-9.61 1973.72,-9.64 1973.33,-9.70 1972.87,-9.80 1972.25,-9.95 1971.51,-6.84 1971.83,-6.40 1971.83,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="C" type="priority" x="2300.00" y="0.00" incLanes="merge_0 merge_1 merge_2" intLanes=":C_0_0 :C_0_1" shape="2304.00,0.00 2304.00,-6.40 2300.97,-7.23 2299.03,-8.77 2297.79,-9.36 2296.00,-9.60 2296.00,0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="D" type="dead_end" x="6300.00" y="0.00" incLanes="hw_out_0 hw_out_1" intLanes="" shape="6300.00,-6.40 6300.00,0.00"/>
    <junction id="R" type="dead_end" x="1500.00" y="-120.00" incLanes="" intLanes="" shape="1500.00,-120.00 1500.75,-123.11"/>

    <connection from="hw_in" to="merge" fromLane="0" toLane="1" via=":B_1_0" dir="s" state="M"/>
    <connection from="hw_in" to="merge" fromLane="1" toLane="2" via=":B_1_1" dir="s" state="M"/>
    <connection from="merge" to="hw_out" fromLane="1" toLane="0" via=":C_0_0" dir="s" state="M"/>
    <connection from="merge" to="hw_out" fromLane="2" toLane="1" via=":C_0_1" dir="s" state="M"/>
    <connection from="ramp" to="merge" fromLane="0" toLane="0" via=":B_0_0" dir="s" state="M"/>

    <connection from=":B_0" to="merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B_1" to="merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":B_1" to="merge" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":C_0" to="hw_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_0" to="hw_out" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
