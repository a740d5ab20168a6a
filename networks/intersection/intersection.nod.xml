<?xml version="1.0" encoding="UTF-8"?>
<!-- Unsignalised four-arm intersection (priority road: the east-west main road has right of way, the
     north-south side road yields) with a left-turn pocket on each main-road approach. The arms reach
     400 m from the centre node; the pockets start at the nodes "west_taper" and "east_taper", 200 m from
     the centre. Coordinates in metres (SUMO network frame: x east, y north). Rebuild: see
     networks/README.md; the design and the left-turn capacity: networks/README.md, "intersection". -->
<nodes>
    <node id="center"     x="400.0" y="400.0" type="priority"/>
    <node id="west"       x="0.0"   y="400.0" type="priority"/>
    <node id="west_taper" x="200.0" y="400.0" type="priority"/>
    <node id="east"       x="800.0" y="400.0" type="priority"/>
    <node id="east_taper" x="600.0" y="400.0" type="priority"/>
    <node id="south"      x="400.0" y="0.0"   type="priority"/>
    <node id="north"      x="400.0" y="800.0" type="priority"/>
</nodes>
