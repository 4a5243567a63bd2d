"""The env's render modes: what ``SumoHighwayEnv(render_mode=...).render()`` returns, and what each needs.

- ``"rgb_array"``: a top-down frame of the road and its vehicles drawn in numpy
  (:class:`~saint_torchrl.environment.rendering.TopDownRenderer`) from the positions the
  simulation backend reports, at the moment ``render()`` is called. No display, no X
  server, no sumo-gui; any backend.
- ``"human"``: sumo-gui's own window on ``$DISPLAY`` (the TraCI backend), which draws
  itself as the simulation runs; ``render()`` returns None, as Gymnasium's convention is.
  Without a display it fails at construction, before SUMO starts, naming the fix.
- ``"sumo_gui_rgb_array"``: sumo-gui's view as a frame, written by SUMO's screenshot
  command at the last sub-step of each decision (the TraCI backend): SUMO's own drawing,
  for figures. sumo-gui needs an X server: an Xvfb of the env's own
  (:class:`~saint_torchrl.environment.sumo.display.VirtualDisplay`, started at the first
  reset, stopped at ``close()``) where Xvfb is installed, else ``$DISPLAY``; with neither
  it fails at construction. The screenshots are read with matplotlib (the ``harness`` extra).

:class:`FramePixels` puts ``render()``'s frame in the tensordict for TorchRL's
``VideoRecorder``, as TorchRL's ``PixelRenderTransform`` does, without the extra reset that
transform makes to learn the frame's shape.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torchrl.data import Composite, TensorSpec, Unbounded
from torchrl.record import PixelRenderTransform

from saint_torchrl.environment.networks import RoadNetwork
from saint_torchrl.environment.rendering import TopDownRenderer, check_render_region, check_render_size
from saint_torchrl.environment.sumo import Simulation, VehiclePlacements
from saint_torchrl.environment.sumo.display import VirtualDisplay, check_display, find_xvfb, needs_display

__all__ = [
    "RENDER_MODES",
    "SUMO_GUI_MODES",
    "FramePixels",
    "RenderView",
    "SumoGuiFrames",
    "SumoGuiWindow",
    "TopDownView",
    "available_render_modes",
    "check_render_mode",
    "make_render_view",
]

RENDER_MODES = ("rgb_array", "human", "sumo_gui_rgb_array")
SUMO_GUI_MODES = ("human", "sumo_gui_rgb_array")  # the modes that run sumo-gui (TraCI)
SUMO_GUI_FRAME = (480, 1200)  # px (height, width): sumo-gui's fixed window (Simulation.command)


def check_render_mode(render_mode: str | None) -> None:
    """``ValueError`` for an unknown mode; :class:`DisplayUnavailable` where sumo-gui would have no display.

    Raises before any SUMO starts: sumo-gui without a display dies at once, and TraCI
    would relaunch it for a minute.
    """
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    if render_mode in SUMO_GUI_MODES:
        check_display(f"render_mode={render_mode!r}", virtual=render_mode == "sumo_gui_rgb_array")


def available_render_modes() -> list[str]:
    """The modes that can render on this machine now: ``"rgb_array"`` always, the sumo-gui ones where it has a display.

    ``"human"`` needs ``$DISPLAY``; ``"sumo_gui_rgb_array"`` ``$DISPLAY`` or Xvfb.
    """
    display = not needs_display() or bool(os.environ.get("DISPLAY"))
    modes = ["rgb_array"]
    if display:
        modes.append("human")
    if display or find_xvfb():
        modes.append("sumo_gui_rgb_array")
    return modes


class RenderView:
    """What a render mode does around the simulation: before it starts, before each interval, at ``render()``."""

    def before_start(self, simulation: Simulation) -> None:
        """Called just before each episode's SUMO starts (or reloads)."""

    def before_interval(self, simulation: Simulation) -> None:
        """Called just before each decision interval runs."""

    def frame(self, simulation: Simulation) -> np.ndarray | None:
        """What ``render()`` returns."""
        return None

    def close(self) -> None:
        """Called by the env's ``close()``, after SUMO has closed."""


class TopDownView(RenderView):
    """``"rgb_array"``: the road and the vehicles where the backend says they are, drawn in numpy."""

    def __init__(self, network: RoadNetwork, size: Sequence[int], region: Sequence[float] | None):
        self.renderer = TopDownRenderer(network, size=size, region=region)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.renderer.shape

    def frame(self, simulation: Simulation) -> np.ndarray:
        """The road alone before the first reset; else the vehicles as they are now."""
        placements = simulation.vehicle_placements() if simulation.running else VehiclePlacements.empty()
        return self.renderer.draw(placements)


class SumoGuiWindow(RenderView):
    """``"human"``: sumo-gui's window on ``$DISPLAY`` draws itself; ``render()`` returns None."""


class SumoGuiFrames(RenderView):
    """``"sumo_gui_rgb_array"``: sumo-gui's view at each decision's end, from its screenshot command.

    A white frame of sumo-gui's window size before the first decision of an episode.
    """

    def __init__(self) -> None:
        self._folder = tempfile.TemporaryDirectory(prefix="saint-frames-")
        self._path = Path(self._folder.name) / "frame.png"
        # an Xvfb of its own where there is one: no window on a desktop, the same frames on every machine
        self.display = VirtualDisplay() if find_xvfb() else None
        self._frame: np.ndarray | None = None

    def before_start(self, simulation: Simulation) -> None:
        if self.display is not None:
            simulation.display = self.display.start()  # started once (again if it died)
        self._path.unlink(missing_ok=True)  # the last episode's view is not this one's
        self._frame = None

    def before_interval(self, simulation: Simulation) -> None:
        simulation.request_screenshot(self._path)
        self._frame = None  # read from the file on demand

    def frame(self, simulation: Simulation) -> np.ndarray:
        if self._frame is None:
            if not self._path.is_file():
                return np.full((*SUMO_GUI_FRAME, 3), 255, np.uint8)
            try:
                from matplotlib.image import imread  # the harness extra: only this mode needs it
            except ImportError as error:
                raise ModuleNotFoundError(
                    "render_mode='sumo_gui_rgb_array' reads sumo-gui's screenshots with matplotlib, which is not "
                    "installed: pip install 'saint-torchrl[harness]' (render_mode='rgb_array' needs nothing more)"
                ) from error
            self._frame = (imread(self._path)[..., :3] * 255).round().astype(np.uint8)
        return self._frame.copy()

    def close(self) -> None:
        self._folder.cleanup()
        if self.display is not None:
            self.display.stop()  # after sumo-gui has closed


def make_render_view(
    render_mode: str | None,
    network: RoadNetwork,
    *,
    size: Sequence[int],
    region: Sequence[float] | None,
) -> RenderView | None:
    """The view of ``render_mode`` (None: no rendering), every argument checked first.

    Raises:
        ValueError: an unknown mode, or a bad ``render_size`` / ``render_region``.
        DisplayUnavailable: a sumo-gui mode with no display to draw on.
    """
    check_render_mode(render_mode)
    check_render_size(size)
    check_render_region(region)
    if render_mode is None:
        return None
    if render_mode == "rgb_array":
        return TopDownView(network, size, region)
    if render_mode == "human":
        return SumoGuiWindow()
    return SumoGuiFrames()


class FramePixels(PixelRenderTransform):
    """TorchRL's ``PixelRenderTransform``: ``render()``'s frame under ``"pixels"`` at every reset and step.

    ``PixelRenderTransform`` learns the frame's shape by resetting its env once, which starts
    an episode of the seed that nobody plays: the next reset then starts the seed's second
    episode. Here the spec comes from the env's ``frame_shape`` (``"rgb_array"`` knows it
    before SUMO starts), so the first episode played is the seed's first, with or without
    the recorder; for the other modes it falls back to ``PixelRenderTransform``'s reset.

    Args:
        out_keys: where the frame goes (default ``["pixels"]``, where ``VideoRecorder`` reads).

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = TransformedEnv(SumoHighwayEnv("onramp", render_mode="rgb_array", seed=1), FramePixels())
        >>> env.observation_spec["pixels"].shape, env.observation_spec["pixels"].dtype
        (torch.Size([90, 1280, 3]), torch.uint8)
        >>> env.close()
    """

    def __init__(self, out_keys: list | None = None) -> None:
        super().__init__(out_keys=out_keys)

    def transform_observation_spec(self, observation_spec: TensorSpec) -> TensorSpec:
        parent = self.parent
        shape = getattr(getattr(parent, "base_env", parent), "frame_shape", None)
        if shape is None or not isinstance(observation_spec, Composite):
            return super().transform_observation_spec(observation_spec)
        observation_spec[self.out_keys[0]] = Unbounded(shape=shape, dtype=torch.uint8, device=observation_spec.device)
        return observation_spec
