<?xml version="1.0" encoding="UTF-8"?>
<!-- Off-ramp scenario nodes (metres). Mainline along y = 0 from x = 0 to x = 1500;
     the 360 m off-ramp leaves the right lane at x = 1000 (see scenario.toml). -->
<nodes>
    <node id="entry"    x="0.0"    y="0.0"   type="priority" radius="0"/>
    <node id="diverge"  x="1000.0" y="0.0"   type="priority" radius="0"/>
    <node id="exit"     x="1500.0" y="0.0"   type="priority" radius="0"/>
    <!-- (1000 + 349.8, -85): 359.98 m from diverge -->
    <node id="ramp_end" x="1349.8" y="-85.0" type="priority" radius="0"/>
</nodes>
