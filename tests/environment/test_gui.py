"""sumo-gui under a virtual display: it starts, steps, and its screenshot shows the road and the equipped cars."""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import numpy as np
import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo import EQUIPPED_COLOR

pytestmark = pytest.mark.skipif(
    shutil.which("Xvfb") is None, reason="needs Xvfb (Debian's xvfb package; .ci/run installs it where it can)"
)


@pytest.fixture
def display():
    number = 90 + os.getpid() % 100  # a display of its own, however many test processes run
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1280x800x24", "-nolisten", "tcp"], stderr=subprocess.DEVNULL
    )
    time.sleep(1.0)
    previous = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{number}"
    try:
        yield
    finally:
        server.terminate()
        server.wait(10)
        if previous is None:
            del os.environ["DISPLAY"]
        else:
            os.environ["DISPLAY"] = previous


def test_sumo_gui_steps_and_its_screenshot_is_not_blank(display, tmp_path):
    from matplotlib.image import imread

    shot = tmp_path / "gui.png"
    env = SumoHighwayEnv("onramp", backend="traci", gui=True, penetration_rate=0.5, seed=2, episode_length=60.0)
    try:
        td = env.reset()
        for _ in range(40):
            td["acc", "action"], td["ttc", "action"] = torch.tensor(4), torch.tensor(8)
            td = env.step(td)["next"]
        assert td["traffic", "vehicles"].item() > 10
        api = env.simulation.api
        api.gui.setZoom("View #0", 230.0)
        api.gui.setOffset("View #0", 300.0, -20.0)
        api.gui.screenshot("View #0", str(shot))
        td["acc", "action"], td["ttc", "action"] = torch.tensor(4), torch.tensor(8)
        env.step(td)  # SUMO writes the screenshot at the next simulation step
    finally:
        env.close()
    image = imread(shot)[..., :3]
    assert image.shape[0] > 100 and image.shape[1] > 500
    dark = (image.sum(-1) < 0.3).mean()  # the asphalt
    red = np.abs(image - np.array(EQUIPPED_COLOR[:3]) / 255).max(-1) < 0.1  # the equipped cars
    assert dark > 0.02 and red.sum() > 20


def test_the_gymnasium_view_renders_every_mode_on_a_display(display):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import saint_torchrl  # noqa: F401  (registers the ids)

    env = gymnasium.make(
        "saint_torchrl/OnRamp-v0", render_mode="sumo_gui_rgb_array", penetration_rate=0.5, episode_length=60.0
    )
    try:
        assert env.metadata["render_modes"] == ["rgb_array", "human", "sumo_gui_rgb_array"]
        check_env(env.unwrapped)  # gymnasium's defaults: every mode, "human" (sumo-gui on the display) included
        env.reset(seed=2)
        for _ in range(30):
            env.step({"acc": 4, "ttc": 8})
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert (frame.sum(-1) < 80).mean() > 0.02  # the road is drawn, not a blank frame
    finally:
        env.close()
