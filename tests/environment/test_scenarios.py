"""Scenario catalogue, net building and bring-your-own networks (real netconvert)."""

from __future__ import annotations

import os

import pytest
from conftest import MAPPING, write_plain_xml

from saint_torchrl.environment.networks import build_network
from saint_torchrl.environment.scenarios import MAINLINE, NON_MAINLINE, Scenario, available_scenarios


def test_catalogue_lists_the_ramps_and_the_roundabout():
    assert {"onramp", "offramp", "roundabout"} <= set(available_scenarios())


def test_onramp_geometry_matches_the_paper():
    onramp = Scenario.load("onramp")
    length = onramp.network.lane_length
    mainline, non_mainline = onramp.lanes_by_role()
    assert onramp.entry_lanes == 3
    # mainline: 700 + 180 + 620 = 1500 m on each of 3 lanes
    assert sum(length[lane] for lane in mainline) == pytest.approx(3 * 1500.0, abs=1.0)
    assert length["ramp_0"] == pytest.approx(360.0, abs=0.5)
    assert length["merge_0"] == pytest.approx(180.0, abs=0.5)  # acceleration lane
    assert set(non_mainline) == {"ramp_0", "merge_0"}
    roles = onramp.lane_roles()
    assert roles["merge_0"] == NON_MAINLINE and roles["merge_1"] == MAINLINE
    # junction-internal lanes inherit the role of the lane they continue
    assert any(lane.startswith(":") for lane in roles)


def test_offramp_geometry_matches_the_paper():
    offramp = Scenario.load("offramp")
    length = offramp.network.lane_length
    mainline, _ = offramp.lanes_by_role()
    assert sum(length[lane] for lane in mainline) == pytest.approx(3 * 1500.0, abs=1.0)
    assert length["ramp_0"] == pytest.approx(360.0, abs=0.5)


def test_network_cache_is_keyed_by_content(tmp_path):
    nodes, edges = write_plain_xml(tmp_path)
    first = build_network(nodes, edges, name="road", cache_dir=tmp_path / "cache")
    stamp = os.stat(first).st_mtime_ns
    assert build_network(nodes, edges, name="road", cache_dir=tmp_path / "cache") == first
    assert os.stat(first).st_mtime_ns == stamp  # not rebuilt
    (tmp_path / "other").mkdir()
    nodes2, edges2 = write_plain_xml(tmp_path / "other", length=2500.0)
    assert build_network(nodes2, edges2, name="road", cache_dir=tmp_path / "cache") != first


def test_bring_your_own_network(road_net):
    scenario = Scenario.from_network(road_net, MAPPING)
    assert scenario.segment_length == pytest.approx(3000.0, abs=20.0)
    assert scenario.ramp_length > 50
    assert scenario.lane_roles()["side_0"] == NON_MAINLINE


def test_bring_your_own_plain_xml(tmp_path):
    nodes, edges = write_plain_xml(tmp_path, length=2000.0)
    scenario = Scenario.from_plain_xml(nodes, edges, None, MAPPING, name="mine")
    assert scenario.segment_length == pytest.approx(2000.0, abs=20.0)


def test_mapping_naming_missing_edges_is_rejected(road_net):
    with pytest.raises(ValueError, match="'nowhere'.*neither an edge nor a lane"):
        Scenario.from_network(road_net, {**MAPPING, "mainline": ["up", "nowhere"]})
    with pytest.raises(ValueError, match="ramp_edge 'ghost' is not an edge"):
        Scenario.from_network(road_net, {**MAPPING, "ramp_edge": "ghost"})
    with pytest.raises(ValueError, match="lacks"):
        Scenario.from_network(road_net, {"kind": "onramp"})
    with pytest.raises(ValueError, match="kind must be one of"):
        Scenario.from_network(road_net, {**MAPPING, "kind": "cloverleaf"})
    with pytest.raises(ValueError, match="unknown keys"):
        Scenario.from_network(road_net, {**MAPPING, "ramp_lenght": 3})


def test_unknown_scenario_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown scenario 'highway9'.*offramp.*onramp.*roundabout"):
        Scenario.load("highway9")
