<?xml version="1.0" encoding="UTF-8"?>
<!-- Speeds in m/s: 13.89 m/s = 50 km/h on the arms (an urban approach), 11.11 m/s = 40 km/h
     in the ring (about the design speed of a 60 m inscribed circle). netconvert lowers the
     speed of the sharply curved entry and exit turns inside the junctions further (to ~7 m/s,
     its lateral-acceleration limit, option junctions.limit-turn-speed). Single-lane ring and
     arms: see scenario.toml for why. -->
<edges>
    <!-- the ring, counter-clockwise; quarter circles of radius 30 m (shapes every 11.25 degrees) -->
    <edge id="ring_en" from="ring_e" to="ring_n" numLanes="1" speed="11.11" priority="3"
          shape="30.00,0.00 29.42,5.85 27.72,11.48 24.94,16.67 21.21,21.21 16.67,24.94 11.48,27.72 5.85,29.42 0.00,30.00"/>
    <edge id="ring_nw" from="ring_n" to="ring_w" numLanes="1" speed="11.11" priority="3"
          shape="0.00,30.00 -5.85,29.42 -11.48,27.72 -16.67,24.94 -21.21,21.21 -24.94,16.67 -27.72,11.48 -29.42,5.85 -30.00,0.00"/>
    <edge id="ring_ws" from="ring_w" to="ring_s" numLanes="1" speed="11.11" priority="3"
          shape="-30.00,0.00 -29.42,-5.85 -27.72,-11.48 -24.94,-16.67 -21.21,-21.21 -16.67,-24.94 -11.48,-27.72 -5.85,-29.42 0.00,-30.00"/>
    <edge id="ring_se" from="ring_s" to="ring_e" numLanes="1" speed="11.11" priority="3"
          shape="0.00,-30.00 5.85,-29.42 11.48,-27.72 16.67,-24.94 21.21,-21.21 24.94,-16.67 27.72,-11.48 29.42,-5.85 30.00,0.00"/>
    <!-- the arms: an entry (in_*) and an exit (out_*) road per arm, 150 m each -->
    <edge id="in_e"  from="end_e"  to="ring_e" numLanes="1" speed="13.89" priority="1"/>
    <edge id="out_e" from="ring_e" to="end_e"  numLanes="1" speed="13.89" priority="1"/>
    <edge id="in_n"  from="end_n"  to="ring_n" numLanes="1" speed="13.89" priority="1"/>
    <edge id="out_n" from="ring_n" to="end_n"  numLanes="1" speed="13.89" priority="1"/>
    <edge id="in_w"  from="end_w"  to="ring_w" numLanes="1" speed="13.89" priority="1"/>
    <edge id="out_w" from="ring_w" to="end_w"  numLanes="1" speed="13.89" priority="1"/>
    <edge id="in_s"  from="end_s"  to="ring_s" numLanes="1" speed="13.89" priority="1"/>
    <edge id="out_s" from="ring_s" to="end_s"  numLanes="1" speed="13.89" priority="1"/>
    <!-- netconvert's roundabout support, declared rather than guessed (option roundabouts.guess):
         circulating traffic has the right of way and entering traffic yields to it. Being
         part of this file, it is part of the network's content hash. -->
    <roundabout nodes="ring_e ring_n ring_w ring_s" edges="ring_en ring_nw ring_ws ring_se"/>
</edges>
