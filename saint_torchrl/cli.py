"""The recipes' entry point: a bad value is one line and exit status 2, logs stay off the progress bars.

Every recipe in ``recipes/`` runs its ``main`` inside :func:`recipe`::

    if __name__ == "__main__":
        with recipe():
            main(tyro.cli(Config, description=__doc__))

Inside it:

- a bad input, a ``ValueError`` or ``FileNotFoundError`` raised by the code of this package
  or of the recipe itself (in this process or in one of its worker processes: its checks,
  ``raise ValueError(...)`` naming the parameter), prints ``error: <message>`` to stderr,
  one line without a traceback, and exits with status 2 (tyro's own status for a flag it
  cannot parse). Any other exception, and the same classes raised inside torch, NumPy,
  pathlib or another library (a file the code writes into a folder it forgot to make), are
  bugs: they keep their traceback.
- logging goes to stderr as ``%(message)s`` at the recipe's level, through
  ``tqdm.contrib.logging.logging_redirect_tqdm``, so log lines and Python's warnings are
  written above the progress bars instead of through them;
- TorchRL's own logger (``torchrl``, which writes INFO lines to stdout by itself) is held at
  WARNING, in this process and in the worker processes it starts, unless
  ``RL_LOGGING_LEVEL`` is set.

Set ``SAINT_TORCHRL_DEBUG=1`` to see everything: bad inputs raise with their traceback and
TorchRL logs at its default level::

    SAINT_TORCHRL_DEBUG=1 python recipes/saint_acc.py --penetration-rate 1.5

Nothing here imports torch (a recipe's ``--help`` runs inside it), and tqdm is imported
only when a recipe enters :func:`recipe` (tqdm is the ``recipes`` extra).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path

__all__ = ["BAD_INPUT", "DEBUG_VARIABLE", "BadInputExit", "debugging", "flags_named", "recipe"]

DEBUG_VARIABLE = "SAINT_TORCHRL_DEBUG"  # set (not "" or "0"): tracebacks for bad inputs, TorchRL's INFO logs
BAD_INPUT = (ValueError, FileNotFoundError)  # what the package's checks raise for a bad value or a missing file
BAD_INPUT_STATUS = 2  # the exit status of a bad input, as tyro's for a flag it cannot parse
PACKAGE = Path(__file__).resolve().parent


class BadInputExit(SystemExit):
    """The ``SystemExit`` :func:`recipe` raises for a bad input, after printing its one line.

    Examples:
        >>> BadInputExit().code
        2
    """

    def __init__(self) -> None:
        super().__init__(BAD_INPUT_STATUS)


def debugging() -> bool:
    """Whether ``SAINT_TORCHRL_DEBUG`` asks for tracebacks and TorchRL's INFO logs (set, and not "0")."""
    return os.environ.get(DEBUG_VARIABLE, "").strip() not in ("", "0")


def _raised_in(error: BaseException) -> Path | None:
    """The file whose code raised ``error``; for one a worker process raised, the worker's file.

    ``multiprocessing`` and ``concurrent.futures`` re-raise a worker's exception in the parent with
    the worker's traceback as text in ``__cause__.tb``: its last frame is where it was raised.
    """
    remote = getattr(error.__cause__, "tb", None)
    if isinstance(remote, str):
        files = re.findall(r'File "([^"]+)", line \d+', remote)
        return Path(files[-1]).resolve() if files else None
    tb = error.__traceback__
    if tb is None:
        return None
    while tb.tb_next is not None:
        tb = tb.tb_next
    return Path(tb.tb_frame.f_code.co_filename).resolve()


def _is_bad_input(error: BaseException) -> bool:
    """A bad value or a missing file, raised by this package's or the running recipe's own code.

    The same classes from inside another library are bugs of ours (the arguments we passed,
    a folder we did not make) and keep their traceback.
    """
    if not isinstance(error, BAD_INPUT):
        return False
    origin = _raised_in(error)
    if origin is None:
        return False
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    return origin.is_relative_to(PACKAGE) or (main is not None and origin == Path(main).resolve())


@contextlib.contextmanager
def flags_named(**names: str) -> Iterator[None]:
    """Re-raises a ``ValueError`` whose message names a setting under the name of the recipe's flag for it.

    A recipe that fills another config (``compare.py``'s ``train_frames`` is the training's
    ``total_frames``) checks it inside this, so its one ``error:`` line names a flag it has.

    Examples:
        >>> with flags_named(total_frames="train_frames"):
        ...     raise ValueError("total_frames must be >= 1, got -5")
        Traceback (most recent call last):
        ...
        ValueError: train_frames must be >= 1, got -5
    """
    try:
        yield
    except ValueError as error:
        message = str(error)
        for setting, flag in names.items():
            message = re.sub(rf"\b{re.escape(setting)}\b", flag, message)
        if message == str(error):
            raise
        raise ValueError(message) from error


@contextlib.contextmanager
def recipe(level: int = logging.WARNING) -> Iterator[None]:
    """Runs a recipe's ``main``: one line and exit status 2 for a bad input, logs above the bars.

    Args:
        level: the recipe's logging level (``logging.INFO`` for the trainings and sweeps,
            which report their progress in log lines).

    Raises:
        BadInputExit: a bad input (see the module docstring), once its line is printed.
    """
    from tqdm.contrib.logging import logging_redirect_tqdm  # the recipes extra, as the recipes' bars

    debug = debugging()
    logging.basicConfig(level=level, format="%(message)s")
    torchrl = logging.getLogger("torchrl")
    torchrl_level, rl_level = torchrl.level, os.environ.get("RL_LOGGING_LEVEL")
    if not debug and rl_level is None:
        # torchrl sets its logger's level from RL_LOGGING_LEVEL when it is imported (later, in main
        # or in a worker process, which inherits the variable); setLevel covers an earlier import
        os.environ["RL_LOGGING_LEVEL"] = "WARNING"
        torchrl.setLevel(logging.WARNING)
    logging.captureWarnings(True)  # warnings go through the logging handlers, above the bars too
    try:
        with logging_redirect_tqdm():
            yield
    except BAD_INPUT as error:
        if debug or not _is_bad_input(error):
            raise
        print(f"error: {error}", file=sys.stderr)
        raise BadInputExit() from None
    finally:
        logging.captureWarnings(False)
        if not debug and rl_level is None:
            os.environ.pop("RL_LOGGING_LEVEL", None)
            torchrl.setLevel(torchrl_level)
