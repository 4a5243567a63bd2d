"""Bad input gets a clear ValueError naming the parameter, before SUMO starts."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl import SumoHighwayEnv


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scenario": "nowhere"}, r"unknown scenario 'nowhere'; known scenarios are \[.*onramp.*roundabout"),
        ({"penetration_rate": 1.5}, r"penetration_rate must be in \[0, 1\], got 1.5"),
        ({"penetration_rate": -0.1}, r"penetration_rate must be in \[0, 1\]"),
        ({"mainline_inflow": -5}, r"mainline_inflow must be in \(0, 2600"),
        ({"mainline_inflow": 18000}, r"mainline_inflow must be in \(0, 2600"),
        ({"merge_inflow": -1}, r"merge_inflow must be in \[0, 2600"),
        ({"scenario": "offramp", "exit_inflow": 9000}, r"exit_inflow must be in \[0, 5400\]"),
        ({"decision_interval": 0.25}, r"decision_interval must be a positive whole multiple of step_length=0.1"),
        ({"decision_interval": 1.05}, r"decision_interval must be a positive whole multiple"),
        ({"decision_interval": -1.0}, r"decision_interval must be a positive whole multiple"),
        ({"step_length": 0.0}, r"step_length must be in \[0.001, 1\]"),
        ({"episode_length": 0.5}, r"episode_length must be in \[decision_interval, 86400\]"),
        ({"initial_gap": 40}, r"initial_gap must be in \[1, 25\]"),
        ({"max_vehicles": 0}, r"max_vehicles must be a positive integer"),
        ({"backend": "sumo-web"}, r"backend must be one of \('native', 'libsumo', 'traci'\)"),
        ({"gui": True, "backend": "libsumo"}, r"gui=True needs backend='traci'"),  # none given: TraCI
        ({"sumo_binary": "/no/such/sumo"}, r"sumo_binary '/no/such/sumo' is not an executable file"),
        ({"seed": -3}, r"seed must be a non-negative integer"),
    ],
)
def test_bad_input_is_rejected_before_sumo_starts(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SumoHighwayEnv(**kwargs)
    from saint_torchrl.environment import sumo

    assert sumo.libsumo_simulation() is None  # no simulation was started


def test_missing_sumo_binary_on_path(monkeypatch):
    from saint_torchrl.environment.sumo import find_sumo_binary

    monkeypatch.delenv("SUMO_HOME", raising=False)
    with pytest.raises(ValueError, match="SUMO binary 'sumo-nonexistent' not found"):
        find_sumo_binary("sumo-nonexistent")


@pytest.mark.parametrize(
    "group, value, message",
    [
        ("acc", torch.tensor(30), r"\('acc', 'action'\) must be an int64 index in \[0, 24\]"),
        ("ttc", torch.tensor(-3), r"\('ttc', 'action'\) must be an int64 index in \[0, 20\]"),
        ("acc", torch.tensor(10.0), r"\('acc', 'action'\) must be an int64 index"),  # a float is not an index
    ],
)
def test_actions_outside_the_spec_are_refused(group, value, message):
    with SumoHighwayEnv("onramp", seed=0, episode_length=5.0) as env:
        td = env.reset()
        td["acc", "action"] = torch.tensor(9)
        td["ttc", "action"] = torch.tensor(8)
        td[group, "action"] = value
        with pytest.raises(ValueError, match=message):
            env.step(td)


def test_a_missing_ttc_action_names_the_key():
    with SumoHighwayEnv("onramp", seed=0, episode_length=5.0) as env:
        td = env.reset()
        td["acc", "action"] = torch.tensor(9)
        with pytest.raises(KeyError, match=r"step\(\) needs \('ttc', 'action'\)"):
            env.step(td)


def test_an_env_dropped_without_close_frees_libsumo():
    import gc

    from saint_torchrl.environment import sumo

    lost = SumoHighwayEnv("onramp", seed=0, episode_length=5.0, backend="libsumo")
    lost.reset()
    assert sumo.libsumo_simulation() is lost.simulation
    del lost
    gc.collect()
    assert sumo.libsumo_simulation() is None
    with SumoHighwayEnv("onramp", seed=1, episode_length=5.0, backend="libsumo") as env:  # not locked out
        env.reset()
        kept = SumoHighwayEnv("onramp", seed=2, episode_length=5.0, backend="libsumo")
        with pytest.raises(sumo.SumoError, match="close_libsumo"):
            kept.reset()
        sumo.close_libsumo()  # closes env's simulation, whoever holds it
        kept.reset()
        kept.close()


def test_a_sumo_that_dies_mid_episode_is_contained():
    """Kill the TraCI server mid-episode: a SumoError with the context, then a fresh simulation."""
    import psutil

    from saint_torchrl.environment.sumo import SumoError

    with SumoHighwayEnv("onramp", backend="traci", seed=4, episode_length=30.0) as env:
        td = env.reset()
        td["acc", "action"] = torch.tensor(9)
        td["ttc", "action"] = torch.tensor(8)
        td = env.step(td)["next"]
        servers = [p for p in psutil.Process().children(recursive=True) if p.name().startswith("sumo")]
        assert servers
        for server in servers:
            server.kill()
        td["acc", "action"] = torch.tensor(9)
        td["ttc", "action"] = torch.tensor(8)
        with pytest.raises(SumoError, match=r"SUMO failed .*scenario 'onramp', seed 4, episode 0"):
            env.step(td)
        assert not env.simulation.running
        td = env.reset()  # a fresh simulation, not "Connection already closed"
        td["acc", "action"] = torch.tensor(9)
        td["ttc", "action"] = torch.tensor(8)
        assert env.step(td)["next", "traffic", "vehicles"].item() >= 0
