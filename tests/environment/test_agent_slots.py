"""The multi-agent view's pure pieces: the slot policy and the distance to the merge or diverge (no SUMO run)."""

from __future__ import annotations

import numpy as np
import pytest

from saint_torchrl import Scenario
from saint_torchrl.environment.agent_features import MergeDistance, lane_index
from saint_torchrl.environment.agent_slots import AgentSlots


def test_a_vehicle_keeps_its_slot_and_a_slot_is_never_reused():
    slots = AgentSlots(3)
    # columns 0..3; serials 0 (equipped), 1 (human), 2 (equipped)
    update = slots.update(np.array([0, 1, 2, -1]), np.array([True, False, True, False]))
    assert update.entered.tolist() == [True, True, False] and not update.acted.any()
    assert slots.serial.tolist() == [0, 2, -1] and slots.column.tolist() == [0, 2, -1]
    # serial 0 leaves; serial 3 (equipped) enters in column 0, the one serial 0 freed
    update = slots.update(np.array([3, 1, 2, -1]), np.array([True, False, True, False]))
    assert update.acted.tolist() == [True, True, False]
    assert update.acted_column.tolist() == [0, 2, -1]
    assert update.left.tolist() == [True, False, False]
    assert slots.serial.tolist() == [0, 2, 3]  # slot 0 keeps its (gone) vehicle; the newcomer takes slot 2
    assert slots.alive.tolist() == [False, True, True] and slots.column.tolist() == [-1, 2, 0]
    # all three slots used: an equipped newcomer gets none, is counted, and stays unslotted
    slots.update(np.array([3, 4, 2, -1]), np.array([True, True, True, False]))
    assert slots.unslotted == 1 and slots.refused == 1
    slots.update(np.array([3, 4, 2, -1]), np.array([True, True, True, False]))
    assert slots.unslotted == 1 and slots.refused == 1  # the same vehicle, counted once per episode
    slots.reset()
    assert slots.opened == 0 and not slots.alive.any() and (slots.serial == -1).all()


def test_several_newcomers_take_slots_in_departure_order():
    slots = AgentSlots(4)
    slots.update(np.array([7, 5, 6]), np.array([True, True, True]))
    assert slots.serial[:3].tolist() == [5, 6, 7] and slots.column[:3].tolist() == [1, 2, 0]


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "8"])
def test_max_agents_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match=r"max_agents must be an integer >= 1"):
        AgentSlots(bad)


def test_distance_to_the_merge_on_the_onramp():
    scenario = Scenario.load("onramp")
    distance = MergeDistance(scenario)
    main_in = scenario.network.lane_length["main_in_0"]
    ramp = scenario.network.lane_length["ramp_0"]
    merge = scenario.network.lane_length["merge_1"]
    assert distance("main_in_1", 100.0) == pytest.approx(main_in - 100.0)
    assert distance("ramp_0", 0.0) == pytest.approx(ramp)
    assert distance("merge_0", 30.0) == pytest.approx(-30.0)  # on the acceleration lane, past the node
    assert distance("main_out_2", 5.0) == pytest.approx(-merge - 5.0)
    internal = next(lane for lane, origin in scenario.network.internal_from.items() if origin == "main_in_1")
    assert distance(internal, 1.0) == pytest.approx(-1.0)  # a junction continues the lane it leaves
    assert distance("no-such-lane", 3.0) == 0.0


def test_distance_to_the_diverge_on_the_offramp_and_on_a_roundabout():
    offramp = MergeDistance(Scenario.load("offramp"))
    assert offramp("main_in_0", 0.0) == pytest.approx(Scenario.load("offramp").network.lane_length["main_in_0"])
    assert offramp("ramp_0", 12.0) == pytest.approx(-12.0) and offramp("main_out_1", 12.0) == pytest.approx(-12.0)
    roundabout = Scenario.load("roundabout")
    distance = MergeDistance(roundabout)
    ring = roundabout.network.lane_length["ring_en_0"]
    assert distance("ring_en_0", 6.0) == pytest.approx(ring - 6.0)  # to the next arm's junction
    assert distance("out_n_0", 6.0) == pytest.approx(-6.0)  # past its diverge
    assert distance("in_w_0", 0.0) == pytest.approx(roundabout.network.lane_length["in_w_0"])


def test_lane_index_reads_sumo_lane_ids():
    assert lane_index("merge_3") == 3 and lane_index(":merge_start_0_1") == 1 and lane_index("") == 0
