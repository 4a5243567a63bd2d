"""The multi-agent experiment: IPPO and MAPPO (a gap per vehicle) beside SAINT-ACC, Zhu and Base (one per fleet).

    python studies/multi_agent.py                      # docs/reproduction-multi-agent -> docs/guide/multi_agent.md
    python studies/multi_agent.py --summarize-only     # the tables and figure of the runs already done

Evaluates the agents that ``studies/marl_trainings.sh`` trains (on the on-ramp at 20 %
penetration, every equipped vehicle its own agent on R_ACC per vehicle, 512 slots), each
training seed's agent playing run ``i mod n``, beside the committed report's SAINT-ACC, Zhu and
Base, on the same paired traffic seeds (``recipes/evaluate.py``'s sweep, resumable: rerun the
same command to go on). A multi-agent policy plays on a ``MultiAgentHighwayEnv`` with its
training slot count. Then it fills the blocks of ``docs/guide/multi_agent.md``:
``marl-measures`` (speed, the paper's near-collision count and safety at speed per method and
point) and ``marl-versus-<name>`` for each of ``versus`` (every method against it, paired: SAINT-ACC,
and SAINT-ACC's agents trained with PPO, the fleet-wide gap under the same algorithm family as
IPPO and MAPPO), and draws the figure of
speed against episode cost (the TTC-indicator cost), a point per agent.
"""

from __future__ import annotations

import dataclasses

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.markdown_blocks import write_block  # torch-free
from saint_torchrl.reproduction.sweep_plan import AgentsStudy  # torch-free

TRAINED = "docs/results/multi_agent"  # where studies/marl_trainings.sh puts the policies
# SAINT-ACC's agents trained with PPO (studies/constrained_trainings.sh): the fleet-wide gap under
# the same algorithm family, so that a per-vehicle gap is also compared without DQN against PPO
FLEET_PPO = "docs/results/constrained/ppo-onramp-s{seed}-policy.pt"


@dataclasses.dataclass
class Config(AgentsStudy):
    agent: tuple[str, ...] = (  # the trained agents, NAME=PATH, {seed} for each of checkpoint_seeds
        f"ippo={TRAINED}/ippo-onramp-s{{seed}}-policy.pt",
        f"mappo={TRAINED}/mappo-onramp-s{{seed}}-policy.pt",
        f"saint-ppo={FLEET_PPO}",
    )
    out_dir: str = "docs/reproduction-multi-agent"  # the sweep's results.jsonl, summary.csv, run_info.json
    markdown: str = "docs/guide/multi_agent.md"  # the page whose blocks are filled
    figure: str = "docs/guide/multi_agent_speed_cost.png"  # speed against episode cost, a point per agent
    versus: tuple[str, ...] = ("saint", "saint-ppo")  # a versus block per one: the fleet-wide gap, DQN and PPO


def main(cfg: Config) -> None:
    names = [*cfg.methods, *(agent.split("=", 1)[0] for agent in cfg.agent)]
    unknown = [name for name in cfg.versus if name not in names]
    if unknown:
        raise ValueError(f"versus must name methods or agents of the sweep ({', '.join(names)}), got {unknown}")
    # torch and matplotlib: not for --help
    from saint_torchrl.reproduction import constrained_report as report

    points, methods = report.study_points(cfg, progress=tqdm)
    blocks = {"marl-measures": report.measures_table(points, methods)}
    for name in cfg.versus:
        blocks[f"marl-versus-{name}"] = report.versus_table(points, methods, name)
    for name, text in blocks.items():
        write_block(cfg.markdown, name, text)
        print(f"## {name}\n\n{text}\n")
    figure = report.plot_speed_cost(points, methods, cfg.penetration_rates, cfg.figure)
    print(f"figure: {figure}; blocks written to {cfg.markdown}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
