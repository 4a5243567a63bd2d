"""What a new machine needs to run the package, checked in seconds: ``python -m saint_torchrl doctor``.

:func:`run_checks` looks at the SUMO binaries (``sumo``, ``netconvert``, ``sumo-gui``) and
the SUMO wheels, whether their releases agree (libsumo must match the ``sumo`` it loads),
which simulation backends start a simulation (``native``, ``libsumo``, ``traci``: each in
its own process, on a network built into a temporary cache), the network cache's write
access, the scenario catalogue, the torch build (CPU or CUDA) with TorchRL and tensordict,
a display (or Xvfb) for ``sumo-gui`` and Ray. Each :class:`Check` says how to fix a miss;
:func:`format_report` is the table the command prints, and it exits non-zero when a
required check fails. The slow checks (a Python with torch, each backend) run as parallel
subprocesses, so a crash in one (a native module built for another SUMO) is a finding,
not the doctor's end.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.environment.networks import network_cache_dir
from saint_torchrl.environment.scenarios import Scenario, available_scenarios, catalogue_dir
from saint_torchrl.environment.sumo import SIMULATION_BACKENDS, SumoSimulation, find_sumo_binary, make_simulation
from saint_torchrl.environment.sumo.display import XVFB_INSTALL, find_xvfb, needs_display
from saint_torchrl.environment.sumo.native import BUILD_HINT, native_extension
from saint_torchrl.manifest import binary_release, distribution_version, environment, version_line

__all__ = ["Check", "check_versions", "format_report", "probe_backend", "run_checks"]

OK, MISSING = "ok", "missing"
# s; a busy machine imports torch and starts each SUMO in a few seconds: these are for a hung probe (TraCI
# retries for a minute to reach a sumo that never listens)
PROBE_TIMEOUT_S = 90
BACKEND_TIMEOUT_S = 30
# The backends the package cannot run without; the others add speed (native) or sumo-gui (traci).
REQUIRED_BACKENDS = ("libsumo",)
BACKEND_USE = {
    "native": "the fast default; without it the env runs on libsumo (same answers, ~2x slower)",
    "libsumo": "the backend every run falls back to",
    "traci": "sumo-gui (recipes/watch.py) and several simulations in one process",
}
SUMO_WHEELS = ("eclipse-sumo", "libsumo", "traci")
# run in a fresh interpreter by the doctor: one check each, its answer as JSON on the last line of
# stdout (TraCI writes "Retrying in 1 seconds" there while sumo starts)
_PROBE_BACKEND = (
    "import json, sys\n"
    "from saint_torchrl.doctor import probe_backend\n"
    "try:\n"
    "    answer = probe_backend(sys.argv[1])\n"
    "except Exception as error:  # the backend's own words, first line (SumoError adds the command line)\n"
    "    answer = {'error': type(error).__name__ + ': ' + (str(error).splitlines() or [''])[0]}\n"
    "sys.stdout.write('\\n' + json.dumps(answer) + '\\n')\n"
)
# torch alone (TorchRL's import takes twice as long again: its version comes from the metadata)
_PROBE_TORCH = (
    "import json, sys\n"
    "import torch\n"
    "sys.stdout.write('\\n' + json.dumps({'torch': torch.__version__, 'cuda': torch.version.cuda,\n"
    "    'gpu': torch.cuda.is_available()}) + '\\n')\n"
)
_PROBE_RAY = "import json, sys\nimport ray\nsys.stdout.write('\\n' + json.dumps({'ray': ray.__version__}) + '\\n')\n"


@dataclasses.dataclass(frozen=True)
class Check:
    """One thing the machine needs: whether it is there, what was found, and how to fix a miss.

    Examples:
        >>> Check("netconvert", MISSING, "not found", fix="pip install eclipse-sumo").failed
        True
        >>> Check("display", MISSING, "no DISPLAY", required=False).failed  # optional: reported, never fatal
        False
    """

    name: str
    status: str  # OK or MISSING
    detail: str
    fix: str = ""
    required: bool = True

    @property
    def failed(self) -> bool:
        """A required check that is missing: the doctor exits non-zero."""
        return self.required and self.status != OK


def _requirement(name: str) -> str:
    """``name`` with the version range this package declares for it (``eclipse-sumo>=1.28,<1.29``)."""
    try:
        requirements = importlib.metadata.requires("saint-torchrl") or []
    except importlib.metadata.PackageNotFoundError:
        return name
    for requirement in requirements:
        match = re.match(rf"{re.escape(name)}\s*([^;]*)", requirement)
        if match and ";" not in requirement:
            return name + ",".join(sorted(match.group(1).strip().split(","), reverse=True))
    return name


def _pinned_release() -> str | None:
    """The SUMO release line pyproject pins (``1.28``), from the installed package's requirements."""
    match = re.search(r">=\s*(\d+\.\d+)", _requirement("eclipse-sumo"))
    return match.group(1) if match else None


def _wheel_fix() -> str:
    return "pip install " + " ".join(f'"{_requirement(name)}"' for name in SUMO_WHEELS)


def check_binary(name: str, *, required: bool = True, use: str = "") -> tuple[Check, str | None]:
    """Whether SUMO's ``name`` binary is found (as the package looks for it) and runs; its ``--version`` line."""
    try:
        binary = find_sumo_binary(name)
    except ValueError as error:
        return Check(name, MISSING, str(error).split(";")[0], fix=_wheel_fix(), required=required), None
    line = version_line(binary)
    if binary_release(line) is None:
        fix = f"{binary} does not run: reinstall the SUMO wheels ({_wheel_fix()}) or unset SUMO_HOME"
        return Check(name, MISSING, f"{binary}: {line}", fix=fix, required=required), None
    detail = f"{line} ({binary})" + (f"; {use}" if use else "")
    return Check(name, OK, detail, required=required), line


def check_versions(releases: dict[str, str | None], pinned: str | None) -> Check:
    """Whether every SUMO piece found is one release, the one pyproject pins.

    Args:
        releases: where the version was read (``eclipse-sumo wheel``, ``sumo --version``, ...) ->
            its release (``None``: not there, not compared).
        pinned: the release line the package declares (``1.28``), or ``None``.

    Examples:
        >>> check_versions({"libsumo wheel": "1.28.0", "sumo --version": "1.28.0"}, "1.28").status
        'ok'
        >>> check = check_versions({"libsumo wheel": "1.20.0", "sumo --version": "1.28.0"}, "1.28")
        >>> check.status, check.detail
        ('missing', 'SUMO 1.20.0: libsumo wheel; SUMO 1.28.0: sumo --version')
    """
    found = {where: release for where, release in releases.items() if release}
    if not found:
        return Check("SUMO versions agree", MISSING, "no SUMO version could be read", fix=_wheel_fix())
    distinct = sorted(set(found.values()))
    if len(distinct) > 1:
        detail = "; ".join(
            f"SUMO {release}: {', '.join(where for where, its in found.items() if its == release)}"
            for release in distinct
        )
        fix = f"one SUMO release everywhere: {_wheel_fix()}; unset SUMO_HOME if it points at another SUMO"
        return Check("SUMO versions agree", MISSING, detail, fix=fix)
    release = distinct[0]
    if pinned and not (release == pinned or release.startswith(pinned + ".")):
        detail = f"SUMO {release} everywhere, but this package is tested on {pinned}.x"
        return Check("SUMO versions agree", MISSING, detail, fix=_wheel_fix())
    return Check("SUMO versions agree", OK, f"SUMO {release} ({', '.join(found)})")


def probe_backend(backend: str) -> dict[str, str]:
    """Starts (and closes) one SUMO simulation of the on-ramp on ``backend``; its SUMO version.

    What each backend check of the doctor runs, in a process of its own (one libsumo or
    native simulation per process); raises whatever the backend raises.
    """
    scenario = Scenario.load("onramp")
    sim = make_simulation(backend, scenario.net_file, scenario.lane_roles(), {})
    with tempfile.TemporaryDirectory() as tmp:
        routes = Path(tmp) / "empty.rou.xml"
        routes.write_text("<routes/>\n")
        sim.start(routes, seed=0)
        try:
            if isinstance(sim, SumoSimulation):  # libsumo or TraCI: getVersion() is (API level, "SUMO 1.28.0")
                version = str(sim.api.getVersion()[1])
            else:  # the release the compiled module was built against (it refuses to load on another)
                version = f"SUMO {native_extension().SUMO_VERSION}"
        finally:
            sim.close()
    return {"backend": backend, "version": version}


def _start(code: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
        start_new_session=True,  # its own process group: a hung probe is killed with the sumo it started
    )


def _answer(process: subprocess.Popen, timeout: float, started: float) -> tuple[dict | None, str]:
    """A probe's JSON answer within ``timeout`` s of ``started``, or ``None`` and why not.

    Why not: the probe's own error, the last line it wrote to stderr, or the timeout.
    """
    try:
        out, err = process.communicate(timeout=max(started + timeout - time.monotonic(), 0.1))
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        return None, f"no answer in {timeout:g} s"
    if process.returncode == 0:
        try:
            answer = json.loads(out.strip().splitlines()[-1])
        except (ValueError, IndexError):
            answer = None
        if isinstance(answer, dict):
            return (None, answer["error"]) if "error" in answer else (answer, "")
    lines = [line.strip() for line in err.splitlines() if line.strip()]
    return None, (lines[-1] if lines else f"exit code {process.returncode}")


def check_cache() -> Check:
    """Whether the network cache folder (``$SAINT_TORCHRL_CACHE/networks``) can be written."""
    folder = network_cache_dir()
    fix = (
        f"make {folder} writable, or point SAINT_TORCHRL_CACHE at a writable folder "
        "(networks are cached in $SAINT_TORCHRL_CACHE/networks)"
    )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".doctor-", suffix=".tmp"):
            pass
    except OSError as error:
        return Check("network cache", MISSING, f"{folder} is not writable ({error.strerror or error})", fix=fix)
    return Check("network cache", OK, f"{folder} is writable")


def check_catalogue() -> Check:
    names = available_scenarios()
    if not names:
        fix = "set SAINT_TORCHRL_ENVS to a checkout's envs/ folder, or reinstall the package (its wheel has them)"
        return Check("scenario catalogue", MISSING, f"no scenarios in {catalogue_dir()}", fix=fix)
    return Check("scenario catalogue", OK, f"{', '.join(names)} ({catalogue_dir()})")


def check_display() -> Check:
    """A display for ``sumo-gui``, or Xvfb to make one (optional: ``render_mode="rgb_array"`` needs neither)."""
    name = "display (sumo-gui)"
    if not needs_display():
        return Check(name, OK, "this system's GUI needs no X display", required=False)
    if os.environ.get("DISPLAY"):
        return Check(name, OK, f"DISPLAY={os.environ['DISPLAY']}", required=False)
    xvfb = find_xvfb()
    if xvfb:
        detail = (
            f"no DISPLAY, but {xvfb}: render_mode='sumo_gui_rgb_array' starts it; "
            "sumo-gui under `xvfb-run -a python ...`"
        )
        return Check(name, OK, detail, required=False)
    fix = f"install Xvfb ({XVFB_INSTALL}), or set DISPLAY to a running X server"
    detail = "no DISPLAY and no Xvfb (only sumo-gui needs one; render_mode='rgb_array' draws without)"
    return Check(name, MISSING, detail, fix=fix, required=False)


def _torch_check(answer: dict | None, error: str) -> Check:
    if answer is None:
        fix = (
            "pip install torch==2.13.0 (the CPU build: add --index-url https://download.pytorch.org/whl/cpu), "
            'then pip install -e "."'
        )
        return Check("torch, torchrl, tensordict", MISSING, f"do not import: {error}", fix=fix)
    if answer["cuda"] is None:
        build = "CPU build"
    else:
        build = f"CUDA {answer['cuda']} build, " + ("a GPU is visible" if answer["gpu"] else "no GPU visible")
    libraries = {name: distribution_version(name) for name in ("torchrl", "tensordict")}
    if not all(libraries.values()):
        absent = ", ".join(name for name, version in libraries.items() if not version)
        detail = f"torch {answer['torch']} ({build}); {absent} not installed"
        return Check("torch, torchrl, tensordict", MISSING, detail, fix='pip install -e "."')
    listed = ", ".join(f"{name} {version}" for name, version in libraries.items())
    return Check("torch, torchrl, tensordict", OK, f"torch {answer['torch']} ({build}), {listed}")


def _ray_check(answer: dict | None, error: str, installed: bool) -> Check:
    if not installed:
        detail = "not installed (only sweeps and collection on Ray need it)"
        return Check("ray", MISSING, detail, fix='pip install -e ".[ray]"', required=False)
    if answer is None:
        return Check(
            "ray", MISSING, f"installed but does not import: {error}", fix='pip install -e ".[ray]"', required=False
        )
    return Check("ray", OK, f"ray {answer['ray']} (backend='ray' for sweeps and collection)", required=False)


def _backend_check(backend: str, answer: dict | None, error: str) -> Check:
    required = backend in REQUIRED_BACKENDS
    name = f"backend {backend}"
    if answer is not None:
        return Check(name, OK, f"starts {answer['version']}; {BACKEND_USE[backend]}", required=required)
    if backend == "native":
        fix = f"{BUILD_HINT} (a C++ compiler: apt-get install g++)"
    elif backend == "libsumo":
        fix = f"{_wheel_fix()}; libsumo must be the release of the sumo it loads"
    else:
        fix = f"{_wheel_fix()} (traci starts the sumo binary: see the sumo check above)"
    return Check(name, MISSING, f"does not start: {error}; {BACKEND_USE[backend]}", fix=fix, required=required)


def run_checks() -> list[Check]:
    """Every check, the slow ones in parallel subprocesses; a few seconds on an idle machine."""
    with tempfile.TemporaryDirectory(prefix="saint-doctor-") as cache:
        started = time.monotonic()
        # the backends build their network into a cache of their own: a bad cache is its own finding
        backends = {b: _start(_PROBE_BACKEND, b, env={"SAINT_TORCHRL_CACHE": cache}) for b in SIMULATION_BACKENDS}
        torch_probe = _start(_PROBE_TORCH)
        ray_installed = importlib.util.find_spec("ray") is not None
        ray_probe = _start(_PROBE_RAY) if ray_installed else None

        checks = []
        sumo, sumo_line = check_binary("sumo")
        netconvert, netconvert_line = check_binary("netconvert", use="builds the networks")
        gui, _ = check_binary("sumo-gui", required=False, use="recipes/watch.py")
        checks += [sumo, netconvert, gui]
        releases: dict[str, str | None] = {f"{name} wheel": distribution_version(name) for name in SUMO_WHEELS}
        releases["sumo --version"] = binary_release(sumo_line)
        releases["netconvert --version"] = binary_release(netconvert_line)
        backend_checks = []
        for backend, process in backends.items():
            answer, error = _answer(process, BACKEND_TIMEOUT_S, started)
            backend_checks.append(_backend_check(backend, answer, error))
            if answer is not None:
                releases[f"{backend} backend"] = binary_release(answer["version"])
        checks.append(check_versions(releases, _pinned_release()))
        checks += backend_checks
        checks += [
            check_cache(),
            check_catalogue(),
            _torch_check(*_answer(torch_probe, PROBE_TIMEOUT_S, started)),
            check_display(),
        ]
        ray_answer, ray_error = _answer(ray_probe, PROBE_TIMEOUT_S, started) if ray_probe is not None else (None, "")
        checks.append(_ray_check(ray_answer, ray_error, ray_installed))
    return checks


def format_report(checks: Sequence[Check]) -> str:
    """The doctor's table: one line per check (status, required or optional, what was found), the fix below a miss."""
    setup = environment()
    git = setup["git"]
    commit = f"git {git['commit'][:10]}{', dirty' if git['dirty'] else ''}" if git["commit"] else git["note"]
    lines = [
        f"saint-torchrl {setup['package']['version']} ({commit}), Python {setup['python']}, "
        f"{setup['platform']['system']}",
        "",
    ]
    width = max(len(check.name) for check in checks)
    for check in checks:
        need = "required" if check.required else "optional"
        lines.append(f"{check.status:<8} {need:<9} {check.name:<{width}}  {check.detail}")
        if check.status != OK and check.fix:
            lines.append(f"{'':<8} {'':<9} {'':<{width}}  fix: {check.fix}")
    failed = [check.name for check in checks if check.failed]
    optional = [check.name for check in checks if check.status != OK and not check.required]
    lines.append("")
    if failed:
        lines.append(
            f"{len(failed)} required check(s) missing: {', '.join(failed)}. Fix them and run the doctor again."
        )
    else:
        lines.append(
            "everything required is here" + (f" (optional, missing: {', '.join(optional)})" if optional else "") + "."
        )
    return "\n".join(lines) + "\n"
