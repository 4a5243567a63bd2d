"""The native measures (C++) give numpy's answers bit for bit: on real intervals and on crafted, awkward ones."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.safety import SafetyThresholds
from saint_torchrl.environment.sumo import IntervalRecord
from saint_torchrl.environment.sumo import native as native_module
from saint_torchrl.environment.sumo.native_measures import NativeMeasures
from saint_torchrl.environment.traffic import NATIVE_ROWS, TRAFFIC_SCHEMA, TrafficMeter

pytestmark = pytest.mark.skipif(
    not native_module.native_built(),
    reason=f"the native SUMO backend is not built ({native_module.BUILD_HINT})",
)
# low thresholds: every count and the exposure integrals see events on a short episode
LOW = SafetyThresholds(ttc_exposure=4.0, drac=0.5, mdrac=0.5, reaction_time=0.5, pet=6.0, hard_braking=1.0)


def assert_bits(actual: torch.Tensor, expected: torch.Tensor, what: str) -> None:
    """Equal as bytes: the same dtype and shape, the same bits (the sign of a zero and NaN included)."""
    assert actual.dtype == expected.dtype and actual.shape == expected.shape, what
    a, e = actual.contiguous().numpy(), expected.contiguous().numpy()
    if not np.array_equal(a.view(np.uint8), e.view(np.uint8)):
        where = np.argwhere(a != e)[:5] if a.dtype != bool else np.argwhere(a ^ e)[:5]
        raise AssertionError(f"{what}: differs at {where.tolist()}: {a[tuple(where.T)]} vs {e[tuple(where.T)]}")


def assert_same(native: tuple, python: tuple, what: str) -> None:
    (traffic, observation), (expected_traffic, expected_observation) = native, python
    assert list(traffic.keys()) == list(TRAFFIC_SCHEMA)
    for key in TRAFFIC_SCHEMA:
        assert_bits(traffic[key], expected_traffic[key], f"{what}: traffic/{key}")
    assert_bits(observation, expected_observation, f"{what}: observation")


@pytest.mark.parametrize(
    "scenario, settings",
    [
        ("onramp", dict(penetration_rate=0.4, merge_inflow=1600.0)),
        ("offramp", dict(penetration_rate=0.2, exit_inflow=1200.0, decision_interval=2.0)),
        ("roundabout", dict(penetration_rate=0.4, entry_inflow=900.0)),
    ],
)
def test_native_measures_equal_numpys_on_real_intervals(scenario, settings):
    """Every decision of an episode on the native backend, measured by both paths from the same record."""
    env = SumoHighwayEnv(scenario, backend="native", seed=3, episode_length=80.0, safety_thresholds=LOW, **settings)
    try:
        assert env._meter.native
        python = dataclasses.replace(env._meter, native=False)
        torch.manual_seed(2)
        td = env.reset()
        python.reset()
        seen = dict.fromkeys(("pet", "tet", "drac_exceedances", "mdrac_exceedances", "hard_brakings", "jerk"), 0)
        for decision in range(80):
            out = env.rand_step(td)["next"]
            expected = python.measure(env._record, env._ttc_threshold, env._gap)
            assert_same((out["traffic"], out["observation"]), expected, f"{scenario} decision {decision}")
            traffic = out["traffic"]
            seen["pet"] += int(torch.isfinite(traffic["post_encroachment_time"]).sum())
            seen["tet"] += int(traffic["tet_total"] > 0)
            seen["jerk"] += int(traffic["jerk_valid"].sum())
            for key in ("drac_exceedances", "mdrac_exceedances", "hard_brakings"):
                seen[key] += int(traffic[key])
            if bool(out["done"]):
                break
            td = out
        assert all(count > 0 for count in seen.values()), seen  # every measure met real events
    finally:
        env.close()


def crafted(rng: np.random.Generator, steps: int, slots: int, used: int, serial: np.ndarray) -> IntervalRecord:
    """A record with what real ones rarely hold: overlaps, zero gaps, stopped vehicles, NaN leader speeds."""
    record = IntervalRecord(steps, slots)
    record.used = used
    shape = (steps, used)
    record.role[:, :used] = rng.choice(np.array([-1, 0, 1], np.int8), shape, p=[0.2, 0.5, 0.3])
    record.speed[:, :used] = rng.choice([0.0, 0.05, 0.1, 3.0], shape) + rng.uniform(0, 30, shape) * (
        rng.random(shape) < 0.8
    )
    record.accel[:, :used] = rng.normal(0, 2.5, shape)
    has_leader = rng.random(shape) < 0.7
    gaps = rng.choice([-1.5, -0.0, 0.0, 2.5], shape) + rng.exponential(15, shape) * (rng.random(shape) < 0.8)
    record.gap[:, :used] = np.where(has_leader, gaps, np.inf)
    leaders = rng.integers(0, used, shape)
    record.leader_slot[:, :used] = np.where(has_leader, leaders, -1)
    leader_speed = np.take_along_axis(record.speed[:, :used], leaders, axis=1)
    record.leader_speed[:, :used] = np.where(has_leader, leader_speed, np.nan)
    record.collisions[:] = rng.integers(0, 2, steps)
    record.arrivals[:] = rng.integers(0, 3, steps)
    record.equipped_collisions = int(rng.integers(0, 2))
    record.equipped[:used] = rng.random(used) < 0.4
    record.length[:used] = rng.choice([4.0, 4.5, 12.0], used)
    record.sigma[:used] = rng.choice([0.0, 0.5], used)
    record.serial[:] = serial
    return record


@pytest.mark.parametrize("steps, slots, used", [(10, 8, 1), (10, 16, 0), (5, 300, 260), (20, 64, 40), (1, 9, 7)])
def test_native_measures_equal_numpys_on_crafted_intervals(steps, slots, used):
    """Random intervals one after another (serials kept, replaced or freed), sums long and short."""
    rng = np.random.default_rng(steps * 1000 + used)
    python = TrafficMeter(
        decision_interval=1.3,
        segment_length=1234.5,
        congested_speed=7.3,
        speed_limit=27.7,
        lane_km=(2.71, 0.33),
        ramp_length=333.3,
        max_accel=2.9,
        max_decel=7.7,
        near_collision_gap=2.7,
        thresholds=SafetyThresholds(ttc_exposure=3.3, drac=2.1, mdrac=2.3, reaction_time=0.7, pet=4.4),
    )
    native = dataclasses.replace(python, native=True)
    serial = np.full(slots, -1, np.int64)
    serial[:used] = np.arange(used)
    for interval in range(6):
        if interval == 3:  # a new episode
            native.reset()
            python.reset()
        record = crafted(rng, steps, slots, used, serial)
        ttc_threshold, gap = float(rng.uniform(0, 10)), float(rng.uniform(1, 25))
        assert_same(
            native.measure(record, ttc_threshold, gap),
            python.measure(record, ttc_threshold, gap),
            f"interval {interval}",
        )
        changed = rng.random(slots) < 0.2
        serial = np.where(changed, np.where(rng.random(slots) < 0.5, -1, serial + 1000), serial)
        serial[used:] = -1


def test_stale_rows_are_refused():
    settings = TrafficMeter(1.0, 1000.0, 10.0, 30.0, (3.0, 0.5), 360.0)._native_settings()
    with pytest.raises(ValueError, match="stale"):
        NativeMeasures(settings, (("speed",), (), (), (), (), (), 11))
    with pytest.raises(ValueError, match="settings must name exactly"):
        NativeMeasures({**settings, "extra": 1.0}, NATIVE_ROWS)
