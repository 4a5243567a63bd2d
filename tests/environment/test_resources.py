"""No SUMO process, file descriptor or temporary folder outlives its env: after close(), a crash, or a bad argument."""

from __future__ import annotations

import tempfile
from pathlib import Path

import psutil
import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.highway import WORK_DIR_PREFIX
from saint_torchrl.environment.sumo import SumoError


def resources() -> dict[str, int]:
    """What this test process holds: its SUMO children, its descriptors, its own route folders.

    Route folders are named ``saint-<pid>-...``: counting this pid's alone, a sweep or test run
    beside this one on the same machine changes nothing here.
    """
    me = psutil.Process()
    return {
        "sumo processes": sum(p.name().startswith("sumo") for p in me.children(recursive=True)),
        "file descriptors": me.num_fds(),
        "temporary folders": sum(1 for _ in Path(tempfile.gettempdir()).glob(f"{WORK_DIR_PREFIX}{me.pid}-*")),
    }


def steps(env: SumoHighwayEnv, count: int, td=None):
    td = env.reset() if td is None else td
    for _ in range(count):
        td["acc", "action"], td["ttc", "action"] = torch.tensor(9), torch.tensor(8)
        td = env.step(td)["next"]
    return td


def test_nothing_outlives_an_env():
    with SumoHighwayEnv("onramp", seed=1, episode_length=10.0) as warm:  # first-use costs (imports, caches)
        steps(warm, 1)
    before = resources()
    for backend in ("libsumo", "traci"):
        env = SumoHighwayEnv("onramp", seed=1, episode_length=10.0, backend=backend)
        steps(env, 3)
        steps(env, 2)  # a second episode reloads the same SUMO
        env.close()
        assert resources() == before, backend
    with pytest.raises(ValueError, match="penetration_rate"):
        SumoHighwayEnv("onramp", penetration_rate=2.0)
    assert resources() == before, "a refused argument"
    with SumoHighwayEnv("onramp", seed=2, episode_length=10.0, backend="traci") as env:  # a crash
        td = steps(env, 1)
        for server in psutil.Process().children(recursive=True):
            if server.name().startswith("sumo"):
                server.kill()
                server.wait(5)
        with pytest.raises(SumoError):
            steps(env, 1, td)
    assert resources() == before, "a killed SUMO"


def test_a_killed_process_leaves_no_route_folder_behind():
    import subprocess
    import sys

    code = (
        "import os, signal, torch; from saint_torchrl import SumoHighwayEnv; "
        "env = SumoHighwayEnv('onramp', seed=3, episode_length=10.0); env.reset(); "
        "print(env._work_dir, flush=True); os.kill(os.getpid(), signal.SIGKILL)"
    )
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    folder = Path(child.stdout.strip())
    assert child.returncode == -9 and folder.is_dir()  # killed: close() never ran
    SumoHighwayEnv("onramp", episode_length=10.0).close()  # the next env, in any process
    assert not folder.exists()
