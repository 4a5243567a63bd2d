<?xml version="1.0" encoding="UTF-8"?>
<!-- Speeds in m/s: 33.33 m/s = 120 km/h mainline, 22.22 m/s = 80 km/h ramp. -->
<edges>
    <edge id="main_in"  from="entry"   to="diverge"  numLanes="3" speed="33.33" priority="3"/>
    <edge id="main_out" from="diverge" to="exit"     numLanes="3" speed="33.33" priority="3"/>
    <!-- the ramp leaves parallel to the mainline, beside its right lane -->
    <edge id="ramp"     from="diverge" to="ramp_end" numLanes="1" speed="22.22" priority="1" length="360"
          shape="1000.0,-11.2 1060.0,-11.2 1349.8,-85.0"/>
</edges>
