"""SumoHighwayEnv on real SUMO: specs, episodes, seeds, backends, parallel workers."""

from __future__ import annotations

import functools

import pytest
import torch
from conftest import MAPPING
from torchrl.envs import ParallelEnv
from torchrl.envs.utils import check_env_specs

from saint_torchrl import Scenario, SumoHighwayEnv
from saint_torchrl.environment.sumo import SumoError

SHORT = dict(episode_length=20.0, max_vehicles=400)


def rollout(env: SumoHighwayEnv, steps: int, seed: int = 0):
    torch.manual_seed(seed)  # the random actions
    return env.rollout(steps, break_when_any_done=False)


@pytest.mark.parametrize("scenario", ["onramp", "offramp"])
@pytest.mark.parametrize("backend", ["libsumo", "traci"])
def test_check_env_specs(scenario, backend):
    env = SumoHighwayEnv(scenario, backend=backend, seed=3, **SHORT)
    try:
        check_env_specs(env)
    finally:
        env.close()


def test_constructing_starts_no_simulation():
    from saint_torchrl.environment import sumo

    env = SumoHighwayEnv("onramp", **SHORT)
    assert not env.simulation.running and sumo.libsumo_simulation() is None
    env.close()


def test_step_shapes_and_traffic_measurements():
    env = SumoHighwayEnv("onramp", penetration_rate=0.5, seed=1, **SHORT)
    try:
        td = rollout(env, 20)
    finally:
        env.close()
    traffic = td["next", "traffic"]
    assert td["next", "observation"].shape == (20, 13)
    assert traffic["time_to_collision"].shape == (20, 10, 400) and traffic["time_to_collision"].dtype == torch.float32
    assert traffic["near_collision"].dtype == torch.bool and traffic["valid"].dtype == torch.bool
    assert traffic["valid"][-1].any()
    # TTC is +inf wherever it is undefined, and finite values are non-negative
    assert torch.isinf(traffic["time_to_collision"][~traffic["valid"]]).all()
    finite = traffic["time_to_collision"][torch.isfinite(traffic["time_to_collision"])]
    assert (finite >= 0).all()
    # near collisions are counted per flagged vehicle-sub-step
    assert torch.equal(traffic["near_collisions"].squeeze(-1), traffic["near_collision"].flatten(1).sum(-1))
    assert (traffic["mean_speed"][5:] > 5).all()
    assert traffic["equipped"][-1].any()
    # jerk is only defined for vehicles present at both ends of an interval
    assert not traffic["jerk_valid"][0].any() and traffic["jerk_valid"][-1].any()
    assert torch.allclose(traffic["congested_travel_time"], torch.tensor(1500.0 / 18.0))
    # the commanded gap and TTC* in force are observation features 11 and 12
    assert torch.allclose(td["next", "observation"][:, 11], td["ttc", "action"].float() * 0.5 / 10)
    assert torch.allclose(td["next", "observation"][:, 12], (td["acc", "action"].float() + 1) / 25)


def test_episode_ends_truncated_after_episode_length():
    env = SumoHighwayEnv("onramp", seed=2, decision_interval=2.0, episode_length=10.0, max_vehicles=300)
    try:
        td = env.rollout(100)  # stops at the first done
        assert td.shape == (5,)
        assert td["next", "truncated"][-1].item() and td["next", "done"][-1].item()
        assert not td["next", "terminated"].any()
        assert not td["next", "done"][:-1].any()
        assert env.sim_time == pytest.approx(10.0)
        assert td["next", "traffic", "valid"].shape[-2] == 20  # 2 s / 0.1 s sub-steps
    finally:
        env.close()
        env.close()  # idempotent


def test_same_seed_same_episode_and_different_seed_different_episode():
    def episode(seed):
        env = SumoHighwayEnv("onramp", penetration_rate=0.3, seed=seed, **SHORT)
        try:
            return rollout(env, 15)
        finally:
            env.close()

    first, again, other = episode(11), episode(11), episode(12)
    keys = [("next", "traffic", "speed"), ("next", "traffic", "gap"), ("next", "observation")]
    for key in keys:
        assert torch.equal(first[key], again[key])
    assert not torch.equal(first["next", "traffic", "speed"], other["next", "traffic", "speed"])


def test_consecutive_episodes_differ_and_reseeding_replays_them():
    env = SumoHighwayEnv("onramp", seed=5, **SHORT)
    try:
        first, second = rollout(env, 10), rollout(env, 10)
        env.set_seed(5)
        replay = rollout(env, 10)
    finally:
        env.close()
    assert not torch.equal(first["next", "traffic", "speed"], second["next", "traffic", "speed"])
    assert torch.equal(first["next", "traffic", "speed"], replay["next", "traffic", "speed"])


def test_too_many_vehicles_is_an_error_not_a_truncation():
    env = SumoHighwayEnv("onramp", seed=1, episode_length=60.0, max_vehicles=20)
    try:
        with pytest.raises(SumoError, match="more than max_vehicles=20"):
            rollout(env, 60)
    finally:
        env.close()


def test_libsumo_allows_one_simulation_per_process():
    first = SumoHighwayEnv("onramp", seed=1, **SHORT)
    second = SumoHighwayEnv("onramp", seed=2, **SHORT)
    try:
        first.reset()
        with pytest.raises(SumoError, match="one simulation per process"):
            second.reset()
    finally:
        first.close()
        second.close()


def test_env_runs_on_a_bring_your_own_network(road_net):
    scenario = Scenario.from_network(road_net, MAPPING, name="road")
    env = SumoHighwayEnv(scenario, seed=4, merge_inflow=600.0, mainline_inflow=1500.0, **SHORT)
    try:
        td = rollout(env, 20)
    finally:
        env.close()
    traffic = td["next", "traffic"]
    assert traffic["valid"][-1].sum() > 5
    assert (traffic["mean_speed"][-5:] > 5).all()


def test_parallel_env_workers_are_distinct_and_reproducible():
    make = functools.partial(SumoHighwayEnv, "onramp", penetration_rate=0.3, **SHORT)

    def run():
        env = ParallelEnv(2, make)
        try:
            env.set_seed(21)
            return rollout(env, 8)
        finally:
            env.close()

    first, again = run(), run()
    speed = first["next", "traffic", "speed"]
    assert speed.shape[:2] == (2, 8)
    assert not torch.equal(speed[0], speed[1])  # distinct SUMO seeds and traffic per worker
    assert torch.equal(speed, again["next", "traffic", "speed"])


def test_traffic_summary_keeps_only_the_decision_scalars():
    from torchrl.envs import TransformedEnv

    from saint_torchrl import TrafficSummary
    from saint_torchrl.environment.traffic import DECISION_KEYS

    summary = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5.0), TrafficSummary())
    try:
        torch.manual_seed(0)
        small = summary.rollout(5)
        check_env_specs(summary)
    finally:
        summary.close()
    full = SumoHighwayEnv("onramp", seed=0, episode_length=5.0)  # libsumo: one simulation at a time
    try:
        torch.manual_seed(0)
        large = full.rollout(5)
    finally:
        full.close()
    assert set(small["next", "traffic"].keys()) == set(DECISION_KEYS)
    for key in DECISION_KEYS:  # the scalars are the full env's, untouched
        assert torch.equal(small["next", "traffic", key], large["next", "traffic", key])
    assert small[0].bytes() < 2_000 < 200_000 < large[0].bytes()  # one frame (two traffics), 512 slots
