"""The traffic condition's settings are listed once (``environment.conditions``), and every place agrees.

The env takes them, a training run (``RunConfig``) and an evaluation run (``RunSpec``)
carry them with the same defaults, and one rule says which of them a scenario kind does
not use: a run records ``NOT_USED`` for those (one run id whatever their value), passes
them to no env, a resumed training run may change them, and they change no traffic.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from saint_torchrl.environment import highway
from saint_torchrl.environment.conditions import TRAFFIC_DEFAULTS, TRAFFIC_SETTINGS, UNUSED_SETTINGS, unused_settings
from saint_torchrl.environment.demand import TrafficDemand, write_routes
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.scenarios import SCENARIO_KINDS, Scenario
from saint_torchrl.environment.vehicles import AccVehicle, HumanDriver
from saint_torchrl.method.runs import RunConfig, check_resumable
from saint_torchrl.reproduction.sweeps import NOT_USED, RunSpec

FLOWS = ("merge_inflow", "exit_inflow", "mainline_inflow", "entry_inflow")


def test_one_list_and_one_rule():
    assert highway.TRAFFIC_SETTINGS is TRAFFIC_SETTINGS and highway.UNUSED_SETTINGS is UNUSED_SETTINGS
    assert tuple(UNUSED_SETTINGS) == SCENARIO_KINDS
    assert all(set(unused) <= set(FLOWS) <= set(TRAFFIC_SETTINGS) for unused in UNUSED_SETTINGS.values())


def test_the_env_takes_every_setting_with_its_default():
    parameters = inspect.signature(SumoHighwayEnv.__init__).parameters
    defaults = {name: parameters[name].default for name in TRAFFIC_SETTINGS}
    driver, acc = defaults.pop("driver"), defaults.pop("acc_vehicle")  # presets, given by name or object
    assert (HumanDriver.preset(driver) if isinstance(driver, str) else driver) == HumanDriver.preset(
        str(TRAFFIC_DEFAULTS["driver"])
    )
    assert (AccVehicle.preset(acc) if isinstance(acc, str) else acc) == AccVehicle.preset(
        str(TRAFFIC_DEFAULTS["acc_vehicle"])
    )
    presets = ("driver", "acc_vehicle")
    assert defaults == {name: value for name, value in TRAFFIC_DEFAULTS.items() if name not in presets}


def test_a_training_run_carries_every_setting_with_its_default():
    fields = {field.name: field.default for field in dataclasses.fields(RunConfig)}
    assert {name: fields[name] for name in TRAFFIC_SETTINGS} == dict(TRAFFIC_DEFAULTS)
    assert RunConfig().env_kwargs() == dict(TRAFFIC_DEFAULTS)


def test_an_evaluation_run_carries_every_setting_with_its_default():
    assert set(TRAFFIC_SETTINGS) <= {field.name for field in dataclasses.fields(RunSpec)}
    parameters = inspect.signature(RunSpec.make).parameters
    held = [name for name in TRAFFIC_SETTINGS if name != "scenario"]  # a run names its scenario
    assert {name: parameters[name].default for name in held} == {name: TRAFFIC_DEFAULTS[name] for name in held}


@pytest.mark.parametrize("kind", SCENARIO_KINDS)
def test_the_settings_a_scenario_does_not_use_are_one_rule(kind):
    unused = set(unused_settings(kind))
    assert unused_settings(Scenario.load(kind)) == unused_settings(kind)  # a catalogue name is its kind
    run = dict(experiment="e", method="random", scenario=kind, x=0.0, run=0, seed=1)
    spec = RunSpec.make(**run)
    assert {name for name in FLOWS if getattr(spec, name) == NOT_USED} == unused
    assert set(TRAFFIC_SETTINGS) - set(spec.env_kwargs()) == unused  # the env keeps its defaults there
    cfg = RunConfig(scenario=kind)
    for name in FLOWS:
        other = RunSpec.make(**run, **{name: 900.0})
        assert (other.run_id == spec.run_id) == (name in unused), name
        saved = {**dataclasses.asdict(cfg), "algorithm": cfg.algorithm, name: 900.0}
        if name in unused:
            check_resumable(saved, cfg)  # a flow the scenario does not have cannot change its traffic
        else:
            with pytest.raises(ValueError, match=name):
                check_resumable(saved, cfg)


@pytest.mark.parametrize("kind", SCENARIO_KINDS)
def test_the_settings_a_scenario_does_not_use_change_no_traffic(kind, tmp_path):
    scenario = Scenario.load(kind)
    unused = unused_settings(kind)

    def routes(**flows) -> str:
        path = tmp_path / "episode.rou.xml"
        write_routes(path, scenario, TrafficDemand(**flows), horizon=120.0, rng=np.random.default_rng(0))
        return path.read_text()

    assert routes(**dict.fromkeys(unused, 900.0)) == routes()
    used = [name for name in FLOWS if name not in unused]
    assert all(routes(**{name: 900.0}) != routes() for name in used), used
