<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane connections of the intersection's main road. The single approach lane continues only into lane 0
     of the widened edge, so a left-turner enters the pocket (lane 1) by a lane change; the pocket leads
     only to the left turn (into lane 1 of the side road), lane 0 to the through and the right-turn exits (the
     right turn into lane 0 of the side road), so a left turn and the opposing right turn never share a
     lane. The side road's single lane takes every turn but the U-turn; its through traffic goes into lane 0. -->
<connections>
    <connection from="west_in"   to="west_near" fromLane="0" toLane="0"/>
    <connection from="west_near" to="east_out"  fromLane="0" toLane="0"/>
    <connection from="west_near" to="south_out" fromLane="0" toLane="0"/>
    <connection from="west_near" to="north_out" fromLane="1" toLane="1"/>
    <connection from="east_in"   to="east_near" fromLane="0" toLane="0"/>
    <connection from="east_near" to="west_out"  fromLane="0" toLane="0"/>
    <connection from="east_near" to="north_out" fromLane="0" toLane="0"/>
    <connection from="east_near" to="south_out" fromLane="1" toLane="1"/>
    <connection from="north_in"  to="west_out"  fromLane="0" toLane="0"/>
    <connection from="north_in"  to="south_out" fromLane="0" toLane="0"/>
    <connection from="north_in"  to="east_out"  fromLane="0" toLane="0"/>
    <connection from="south_in"  to="east_out"  fromLane="0" toLane="0"/>
    <connection from="south_in"  to="north_out" fromLane="0" toLane="0"/>
    <connection from="south_in"  to="west_out"  fromLane="0" toLane="0"/>
</connections>
