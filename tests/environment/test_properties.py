"""Property tests: every invalid constructor argument is a ValueError before SUMO starts; every
valid combination constructs and steps."""

from __future__ import annotations

import math

import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo import libsumo_simulation
from saint_torchrl.method import TrainConfig

JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.just(float("nan")),
    st.floats(allow_nan=False, allow_infinity=True),
)


def mixed(valid):
    return st.one_of(valid, valid, valid, JUNK)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    penetration_rate=mixed(st.floats(0.0, 1.0)),
    decision_interval=mixed(st.sampled_from([0.1, 0.5, 1.0, 2.0])),
    episode_length=mixed(st.sampled_from([2.0, 4.0, 10.0, 12.0])),
    merge_inflow=mixed(st.floats(0.0, 2600.0)),
    mainline_inflow=mixed(st.floats(1.0, 2600.0)),
    initial_gap=mixed(st.floats(1.0, 25.0)),
    seed=st.one_of(st.integers(0, 2**31), st.integers(max_value=-1), st.floats(0, 10), st.text(max_size=2)),
)
def test_constructor_arguments(**kwargs):
    try:
        env = SumoHighwayEnv("onramp", max_vehicles=400, **kwargs)
    except ValueError:
        assert libsumo_simulation() is None  # refused before any SUMO started
        return
    try:
        td = env.reset()
        td = env.step(env.full_action_spec.rand().update(td))
        assert torch.isfinite(td["next", "observation"]).all()
    finally:
        env.close()
    assert 0 <= kwargs["penetration_rate"] <= 1 and not math.isnan(kwargs["merge_inflow"])


@settings(max_examples=200, deadline=None)
@given(
    total_frames=st.integers(-5, 50),
    frames_per_batch=st.integers(-5, 50),
    workers=st.integers(-2, 4),
    ttc_period=st.integers(-2, 5),
    logger=st.sampled_from(["csv", "none", "tensorboard"]),
    backend=st.sampled_from(["process", "ray", "dask"]),
)
def test_training_configs(**fields):
    cfg = TrainConfig(**fields)
    try:
        cfg.validate()
    except ValueError:
        return
    assert cfg.total_frames >= 1 and cfg.frames_per_batch % cfg.workers == 0
    assert (cfg.frames_per_batch // cfg.workers) % cfg.ttc_period == 0
