"""Verdicts on the paper's claims: their classes, their sentences and the mechanical rule.

A :class:`Verdict` is a :class:`VerdictClass` and a detail; its text is the claims table's
sentence and :meth:`Verdict.parse` reads a committed table's sentence back. :data:`VERDICT_RULE`
is the rule in words, as the report prints it under the table;
:func:`saint_torchrl.reproduction.claims.judge` applies it to one claim's result.
"""

from __future__ import annotations

import dataclasses
import enum

from saint_torchrl.reproduction.bootstrap import CONFIDENCE

__all__ = [
    "ABSOLUTE_DETAIL",
    "ABSOLUTE_DIRECTION",
    "ABSOLUTE_NONE",
    "MARGINAL",
    "MIN_RUNS",
    "NO_VERDICT_REASONS",
    "VERDICT_RULE",
    "Verdict",
    "VerdictClass",
]

MIN_RUNS = 5  # fewer paired runs get no verdict: a bootstrap CI of 1-4 runs means little
MARGINAL = 1.0  # m/s: a "marginal" speed difference (the update-interval claim)


class VerdictClass(enum.Enum):
    """The class of a verdict under :data:`VERDICT_RULE`, best first; the value is the name the tally prints.

    Examples:
        >>> VerdictClass.PARTLY.value
        'partly (direction)'
        >>> [kind.name for kind in VerdictClass][-1]
        'NO_VERDICT'
    """

    REPRODUCED = "reproduced"
    PARTLY = "partly (direction)"
    INCONCLUSIVE = "inconclusive"
    NOT_REPRODUCED = "not reproduced"
    CONTRADICTED = "contradicted"
    NO_VERDICT = "no verdict"  # no runs, too few runs, or undefined


# why a claim gets no verdict: the whole text of a VerdictClass.NO_VERDICT verdict
NO_RUNS = "no runs"
NOT_TRAINED = "no runs (agents not trained)"
TOO_FEW_RUNS = f"too few runs (< {MIN_RUNS})"
UNDEFINED = "undefined (reference mean 0 in too many resamples)"
NO_VERDICT_REASONS = (NO_RUNS, NOT_TRAINED, TOO_FEW_RUNS, UNDEFINED)
# the details of a gain claim judged on an absolute per-run difference (the reference's mean is 0)
ABSOLUTE_DETAIL = "absolute difference"
ABSOLUTE_DIRECTION = "absolute difference, direction only"
ABSOLUTE_NONE = "absolute difference: none on either side"


@dataclasses.dataclass(frozen=True)
class Verdict:
    """A claim's verdict: its class and a detail; :attr:`text` (and ``str()``) is the claims table's sentence.

    A graded verdict's detail follows its class in parentheses (inside them for
    ``partly (direction)``, whose name has its own); a ``NO_VERDICT``'s detail is the reason,
    and the whole text. :meth:`parse` reads a text back, and refuses one it did not write.

    Examples:
        >>> str(Verdict(VerdictClass.PARTLY, "ours larger"))
        'partly (direction; ours larger)'
        >>> Verdict(VerdictClass.NOT_REPRODUCED, "no effect found").text
        'not reproduced (no effect found)'
        >>> Verdict.parse("inconclusive (consistent with the paper and with no effect)").kind
        <VerdictClass.INCONCLUSIVE: 'inconclusive'>
        >>> Verdict.parse("too few runs (< 5)")
        Verdict(kind=<VerdictClass.NO_VERDICT: 'no verdict'>, detail='too few runs (< 5)')
    """

    kind: VerdictClass
    detail: str = ""

    @property
    def text(self) -> str:
        """The sentence of the claims table's verdict column."""
        name = self.kind.value
        if self.kind is VerdictClass.NO_VERDICT:
            return self.detail or name
        if not self.detail:
            return name
        if name.endswith(")"):  # "partly (direction)": "partly (direction; ours larger)"
            return f"{name[:-1]}; {self.detail})"
        return f"{name} ({self.detail})"

    def __str__(self) -> str:
        return self.text

    @classmethod
    def parse(cls, text: str) -> Verdict:
        """The verdict whose :attr:`text` is ``text`` (e.g. a committed table's verdict column).

        Raises:
            ValueError: ``text`` is no verdict's text (a reworded or unknown sentence).
        """
        if text in NO_VERDICT_REASONS or text == VerdictClass.NO_VERDICT.value:
            return cls(VerdictClass.NO_VERDICT, "" if text == VerdictClass.NO_VERDICT.value else text)
        for kind in VerdictClass:
            name = kind.value
            if kind is VerdictClass.NO_VERDICT:
                continue
            if text == name:
                return cls(kind)
            opening = f"{name[:-1]}; " if name.endswith(")") else f"{name} ("
            if text.startswith(opening) and text.endswith(")") and len(text) > len(opening) + 1:
                return cls(kind, text[len(opening) : -1])
        raise ValueError(f"{text!r} is not the text of a verdict (classes: {[kind.value for kind in VerdictClass]})")


def _verdict_rule(min_runs: int, marginal: float) -> str:
    """The text of :data:`VERDICT_RULE` for a minimum of paired runs and a marginal difference (m/s)."""
    c = VerdictClass
    reproduced, not_reproduced, inconclusive = c.REPRODUCED.value, c.NOT_REPRODUCED.value, c.INCONCLUSIVE.value
    return (
        f"Verdict rule (mechanical): *{reproduced}* when our {CONFIDENCE * 100:g} % CI contains the paper's "
        "number and excludes 0 (for a direction claim: excludes 0 on the claimed side); "
        f"*{inconclusive}* when it contains both; *{c.PARTLY.value}* when it excludes 0 on the paper's side "
        f"but misses its number (larger or smaller); *{not_reproduced}* when it contains 0 but not the "
        f"paper's number; *{c.CONTRADICTED.value}* when it excludes 0 on the other side. Gains are in % of "
        "the reference method's mean, positive = SAINT-ACC better; safety = near-collision events; comfort = "
        "mean |acceleration|; direction claims are differences in the metric's unit (m/s, events), and *≈ 0* "
        f"counts as {reproduced} when the CI lies within ±{marginal:g} m/s, *{not_reproduced}* when it lies "
        f"beyond, *{inconclusive}* otherwise. Fewer than {min_runs} paired runs get {c.NO_VERDICT.value}. "
        '"Up to" claims give our best grid point (a maximum over points, so biased upwards like the paper\'s). '
        "Where the reference's mean is 0 (in the sample or in too many resamples) a gain in % is undefined: "
        'the cell gives the paired difference "per run" in the metric\'s unit (positive = SAINT-ACC better) and '
        f"the verdict holds its direction only: *{c.PARTLY.value}* when its CI excludes 0 on the paper's side, "
        f"*{c.CONTRADICTED.value}* on the other, *{inconclusive}* when it contains 0, *{not_reproduced}* when "
        "neither side has any."
    )


VERDICT_RULE = _verdict_rule(MIN_RUNS, MARGINAL)
