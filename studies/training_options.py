"""The training options that change the arithmetic: agents trained with them beside the default's.

    python studies/training_options.py                     # docs/reproduction-training-options -> docs/guide/speed.md
    python studies/training_options.py --summarize-only    # the tables of the runs already done

``fused_adam`` (Adam's fused kernel) and ``async_collection`` (a worker process collects while the
learner updates, its policy one batch behind) make a DQN training faster but not the same bits
as the default's, so they stay off until trained agents show they change nothing that matters
(issue 28). ``studies/training_options_trainings.sh`` trains SAINT-ACC and Zhu with each, 5
seeds on the on-ramp at the paper's budget, the seeds of the committed report's agents. This
study evaluates them beside those agents, each training seed's agent playing run ``i mod n``, on
the same paired traffic seeds (``recipes/evaluate.py``'s sweep, resumable: rerun the same
command to go on), and fills the blocks of ``docs/guide/speed.md``: ``options-measures`` (speed,
episode cost and safety at speed per method and point) and ``options-versus-<method>`` (each
option's agents against the default's agents of the same method, paired).
"""

from __future__ import annotations

import dataclasses

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.markdown_blocks import write_block  # torch-free
from saint_torchrl.reproduction.sweep_plan import AgentsStudy  # torch-free

TRAINED = "docs/results/training_options"  # where studies/training_options_trainings.sh puts the policies


@dataclasses.dataclass
class Config(AgentsStudy):
    agent: tuple[str, ...] = (  # the trained agents, NAME=PATH, NAME <method>-<option>, {seed} per checkpoint_seeds
        f"saint-fused-adam={TRAINED}/fused_adam/saint-onramp-s{{seed}}-policy.pt",
        f"zhu-fused-adam={TRAINED}/fused_adam/zhu-onramp-s{{seed}}-policy.pt",
        f"saint-async={TRAINED}/async_collection/saint-onramp-s{{seed}}-policy.pt",
        f"zhu-async={TRAINED}/async_collection/zhu-onramp-s{{seed}}-policy.pt",
    )
    out_dir: str = "docs/reproduction-training-options"  # the sweep's results.jsonl, summary.csv, run_info.json
    markdown: str = "docs/guide/speed.md"  # the page whose blocks are filled


def option_agents(cfg: Config) -> dict[str, list[str]]:
    """Each of ``cfg.methods``' option agents by method: ``saint-fused-adam`` is SAINT-ACC's.

    Examples:
        >>> option_agents(Config(agent=("saint-a=x", "zhu-a=y", "saint-b=z")))
        {'zhu': ['zhu-a'], 'saint': ['saint-a', 'saint-b']}
    """
    names = [agent.split("=", 1)[0] for agent in cfg.agent]
    grouped = {method: [name for name in names if name.startswith(f"{method}-")] for method in cfg.methods}
    orphans = sorted(set(names) - {name for group in grouped.values() for name in group})
    if orphans:
        raise ValueError(
            f"agent names must be <method>-<option> for a method of methods ({', '.join(cfg.methods)}), got {orphans}"
        )
    return {method: group for method, group in grouped.items() if group}


def main(cfg: Config) -> None:
    groups = option_agents(cfg)  # checked before any run
    # torch: not for --help
    from saint_torchrl.reproduction import constrained_report as report

    points, methods = report.study_points(cfg, progress=tqdm)
    blocks = {"options-measures": report.measures_table(points, methods)}
    for method, agents in groups.items():
        blocks[f"options-versus-{method}"] = report.versus_table(points, [method, *agents], method)
    for name, text in blocks.items():
        write_block(cfg.markdown, name, text)
        print(f"## {name}\n\n{text}\n")
    print(f"blocks written to {cfg.markdown}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
