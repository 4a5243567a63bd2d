"""What trained agents choose and how much their choice moves with the traffic: TTC* and gaps, one table per set.

    python recipes/policy_actions.py             # SAINT-ACC's on-ramp seeds 0-4, light to heavy merging
    python recipes/policy_actions.py --methods saint zhu ablation_trained
    python recipes/policy_actions.py --scenario offramp           # exit_inflow 400, 1200, 2000 veh/h
    python recipes/policy_actions.py --scenario roundabout        # entry_inflow 200, 600, 1000 veh/h per arm
    python recipes/policy_actions.py --seeds 0 --setting penetration_rate --values 0.05 0.2 0.8

Plays one greedy episode per agent, condition and held-out traffic seed and counts the
decisions: per agent and condition the most frequent TTC* (SAINT-ACC's TTC agent; Zhu's
and the trained ablation's are 4 s) and gaps with their shares; per agent the mutual
information of the traffic (the condition, and the state the agent acted on) with its
TTC* and with its gap, each with a permutation null over whole episodes
(``saint_torchrl.reproduction.adaptation`` says how). The paper's premise is that the best
TTC* depends on the traffic: this shows whether a trained TTC agent's choice moves with it.

The traffic seeds 20000-20002 are held out: training draws its episodes from seeds 0-4 (and
1000003 on for extra workers), the calibrations and studies from 100-4001, the evaluation
sweeps from 10000 on (10000-10039 in the committed ones, to 10199 at the paper's 200 runs).
The sets accumulate in ``<out>.csv``: a run replaces the rows of the sets (method,
scenario) it plays and keeps the others; ``<out>.md`` is written from all of them and printed.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import TrafficDemand
from saint_torchrl.environment.conditions import EPISODE_LENGTH, unused_settings
from saint_torchrl.reproduction import adaptation
from saint_torchrl.reproduction.studies import check_study, write_rows
from saint_torchrl.reproduction.sweep_plan import CURRENT_AGENTS, METHOD_LABELS

SETTINGS = ("merge_inflow", "exit_inflow", "entry_inflow", "penetration_rate")
NATURAL_SETTING = {"onramp": "merge_inflow", "offramp": "exit_inflow", "roundabout": "entry_inflow"}
DEFAULT_VALUES = {
    "merge_inflow": (400.0, 1200.0, 2000.0),
    "exit_inflow": (400.0, 1200.0, 2000.0),
    "entry_inflow": (200.0, 600.0, 1000.0),
    "penetration_rate": (0.05, 0.2, 0.8),
}
TRAINED = ("saint", "zhu", "ablation_trained", "ppo")
TESTS = {"condition_ttc": ("condition", "ttc"), "state_ttc": ("state", "ttc")}
TESTS |= {"condition_gap": ("condition", "gap"), "state_gap": ("state", "gap")}


@dataclasses.dataclass
class Config:
    methods: tuple[str, ...] = ("saint",)  # whose agents: saint, zhu, ablation_trained, ppo (a section each)
    scenario: str = "onramp"  # the scenario the agents were trained on
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  # training seeds of the agents (<method>-<scenario>-s<seed>-policy.pt)
    checkpoint_dir: str = CURRENT_AGENTS  # the policy files (previous report: docs/results/paper-regime-event)
    setting: str = ""  # merge_inflow, exit_inflow, entry_inflow or penetration_rate; empty: the scenario's inflow
    values: tuple[float, ...] = ()  # its values (veh/h, or a share for penetration_rate); empty: light, middle, heavy
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles where it is not varied
    traffic_seeds: tuple[int, ...] = (20_000, 20_001, 20_002)  # held-out traffic seeds: an episode each per condition
    episode_length: float = EPISODE_LENGTH  # s of simulated time per episode (a decision every second)
    bins: int = 3  # quantile bins per traffic feature of the state (adaptation.STATE_FEATURES)
    permutations: int = 1000  # draws of each permutation null (whole episodes permuted)
    null_seed: int = 0  # seed of the permutations
    top: int = 3  # how many of the most frequent TTC* and gaps the table lists
    out: str = "docs/agent_adaptation"  # writes <out>.csv (the sets accumulate) and <out>.md
    markdown_only: bool = False  # play nothing: rewrite <out>.md from <out>.csv


def checked(cfg: Config) -> tuple[str, tuple[float, ...], list[tuple[str, int, Path]]]:
    """The setting, its values and the agents (method, seed, policy file); ``ValueError`` before any SUMO starts."""
    if not cfg.methods or len(set(cfg.methods)) != len(cfg.methods) or set(cfg.methods) - set(TRAINED):
        raise ValueError(f"methods must be distinct names among {TRAINED}, got {cfg.methods}")
    setting = cfg.setting or NATURAL_SETTING.get(cfg.scenario, "")
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {SETTINGS} (empty: the scenario's inflow), got {setting!r}")
    if setting in unused_settings(cfg.scenario):
        raise ValueError(f"setting {setting!r} has no effect on the {cfg.scenario} scenario")
    values = cfg.values or DEFAULT_VALUES[setting]
    if len(set(values)) != len(values):
        raise ValueError(f"values must be distinct, got {values}")
    seeds = cfg.traffic_seeds
    if not seeds or len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds) or set(seeds) & set(cfg.seeds):
        raise ValueError(f"traffic_seeds must be distinct non-negative seeds outside the training seeds, got {seeds}")
    if cfg.bins < 1 or cfg.permutations < 1 or cfg.top < 1:
        raise ValueError(f"bins, permutations and top must be >= 1, got {cfg.bins}, {cfg.permutations}, {cfg.top}")
    folder = Path(cfg.checkpoint_dir)
    agents = [(m, s, folder / f"{m}-{cfg.scenario}-s{s}-policy.pt") for m in cfg.methods for s in cfg.seeds]
    missing = [str(file) for _, _, file in agents if not file.is_file()]
    if missing:
        raise FileNotFoundError(f"no policy file {', '.join(missing)}: train it with recipes/train_seeds.py")
    return setting, tuple(values), agents


def top_shares(values: np.ndarray, top: int) -> str:
    """``"1.5:1.000"``, the ``top`` most frequent values and their shares (most frequent first)."""
    unique, counts = np.unique(values, return_counts=True)
    order = np.argsort(-counts, kind="stable")[:top]
    return " ".join(f"{unique[i]:g}:{counts[i] / counts.sum():.3f}" for i in order)


def rows_of_agent(cfg: Config, head: dict, episodes: list[dict]) -> list[dict]:
    """The agent's rows: one per condition (modal shares, entropies), then "all" (the same, and the four tests)."""
    data = {key: np.concatenate([e[key] for e in episodes]) for key in ("ttc", "gap", "condition", "episode")}
    data["state"] = adaptation.quantile_states(np.concatenate([e["traffic"] for e in episodes]), cfg.bins)
    rows = []
    for condition in [*dict.fromkeys(data["condition"].tolist()), "all"]:
        mask = np.ones(len(data["ttc"]), bool) if condition == "all" else data["condition"] == condition
        row = {**head, "condition": "all" if condition == "all" else f"{condition:g}"}
        row |= {"episodes": len(set(data["episode"][mask].tolist())), "decisions": int(mask.sum())}
        for name, unit in (("ttc", "s"), ("gap", "m")):
            mode, share = adaptation.modal_share(data[name][mask])
            row |= {f"{name}_mode_{unit}": f"{mode:g}", f"{name}_mode_share": f"{share:.3f}"}
            row |= {f"{name}_top": top_shares(data[name][mask], cfg.top)}
            row[f"{name}_entropy_bits"] = f"{adaptation.entropy(data[name][mask]):.3f}"
        for test, (x, action) in TESTS.items():
            result = None
            if condition == "all":  # the null permutes whole episodes (decisions a second apart are not independent)
                kwargs = {"groups": data["episode"], "permutations": cfg.permutations, "seed": cfg.null_seed}
                result = adaptation.mutual_information_test(data[x], data[action], **kwargs)
            row[f"mi_{test}_bits"] = "" if result is None else f"{result.bits:.4f}"
            row[f"null95_{test}_bits"] = "" if result is None else f"{result.null_p95_bits:.4f}"
            row[f"p_{test}"] = "" if result is None else f"{result.p_value:.4f}"
        rows.append(row)
    return rows


def merged(path: Path, rows: list[dict]) -> list[dict]:
    """The rows of ``path`` whose sets (method, scenario) this run did not play, then this run's."""
    if not path.is_file():
        return rows
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        old = list(reader)
    if reader.fieldnames != list(rows[0]):
        tqdm.write(f"{path} has other columns: its sets are left out")
        return rows
    played = {(row["method"], row["scenario"]) for row in rows}
    return [row for row in old if (row["method"], row["scenario"]) not in played] + rows


def floor(conditions: int, per_condition: int, permutations: int) -> float:
    """The expected smallest p of the condition's episode null: k! (m!)^k / (km)! of the orders tie the observation."""
    ties = math.factorial(conditions) * math.factorial(per_condition) ** conditions
    return (1 + permutations * ties / math.factorial(conditions * per_condition)) / (1 + permutations)


def cell(row: dict, test: str) -> str:
    return (
        f"{float(row[f'mi_{test}_bits']):.3f} [{float(row[f'null95_{test}_bits']):.3f}] p {float(row[f'p_{test}']):.3f}"
    )


def listed(row: dict, name: str) -> str:
    return ", ".join(
        f"{v} ({100 * float(s):.0f} %)" for v, s in (pair.split(":") for pair in row[f"{name}_top"].split())
    )


def markdown(rows: list[dict], table: str) -> str:
    """The page: a section per set (scenario, then method), the per-condition table and the per-agent tests."""
    lines = [
        "# How much the agents adapt",
        "",
        f"Written by `recipes/policy_actions.py` from [{table}]({table}) (the recipe "
        "rewrites this page). Greedy episodes of every committed agent on held-out traffic seeds (none "
        "trains, tunes or evaluates on them); the varied setting is the scenario's inflow. TTC* is 0.5 s x "
        "the TTC agent's action (Zhu and the trained ablation hold 4 s); the gap is the ACC agent's action + 1 m.",
        "",
        "I(X; A) is in bits (Miller-Madow corrected; H(A) is the most it can be), X the traffic condition or "
        "the traffic state the agent acted on (joint quantile bins of the mainline and non-mainline density "
        "and speed; not the agent's own previous TTC* and gap). Each cell reads `I [null's 95th percentile] "
        "p`: the null permutes whole episodes' action sequences among the agent's episodes, so a small p "
        "says the actions go with their own episode's traffic more than with another's "
        "(`saint_torchrl.reproduction.adaptation`).",
    ]
    sets = dict.fromkeys((row["scenario"], row["method"]) for row in rows)
    order = {name: i for i, name in enumerate((*NATURAL_SETTING, *TRAINED))}
    for scenario, method in sorted(sets, key=lambda s: (order.get(s[0], 99), order.get(s[1], 99))):
        own = [row for row in rows if (row["scenario"], row["method"]) == (scenario, method)]
        first, pooled = own[0], [row for row in own if row["condition"] == "all"]
        conditions = list(dict.fromkeys(row["condition"] for row in own if row["condition"] != "all"))
        lines += ["", f"## {METHOD_LABELS.get(method, method)}, {scenario}: {first['setting']} {', '.join(conditions)}"]
        lines += [
            "",
            f"Agents `{first['checkpoint_dir']}`, traffic seeds {first['traffic_seeds']}, penetration "
            f"{first['penetration_rate']} (where not varied), {first['episode_length']} s episodes: "
            f"{first['decisions']} decisions per agent and condition; {first['bins']} bins per feature, "
            f"{first['permutations']} permutations (seed {first['null_seed']}). The smallest p the condition "
            f"can get is about {floor(len(conditions), int(first['episodes']), int(first['permutations'])):.3f}: "
            "the orders of the episodes that keep each condition's episodes together (up to renaming the "
            "conditions) reproduce the observed value.",
            "",
            f"| agent | {first['setting']} | TTC* s (share of decisions) | gap m (share of decisions) |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| s{row['agent_seed']} | {row['condition']} | {listed(row, 'ttc')} | {listed(row, 'gap')} |"
            for row in own
            if row["condition"] != "all"
        ]
        lines += [
            "",
            "| agent | TTC* modal share | H(TTC*) | I(condition; TTC*) | I(state; TTC*) | gap modal share | H(gap) "
            "| I(condition; gap) | I(state; gap) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for row in pooled:
            ttc = f"{row['ttc_mode_s']} s: {100 * float(row['ttc_mode_share']):.0f} %"
            gap = f"{row['gap_mode_m']} m: {100 * float(row['gap_mode_share']):.0f} %"
            lines.append(
                f"| s{row['agent_seed']} | {ttc} | {row['ttc_entropy_bits']} | {cell(row, 'condition_ttc')} | "
                f"{cell(row, 'state_ttc')} | {gap} | {row['gap_entropy_bits']} | {cell(row, 'condition_gap')} | "
                f"{cell(row, 'state_gap')} |"
            )
        moved = {test: [f"s{r['agent_seed']}" for r in pooled if float(r[f"p_{test}"]) < 0.05] for test in TESTS}
        said = {test: f"{', '.join(agents) or 'none'} of {len(pooled)}" for test, agents in moved.items()}
        held = sorted({r["ttc_mode_s"] for r in pooled if float(r["ttc_mode_share"]) == 1.0}, key=float)
        ttc = f"the condition for {said['condition_ttc']}, with the state for {said['state_ttc']}"
        constant = [f"s{r['agent_seed']}" for r in pooled if float(r["ttc_mode_share"]) == 1.0]
        if len(held) == 1 and len(constant) == len(pooled):
            ttc = f"nothing: every agent holds {held[0]} s in every decision"
        elif constant:
            ttc += f" ({', '.join(constant)} never changes it)"
        lines += [
            "",
            f"At p < 0.05 (per agent, uncorrected): TTC* goes with {ttc}; the gap with the condition for "
            f"{said['condition_gap']}, with the state for {said['state_gap']}.",
        ]
    return "\n".join(lines) + "\n"


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this recipe's flags, before any SUMO
    table, page = Path(f"{cfg.out}.csv"), Path(f"{cfg.out}.md")
    if cfg.markdown_only:
        if not table.is_file():
            raise FileNotFoundError(f"no {table} to rewrite {page} from: run without --markdown-only first")
        with open(table, newline="") as handle:
            page.write_text(text := markdown(list(csv.DictReader(handle)), table.name))
        print(text)
        return
    setting, values, agents = checked(cfg)
    # torch and TorchRL load here, once the command line is parsed and checked: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment.actions import gap_of_action, ttc_threshold_of_action
    from saint_torchrl.environment.traffic import FEATURES
    from saint_torchrl.reproduction.evaluation import make_policy, play_episode

    columns = [FEATURES.index(name) for name in adaptation.STATE_FEATURES]
    jobs = [(agent, value, seed) for agent in agents for value in values for seed in cfg.traffic_seeds]
    episodes: dict[tuple, list[dict]] = {agent: [] for agent in agents}
    policies = {file: make_policy(method, file) for method, _, file in agents}  # each file loaded once
    for agent, value, traffic_seed in tqdm(jobs, desc="episodes"):
        settings: dict[str, Any] = {"penetration_rate": cfg.penetration_rate, setting: value}
        traffic, ttc, gap = [], [], []
        with SumoHighwayEnv(cfg.scenario, seed=traffic_seed, episode_length=cfg.episode_length, **settings) as env:
            for td, _ in play_episode(env, policies[agent[2]]):
                traffic.append(td["observation"][columns].numpy())  # the state the agents acted on
                ttc.append(float(ttc_threshold_of_action(int(td["ttc", "action"]))))
                gap.append(float(gap_of_action(int(td["acc", "action"]))))
        n, index = len(ttc), len(episodes[agent])
        episodes[agent].append(
            {"traffic": np.stack(traffic), "ttc": np.array(ttc), "gap": np.array(gap)}
            | {"condition": np.full(n, value), "episode": np.full(n, index)}
        )
    rows = []
    for method, seed, file in agents:
        head = {"method": method, "scenario": cfg.scenario, "setting": setting, "agent_seed": seed}
        head |= {"checkpoint_dir": cfg.checkpoint_dir, "traffic_seeds": " ".join(map(str, cfg.traffic_seeds))}
        head |= {"penetration_rate": f"{cfg.penetration_rate:g}", "episode_length": f"{cfg.episode_length:g}"}
        head |= {"bins": cfg.bins, "permutations": cfg.permutations, "null_seed": cfg.null_seed}
        rows += rows_of_agent(cfg, head, episodes[(method, seed, file)])
    rows = merged(table, [{key: str(value) for key, value in row.items()} for row in rows])
    write_rows(table, rows)
    text = markdown(rows, table.name)
    page.write_text(text)
    print(text)
    print(f"wrote {table} and {page}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
