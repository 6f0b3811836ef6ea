"""The throughput gate's statistics: is the head significantly and materially slower (or faster) than the base?

Input: per round ``r``, the head's time ``h_r`` and the base's ``b_r`` for the same work, measured back to back
in one run on one machine (:mod:`harness.bench.driver`). Output (:func:`ab_verdict`):

* ``ratio`` = median over rounds of ``h_r / b_r`` — the time ratio (> 1: the head is slower);
* ``ci`` = the 95 % bootstrap confidence interval of that median (:data:`BOOTSTRAP` resamples of the rounds,
  a fixed seed so that a verdict is reproducible from the stored times);
* ``p`` = the two-sided Wilcoxon signed-rank p-value of the rounds' log ratios ``log(h_r / b_r)`` (scipy,
  exact for these round counts): is the head consistently slower or faster *in the same round*? A paired test,
  because the rounds are paired — the machine's speed drifts between rounds (another user's load, seen here as
  ±50 % in CPU time on a pinned thread), and an unpaired test (Mann–Whitney U, the first version of this gate)
  lost a real 1.3× slowdown in that drift (p 0.003–0.02 over 9 rounds) while every round still showed it;
* ``status``: ``regressed`` when ``ratio ≥ 1 + MIN_EFFECT`` *and* ``p ≤ ALPHA`` *and* the interval lies above 1;
  ``improved`` in the mirror case (``ratio ≤ 1 / (1 + MIN_EFFECT)``): a faster head also stops the gate, since
  an old baseline would let a later regression hide inside an earlier speed-up; ``ok`` otherwise.

**Confirmation.** An alarm is measured again with fresh rounds (:mod:`harness.bench.cases`,
up to 3 measurements) and the benchmark's status is the :func:`majority` of their verdicts: a burst of another
user's load can slow one side for longer than a round (seen here: 26 % on the all-cores wall clock while two
test suites compiled on both cores), but it does not come back on the same side in a fresh measurement, and a
real regression does.

**Where the numbers come from.** ``ALPHA = 0.01``: two-sided, with ~28 gated figures per run, a 1 % test keeps
the chance of one false alarm from significance alone near 25 % — so significance is never enough on its own:
the effect must also exceed ``MIN_EFFECT``. ``MIN_EFFECT = 0.15`` (a time ratio of 1.15): same-commit (A/A)
runs — the head against a materialised copy of the same kernels (``rtbench bench --quick --compare-ref HEAD``,
or the committed ref while it has the head's kernels) — gave, on this 2-core machine with the machine otherwise
quiet, median ratios within 0.93–1.08 on every one of the 28 figures (the largest offsets are systematic per
process, e.g. code placement of the JIT-compiled polygon kernel, ±7 %); under load average 3.5–5.4 from other
users' test suites, 12 consecutive runs kept the median |ratio − 1| over the figures at 0.8–2 %, with single
all-cores figures off by up to ×1.7 but never significant and confirmed. 0.15 is twice the quiet systematic
spread and half the 1.3× slowdown the gate must catch (measured at ×1.31 one thread, ×1.34–1.40 all cores).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

MIN_EFFECT = 0.15
ALPHA = 0.01
BOOTSTRAP = 4000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class ABVerdict:
    ratio: float  # median of head/base time ratios (> 1: head slower)
    ci_low: float
    ci_high: float
    p: float
    rounds: int
    status: str  # ok | regressed | improved
    min_effect: float = MIN_EFFECT
    alpha: float = ALPHA

    def as_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


def paired_ratios(head_s: list[float], base_s: list[float]) -> np.ndarray:
    n = min(len(head_s), len(base_s))
    return np.asarray(head_s[:n], np.float64) / np.asarray(base_s[:n], np.float64)


def bootstrap_median_ci(values: np.ndarray, resamples: int = BOOTSTRAP, confidence: float = CONFIDENCE,
                        seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the median of ``values`` (fixed seed: reproducible)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, values.size, size=(resamples, values.size))
    medians = np.median(values[idx], axis=1)
    lo, hi = np.quantile(medians, [(1 - confidence) / 2, 1 - (1 - confidence) / 2])
    return float(lo), float(hi)


def signed_rank_p(ratios: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of ``log(ratios)`` against 0 (1.0 when it cannot be computed:
    fewer than 2 rounds, or every ratio exactly 1)."""
    from scipy.stats import wilcoxon

    d = np.log(ratios)
    if d.size < 2 or not np.any(d != 0):
        return 1.0
    return float(wilcoxon(d, alternative="two-sided").pvalue)


def ab_verdict(head_s: list[float], base_s: list[float], min_effect: float = MIN_EFFECT,
               alpha: float = ALPHA) -> ABVerdict:
    """The verdict of one benchmark (see the module docstring)."""
    r = paired_ratios(head_s, base_s)
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        return ABVerdict(math.nan, math.nan, math.nan, 1.0, int(r.size), "ok", min_effect, alpha)
    ratio = float(np.median(r))
    lo, hi = bootstrap_median_ci(r)
    p = signed_rank_p(r)
    status = "ok"
    if ratio >= 1 + min_effect and p <= alpha and lo > 1:
        status = "regressed"
    elif ratio <= 1 / (1 + min_effect) and p <= alpha and hi < 1:
        status = "improved"
    return ABVerdict(ratio, lo, hi, p, int(r.size), status, min_effect, alpha)


def majority(votes: list[str]) -> str:
    """The alarm (``regressed``/``improved``) that more than half of the measurements of one benchmark gave,
    else ``ok``: a false alarm must repeat on the same side in fresh measurements to fail the gate."""
    for status in ("regressed", "improved"):
        if 2 * votes.count(status) > len(votes):
            return status
    return "ok"


def spread(values: list[float] | np.ndarray) -> dict[str, float]:
    """Median and the interquartile range of ``values`` (the spread quoted beside every figure)."""
    v = np.asarray(values, np.float64)
    if v.size == 0:
        return {"median": math.nan, "q25": math.nan, "q75": math.nan}
    q25, med, q75 = np.quantile(v, [0.25, 0.5, 0.75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75)}
