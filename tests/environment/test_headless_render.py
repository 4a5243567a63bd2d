"""Rendering without a screen: "rgb_array" needs no X at all; sumo-gui's frames an Xvfb of the env's own.

Real SUMO, no display in the environment: ``DISPLAY`` is unset in every test, as on a
server or in CI, and where a test says so Xvfb is hidden from ``PATH`` too.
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


@pytest.fixture
def no_xvfb(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no Xvfb to be found (SUMO's binaries come from its wheel)


def test_rgb_array_passes_gymnasiums_checks_with_no_display_and_no_xvfb(no_display, no_xvfb):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import saint_torchrl  # noqa: F401  (registers the ids)

    env = gymnasium.make("saint_torchrl/OnRamp-v0", render_mode="rgb_array", penetration_rate=0.5, episode_length=30.0)
    try:
        assert env.metadata["render_modes"] == ["rgb_array"]  # what this machine can render
        check_env(env.unwrapped)  # gymnasium's defaults: the render checks, and a second env made from the spec
        env.reset(seed=2)
        for _ in range(15):
            env.step({"acc": 4, "ttc": 8})
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.shape == (90, 1280, 3)
        assert (np.abs(frame.astype(int) - (220, 30, 30)).max(-1) == 0).sum() > 4  # equipped cars drawn
        assert "DISPLAY" not in os.environ
    finally:
        env.close()
    env.close()  # twice is fine


@needs_xvfb
def test_sumo_gui_frames_come_from_a_virtual_display_of_its_own(no_display):
    env = SaintGymEnv("onramp", render_mode="sumo_gui_rgb_array", penetration_rate=0.5, episode_length=30.0)
    display = env._base._view.display
    try:
        assert env.render().shape == (480, 1200, 3)  # white before the first decision
        env.reset(seed=2)
        assert display.running and "DISPLAY" not in os.environ  # sumo-gui got the display, this process did not
        for _ in range(3):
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


@needs_xvfb
def test_virtual_displays_run_side_by_side_and_stop_once():
    with VirtualDisplay() as first, VirtualDisplay() as second:
        assert first.running and second.running and first.name != second.name
    assert not first.running and not second.running
    first.stop()  # again: nothing to do


def test_without_a_display_or_xvfb_the_sumo_gui_modes_fail_at_once_naming_the_fix(no_display, no_xvfb):
    with pytest.raises(
        DisplayUnavailable,
        match=r"render_mode='sumo_gui_rgb_array' needs a display: none in \$DISPLAY and no Xvfb found; install Xvfb "
        r"\(`apt-get install xvfb` on Debian/Ubuntu.*render_mode='rgb_array' draws frames with no display",
    ):
        SaintGymEnv("onramp", render_mode="sumo_gui_rgb_array")  # at construction: before any SUMO
    with pytest.raises(DisplayUnavailable, match=r"render_mode='human' needs a display: none in \$DISPLAY"):
        SaintGymEnv("onramp", render_mode="human")
    # sumo-gui asked for directly: the first reset fails before SUMO starts, instead of a minute of relaunches
    env = SumoHighwayEnv("onramp", gui=True, episode_length=5.0)  # no backend given: TraCI, sumo-gui's
    try:
        assert env.simulation.backend == "traci"
        with pytest.raises(DisplayUnavailable, match=r"gui=True needs a display: none in \$DISPLAY"):
            env.reset()
        assert not env.simulation.running
    finally:
        env.close()
    with pytest.raises(DisplayUnavailable, match="no Xvfb found on PATH"):
        VirtualDisplay().start()
