"""render_mode="rgb_array" without a screen: an Xvfb of the env's own where there is one, else a clear error at once.

Real SUMO (sumo-gui over TraCI), no display in the environment: ``DISPLAY`` is unset in
every test, as on a server or in CI.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo.display import DisplayUnavailable, VirtualDisplay
from saint_torchrl.method.gymnasium_view import SaintGymEnv

needs_xvfb = pytest.mark.skipif(
    shutil.which("Xvfb") is None, reason="needs Xvfb (Debian's xvfb package; .ci/run installs it where it can)"
)


@pytest.fixture
def no_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)


@needs_xvfb
def test_rgb_array_renders_on_a_virtual_display_of_its_own_and_passes_gymnasiums_checks(no_display):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import saint_torchrl  # noqa: F401  (registers the ids)

    env = gymnasium.make("saint_torchrl/OnRamp-v0", render_mode="rgb_array", penetration_rate=0.5, episode_length=30.0)
    display = env.unwrapped.display
    try:
        check_env(env)  # gymnasium's defaults: the render checks, and a second env made from the spec
        env.reset(seed=2)
        assert display.running and "DISPLAY" not in os.environ  # sumo-gui got the display, this process did not
        for _ in range(20):
            env.step({"acc": 4, "ttc": 8})
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert frame.shape[0] > 100 and frame.shape[1] > 500  # sumo-gui's view of its 1200 x 480 window
        assert (frame.sum(-1) < 80).mean() > 0.02  # the road is drawn: not a blank frame
        number = display.name.lstrip(":")
    finally:
        env.close()
    assert not display.running and display.name is None
    assert not Path(f"/tmp/.X{number}-lock").exists()  # that Xvfb is gone, its lock with it
    env.close()  # twice is fine


@needs_xvfb
def test_virtual_displays_run_side_by_side_and_stop_once():
    with VirtualDisplay() as first, VirtualDisplay() as second:
        assert first.running and second.running and first.name != second.name
    assert not first.running and not second.running
    first.stop()  # again: nothing to do


def test_without_a_display_or_xvfb_it_fails_at_once_naming_the_fix(no_display, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no Xvfb to be found (SUMO's binaries come from its wheel)
    with pytest.raises(
        DisplayUnavailable,
        match=r"render_mode='rgb_array' needs a display: none in \$DISPLAY and no Xvfb found; install Xvfb "
        r"\(`apt-get install xvfb` on Debian/Ubuntu",
    ):
        SaintGymEnv("onramp", render_mode="rgb_array")  # at construction: before any SUMO
    # sumo-gui asked for directly: the first reset fails before SUMO starts, instead of a minute of relaunches
    env = SumoHighwayEnv("onramp", backend="traci", gui=True, episode_length=5.0)
    try:
        with pytest.raises(DisplayUnavailable, match=r"gui=True needs a display: none in \$DISPLAY"):
            env.reset()
        assert not env.simulation.running
    finally:
        env.close()
    with pytest.raises(DisplayUnavailable, match="no Xvfb found on PATH"):
        VirtualDisplay().start()
