"""Property tests: an invalid argument is a ValueError before SUMO starts, and a valid one constructs.

Each argument is drawn with a flag: a valid value, or (now and then) a specific junk value. A
property asserts that the constructor or validator raises exactly when some argument is junk, so
one that refused everything (or nothing) fails it (``test_the_properties_can_fail`` shows it).
Stepping costs seconds, so only ``test_valid_envs_step`` steps, on a few fixed settings.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.highway import STEP_LENGTH
from saint_torchrl.environment.sumo import libsumo_simulation
from saint_torchrl.environment.traffic import OBSERVATION_SIZE
from saint_torchrl.method import TrainConfig
from saint_torchrl.method.ttc_reward_readings import READINGS

ROOT = Path(__file__).resolve().parents[2]
NAN, INF = float("nan"), float("inf")
MAX_VEHICLES = 400


def valid_or_junk(valid: st.SearchStrategy, junk: st.SearchStrategy, odds: int = 8) -> st.SearchStrategy:
    """``(is_junk, value)``: a value of ``valid``, or about once in ``odds`` draws one of ``junk``.

    Hypothesis shrinks towards the valid side, so a failure reports the fewest junk arguments.
    """
    return st.sampled_from([False] * (odds - 1) + [True]).flatmap(
        lambda is_junk: (junk if is_junk else valid).map(lambda value: (is_junk, value))
    )


def junk(*values) -> st.SearchStrategy:
    return st.sampled_from(values)


def split(drawn: dict) -> tuple[dict, list[str]]:
    """The values of ``{name: (is_junk, value)}`` and the names whose value is junk."""
    return {name: value for name, (_, value) in drawn.items()}, [name for name, (bad, _) in drawn.items() if bad]


def raised_value_error(make) -> tuple[object, ValueError | None]:
    try:
        return make(), None
    except ValueError as error:
        return None, error


# Each argument with its valid values and specific junk (every junk value is invalid whatever the
# other arguments are). Not drawn, known bugs (test_known_junk_is_refused): decision_interval=inf
# raises OverflowError, and seed=True (or first_episode=True) is accepted as 1.
ENV_ARGUMENTS = {
    "penetration_rate": valid_or_junk(st.floats(0.0, 1.0), junk(-0.1, 1.5, NAN, INF, None, "0.5", True)),
    "decision_interval": valid_or_junk(st.sampled_from([0.1, 0.5, 1.0, 2.0]), junk(0.0, -1.0, 0.15, NAN, None, "1")),
    # every valid episode_length is a whole number of every valid decision_interval
    "episode_length": valid_or_junk(st.sampled_from([2.0, 4.0, 10.0, 12.0]), junk(0.05, 12.05, 1e6, NAN, INF, "4")),
    "merge_inflow": valid_or_junk(st.floats(0.0, 2600.0), junk(-1.0, 2600.5, NAN, INF, None, False)),
    "mainline_inflow": valid_or_junk(st.floats(1.0, 2600.0), junk(0.0, -5.0, 3000.0, NAN, INF, None)),
    "initial_gap": valid_or_junk(st.floats(1.0, 25.0), junk(0.5, 26.0, NAN, INF, None, "10")),
    "seed": valid_or_junk(st.integers(0, 2**31), junk(-1, 1.0, "3", None)),
}


def check_env_arguments(drawn: dict) -> None:
    kwargs, bad = split(drawn)
    env, error = raised_value_error(lambda: SumoHighwayEnv("onramp", max_vehicles=MAX_VEHICLES, **kwargs))
    assert libsumo_simulation() is None  # constructing (or refusing) starts no SUMO
    assert (error is not None) == bool(bad), f"junk {bad}, raised {error!r}"
    if env is None:
        return
    try:  # a valid env builds its specs from its arguments
        steps = round(kwargs["decision_interval"] / STEP_LENGTH)
        assert env.full_observation_spec["observation"].shape == (OBSERVATION_SIZE,)
        assert env.full_observation_spec["traffic", "valid"].shape == (steps, MAX_VEHICLES)
        assert env.full_action_spec.is_in(env.full_action_spec.rand())
        assert env.decision_interval == kwargs["decision_interval"] and env.steps_per_decision == steps
    finally:
        env.close()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries(ENV_ARGUMENTS))
def test_constructor_arguments(drawn):
    """Every constructor argument: a ValueError exactly when one is junk, else an env with its specs."""
    check_env_arguments(drawn)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"decision_interval": 0.5, "episode_length": 2.0, "penetration_rate": 1.0, "merge_inflow": 0.0},
        {"decision_interval": 2.0, "episode_length": 4.0, "penetration_rate": 0.0, "initial_gap": 25.0, "seed": 7},
    ],
)
def test_valid_envs_step(kwargs):
    """Valid edge settings also run: a reset and one step with finite observations."""
    env = SumoHighwayEnv("onramp", max_vehicles=MAX_VEHICLES, **kwargs)
    try:
        td = env.step(env.full_action_spec.rand().update(env.reset()))
        assert torch.isfinite(td["next", "observation"]).all()
    finally:
        env.close()
    assert libsumo_simulation() is None


@pytest.mark.parametrize("kwargs", [{"decision_interval": INF}, {"seed": True}, {"first_episode": True}])
def test_known_junk_is_refused(kwargs):
    """Junk the property tests once found accepted (or refused with the wrong error)."""
    with pytest.raises(ValueError):
        SumoHighwayEnv("onramp", max_vehicles=MAX_VEHICLES, **kwargs).close()


@st.composite
def training_fields(draw) -> dict:
    """A TrainConfig's collection fields, each ``(is_junk, value)``; batches split over workers and periods."""
    workers = draw(valid_or_junk(st.integers(1, 4), junk(0, -2)))
    ttc_period = draw(valid_or_junk(st.integers(1, 5), junk(0, -2)))
    whole = workers[1] * ttc_period[1] if not (workers[0] or ttc_period[0]) else 1
    # junk: below 1, or (where it can be) not a whole number of ttc periods per worker
    uneven = [whole * k + 1 for k in range(1, 4)] if whole > 1 else []
    frames_per_batch = draw(valid_or_junk(st.integers(1, 3).map(lambda k: whole * k), junk(0, -5, *uneven)))
    # the budget is whole batches (of a batch size that can be one); junk: below 1, or between two
    batch = frames_per_batch[1]
    budget = st.integers(1, 20).map(lambda k: batch * k) if batch >= 1 else st.integers(1, 50)
    between = [batch * k + 1 for k in range(1, 4)] if batch > 1 else []
    total_frames = draw(valid_or_junk(budget, junk(0, -5, *between)))
    # the warm-up: at most the budget (the agents then take a gradient step); junk: past a valid budget, or < 0
    total = total_frames[1] if not total_frames[0] and batch >= 1 else 0
    warmup = draw(valid_or_junk(st.integers(0, total), junk(-1, *([total + 1, total * 3] if total else []))))
    return {
        "workers": workers,
        "ttc_period": ttc_period,
        "frames_per_batch": frames_per_batch,
        "total_frames": total_frames,
        "warmup_frames": warmup,
        "logger": draw(valid_or_junk(st.sampled_from(["csv", "none"]), junk("tensorboard", ""))),
        "backend": draw(valid_or_junk(st.sampled_from(["process", "ray"]), junk("dask", ""))),
        "ttc_reading": draw(valid_or_junk(st.sampled_from(READINGS), junk("per_vehicle", "Event"))),
        "driver": draw(valid_or_junk(st.sampled_from(["paper-regime", "v1"]), junk("v2", ""))),
    }


def check_training_fields(drawn: dict) -> None:
    fields, bad = split(drawn)
    cfg = TrainConfig(**fields)
    _, error = raised_value_error(cfg.validate)
    assert (error is not None) == bool(bad), f"junk {bad}, raised {error!r}"
    if error is not None:  # the message names a junk field or its value
        assert any(name in str(error) or repr(fields[name]) in str(error) for name in bad), f"junk {bad}: {error}"


@settings(max_examples=200, deadline=None)
@given(training_fields())
def test_training_configs(drawn):
    """A training config's validate: a ValueError naming a junk field exactly when there is one."""
    check_training_fields(drawn)


def grid(values: st.SearchStrategy, *bad: float) -> st.SearchStrategy:
    """``(is_junk, grid)``: distinct valid values, or an empty grid, a repeated value or one bad value."""
    valid = st.lists(values, min_size=1, max_size=2, unique=True).map(tuple)
    return valid_or_junk(
        valid,
        st.one_of(
            st.just(()),
            valid.map(lambda values: (*values, values[0])),
            st.tuples(valid, st.sampled_from(bad)).map(lambda pair: (*pair[0], pair[1])),
        ),
    )


GRID_FIELDS = {
    "penetration_rates": grid(st.floats(0.01, 1.0), 0.0, -0.5, 1.5, NAN),  # 0 is Base: no equipped vehicle
    "merge_inflows": grid(st.floats(0.0, 2600.0), -100.0, 4000.0),
    # 0.25 s is no whole number of 0.1 s sub-steps, 8 s no whole number of decisions in 420 s
    "decision_intervals": grid(st.sampled_from([0.1, 0.5, 1.0, 2.0, 3.0]), 0.0, 0.25, 8.0, 100.0),
    "runs": valid_or_junk(st.integers(1, 3), junk(0, -1)),
    "workers": valid_or_junk(st.integers(0, 2), junk(-1)),
    "driver": valid_or_junk(st.sampled_from(["paper-regime", "v1"]), junk("v2")),
}


def check_grid(drawn: dict) -> None:
    from saint_torchrl.reproduction import SweepPlan, build_specs
    from saint_torchrl.reproduction.experiments import X_FIELDS

    fields, bad = split(drawn)
    plan = SweepPlan(  # the first agents in docs/results: no trained ablation among them
        experiments=("penetration_on", "merging", "interval"),
        checkpoint_dir=str(ROOT / "docs" / "results"),
        trained_ablation=False,
        **fields,
    )
    built, error = raised_value_error(lambda: build_specs(plan))
    assert libsumo_simulation() is None
    assert (error is not None) == bool(bad), f"junk {bad}, raised {error!r}"
    if built is None:
        return
    specs = [spec for _, specs in built.values() for spec in specs]
    assert len({spec.seed for spec in specs}) == fields["runs"]
    for name, grid_field in (
        ("penetration_rate", "penetration_rates"),
        ("merge_inflow", "merge_inflows"),
        ("decision_interval", "decision_intervals"),
    ):
        low, high = X_FIELDS[name][1]
        assert all(low <= getattr(spec, name) <= high for spec in specs), name
        assert set(fields[grid_field]) <= {getattr(spec, name) for spec in specs}, name
    # every run's env accepted its settings: build_specs constructed one per distinct setting


@settings(max_examples=60, deadline=None)  # a valid grid constructs an env per setting: ~0.2 s
@given(st.fixed_dictionaries(GRID_FIELDS))
def test_grid_specs(drawn):
    """A sweep's grid is checked whole before any run: a ValueError exactly when some grid is junk."""
    check_grid(drawn)


def _onramp_mapping():
    from saint_torchrl import Scenario

    scenario = Scenario.load("onramp")
    fields = ("kind", "mainline", "non_mainline", "entry_edge", "exit_edge", "ramp_edge")
    numbers = ("segment_length", "ramp_length", "congested_speed", "speed_limit", "acceleration_lane_length")
    return scenario.net_file, {f: getattr(scenario, f) for f in fields + numbers}


NET_FILE, MAPPING = _onramp_mapping()
NAMES = ("mainline", "non_mainline", "entry_edge", "exit_edge", "ramp_edge")
DROP = "<left out>"  # the field is not in the mapping
NUMBER_JUNK = (0, -1.0, NAN, INF, "10", True, None)
EDGE_JUNK = ("no-such-edge", 3, None, ["e"], DROP)
# field -> (is_junk, value); "lanes" is no field: any value of it is junk
MAPPING_FIELDS = {
    "kind": valid_or_junk(st.just(MAPPING["kind"]), junk("highway", 3, None, DROP)),
    "mainline": valid_or_junk(st.just(MAPPING["mainline"]), junk((), "e", [3], ["no-such-edge"], DROP)),
    # an empty non_mainline is a road whose every lane is mainline; naming the mainline is an overlap
    "non_mainline": valid_or_junk(
        st.sampled_from([MAPPING["non_mainline"], ()]), junk("e", [None], ["no-such-edge"], MAPPING["mainline"], DROP)
    ),
    "entry_edge": valid_or_junk(st.just(MAPPING["entry_edge"]), junk(*EDGE_JUNK)),
    "exit_edge": valid_or_junk(st.just(MAPPING["exit_edge"]), junk(*EDGE_JUNK)),
    "ramp_edge": valid_or_junk(st.just(MAPPING["ramp_edge"]), junk(*EDGE_JUNK)),
    "segment_length": valid_or_junk(st.one_of(st.just(DROP), st.floats(1.0, 5000.0)), junk(*NUMBER_JUNK)),
    "ramp_length": valid_or_junk(st.one_of(st.just(DROP), st.floats(1.0, 1000.0)), junk(*NUMBER_JUNK)),
    # every valid congested speed is below every valid speed limit (the default 33.33 m/s included)
    "congested_speed": valid_or_junk(st.one_of(st.just(DROP), st.floats(2.0, 20.0)), junk(*NUMBER_JUNK, 1000.0)),
    "speed_limit": valid_or_junk(st.one_of(st.just(DROP), st.floats(25.0, 40.0)), junk(*NUMBER_JUNK, 1.0)),
    "acceleration_lane_length": valid_or_junk(
        st.one_of(st.just(DROP), st.none(), st.floats(0.0, 500.0)), junk(-1.0, NAN, INF, "5", True)
    ),
    "lanes": valid_or_junk(st.just(DROP), junk(3, ["e"], None)),
}


def test_every_mapping_field_is_drawn():
    assert set(MAPPING_FIELDS) - {"lanes"} == set(MAPPING)


def check_mapping(drawn: dict) -> None:
    from saint_torchrl import Scenario

    values, bad = split(drawn)
    mapping = {name: value for name, value in values.items() if value != DROP}
    scenario, error = raised_value_error(lambda: Scenario.from_network(NET_FILE, mapping))
    assert (error is not None) == bool(bad), f"junk {bad}, raised {error!r}"
    if scenario is None:
        return
    SumoHighwayEnv(scenario, max_vehicles=MAX_VEHICLES).close()  # constructs (no SUMO starts)
    assert libsumo_simulation() is None
    for field, value in mapping.items():  # what the mapping gives is what the scenario holds
        held = getattr(scenario, field)
        assert (tuple(held) == tuple(value)) if field in ("mainline", "non_mainline") else held == value, field
    for field in ("segment_length", "ramp_length", "congested_speed", "speed_limit"):
        value = getattr(scenario, field)
        assert isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    for field in NAMES:  # non_mainline may be empty (a road whose every lane is mainline)
        assert getattr(scenario, field) or field == "non_mainline", field


@settings(max_examples=120, deadline=None)
@given(st.fixed_dictionaries(MAPPING_FIELDS))
def test_scenario_mappings(drawn):
    """A user's scenario mapping is a ValueError exactly when some field is junk, else a scenario an env accepts."""
    check_mapping(drawn)


def _always_raises(*args, **kwargs):
    raise ValueError("refuses everything")


def _never_raises(original, fallback):
    """``original`` that, where it would raise ValueError, returns ``fallback(*args)`` instead."""

    def accepting(*args, **kwargs):
        try:
            return original(*args, **kwargs)
        except ValueError:
            return fallback(*args)

    return accepting


def _broken(target: str, broken: str) -> tuple:
    """``(owner, name, replacement)``: ``target``'s constructor or validator refusing everything, or nothing."""
    from saint_torchrl import Scenario, reproduction

    if target == "env":
        init = SumoHighwayEnv.__init__
        patch = (SumoHighwayEnv, "__init__", _never_raises(init, lambda env, *_: init(env, max_vehicles=MAX_VEHICLES)))
    elif target == "training":
        patch = (TrainConfig, "validate", lambda cfg: None)
    elif target == "grid":
        build = reproduction.build_specs
        valid = {"penetration_rates": (0.5,), "merge_inflows": (100.0,), "decision_intervals": (1.0,), "runs": 1}
        valid |= {"workers": 0, "driver": "paper-regime"}
        patch = (
            reproduction,
            "build_specs",
            _never_raises(build, lambda plan: build(dataclasses.replace(plan, **valid))),
        )
    else:
        patch = (Scenario, "from_network", _never_raises(Scenario.from_network, lambda *_: Scenario.load("onramp")))
    return (*patch[:2], _always_raises) if broken == "always raises" else patch


PROPERTIES = {  # each property's check and strategy (the tests above are them under @given)
    "env": (check_env_arguments, st.fixed_dictionaries(ENV_ARGUMENTS)),
    "training": (check_training_fields, training_fields()),
    "grid": (check_grid, st.fixed_dictionaries(GRID_FIELDS)),
    "mapping": (check_mapping, st.fixed_dictionaries(MAPPING_FIELDS)),
}


@pytest.mark.parametrize("broken", ["always raises", "never raises"])
@pytest.mark.parametrize("target", sorted(PROPERTIES))
def test_the_properties_can_fail(target, broken, monkeypatch):
    """Each property fails against its constructor or validator refusing everything, or nothing.

    Run until the first failure (no shrinking, no example database), so this stays cheap.
    """
    check, strategy = PROPERTIES[target]
    monkeypatch.setattr(*_broken(target, broken))

    @settings(
        max_examples=200,
        deadline=None,
        database=None,
        phases=[Phase.generate],
        report_multiple_bugs=False,
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def prop(drawn):
        check(drawn)

    with pytest.raises(AssertionError, match="junk"):
        prop()
