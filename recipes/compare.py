"""The main job: a brief demo training of SAINT-ACC and Zhu, and the committed report agents, against Base.

    python recipes/compare.py                       # minutes on a quiet machine (the README times it)
    python recipes/compare.py --train-frames 42000 --eval-seeds 10   # the demo at the paper's budget
    python recipes/compare.py --saint-run runs/saint-onramp-s0 --zhu-run runs/zhu-onramp-s0   # your runs
    python recipes/compare.py --report-agents ""    # the demo alone

Three kinds of agent, each evaluated greedily on the same held-out traffic seeds (paired:
seed i is the same traffic for every method), beside Base (no equipped vehicle) and a
random policy:

- **demo**: SAINT-ACC and Zhu trained here for ``--train-frames`` decisions each (default
  15 episodes, a demo of the training in minutes, not the paper's 100 episodes) with
  ``saint_torchrl.method.train``; ``--saint-run`` / ``--zhu-run`` evaluate a run of yours
  instead (labelled by what its file is: a PPO run of SAINT-ACC is "SAINT-ACC (PPO)").
- **report**: the committed agents of REPRODUCTION.md (``--report-agents``, default
  ``CURRENT_AGENTS``: five training seeds per method, the paper's budget), taking turns: held-out
  seed i is played by the agent of training seed ``report_seeds[i mod 5]``, so with five seeds
  each agent plays one and the interval holds agent-to-agent variation.

Every cell is the per-episode mean with its 95 % bootstrap CI over the held-out seeds (fewer
than 5 seeds: their count, no CI), in the units of its heading. The safety measure is
near-collision *events* (a vehicle entering a near collision: bumper gap under 2.5 m while
faster than its leader), as ``recipes/evaluate.py`` counts them. An agent whose file says it
took no or few gradient steps is warned of before the table. The penetration rate defaults to
the agents' training rate (20 %).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl.cli import flags_named, recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, TRAFFIC_SETTINGS, TrafficDemand
from saint_torchrl.environment.conditions import DECISION_INTERVAL, EPISODE_LENGTH, UNUSED_SETTINGS
from saint_torchrl.method.training_configs import DEFAULT_TTC_READING, SETTINGS_BEFORE_THEY_EXISTED, TrainConfig
from saint_torchrl.reproduction.studies import check_study
from saint_torchrl.reproduction.sweep_plan import CURRENT_AGENTS, trained_label

DEMO_METHODS = ("zhu", "saint")  # trained here (or given), and the report's agents of the same methods
# the table's columns: result key, heading (the measure and its unit), decimals (one fixed-point notation each)
COLUMNS = (
    ("near_collision_events", "near-coll. events", 0),
    ("collisions", "collisions", 1),
    ("mean_speed", "speed m/s", 2),
    ("mean_abs_accel", "|accel| m/s2", 3),
    ("ttc_reward", "SAINT R_TTC", 0),
    ("acc_reward", "SAINT R_ACC", 0),
)


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles, training and evaluation
    merge_inflow: float = TrafficDemand.merge_inflow  # veh/h
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    ttc_reading: str = DEFAULT_TTC_READING  # what one FP / FN of R_TTC is (docs/ttc_readings.md)
    train_frames: int = 6300  # decisions per method of the demo training: 15 episodes of 420 (paper: 42000)
    seed: int = 0  # the demo training's seed (and the random policy's)
    eval_seeds: int = 5  # held-out traffic seeds (paired across methods); under 5 the table gives no CI
    first_eval_seed: int = 10_000  # far from the training seeds
    report_agents: str = CURRENT_AGENTS  # the committed agents (<method>-<scenario>-s<seed>-policy.pt); "": none
    report_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  # the report agents' training seeds, taking turns over the seeds
    out_dir: str = "runs/compare"  # the demo's training runs and results.json
    saint_run: str = ""  # evaluate this trained SAINT run (folder or policy.pt) instead of training the demo's
    zhu_run: str = ""  # evaluate this trained Zhu run instead of training the demo's


def training_config(cfg: Config, method: str) -> TrainConfig:
    """The demo training of ``method``, checked before torch loads (its errors name this recipe's flags)."""
    run = TrainConfig(
        method=method,
        total_frames=cfg.train_frames,
        seed=cfg.seed,
        penetration_rate=cfg.penetration_rate,
        out_dir=f"{cfg.out_dir}/{method}",
        checkpoint_frames=max(cfg.train_frames, 1),
        ttc_reading=cfg.ttc_reading,
        scenario=cfg.scenario,
        merge_inflow=cfg.merge_inflow,
        driver=cfg.driver,
    )
    if cfg.train_frames >= 1 and run.frames_per_batch >= 1 and run.gradient_steps() == 0:
        least = -(-run.warmup_frames // run.frames_per_batch) * run.frames_per_batch
        raise ValueError(
            f"train_frames={cfg.train_frames} trains nothing: DQN learning starts once the replay buffer holds "
            f"{run.warmup_frames} transitions (one per decision), so the demo's agents would take no gradient "
            f"step; use train_frames >= {least}"
        )
    with flags_named(total_frames="train_frames"):
        run.validate()
    return run


def report_files(cfg: Config) -> dict[str, list[Path]]:
    """The report agents' policy files per method, one per training seed; a missing one names the flag."""
    if not cfg.report_agents:
        return {}
    if not cfg.report_seeds or len(set(cfg.report_seeds)) != len(cfg.report_seeds) or min(cfg.report_seeds) < 0:
        raise ValueError(f"report_seeds must be distinct non-negative training seeds, got {cfg.report_seeds}")
    files = {}
    for method in DEMO_METHODS:
        files[method] = [
            Path(cfg.report_agents) / f"{method}-{cfg.scenario}-s{seed}-policy.pt" for seed in cfg.report_seeds
        ]
        missing = [str(path) for path in files[method] if not path.is_file()]
        if missing:
            raise FileNotFoundError(
                f"report_agents: no {', '.join(missing)} (give the folder of the committed agents, "
                f'{CURRENT_AGENTS}, run from the repository root, or --report-agents "" for the demo alone)'
            )
    return files


def check(cfg: Config) -> dict[str, TrainConfig]:
    """Every setting checked before torch loads or SUMO starts; the demo's trainings to run."""
    check_study(cfg)  # the penetration rate, the inflow and the driver, named by this recipe's flags
    if cfg.eval_seeds < 1:
        raise ValueError(f"eval_seeds must be >= 1, got {cfg.eval_seeds}")
    if cfg.first_eval_seed < 0:
        raise ValueError(f"first_eval_seed must be >= 0, got {cfg.first_eval_seed}")
    for flag in ("saint_run", "zhu_run"):
        if getattr(cfg, flag) and not Path(getattr(cfg, flag)).exists():
            raise FileNotFoundError(f"{flag}: no run folder or policy file at {getattr(cfg, flag)}")
    trainings = {method: training_config(cfg, method) for method in DEMO_METHODS}  # checks the traffic settings too
    return {method: run for method, run in trainings.items() if not getattr(cfg, f"{method}_run")}


def episodes_of(trained: dict) -> str:
    """A loaded run's budget in words: its decisions and episodes, and its gradient steps."""
    from saint_torchrl.method.checkpoints import updates_text

    per_episode = trained.get("episode_length", EPISODE_LENGTH) / trained.get("decision_interval", DECISION_INTERVAL)
    return (
        f"{trained['trained_frames']} decisions ({trained['trained_frames'] / per_episode:g} episodes), "
        f"{updates_text(trained['trained_updates'])}"
    )


def settings_notes(name: str, trained: dict, cfg: Config) -> list[str]:
    """The traffic settings a run was trained under that differ from the evaluation's."""
    env_kwargs = dict(scenario=cfg.scenario, merge_inflow=cfg.merge_inflow, driver=cfg.driver)
    evaluated = {**dataclasses.asdict(TrainConfig()), **env_kwargs, "penetration_rate": cfg.penetration_rate}
    trained = {**SETTINGS_BEFORE_THEY_EXISTED, **trained}  # an older run used the earlier values
    return [
        f"note: {name} was trained with {key}={trained[key]}, is evaluated with {evaluated[key]}"
        for key in TRAFFIC_SETTINGS
        if key not in UNUSED_SETTINGS.get(cfg.scenario, ()) and trained[key] != evaluated[key]
    ]


@dataclasses.dataclass
class Player:
    """A row of the table: what plays each held-out seed, at which penetration rate."""

    label: str  # the table's name for it
    what: str  # the line under the table saying what it is
    policies: list  # one per held-out seed (the report's agents take turns)
    penetration_rate: float
    agents: list[str]  # the trained file behind each seed's episode ("" for none): the bootstrap resamples them


def demo_and_report(cfg: Config, trainings: dict, reports: dict, seeds: list[int]) -> tuple[dict, list[str]]:
    """The trained players (the demo's trainings run here) and the notes on them: caveats, settings."""
    from saint_torchrl.method import load_greedy_policy, train
    from saint_torchrl.method.checkpoints import training_caveat

    players, notes = {}, []
    for method in DEMO_METHODS:
        if method in trainings:
            run = train(trainings[method], progress=tqdm)
            run_dir, kind = run["run_dir"], "demo"
            print(f"trained the {method} demo: {run['frames']} frames in {run['wall_time_s']:.0f} s")
        else:
            run_dir, kind = getattr(cfg, f"{method}_run"), "yours"
        policy, trained = load_greedy_policy(run_dir)
        label = trained_label(trained["method"], trained["algorithm"])  # what the file is, not its flag
        label += " demo" if kind == "demo" else " (your run)"
        what = f"{'trained here' if kind == 'demo' else run_dir}: {episodes_of(trained)}"
        if kind == "demo":
            what += "; a demo of the training, not the paper's budget (100 episodes)"
        if caveat := training_caveat(trained["trained_updates"]):
            notes.append(f"warning: {label}: {caveat}")
        notes += settings_notes(label, trained, cfg)
        players[f"{method}-{kind}"] = Player(
            label, what, [policy] * len(seeds), cfg.penetration_rate, [run_dir] * len(seeds)
        )
    for method, files in reports.items():
        loaded = [load_greedy_policy(path) for path in files]
        label = f"{trained_label(method)} report"
        turns = [i % len(files) for i in range(len(seeds))]
        what = (
            f"the committed agents in {cfg.report_agents} (training seeds {', '.join(map(str, cfg.report_seeds))}; "
            f"each: {episodes_of(loaded[0][1])}); held-out seed i is played by the agent of seed i mod {len(files)}"
        )
        caveats = [c for _, trained in loaded if (c := training_caveat(trained["trained_updates"]))]
        if caveats:
            notes.append(f"warning: {label}: {caveats[0]}")
        notes += settings_notes(label, loaded[0][1], cfg)
        policies, agents = [loaded[t][0] for t in turns], [str(files[t]) for t in turns]
        players[f"{method}-report"] = Player(label, what, policies, cfg.penetration_rate, agents)
    return players, notes


def cells_of(runs: list[dict]) -> list[str]:
    """A row's cells: per column the mean with its 95 % bootstrap CI (two-level over the report's agents)."""
    import torch  # loaded already by the evaluation: the bootstrap takes tensors

    from saint_torchrl.reproduction.bootstrap import MIN_RUNS_FOR_CI, estimate_cell, mean_interval

    cells = []
    for key, _, digits in COLUMNS:
        values = torch.tensor([float(run[key]) for run in runs], dtype=torch.float64)
        estimate, low, high = float(values.mean()), float("nan"), float("nan")
        if len(runs) >= MIN_RUNS_FOR_CI:
            estimate, low, high = mean_interval(values, [run["agent"] for run in runs])
        cells.append(estimate_cell(estimate, low, high, len(runs), digits))
    return cells


def print_table(cfg: Config, players: dict[str, Player], results: dict[str, list[dict]], notes: list[str]) -> None:
    seeds = [run["seed"] for run in next(iter(results.values()))]
    rows = {players[name].label: cells_of(runs) for name, runs in results.items()}
    print(
        f"\n{cfg.scenario}, penetration {cfg.penetration_rate:.0%}, merging {cfg.merge_inflow:g} veh/h, "
        f"driver {cfg.driver!r}, R_TTC reading {cfg.ttc_reading!r}; {len(seeds)} held-out traffic seeds "
        f"({seeds[0]}-{seeds[-1]}), one greedy episode each"
    )
    print(
        "per episode: mean [95 % bootstrap CI] over the seeds (fewer than 5: their count, no CI). near-coll. events: "
        "vehicles entering a near collision (count); collisions (count); mean speed (m/s); mean |acceleration| "
        "(m/s2); SAINT-ACC's own R_TTC and R_ACC (episode returns, computed for every method's traffic)"
    )
    label_width = max(len(label) for label in rows) + 1
    widths = [max(len(title), *(len(row[i]) for row in rows.values())) + 2 for i, (_, title, _) in enumerate(COLUMNS)]
    print(f"{'method':<{label_width}}" + "".join(f"{title:>{w}}" for (_, title, _), w in zip(COLUMNS, widths)))
    for label, cells in rows.items():
        print(f"{label:<{label_width}}" + "".join(f"{cell:>{w}}" for cell, w in zip(cells, widths)))
    for player in players.values():
        print(f"  {player.label}: {player.what}")
    for note in notes:  # under the table, where they are read with it; each once
        print(note)


def main(cfg: Config) -> None:
    trainings = check(cfg)
    reports = report_files(cfg)
    # torch and TorchRL load here, once every setting is known good: --help and a bad value need neither
    from saint_torchrl.method import make_env
    from saint_torchrl.reproduction import RandomActions, base_policy, evaluate

    seeds = list(range(cfg.first_eval_seed, cfg.first_eval_seed + cfg.eval_seeds))
    players = {
        "base": Player("Base", "no equipped vehicle", [base_policy] * len(seeds), 0.0, [""] * len(seeds)),
        "random": Player(
            "random",
            "random gaps and TTC*",
            [RandomActions(cfg.seed)] * len(seeds),
            cfg.penetration_rate,
            [""] * len(seeds),
        ),
    }
    trained, notes = demo_and_report(cfg, trainings, reports, seeds)
    players.update(trained)

    env_kwargs = dict(scenario=cfg.scenario, merge_inflow=cfg.merge_inflow, driver=cfg.driver)
    results = {}
    for name, player in tqdm(players.items(), desc="evaluating methods"):
        # every env scores SAINT-ACC's rewards, so they can be compared across methods
        make = functools.partial(
            make_env,
            "saint",
            penetration_rate=player.penetration_rate,
            ttc_reading=cfg.ttc_reading,
            keep_traffic=True,
            **env_kwargs,
        )
        results[name] = [
            {**row, "agent": agent}
            for seed, policy, agent in zip(seeds, player.policies, player.agents)
            for row in evaluate(lambda s, make=make: make(seed=s), policy, [seed])
        ]
    Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
    (Path(cfg.out_dir) / "results.json").write_text(json.dumps(results, indent=1))
    print_table(cfg, players, results, notes)


if __name__ == "__main__":
    with recipe(logging.INFO):
        main(tyro.cli(Config, description=__doc__))
