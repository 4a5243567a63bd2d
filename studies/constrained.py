"""The constrained-RL experiment: PPO, PPO-Lagrangian and a DRAC threshold beside SAINT-ACC, Zhu and Base.

    python studies/constrained.py                      # docs/reproduction-constrained -> docs/guide/constrained.md
    python studies/constrained.py --summarize-only     # the tables and figure of the runs already done

Evaluates the agents that ``studies/constrained_trainings.sh`` trains (on the on-ramp at 20 %
penetration: SAINT-ACC's agents with PPO, with PPO-Lagrangian under two cost limits, and
SAINT-ACC with a DRAC threshold agent), each training seed's agent playing run ``i mod n``,
beside the committed report's SAINT-ACC, Zhu and Base, on the same paired traffic seeds
(``recipes/evaluate.py``'s sweep, resumable: rerun the same command to go on). Then it fills
the blocks of ``docs/guide/constrained.md``: ``constrained-measures`` (speed, episode cost and
safety at speed per method and point), ``constrained-limits`` (the runs and agents within each
cost limit), ``constrained-versus`` (every method against SAINT-ACC, paired) and draws the
figure of speed against episode cost, a point per agent.
"""

from __future__ import annotations

import dataclasses

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.markdown_blocks import write_block  # torch-free
from saint_torchrl.reproduction.sweep_plan import AgentsStudy  # torch-free

TRAINED = "docs/results/constrained"  # where studies/constrained_trainings.sh puts the policies


@dataclasses.dataclass
class Config(AgentsStudy):
    agent: tuple[str, ...] = (  # the trained agents, NAME=PATH, {seed} for each of checkpoint_seeds
        f"saint-ppo={TRAINED}/ppo-onramp-s{{seed}}-policy.pt",
        f"ppolag4000={TRAINED}/ppolag4000-onramp-s{{seed}}-policy.pt",
        f"ppolag2000={TRAINED}/ppolag2000-onramp-s{{seed}}-policy.pt",
        f"saint-drac={TRAINED}/saint_drac-onramp-s{{seed}}-policy.pt",
    )
    out_dir: str = "docs/reproduction-constrained"  # the sweep's results.jsonl, summary.csv, run_info.json
    markdown: str = "docs/guide/constrained.md"  # the page whose blocks are filled
    figure: str = "docs/guide/constrained_speed_cost.png"  # speed against episode cost, a point per agent
    cost_limits: tuple[float, ...] = (4000.0, 2000.0)  # the PPO-Lagrangian agents' limits, for the limits table
    versus: str = "saint"  # every method's paired gains are against this one


def main(cfg: Config) -> None:
    if any(limit < 0 for limit in cfg.cost_limits):
        raise ValueError(f"cost_limits must be >= 0, got {cfg.cost_limits}")
    # torch and matplotlib: not for --help
    from saint_torchrl.reproduction import constrained_report as report

    points, methods = report.study_points(cfg, progress=tqdm)
    blocks = {
        "constrained-measures": report.measures_table(points, methods),
        "constrained-limits": report.limit_table(points, [m for m in methods if m != "base"], cfg.cost_limits),
        "constrained-versus": report.versus_table(points, methods, cfg.versus),
    }
    for name, text in blocks.items():
        write_block(cfg.markdown, name, text)
        print(f"## {name}\n\n{text}\n")
    figure = report.plot_speed_cost(points, methods, cfg.penetration_rates, cfg.figure, cfg.cost_limits)
    print(f"figure: {figure}; blocks written to {cfg.markdown}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
