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


@settings(max_examples=150, deadline=None)
@given(
    penetration_rates=st.lists(st.one_of(st.floats(0.01, 1.0), st.floats(-0.5, 1.5)), min_size=0, max_size=3),
    merge_inflows=st.lists(st.one_of(st.floats(0.0, 2600.0), st.floats(-100.0, 4000.0)), min_size=1, max_size=3),
    decision_intervals=st.lists(st.sampled_from([0.0, 0.1, 1.0, 10.0, 0.25, 100.0]), min_size=1, max_size=2),
    runs=st.integers(-1, 3),
    workers=st.integers(-1, 2),
    driver=st.sampled_from(["paper-regime", "v1", "paper-regime", "v2"]),
    ttc_reading=st.sampled_from(["predictive", "instantaneous", "per_vehicle"]),
)
def test_grid_specs(ttc_reading, **fields):
    """A sweep's grid is checked whole before any run: a ValueError, or specs that all hold."""
    from saint_torchrl.reproduction import SweepPlan, build_specs
    from saint_torchrl.reproduction.experiments import X_FIELDS

    plan = SweepPlan(experiments=("penetration_on", "merging", "interval"), checkpoint_dir="docs/results", **fields)
    try:
        built = build_specs(plan)
    except ValueError:
        assert libsumo_simulation() is None
        return
    specs = [spec for _, specs in built.values() for spec in specs]
    assert specs and fields["runs"] >= 1 and fields["workers"] >= 0 and fields["driver"] != "v2"
    for name in ("penetration_rate", "merge_inflow", "decision_interval"):
        low, high = X_FIELDS[name][1]
        assert all(low <= getattr(spec, name) <= high for spec in specs), name
    for spec in {spec.run_id: spec for spec in specs}.values():  # every run's env accepts its settings
        SumoHighwayEnv(**spec.env_kwargs()).close()  # constructing starts no SUMO
    # a training config is checked the same way: an unknown reading never reaches an env
    try:
        TrainConfig(ttc_reading=ttc_reading, driver=fields["driver"]).validate()
    except ValueError as error:
        assert "per_vehicle" in str(error) or "v2" in str(error)
    else:
        assert ttc_reading != "per_vehicle"


def _onramp_mapping():
    from saint_torchrl import Scenario

    scenario = Scenario.load("onramp")
    fields = ("kind", "mainline", "non_mainline", "entry_edge", "exit_edge", "ramp_edge")
    numbers = ("segment_length", "ramp_length", "congested_speed", "speed_limit", "acceleration_lane_length")
    return scenario.net_file, {f: getattr(scenario, f) for f in fields + numbers}


NET_FILE, MAPPING = _onramp_mapping()
NAMES = ("mainline", "non_mainline", "entry_edge", "exit_edge", "ramp_edge")


@settings(max_examples=120, deadline=None)
@given(
    data=st.data(),
    drop=st.sampled_from([None, None, *MAPPING]),
    junk_field=st.sampled_from([None, None, *MAPPING, "lanes"]),
)
def test_scenario_mappings(data, drop, junk_field):
    """A user's scenario mapping is a ValueError naming what is wrong, or a scenario an env accepts."""
    from saint_torchrl import Scenario

    mapping = dict(MAPPING)
    if drop is not None:
        del mapping[drop]
    if junk_field is not None:
        mapping[junk_field] = data.draw(
            st.one_of(JUNK, st.floats(-10, 10), st.text(max_size=8), st.lists(st.text(max_size=8), max_size=2))
        )
    try:
        scenario = Scenario.from_network(NET_FILE, mapping)
    except ValueError:
        return
    SumoHighwayEnv(scenario, max_vehicles=400).close()  # constructs (no SUMO starts)
    for field in ("segment_length", "ramp_length", "congested_speed", "speed_limit"):
        value = getattr(scenario, field)
        assert isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    for field in NAMES:  # non_mainline may be empty (a road whose every lane is mainline)
        assert getattr(scenario, field) or field == "non_mainline", field
