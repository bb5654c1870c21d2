<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-14T20:35:31.227105+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/networks/ring/ring.nod.xml"/>
        <edge-files value="/work/main/networks/ring/ring.edg.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/ring/ring.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="-47.75,-47.75,47.75,47.75" origBoundary="-47.75,-47.75,47.75,47.75" projParameter="!"/>

    <edge id=":n0_0" function="internal">
        <lane id=":n0_0_0" index="0" speed="30.00" length="0.16" shape="49.35,-0.08 49.35,-0.03 49.35,0.00 49.35,0.03 49.35,0.08"/>
    </edge>
    <edge id=":n1_0" function="internal">
        <lane id=":n1_0_0" index="0" speed="30.00" length="0.16" shape="0.08,49.35 0.03,49.35 -0.00,49.35 -0.03,49.35 -0.08,49.35"/>
    </edge>
    <edge id=":n2_0" function="internal">
        <lane id=":n2_0_0" index="0" speed="30.00" length="0.16" shape="-49.35,0.08 -49.35,0.03 -49.35,-0.00 -49.35,-0.03 -49.35,-0.08"/>
    </edge>
    <edge id=":n3_0" function="internal">
        <lane id=":n3_0_0" index="0" speed="30.00" length="0.16" shape="-0.08,-49.35 -0.03,-49.35 0.00,-49.35 0.03,-49.35 0.08,-49.35"/>
    </edge>

    <edge id="r0" from="n0" to="n1" priority="-1" shape="47.75,0.00 47.52,4.68 46.83,9.32 45.69,13.86 44.11,18.27 42.11,22.51 39.70,26.53 36.91,30.29 33.76,33.76 30.29,36.91 26.53,39.70 22.51,42.11 18.27,44.11 13.86,45.69 9.32,46.83 4.68,47.52 0.00,47.75">
        <lane id="r0_0" index="0" speed="30.00" length="77.33" shape="49.35,0.08 49.11,4.84 48.40,9.63 47.22,14.33 45.59,18.88 43.52,23.26 41.03,27.42 38.15,31.31 34.89,34.89 31.31,38.15 27.42,41.03 23.26,43.52 18.88,45.59 14.33,47.22 9.63,48.40 4.84,49.11 0.08,49.35"/>
    </edge>
    <edge id="r1" from="n1" to="n2" priority="-1" shape="0.00,47.75 -4.68,47.52 -9.32,46.83 -13.86,45.69 -18.27,44.11 -22.51,42.11 -26.53,39.70 -30.29,36.91 -33.76,33.76 -36.91,30.29 -39.70,26.53 -42.11,22.51 -44.11,18.27 -45.69,13.86 -46.83,9.32 -47.52,4.68 -47.75,0.00">
        <lane id="r1_0" index="0" speed="30.00" length="77.33" shape="-0.08,49.35 -4.84,49.11 -9.63,48.40 -14.33,47.22 -18.88,45.59 -23.26,43.52 -27.42,41.03 -31.31,38.15 -34.89,34.89 -38.15,31.31 -41.03,27.42 -43.52,23.26 -45.59,18.88 -47.22,14.33 -48.40,9.63 -49.11,4.84 -49.35,0.08"/>
    </edge>
    <edge id="r2" from="n2" to="n3" priority="-1" shape="-47.75,0.00 -47.52,-4.68 -46.83,-9.32 -45.69,-13.86 -44.11,-18.27 -42.11,-22.51 -39.70,-26.53 -36.91,-30.29 -33.76,-33.76 -30.29,-36.91 -26.53,-39.70 -22.51,-42.11 -18.27,-44.11 -13.86,-45.69 -9.32,-46.83 -4.68,-47.52 0.00,-47.75">
        <lane id="r2_0" index="0" speed="30.00" length="77.33" shape="-49.35,-0.08 -49.11,-4.84 -48.40,-9.63 -47.22,-14.33 -45.59,-18.88 -43.52,-23.26 -41.03,-27.42 -38.15,-31.31 -34.89,-34.89 -31.31,-38.15 -27.42,-41.03 -23.26,-43.52 -18.88,-45.59 -14.33,-47.22 -9.63,-48.40 -4.84,-49.11 -0.08,-49.35"/>
    </edge>
    <edge id="r3" from="n3" to="n0" priority="-1" shape="0.00,-47.75 4.68,-47.52 9.32,-46.83 13.86,-45.69 18.27,-44.11 22.51,-42.11 26.53,-39.70 30.29,-36.91 33.76,-33.76 36.91,-30.29 39.70,-26.53 42.11,-22.51 44.11,-18.27 45.69,-13.86 46.83,-9.32 47.52,-4.68 47.75,0.00">
        <lane id="r3_0" index="0" speed="30.00" length="77.33" shape="0.08,-49.35 4.84,-49.11 9.63,-48.40 14.33,-47.22 18.88,-45.59 23.26,-43.52 27.42,-41.03 31.31,-38.15 34.89,-34.89 38.15,-31.31 41.03,-27.42 43.52,-23.26 45.59,-18.88 47.22,-14.33 48.40,-9.63 49.11,-4.84 49.35,-0.08"/>
    </edge>

    <junction id="n0" type="priority" x="47.75" y="0.00" incLanes="r3_0" intLanes=":n0_0_0" shape="50.95,-0.16 47.75,0.00 50.95,0.16 50.95,0.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="n1" type="priority" x="0.00" y="47.75" incLanes="r0_0" intLanes=":n1_0_0" shape="0.16,50.95 -0.00,47.75 -0.16,50.95 -0.00,50.95">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="n2" type="priority" x="-47.75" y="0.00" incLanes="r1_0" intLanes=":n2_0_0" shape="-50.95,0.16 -47.75,-0.00 -50.95,-0.16 -50.95,-0.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="n3" type="priority" x="0.00" y="-47.75" incLanes="r2_0" intLanes=":n3_0_0" shape="0.00,-47.75 0.16,-50.95 0.00,-50.95 -0.09,-50.95">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>

    <connection from="r0" to="r1" fromLane="0" toLane="0" via=":n1_0_0" dir="s" state="M"/>
    <connection from="r1" to="r2" fromLane="0" toLane="0" via=":n2_0_0" dir="s" state="M"/>
    <connection from="r2" to="r3" fromLane="0" toLane="0" via=":n3_0_0" dir="s" state="M"/>
    <connection from="r3" to="r0" fromLane="0" toLane="0" via=":n0_0_0" dir="s" state="M"/>

    <connection from=":n0_0" to="r0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n1_0" to="r1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n2_0" to="r2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n3_0" to="r3" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
