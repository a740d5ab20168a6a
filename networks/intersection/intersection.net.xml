<?xml version="1.0" encoding="UTF-8"?>
<!-- Built by cosim.sumo.netbuild (python -m cosim.sumo.netbuild intersection) from intersection.nod.xml, intersection.edg.xml, intersection.con.xml
     with the netconvert options NETCONVERT_OPTIONS of cosim/sumo/netbuild.py. -->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,800.00,800.00" origBoundary="0.00,0.00,800.00,800.00" projParameter="!"/>

    <edge id=":center_0" function="internal">
        <lane id=":center_0_0" index="0" speed="8.00" length="14.19" width="3.20" shape="398.40,410.40 397.85,406.55 396.20,403.80 393.45,402.15 389.60,401.60"/>
    </edge>
    <edge id=":center_1" function="internal">
        <lane id=":center_1_0" index="0" speed="13.89" length="21.09" width="3.20" shape="398.40,410.40 397.90,406.45 396.80,401.88 395.70,396.37 395.20,389.60"/>
    </edge>
    <edge id=":center_2" function="internal">
        <lane id=":center_2_0" index="0" speed="9.26" length="19.35" width="3.20" shape="398.40,410.40 399.15,405.15 401.40,401.40 405.15,399.15 410.40,398.40"/>
    </edge>
    <edge id=":center_3" function="internal">
        <lane id=":center_3_0" index="0" speed="6.51" length="9.03" width="3.20" shape="410.40,404.80 407.95,405.15 406.20,406.20 405.15,407.95 404.80,410.40"/>
    </edge>
    <edge id=":center_4" function="internal">
        <lane id=":center_4_0" index="0" speed="13.89" length="21.09" width="3.20" shape="410.40,404.80 403.63,404.30 398.12,403.20 393.55,402.10 389.60,401.60"/>
    </edge>
    <edge id=":center_5" function="internal">
        <lane id=":center_5_0" index="0" speed="9.26" length="7.32" width="3.20" shape="410.40,401.60 405.15,400.85 403.42,399.81"/>
    </edge>
    <edge id=":center_12" function="internal">
        <lane id=":center_12_0" index="0" speed="9.26" length="12.03" width="3.20" shape="403.42,399.81 401.40,398.60 399.15,394.85 398.40,389.60"/>
    </edge>
    <edge id=":center_6" function="internal">
        <lane id=":center_6_0" index="0" speed="8.00" length="14.19" width="3.20" shape="401.60,389.60 402.15,393.45 403.80,396.20 406.55,397.85 410.40,398.40"/>
    </edge>
    <edge id=":center_7" function="internal">
        <lane id=":center_7_0" index="0" speed="13.89" length="21.09" width="3.20" shape="401.60,389.60 402.10,393.55 403.20,398.12 404.30,403.63 404.80,410.40"/>
    </edge>
    <edge id=":center_8" function="internal">
        <lane id=":center_8_0" index="0" speed="9.26" length="19.35" width="3.20" shape="401.60,389.60 400.85,394.85 398.60,398.60 394.85,400.85 389.60,401.60"/>
    </edge>
    <edge id=":center_9" function="internal">
        <lane id=":center_9_0" index="0" speed="6.51" length="9.03" width="3.20" shape="389.60,395.20 392.05,394.85 393.80,393.80 394.85,392.05 395.20,389.60"/>
    </edge>
    <edge id=":center_10" function="internal">
        <lane id=":center_10_0" index="0" speed="13.89" length="21.09" width="3.20" shape="389.60,395.20 396.37,395.70 401.88,396.80 406.45,397.90 410.40,398.40"/>
    </edge>
    <edge id=":center_11" function="internal">
        <lane id=":center_11_0" index="0" speed="9.26" length="7.32" width="3.20" shape="389.60,398.40 394.85,399.15 396.58,400.19"/>
    </edge>
    <edge id=":center_13" function="internal">
        <lane id=":center_13_0" index="0" speed="9.26" length="12.03" width="3.20" shape="396.58,400.19 398.60,401.40 400.85,405.15 401.60,410.40"/>
    </edge>
    <edge id=":east_taper_0" function="internal">
        <lane id=":east_taper_0_0" index="0" speed="13.89" length="8.81" width="3.20" shape="604.00,401.60 601.54,402.10 600.00,403.20 598.46,404.30 596.00,404.80"/>
    </edge>
    <edge id=":west_taper_0" function="internal">
        <lane id=":west_taper_0_0" index="0" speed="13.89" length="8.81" width="3.20" shape="196.00,398.40 198.46,397.90 200.00,396.80 201.54,395.70 204.00,395.20"/>
    </edge>

    <edge id="east_in" from="east" to="east_taper" priority="3">
        <lane id="east_in_0" index="0" speed="13.89" length="196.00" width="3.20" shape="800.00,401.60 604.00,401.60"/>
    </edge>
    <edge id="east_near" from="east_taper" to="center" priority="3">
        <lane id="east_near_0" index="0" speed="13.89" length="185.60" width="3.20" shape="596.00,404.80 410.40,404.80"/>
        <lane id="east_near_1" index="1" speed="13.89" length="185.60" width="3.20" shape="596.00,401.60 410.40,401.60"/>
    </edge>
    <edge id="east_out" from="center" to="east" priority="3">
        <lane id="east_out_0" index="0" speed="13.89" length="389.60" width="3.20" shape="410.40,398.40 800.00,398.40"/>
    </edge>
    <edge id="north_in" from="north" to="center" priority="1">
        <lane id="north_in_0" index="0" speed="13.89" length="389.60" width="3.20" shape="398.40,800.00 398.40,410.40"/>
    </edge>
    <edge id="north_out" from="center" to="north" priority="1">
        <lane id="north_out_0" index="0" speed="13.89" length="389.60" width="3.20" shape="404.80,410.40 404.80,800.00"/>
        <lane id="north_out_1" index="1" speed="13.89" length="389.60" width="3.20" shape="401.60,410.40 401.60,800.00"/>
    </edge>
    <edge id="south_in" from="south" to="center" priority="1">
        <lane id="south_in_0" index="0" speed="13.89" length="389.60" width="3.20" shape="401.60,0.00 401.60,389.60"/>
    </edge>
    <edge id="south_out" from="center" to="south" priority="1">
        <lane id="south_out_0" index="0" speed="13.89" length="389.60" width="3.20" shape="395.20,389.60 395.20,0.00"/>
        <lane id="south_out_1" index="1" speed="13.89" length="389.60" width="3.20" shape="398.40,389.60 398.40,0.00"/>
    </edge>
    <edge id="west_in" from="west" to="west_taper" priority="3">
        <lane id="west_in_0" index="0" speed="13.89" length="196.00" width="3.20" shape="0.00,398.40 196.00,398.40"/>
    </edge>
    <edge id="west_near" from="west_taper" to="center" priority="3">
        <lane id="west_near_0" index="0" speed="13.89" length="185.60" width="3.20" shape="204.00,395.20 389.60,395.20"/>
        <lane id="west_near_1" index="1" speed="13.89" length="185.60" width="3.20" shape="204.00,398.40 389.60,398.40"/>
    </edge>
    <edge id="west_out" from="center" to="west" priority="3">
        <lane id="west_out_0" index="0" speed="13.89" length="389.60" width="3.20" shape="389.60,401.60 0.00,401.60"/>
    </edge>

    <junction id="center" type="priority" x="400.00" y="400.00" incLanes="north_in_0 east_near_0 east_near_1 south_in_0 west_near_0 west_near_1" intLanes=":center_0_0 :center_1_0 :center_2_0 :center_3_0 :center_4_0 :center_12_0 :center_6_0 :center_7_0 :center_8_0 :center_9_0 :center_10_0 :center_13_0" shape="396.80,410.40 406.40,410.40 406.84,408.18 407.40,407.40 408.18,406.84 409.18,406.51 410.40,406.40 410.40,396.80 408.20,396.60 406.40,396.00 405.00,395.00 404.00,393.60 403.40,391.80 403.20,389.60 393.60,389.60 393.16,391.82 392.60,392.60 391.82,393.16 390.82,393.49 389.60,393.60 389.60,403.20 391.80,403.40 393.60,404.00 395.00,405.00 396.00,406.40 396.60,408.20">
        <request index="0"  response="000000010000" foes="000100010000" cont="0"/>
        <request index="1"  response="111000010000" foes="111100010000" cont="0"/>
        <request index="2"  response="110011110000" foes="110011110000" cont="0"/>
        <request index="3"  response="000000000000" foes="000010000000" cont="0"/>
        <request index="4"  response="000000000000" foes="100110000111" cont="0"/>
        <request index="5"  response="010000000000" foes="010110000100" cont="1"/>
        <request index="6"  response="010000000000" foes="010000000100" cont="0"/>
        <request index="7"  response="010000111000" foes="010000111100" cont="0"/>
        <request index="8"  response="110000110011" foes="110000110011" cont="0"/>
        <request index="9"  response="000000000000" foes="000000000010" cont="0"/>
        <request index="10" response="000000000000" foes="000111100110" cont="0"/>
        <request index="11" response="000000010000" foes="000100010110" cont="1"/>
    </junction>
    <junction id="east" type="dead_end" x="800.00" y="400.00" incLanes="east_out_0" intLanes="" shape="800.00,400.00 800.00,396.80 800.00,400.00"/>
    <junction id="east_taper" type="priority" x="600.00" y="400.00" incLanes="east_in_0" intLanes=":east_taper_0_0" shape="604.00,403.20 604.00,400.00 596.00,400.00 596.00,406.40 599.03,405.57 600.97,404.03 602.21,403.44">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="north" type="dead_end" x="400.00" y="800.00" incLanes="north_out_0 north_out_1" intLanes="" shape="400.00,800.00 406.40,800.00 400.00,800.00"/>
    <junction id="south" type="dead_end" x="400.00" y="0.00" incLanes="south_out_0 south_out_1" intLanes="" shape="400.00,0.00 393.60,0.00 400.00,0.00"/>
    <junction id="west" type="dead_end" x="0.00" y="400.00" incLanes="west_out_0" intLanes="" shape="0.00,400.00 0.00,403.20 0.00,400.00"/>
    <junction id="west_taper" type="priority" x="200.00" y="400.00" incLanes="west_in_0" intLanes=":west_taper_0_0" shape="204.00,400.00 204.00,393.60 200.97,394.43 199.03,395.97 197.79,396.56 196.00,396.80 196.00,400.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>

    <junction id=":center_12_0" type="internal" x="403.42" y="399.81" incLanes=":center_5_0 west_near_0" intLanes=":center_1_0 :center_2_0 :center_7_0 :center_8_0 :center_9_0 :center_10_0"/>
    <junction id=":center_13_0" type="internal" x="396.58" y="400.19" incLanes=":center_11_0 east_near_0" intLanes=":center_1_0 :center_2_0 :center_3_0 :center_4_0 :center_7_0 :center_8_0"/>

    <connection from="east_in" to="east_near" fromLane="0" toLane="0" via=":east_taper_0_0" dir="s" state="M"/>
    <connection from="east_near" to="north_out" fromLane="0" toLane="0" via=":center_3_0" dir="r" state="M"/>
    <connection from="east_near" to="west_out" fromLane="0" toLane="0" via=":center_4_0" dir="s" state="M"/>
    <connection from="east_near" to="south_out" fromLane="1" toLane="1" via=":center_5_0" dir="l" state="m"/>
    <connection from="north_in" to="west_out" fromLane="0" toLane="0" via=":center_0_0" dir="r" state="m"/>
    <connection from="north_in" to="south_out" fromLane="0" toLane="0" via=":center_1_0" dir="s" state="m"/>
    <connection from="north_in" to="east_out" fromLane="0" toLane="0" via=":center_2_0" dir="l" state="m"/>
    <connection from="south_in" to="east_out" fromLane="0" toLane="0" via=":center_6_0" dir="r" state="m"/>
    <connection from="south_in" to="north_out" fromLane="0" toLane="0" via=":center_7_0" dir="s" state="m"/>
    <connection from="south_in" to="west_out" fromLane="0" toLane="0" via=":center_8_0" dir="l" state="m"/>
    <connection from="west_in" to="west_near" fromLane="0" toLane="0" via=":west_taper_0_0" dir="s" state="M"/>
    <connection from="west_near" to="south_out" fromLane="0" toLane="0" via=":center_9_0" dir="r" state="M"/>
    <connection from="west_near" to="east_out" fromLane="0" toLane="0" via=":center_10_0" dir="s" state="M"/>
    <connection from="west_near" to="north_out" fromLane="1" toLane="1" via=":center_11_0" dir="l" state="m"/>

    <connection from=":center_0" to="west_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":center_1" to="south_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":center_2" to="east_out" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":center_3" to="north_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":center_4" to="west_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":center_5" to="south_out" fromLane="0" toLane="1" via=":center_12_0" dir="l" state="m"/>
    <connection from=":center_12" to="south_out" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":center_6" to="east_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":center_7" to="north_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":center_8" to="west_out" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":center_9" to="south_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":center_10" to="east_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":center_11" to="north_out" fromLane="0" toLane="1" via=":center_13_0" dir="l" state="m"/>
    <connection from=":center_13" to="north_out" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":east_taper_0" to="east_near" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":west_taper_0" to="west_near" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
