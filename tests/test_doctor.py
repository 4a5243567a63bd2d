"""``python -m saint_torchrl doctor``: the table on this machine, and a machine missing what it needs."""

from __future__ import annotations

import os
import subprocess
import sys

from saint_torchrl.doctor import MISSING, OK, Check, check_versions, format_report

REQUIRED = (
    "sumo",
    "netconvert",
    "SUMO versions agree",
    "backend libsumo",
    "network cache",
    "scenario catalogue",
    "torch, torchrl, tensordict",
)
OPTIONAL = ("sumo-gui", "backend native", "backend traci", "display (sumo-gui)", "ray")


def doctor(**env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "saint_torchrl", "doctor"],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        timeout=300,
    )


def rows(out: str) -> dict[str, tuple[str, str]]:
    """check name -> (status, required/optional) from the doctor's table."""
    names = sorted((*REQUIRED, *OPTIONAL), key=len, reverse=True)  # "sumo-gui" before "sumo"
    table = {}
    for line in out.splitlines():
        parts = line.split(maxsplit=2)
        if len(parts) == 3 and parts[0] in (OK, MISSING) and parts[1] in ("required", "optional"):
            name = next(name for name in names if parts[2].startswith(name + " "))
            table[name] = (parts[0], parts[1])
    return table


def test_the_doctor_finds_what_this_machine_has():
    done = doctor()
    assert done.returncode == 0, done.stdout + done.stderr
    found = rows(done.stdout)
    for name in REQUIRED:
        assert found[name] == (OK, "required"), (name, done.stdout)
    assert {name: need for name, (_, need) in found.items() if name in OPTIONAL} == dict.fromkeys(OPTIONAL, "optional")
    assert "SUMO 1.28" in done.stdout and done.stdout.rstrip().endswith(".")
    assert "everything required is here" in done.stdout


def test_an_unwritable_network_cache_fails_the_doctor_and_says_how_to_fix_it(tmp_path):
    not_a_folder = tmp_path / "cache"
    not_a_folder.write_text("")  # a file where the folder should be: not writable even for root
    done = doctor(SAINT_TORCHRL_CACHE=str(not_a_folder))
    assert done.returncode == 1
    found = rows(done.stdout)
    assert found["network cache"] == (MISSING, "required")
    assert found["backend libsumo"] == (OK, "required")  # the backends build into a cache of their own
    assert "fix: make" in done.stdout and "point SAINT_TORCHRL_CACHE at a writable folder" in done.stdout
    assert "1 required check(s) missing: network cache" in done.stdout


def test_sumo_pieces_of_two_releases_are_a_miss_that_names_them():
    check = check_versions(
        {"eclipse-sumo wheel": "1.28.0", "libsumo wheel": "1.28.0", "sumo --version": "1.20.0"}, "1.28"
    )
    assert (
        check.failed and check.detail == "SUMO 1.20.0: sumo --version; SUMO 1.28.0: eclipse-sumo wheel, libsumo wheel"
    )
    assert "unset SUMO_HOME" in check.fix and '"libsumo>=1.28,<1.29"' in check.fix
    assert check_versions({"libsumo wheel": "1.29.1"}, "1.28").failed  # one release, but not the pinned one
    assert not check_versions({"libsumo wheel": "1.28.0", "traci wheel": None}, "1.28").failed


def test_the_report_fails_only_on_required_misses():
    checks = [Check("sumo", OK, "found"), Check("ray", MISSING, "not installed", fix="pip install ray", required=False)]
    report = format_report(checks)
    assert "fix: pip install ray" in report and "(optional, missing: ray)" in report
    assert not any(check.failed for check in checks)
    failing = format_report([*checks, Check("netconvert", MISSING, "not found", fix="pip install eclipse-sumo")])
    assert failing.rstrip().endswith("1 required check(s) missing: netconvert. Fix them and run the doctor again.")
