<?xml version="1.0" encoding="UTF-8"?>
<!-- On-ramp scenario nodes (metres). Mainline runs along y = 0 from x = 0 to x = 1500.
     The ramp is a straight 360 m edge joining the mainline at x = 700; the 180 m
     acceleration lane runs from x = 700 to x = 880 (see scenario.toml). -->
<nodes>
    <node id="entry"       x="0.0"    y="0.0"   type="priority" radius="0"/>
    <node id="merge_start" x="700.0"  y="0.0"   type="priority" radius="0"/>
    <node id="merge_end"   x="880.0"  y="0.0"   type="priority" radius="0"/>
    <node id="exit"        x="1500.0" y="0.0"   type="priority" radius="0"/>
    <!-- (700 - 349.8, -85): 359.98 m from merge_start -->
    <node id="ramp_start"  x="350.2"  y="-85.0" type="priority" radius="0"/>
</nodes>
