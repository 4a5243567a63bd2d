<?xml version="1.0" encoding="UTF-8"?>
<!-- Speeds in m/s: 33.33 m/s = 120 km/h mainline, 22.22 m/s = 80 km/h ramp. -->
<edges>
    <edge id="main_in"  from="entry"       to="merge_start" numLanes="3" speed="33.33" priority="3"/>
    <!-- the ramp ends parallel to the mainline, on the line of the acceleration lane -->
    <edge id="ramp"     from="ramp_start"  to="merge_start" numLanes="1" speed="22.22" priority="1" length="360"
          shape="350.2,-85.0 640.0,-11.2 700.0,-11.2"/>
    <!-- lane 0 is the 180 m acceleration lane; lanes 1-3 carry the mainline -->
    <edge id="merge"    from="merge_start" to="merge_end"   numLanes="4" speed="33.33" priority="3"/>
    <edge id="main_out" from="merge_end"   to="exit"        numLanes="3" speed="33.33" priority="3"/>
</edges>
