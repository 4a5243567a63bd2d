<?xml version="1.0" encoding="UTF-8"?>
<!-- Roundabout scenario nodes (metres). The ring is a circle of radius 30 m around the
     origin with one junction per arm (east, north, west, south). Each arm runs from its
     ring junction to a dead end 186.52 m from the centre, where its traffic enters and
     leaves the network: netconvert cuts the junction (6.52 m) out of the arm, leaving
     entry and exit roads of 150 m. Vehicles circulate counter-clockwise (right-hand
     traffic): e -> n -> w -> s -> e. -->
<nodes>
    <node id="ring_e" x="30.0"   y="0.0"    type="priority"/>
    <node id="ring_n" x="0.0"    y="30.0"   type="priority"/>
    <node id="ring_w" x="-30.0"  y="0.0"    type="priority"/>
    <node id="ring_s" x="0.0"    y="-30.0"  type="priority"/>
    <node id="end_e"  x="186.52"  y="0.0"     type="priority" radius="0"/>
    <node id="end_n"  x="0.0"     y="186.52"  type="priority" radius="0"/>
    <node id="end_w"  x="-186.52" y="0.0"    type="priority" radius="0"/>
    <node id="end_s"  x="0.0"     y="-186.52" type="priority" radius="0"/>
</nodes>
