<?xml version="1.0" encoding="UTF-8"?>
<!-- Edges of the intersection. Main road (east-west), priority 3: one lane per direction, widening to two
     lanes on the last 200 m before the junction ("west_near", "east_near"), where lane 1 is a left-turn
     pocket (left only) and lane 0 carries through and right-turning traffic (connections in
     intersection.con.xml). Side road (north-south), priority 1, so it yields at the
     priority junction "center": 1 lane towards the junction, 2 lanes away from it, so that a main-road left
     turn (into lane 1) and the opposing right turn (into lane 0) do not merge into one lane. speed [m/s] (13.89 m/s = 50 km/h), lane width [m]. No U-turns. -->
<edges>
    <edge id="west_in"   from="west"       to="west_taper" numLanes="1" speed="13.89" width="3.20" priority="3"/>
    <edge id="west_near" from="west_taper" to="center"     numLanes="2" speed="13.89" width="3.20" priority="3"/>
    <edge id="west_out"  from="center"     to="west"       numLanes="1" speed="13.89" width="3.20" priority="3"/>
    <edge id="east_in"   from="east"       to="east_taper" numLanes="1" speed="13.89" width="3.20" priority="3"/>
    <edge id="east_near" from="east_taper" to="center"     numLanes="2" speed="13.89" width="3.20" priority="3"/>
    <edge id="east_out"  from="center"     to="east"       numLanes="1" speed="13.89" width="3.20" priority="3"/>
    <edge id="south_in"  from="south"      to="center"     numLanes="1" speed="13.89" width="3.20" priority="1"/>
    <edge id="south_out" from="center"     to="south"      numLanes="2" speed="13.89" width="3.20" priority="1"/>
    <edge id="north_in"  from="north"      to="center"     numLanes="1" speed="13.89" width="3.20" priority="1"/>
    <edge id="north_out" from="center"     to="north"      numLanes="2" speed="13.89" width="3.20" priority="1"/>
</edges>
