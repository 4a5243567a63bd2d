"""The X display sumo-gui draws on: ``$DISPLAY``, or a virtual one (Xvfb) that its owner starts and stops.

sumo-gui (a FOX toolkit program) needs an X server. On a desktop that is ``$DISPLAY``; on
a server, a container or CI there is none, and sumo-gui dies at once with ``unable to open
display`` (which TraCI answers by relaunching it for a minute). :class:`VirtualDisplay`
runs an Xvfb server of its own, in memory, for as long as its owner needs it
(``SumoHighwayEnv(render_mode="sumo_gui_rgb_array")``, sumo-gui's own view as frames, starts
one at its first reset and stops it at ``close()``); :func:`check_display` fails at once,
before SUMO starts, where there is neither, naming the fix. ``render_mode="rgb_array"``
needs none of this: it draws in numpy (:mod:`saint_torchrl.environment.rendering`).

Written here rather than taken from ``pyvirtualdisplay``: what the package needs is one
subprocess that reports its display number when it is ready (Xvfb's ``-displayfd``) and
never touches this process's ``$DISPLAY``, which is a few lines; a dependency would add an
install step (and an extra to name in the error) for no more than that, and Xvfb itself
must be installed either way.
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Iterator

__all__ = [
    "XVFB_INSTALL",
    "DisplayUnavailable",
    "VirtualDisplay",
    "check_display",
    "display_environment",
    "find_xvfb",
    "needs_display",
]

logger = logging.getLogger(__name__)

# how to get Xvfb (the error says it)
XVFB_INSTALL = "`apt-get install xvfb` on Debian/Ubuntu, `dnf install xorg-x11-server-Xvfb` on Fedora"
# room for sumo-gui's fixed 1200x480 window (common.Simulation.command), 24-bit colour
SCREEN = "1280x800x24"
START_TIMEOUT = 10.0  # s for Xvfb to report its display (it takes ~0.1 s)


class DisplayUnavailable(RuntimeError):
    """sumo-gui has no display to draw on: none in ``$DISPLAY`` and no Xvfb to start one."""


def needs_display() -> bool:
    """Whether sumo-gui needs an X display here (every system but Windows: X11, or XQuartz on macOS)."""
    return sys.platform != "win32"


def find_xvfb() -> str | None:
    """The Xvfb executable on ``PATH``, or None."""
    return shutil.which("Xvfb")


def check_display(who: str, *, virtual: bool) -> None:
    """Raises :class:`DisplayUnavailable` unless sumo-gui will have a display; starts nothing.

    Args:
        who: what needs it, named first in the message (``"render_mode='human'"``).
        virtual: a :class:`VirtualDisplay` would be started where Xvfb is found.
    """
    if not needs_display() or os.environ.get("DISPLAY") or (virtual and find_xvfb()):
        return
    if virtual:
        raise DisplayUnavailable(
            f"{who} needs a display: none in $DISPLAY and no Xvfb found; install Xvfb ({XVFB_INSTALL}), "
            f"which it then starts and stops itself, or set DISPLAY to a running X server; "
            f"render_mode='rgb_array' draws frames with no display at all"
        )
    raise DisplayUnavailable(
        f"{who} needs a display: none in $DISPLAY; set DISPLAY to a running X server (or run under "
        f"`xvfb-run -a python ...`, {XVFB_INSTALL}), or render without one: render_mode='rgb_array' draws "
        f"frames in numpy with no display at all"
    )


@contextlib.contextmanager
def display_environment(display: str | None) -> Iterator[None]:
    """``$DISPLAY`` set to ``display`` while the block runs (what a process started in it inherits).

    TraCI starts sumo-gui with ``subprocess.Popen`` and no ``env`` argument, so the
    display travels in this process's environment for that moment. ``None`` changes nothing.
    """
    if display is None:
        yield
        return
    before = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = display
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = before


class VirtualDisplay:
    """An Xvfb server of its own, for sumo-gui without a screen: :meth:`start`, then :meth:`stop`.

    Xvfb picks a free display number itself (``-displayfd``), so any number of them run
    side by side (one per env, per process). This process's ``$DISPLAY`` is never changed:
    the simulation is given :attr:`name` (``SumoSimulation.display``). It stops at
    :meth:`stop`, when it is garbage-collected, and when the interpreter exits; a process
    killed with SIGKILL leaves its Xvfb running.

    Args:
        screen: Xvfb's screen, ``WIDTHxHEIGHTxDEPTH``.

    Examples:
        >>> display = VirtualDisplay()
        >>> display.running, display.name
        (False, None)
        >>> display.stop()  # safe before start, and twice
    """

    def __init__(self, screen: str = SCREEN):
        self.screen = screen
        self._process: subprocess.Popen | None = None
        self._name: str | None = None
        self._finalizer: weakref.finalize | None = None

    @property
    def name(self) -> str | None:
        """The display (``":N"``) while it runs, else None."""
        return self._name if self.running else None

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def start(self) -> str:
        """Starts Xvfb (if not running) and returns its display, once it accepts clients.

        Raises:
            DisplayUnavailable: no Xvfb on ``PATH``, or it failed to start (its messages quoted).
        """
        if self.running:
            return self._name  # type: ignore[return-value]
        self.stop()  # one that died: forget it
        xvfb = find_xvfb()
        if xvfb is None:
            raise DisplayUnavailable(f"no Xvfb found on PATH to start a virtual display; install it ({XVFB_INSTALL})")
        read, write = os.pipe()
        errors = tempfile.TemporaryFile()  # a file, not a pipe: nobody reads Xvfb's chatter while it runs
        try:
            process = subprocess.Popen(
                [xvfb, "-displayfd", str(write), "-screen", "0", self.screen, "-nolisten", "tcp"],
                pass_fds=(write,),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=errors,
            )
        except OSError as error:
            os.close(read)
            errors.close()
            raise DisplayUnavailable(f"Xvfb ({xvfb}) failed to start: {error}") from error
        finally:
            os.close(write)
        try:
            number = _read_display_number(read, process)
        except DisplayUnavailable as error:
            _end(process)
            errors.seek(0)
            said = errors.read().decode(errors="replace").strip().splitlines()[-5:]
            raise DisplayUnavailable(f"{error}; Xvfb said: {' | '.join(said) or 'nothing'}") from None
        finally:
            os.close(read)
            errors.close()
        self._process, self._name = process, f":{number}"
        self._finalizer = weakref.finalize(self, _end, process)
        logger.debug("virtual display %s started (Xvfb pid %d)", self._name, process.pid)
        return self._name

    def stop(self) -> None:
        """Stops Xvfb. Safe to call twice, or before :meth:`start`."""
        if self._finalizer is not None:
            self._finalizer()  # ends the process once, whoever calls first
        self._process, self._name, self._finalizer = None, None, None

    def __enter__(self) -> VirtualDisplay:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _read_display_number(read: int, process: subprocess.Popen) -> int:
    """The display number Xvfb writes to its ``-displayfd`` once it is ready."""
    data, deadline = b"", time.monotonic() + START_TIMEOUT
    while not data.endswith(b"\n"):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise DisplayUnavailable(f"Xvfb reported no display within {START_TIMEOUT:g} s")
        ready, _, _ = select.select([read], [], [], remaining)
        if ready:
            chunk = os.read(read, 64)
            if not chunk:  # it closed the pipe without a number: it exited
                raise DisplayUnavailable(f"Xvfb exited (status {process.wait()}) before reporting a display")
            data += chunk
    return int(data.strip())


def _end(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
