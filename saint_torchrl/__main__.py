"""The package's command line: ``python -m saint_torchrl doctor`` checks what this machine needs.

The command writes its table to stdout (the library itself logs and never prints): see
:mod:`saint_torchrl.doctor`. Exit status 0 when everything required is there, 1 when a
required check fails, 2 for a bad command line.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m saint_torchrl", description="saint-torchrl's command line.")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser(
        "doctor",
        help="check the SUMO binaries and wheels, the simulation backends, the network cache, torch, a display and Ray",
        description="Checks in seconds what this machine needs to run saint-torchrl and says how to fix each miss; "
        "exits 1 if something required is missing.",
    )
    args = parser.parse_args(argv)
    if args.command == "doctor":
        from saint_torchrl.doctor import format_report, run_checks  # after parsing: --help starts no SUMO

        checks = run_checks()
        sys.stdout.write(format_report(checks))
        return 1 if any(check.failed for check in checks) else 0
    return 2  # unreachable: argparse refuses unknown commands


if __name__ == "__main__":
    sys.exit(main())
