<?xml version="1.0" encoding="UTF-8"?>
<!-- Exiting vehicles leave from the right lane (main_in_0); they are inserted on all
     three lanes and must change right on the way, as in the paper. -->
<connections>
    <connection from="main_in" to="main_out" fromLane="0" toLane="0"/>
    <connection from="main_in" to="main_out" fromLane="1" toLane="1"/>
    <connection from="main_in" to="main_out" fromLane="2" toLane="2"/>
    <connection from="main_in" to="ramp"     fromLane="0" toLane="0"/>
</connections>
