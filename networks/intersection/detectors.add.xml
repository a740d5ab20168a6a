<?xml version="1.0" encoding="UTF-8"?>
<!-- E1 induction loops on the exit lanes of intersection; period [s], pos [m] from the lane start. -->
<additional>
    <inductionLoop id="e1_east_out_0" lane="east_out_0" pos="369.60" period="60" file="e1.out.xml"/>
    <inductionLoop id="e1_north_out_0" lane="north_out_0" pos="369.60" period="60" file="e1.out.xml"/>
    <inductionLoop id="e1_north_out_1" lane="north_out_1" pos="369.60" period="60" file="e1.out.xml"/>
    <inductionLoop id="e1_south_out_0" lane="south_out_0" pos="369.60" period="60" file="e1.out.xml"/>
    <inductionLoop id="e1_south_out_1" lane="south_out_1" pos="369.60" period="60" file="e1.out.xml"/>
    <inductionLoop id="e1_west_out_0" lane="west_out_0" pos="369.60" period="60" file="e1.out.xml"/>
</additional>
