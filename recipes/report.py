"""The paper's quantitative claims beside ours, from a finished sweep of recipes/evaluate.py.

    python recipes/report.py                               # docs/reproduction -> REPRODUCTION.md
    python recipes/report.py --results docs/reproduction --markdown claims.md
    python recipes/report.py --results docs/reproduction-paper-regime --before docs/reproduction

Rebuilds the sweep's runs from its ``run_info.json`` (same config, same checkpoints),
pairs every comparison by traffic seed and writes one table row per claim: the paper's
number, ours with its 95 % paired-bootstrap CI, the number of paired runs and a
mechanical verdict (the rule is printed under the table). The table replaces the text
between ``<!-- claims:begin -->`` and ``<!-- claims:end -->`` of the markdown file
(``--block NAME``: between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``).
With ``--before``, a second sweep's verdicts are tallied beside this one's (how many
claims are reproduced, contradicted, ... in each, and which claims changed class) and
replace the text between ``<!-- tally:begin -->`` and ``<!-- tally:end -->``
(``--tally-block NAME``: another block).

    python recipes/report.py --results docs/reproduction-paper-regime-instantaneous \
        --block claims-instantaneous --before docs/reproduction-paper-regime \
        --tally-block tally-instantaneous --labels "event (chosen)" "instantaneous (literal)"

With ``--matrix SWEEP ...``, the verdicts of the central claims under each sweep's readings
(drivers, ACC vehicle, R_e, R_TTC, Zhu's penalty; trained or substituted agents) replace
the text between ``<!-- matrix:begin -->`` and ``<!-- matrix:end -->`` instead:

    python recipes/report.py --matrix docs/reproduction docs/reproduction-paper-regime \
        docs/reproduction-fidelity
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.markdown_blocks import block_markers, replace_block, write_block  # torch-free


@dataclasses.dataclass
class Config:
    results: str = "docs/reproduction"  # a finished sweep's out_dir (results.jsonl, run_info.json)
    markdown: str = "REPRODUCTION.md"  # the file whose claims block (and tally block, with --before) is replaced
    block: str = "claims"  # the claims table goes between <!-- BLOCK:begin --> and <!-- BLOCK:end -->
    runs: int | None = None  # runs per point (default: the sweep's, from run_info.json)
    before: str = ""  # another finished sweep's out_dir whose verdicts are tallied beside these; empty: none
    labels: tuple[str, str] = ("before", "now")  # the tally's column names: --before's sweep, then --results'
    tally_block: str = "tally"  # with --before, the tally goes between <!-- TALLY_BLOCK:begin --> and ...:end -->
    matrix: tuple[str, ...] = ()  # finished sweeps: write their readings x claims matrix (no claims table)
    matrix_block: str = "matrix"  # with --matrix, it goes between <!-- MATRIX_BLOCK:begin --> and ...:end -->


def main(cfg: Config) -> None:
    from saint_torchrl.reproduction.claims_report import (
        claim_verdicts,
        claims_table,
        sweep_plan,
        verdict_changes,
    )  # torch: not for --help

    path = Path(cfg.markdown)
    if cfg.matrix:
        from saint_torchrl.reproduction.readings_matrix import readings_matrix  # torch: not for --help

        text = readings_matrix(cfg.matrix)
        write_block(path, cfg.matrix_block, text)
        print(text)
        return
    results_dir = Path(cfg.results)
    plan = sweep_plan(results_dir, cfg.runs)
    begin, end = block_markers(cfg.block)
    document = path.read_text() if path.is_file() else f"{begin}\n{end}\n"
    text = claims_table(plan, results_dir)
    document = replace_block(document, cfg.block, text, path)
    print(text)
    if cfg.before:
        before_dir = Path(cfg.before)
        before = [v for _, _, v in claim_verdicts(sweep_plan(before_dir, None), before_dir)]
        now = [v for _, _, v in claim_verdicts(plan, results_dir)]
        tally = verdict_changes(before, now, cfg.labels)
        document = replace_block(document, cfg.tally_block, tally, path)
        print(f"\n{tally}")
    path.write_text(document)


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
