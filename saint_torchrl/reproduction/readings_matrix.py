"""One table of the central claims' verdicts under every combination of readings a sweep ran.

Each committed sweep fixes one combination of the simulation's and the rewards' readings: the
human drivers' calibration, the ACC vehicle (its time gap tau and SUMO's collision-avoidance
override), R_e's reading, R_TTC's reading and Zhu's collision penalty. :func:`sweep_readings`
reads them back from the sweep's ``run_info.json`` (what the harness simulated) and from the
SAINT-ACC agent it evaluated (what the agents were trained under). A row is *trained* when the
agents were trained under the ACC vehicle they are evaluated with, *substituted* when agents
trained under one are evaluated under another (cheap: no training, but the agents never saw
that physics). :func:`readings_matrix` puts the verdicts of :data:`MATRIX_CLAIMS` side by side,
and where a sweep's runs have the severity split, a second row judges the safety claims on
near-collision events at speed only.

Examples:
    >>> [number for number, _ in MATRIX_CLAIMS]
    [1, 2, 3, 4, 5, 6, 19, 33, 34]
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.environment.vehicles import ACC_PRESETS
from saint_torchrl.method.policy_file import PolicyFile
from saint_torchrl.method.training_configs import SETTINGS_BEFORE_THEY_EXISTED
from saint_torchrl.reproduction.claims import AT_SPEED_SAFETY, CLAIMS, Claim
from saint_torchrl.reproduction.claims_report import claim_points, claims_plan, judge_claims
from saint_torchrl.reproduction.plan import SweepPlan, find_checkpoint
from saint_torchrl.reproduction.results_file import load_results
from saint_torchrl.reproduction.verdicts import Verdict, VerdictClass

__all__ = ["MATRIX_CLAIMS", "SweepReadings", "readings_matrix", "sweep_readings"]

# the central claim (on-ramp safety over Zhu at each penetration and on average), merging's
# safety over Zhu, and the trained ablation's two: (number in CLAIMS, the claim)
MATRIX_CLAIMS: tuple[tuple[int, Claim], ...] = tuple((n, CLAIMS[n - 1]) for n in (1, 2, 3, 4, 5, 6, 19, 33, 34))
SUMO_DEFAULT_OVERRIDE = 2.0  # m/s, SUMO's collisionAvoidanceOverride when the vType sets none (SUMO >= 1.15)


@dataclasses.dataclass(frozen=True)
class SweepReadings:
    """The readings one sweep ran under (see the module docstring).

    Examples:
        >>> readings = sweep_readings(Path("docs/reproduction-paper-regime"))
        >>> readings.acc_vehicle, readings.efficiency, readings.ttc_reading, readings.agents
        ('sumo-default', 'mainline_speed', 'event', 'trained')
    """

    results_dir: str
    driver: str
    acc_vehicle: str  # the preset the harness simulated
    trained_acc_vehicle: str  # the preset the agents were trained under
    efficiency: str  # R_e's reading of the SAINT-ACC agents
    ttc_reading: str  # R_TTC's reading of the SAINT-ACC agents
    zhu_collision_penalty: float  # of the Zhu agents
    severity: bool  # whether every run has the near-collision events' severity split

    @property
    def agents(self) -> str:
        return "trained" if self.acc_vehicle == self.trained_acc_vehicle else "substituted"

    def acc_text(self) -> str:
        """The simulated ACC as tau and override, and the training one where they differ."""
        text = _acc(self.acc_vehicle)
        return text if self.agents == "trained" else f"{text} (agents trained at {_acc(self.trained_acc_vehicle)})"


def _acc(preset: str) -> str:
    vehicle = ACC_PRESETS[preset]
    override = vehicle.collision_avoidance_override
    override = SUMO_DEFAULT_OVERRIDE if override is None else override
    return f"`{preset}`: τ {vehicle.time_headway:g} s, override {override:g} m/s"


def _plan(results_dir: Path) -> SweepPlan:
    return claims_plan(SweepPlan.from_dict(json.loads((results_dir / "run_info.json").read_text())["config"]))


def _trained_config(plan: SweepPlan, agent: str) -> dict:
    """The training config of the plan's first ``agent`` on the on-ramp, older runs' settings filled in."""
    config = PolicyFile.read(find_checkpoint(plan, agent, "onramp")).config
    return {**SETTINGS_BEFORE_THEY_EXISTED, **config}


def sweep_readings(results_dir: Path, plan: SweepPlan | None = None) -> SweepReadings:
    """What ``results_dir``'s sweep simulated and what its agents were trained under.

    Args:
        plan: the sweep's plan widened to every claim (read from its ``run_info.json`` if not given).
    """
    plan = _plan(results_dir) if plan is None else plan
    saint, zhu = _trained_config(plan, "saint"), _trained_config(plan, "zhu")
    rows = load_results(results_dir / "results.jsonl").values()
    return SweepReadings(
        results_dir=str(results_dir),
        driver=plan.driver,
        acc_vehicle=plan.acc_vehicle,
        trained_acc_vehicle=saint["acc_vehicle"],
        efficiency=saint["efficiency"],
        ttc_reading=saint["ttc_reading"],
        zhu_collision_penalty=float(zhu["zhu_collision_penalty"]),
        severity=bool(rows) and all(AT_SPEED_SAFETY in row for row in rows),
    )


def _verdict_cell(result: dict, verdict: Verdict) -> str:
    if verdict.kind is VerdictClass.NO_VERDICT or math.isnan(result["ours"]):  # no runs, or gains over a mean of 0
        return str(verdict)
    return f"{result['ours']:+.1f}{result['unit']} {verdict.kind.value}"


def readings_matrix(results_dirs: Sequence[str | Path]) -> str:
    """The markdown matrix: a row per sweep (and per severity), a column per claim of :data:`MATRIX_CLAIMS`.

    Args:
        results_dirs: committed sweeps (each with ``run_info.json``, ``results.jsonl`` and the
            checkpoint folder its plan names).
    """
    numbers = [number for number, _ in MATRIX_CLAIMS]
    lines = [
        "| sweep | agents | drivers | ACC | R_e | R_TTC | Zhu's penalty | safety counts "
        + "".join(f"| {n} " for n in numbers)
        + "|",
        "|" + "---|" * (8 + len(numbers)),
    ]
    for results_dir in map(Path, results_dirs):
        plan = _plan(results_dir)
        readings = sweep_readings(results_dir, plan)
        found = claim_points(plan, results_dir)  # the sweep's runs, looked up once for both counts
        counts = [("all events", False)] + ([("events at ≥ 5 m/s", True)] if readings.severity else [])
        for label, severity in counts:
            judged = judge_claims(*found, severity=severity)
            cells = [_verdict_cell(judged[n - 1][1], judged[n - 1][2]) for n in numbers]
            lines.append(
                f"| `{results_dir.as_posix()}` | {readings.agents} | {readings.driver} | {readings.acc_text()} "
                f"| {readings.efficiency} | {readings.ttc_reading} | {readings.zhu_collision_penalty:g} | {label} | "
                + " | ".join(cells)
                + " |"
            )
    claims = "; ".join(f"{n}: {claim.text}" for n, claim in MATRIX_CLAIMS)
    return "\n".join([*lines, "", f"Claims: {claims}."])
