"""The paper's quantitative claims beside ours, from a finished sweep of recipes/evaluate.py.

    python recipes/report.py                               # docs/reproduction -> REPRODUCTION.md
    python recipes/report.py --results docs/reproduction --markdown claims.md

Rebuilds the sweep's runs from its ``run_info.json`` (same config, same checkpoints),
pairs every comparison by traffic seed and writes one table row per claim: the paper's
number, ours with its 95 % paired-bootstrap CI, the number of paired runs and a
mechanical verdict (the rule is printed under the table). The table replaces the text
between ``<!-- claims:begin -->`` and ``<!-- claims:end -->`` of the markdown file.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import tyro

from saint_torchrl.reproduction import SweepPlan
from saint_torchrl.reproduction.claims import claims_table
from saint_torchrl.reproduction.experiments import OPTIONAL_EXPERIMENTS

BEGIN, END = "<!-- claims:begin -->", "<!-- claims:end -->"


@dataclasses.dataclass
class Config:
    results: str = "docs/reproduction"  # a finished sweep's out_dir (results.jsonl, run_info.json)
    markdown: str = "REPRODUCTION.md"  # the file whose claims block is replaced
    runs: int | None = None  # runs per point (default: the sweep's, from run_info.json)


def main(cfg: Config) -> None:
    results_dir = Path(cfg.results)
    info = results_dir / "run_info.json"
    if info.is_file():
        plan = SweepPlan.from_dict(json.loads(info.read_text())["config"])
    elif cfg.runs is None:
        raise FileNotFoundError(
            f"{info} not found (the sweep has not finished once): give the sweep's --runs "
            f"(and run from the checkout that holds its checkpoints)"
        )
    else:
        plan = SweepPlan()
    # every claim is looked up, whatever subset the last sweep call ran; missing runs show as such
    # (an optional experiment, e.g. the roundabout's, is looked up when the sweep named it)
    optional = tuple(name for name in plan.experiments if name in OPTIONAL_EXPERIMENTS)
    plan = dataclasses.replace(
        plan,
        experiments=("all", *optional),
        methods=("all",),
        runs=cfg.runs if cfg.runs is not None else plan.runs,
    )
    text = claims_table(plan, results_dir)
    path = Path(cfg.markdown)
    document = path.read_text() if path.is_file() else f"{BEGIN}\n{END}\n"
    if BEGIN not in document or END not in document:
        raise ValueError(f"{path} has no {BEGIN} ... {END} block to fill")
    head, rest = document.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")
    print(text)


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
