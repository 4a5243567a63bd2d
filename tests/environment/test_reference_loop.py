"""The benchmarks' bare loop (``reference_loop.raw_episode``): an env's episode on its copy of SUMO, left free after."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo import SumoError
from saint_torchrl.environment.sumo import native as native_module
from saint_torchrl.environment.sumo.reference_loop import raw_episode

BACKENDS = [
    "libsumo",
    pytest.param(
        "native", marks=pytest.mark.skipif(not native_module.native_built(), reason="the native backend is not built")
    ),
]


def loaded(backend: str) -> bool:
    """Whether the backend's copy of SUMO has a simulation loaded."""
    if backend == "native":
        return native_module.native_extension().is_loaded()
    import libsumo

    return libsumo.simulation.isLoaded()


def episode_of(env: SumoHighwayEnv, decisions: int, **options) -> float:
    route_file, sumo_seed = env.episode_inputs()
    gaps = [11.0, 21.0, 5.0][:decisions]
    return raw_episode(env.simulation, route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap, **options)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("reads", [True, False])
def test_the_loop_times_an_episode_and_frees_the_process(backend, reads):
    with SumoHighwayEnv("onramp", seed=3, episode_length=3.0, backend=backend) as env:
        assert episode_of(env, 3, reads=reads) > 0
        assert not loaded(backend)  # the loop closed its SUMO: the env starts its own
        td = env.reset()
        td["acc", "action"], td["ttc", "action"] = torch.tensor(9), torch.tensor(8)
        assert env.step(td)["next", "observation"].shape == (13,)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_loop_refuses_a_running_simulation_and_a_held_process(backend):
    with SumoHighwayEnv("onramp", seed=3, episode_length=3.0, backend=backend) as running:
        running.reset()
        with pytest.raises(RuntimeError, match="needs a closed simulation"):
            episode_of(running, 1)
        closed = SumoHighwayEnv("onramp", seed=5, episode_length=3.0, backend=backend)
        try:
            with pytest.raises(SumoError, match="one simulation per process"):
                episode_of(closed, 1)
        finally:
            closed.close()
