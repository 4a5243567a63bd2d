"""Shared fixtures: small networks that tests build themselves with netconvert."""

from __future__ import annotations

from pathlib import Path

import pytest

from saint_torchrl.environment.networks import build_network


def write_plain_xml(folder: Path, length: float = 3000.0, lanes: int = 1) -> tuple[Path, Path]:
    """A straight road ``up`` -> ``down`` plus a short ``side`` road joining it (on-ramp shape)."""
    nodes = folder / "road.nod.xml"
    edges = folder / "road.edg.xml"
    nodes.write_text(
        "<nodes>\n"
        '  <node id="a" x="0" y="0"/>\n'
        '  <node id="b" x="200" y="0"/>\n'
        f'  <node id="c" x="{length}" y="0"/>\n'
        '  <node id="s" x="0" y="-60"/>\n'
        "</nodes>\n"
    )
    edges.write_text(
        "<edges>\n"
        f'  <edge id="up" from="a" to="b" numLanes="{lanes}" speed="33.33" priority="2"/>\n'
        f'  <edge id="down" from="b" to="c" numLanes="{lanes}" speed="33.33" priority="2"/>\n'
        '  <edge id="side" from="s" to="b" numLanes="1" speed="22.22" priority="1"/>\n'
        "</edges>\n"
    )
    return nodes, edges


MAPPING = {
    "kind": "onramp",
    "mainline": ["up", "down"],
    "non_mainline": ["side"],
    "entry_edge": "up",
    "exit_edge": "down",
    "ramp_edge": "side",
}


@pytest.fixture(scope="session")
def road_net(tmp_path_factory) -> Path:
    """A 3 km single-lane road with a side road: a network the tests build themselves."""
    folder = tmp_path_factory.mktemp("road")
    nodes, edges = write_plain_xml(folder)
    return build_network(nodes, edges, name="test-road", cache_dir=folder / "cache")
