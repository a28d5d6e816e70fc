"""The group-sequential design and the fixed-n t interval: boundaries against published constants, crossing
probabilities against the spending by simulation, and coverage (simulated, vectorised, a few seconds) on normal,
skewed-Beta and resampled real paired differences (the quick log's online runs, ``tests/data``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.stats import t as student_t

from sparq_replay.online.frontier import OnlinePlan
from sparq_replay.stats.group_sequential import (
    DesignError,
    GroupDesign,
    collapses,
    constant_boundaries,
    fixed_operating,
    simulate,
    spending_boundaries,
    spent,
)
from sparq_replay.stats.intervals import MARGIN, t_interval

DATA = Path(__file__).parent / "data" / "quick-online-outcomes.parquet"
QUARTERS = [0.25, 0.5, 0.75, 1.0]
STUDIES = 40_000
#: Coverage is asserted at >= 0.945 less two Monte Carlo standard errors of ``STUDIES`` simulated studies.
FLOOR = 0.945 - 2 * math.sqrt(0.95 * 0.05 / STUDIES)


def test_boundaries_match_published_constants():
    # Lan–DeMets O'Brien–Fleming spending, K = 4 equally spaced, two-sided 0.05 (ldbounds, gsDesign).
    assert spending_boundaries(QUARTERS, "obf") == pytest.approx([4.3326, 2.9631, 2.3590, 2.0141], abs=2e-4)
    # Jennison & Turnbull (2000), Table 2.1: O'Brien–Fleming C_B(K) and Pocock C_P(K) at two-sided 0.05.
    obf = constant_boundaries(QUARTERS, "obf")
    assert obf[-1] == pytest.approx(2.024, abs=1e-3)
    assert obf == pytest.approx(2.024 * np.sqrt(4 / np.arange(1, 5)), abs=2e-3)
    assert constant_boundaries(QUARTERS, "pocock") == pytest.approx([2.361] * 4, abs=1e-3)
    fifths = [0.2, 0.4, 0.6, 0.8, 1.0]
    assert constant_boundaries(fifths, "obf")[-1] == pytest.approx(2.040, abs=1e-3)
    assert constant_boundaries(fifths, "pocock")[0] == pytest.approx(2.413, abs=1e-3)
    # One look spends everything at once: the fixed design's 1.96.
    assert spending_boundaries([1.0], "obf") == pytest.approx([1.95996], abs=1e-4)


@pytest.mark.parametrize("kind", ["obf", "pocock"])
def test_crossing_probabilities_are_the_spending(kind):
    """Brownian motion simulated at the looks: the first crossings at each look are the spent increments."""
    t = np.array([0.2, 0.45, 0.7, 1.0])  # unequal looks
    c = spending_boundaries(t, kind)
    rng = np.random.default_rng(7)
    s = np.cumsum(rng.standard_normal((1_000_000, 4)) * np.sqrt(np.diff(np.concatenate([[0.0], t]))), axis=1)
    cross = np.abs(s) / np.sqrt(t) >= c
    first = np.where(cross.any(axis=1), cross.argmax(axis=1), -1)
    simulated = np.array([(first == k).mean() for k in range(4)])
    expected = np.diff(np.concatenate([[0.0], spent(kind, t)]))
    assert simulated == pytest.approx(expected, abs=4e-4)
    assert spent(kind, 1.0) == pytest.approx(0.05)


def test_bad_designs_are_refused():
    for looks, match in [((10, 5), "increasing"), ((2, 10), "at least 3"), ((), "increasing")]:
        with pytest.raises(DesignError, match=match):
            GroupDesign(looks)
    with pytest.raises(DesignError, match="spending"):
        GroupDesign((5, 10), spending="nope")
    with pytest.raises(DesignError, match="not a planned look"):
        GroupDesign((5, 10)).interval([0.1] * 7)


def _beta(rng: np.random.Generator, mean: float, sd: float, size: tuple[int, int]) -> np.ndarray:
    k = mean * (1 - mean) / sd**2 - 1
    return rng.beta(mean * k, (1 - mean) * k, size)


def real_differences(outcome: str = OnlinePlan.outcome) -> dict[str, np.ndarray]:
    """Paired differences (policy minus random) of the quick log's online runs, by pair, of an outcome (default:
    the online frontier's)."""
    rows = pq.read_table(DATA).to_pylist()
    final = {(r["policy"], r["budget_pct"], r["seed"]): r[f"{outcome}_success"] for r in rows}
    out = {}
    for policy, budget in {(p, b) for p, b, _ in final if p != "random"}:
        seeds = sorted(s for p, b, s in final if (p, b) == (policy, budget) and ("random", budget, s) in final)
        out[f"{policy}-{budget:g}"] = np.array([final[(policy, budget, s)] - final[("random", budget, s)]
                                                for s in seeds])
    return out


def cases(seed: int) -> list[tuple[str, np.ndarray, float]]:
    """(name, studies [STUDIES, 40], true mean) where the calibration is meant to hold: normal with each observed
    pair's mean and sd, and a skewed-Beta pair with the observed always-at-10 % levels (one cell near the
    ceiling)."""
    rng = np.random.default_rng(seed)
    out = [(f"normal {m:+.3f}/{s:.3f}", rng.normal(m, s, (STUDIES, 40)), m)
           for m, s in [(0.168, 0.127), (0.116, 0.214), (-0.025, 0.174)]]
    hi, lo = (0.907, 0.07), (0.739, 0.11)
    out.append((f"beta {hi[0]}-{lo[0]}", _beta(rng, *hi, (STUDIES, 40)) - _beta(rng, *lo, (STUDIES, 40)), hi[0] - lo[0]))
    return out


def skewed_case(seed: int) -> tuple[str, np.ndarray, float]:
    """Where the normal model is stretched: a strongly skewed Beta pair (0.96 with sd 0.04 against 0.80)."""
    rng = np.random.default_rng(seed)
    return "beta 0.96-0.80", _beta(rng, 0.96, 0.04, (STUDIES, 40)) - _beta(rng, 0.80, 0.12, (STUDIES, 40)), 0.16


def real_cases(seed: int, outcome: str = OnlinePlan.outcome) -> list[tuple[str, np.ndarray, float]]:
    """Each real pair of the quick log resampled with replacement (its own mean the truth): 10 seeds a pair, so
    a resampling world of 10 atoms, where a t interval's spread is easily underestimated."""
    rng = np.random.default_rng(seed)
    return [(f"real {name} ({len(d)} seeds, {outcome})", rng.choice(d, (STUDIES, 40)), float(d.mean()))
            for name, d in sorted(real_differences(outcome).items())]


def test_the_real_differences_are_there():
    real = real_differences()
    assert len(real) == 4 and all(len(d) >= 10 for d in real.values())


@pytest.mark.parametrize("looks", [(5, 10, 15, 20), (10, 20, 30, 40)])
@pytest.mark.parametrize("spending", ["obf", "pocock"])
def test_the_group_design_covers_jointly(looks, spending):
    design = GroupDesign(looks, spending)
    low = {name: simulate(design, draw, MARGIN, mu).coverage for name, draw, mu in cases(1)}
    assert min(low.values()) >= FLOOR, low


def test_the_default_design_covers_on_the_real_differences_resampled():
    """Measured on the 60 runs (10 seeds a pair), the default outcome (last4): OBF 10..40 holds 0.945-0.952 on
    each pair. The final evaluation's differences do not all reach it (0.917 on sparq at 5 %, whose final
    evaluations take few values): one more reason the default outcome is the mean of the last four."""
    design = GroupDesign((10, 20, 30, 40))
    low = {name: simulate(design, draw, MARGIN, mu).coverage for name, draw, mu in real_cases(1)}
    assert min(low.values()) >= FLOOR, low


def test_the_group_design_covers_where_the_normal_model_is_stretched():
    """Borderline, measured: 0.948 / 0.944 / 0.947 on three simulation seeds (the previous release read 0.942 off
    one stream drawn beside the real pairs and kept it as a strict xfail): within Monte Carlo error of 0.945."""
    _name, draw, mu = skewed_case(1)
    assert simulate(GroupDesign((10, 20, 30, 40)), draw, MARGIN, mu).coverage >= FLOOR


def test_the_fixed_t_interval_covers_from_3_to_20_seeds():
    worst = {}
    for name, draw, mu in cases(2):
        for n in range(3, 21):
            x = draw[:, :n]
            m, half = x.mean(axis=1), student_t.isf(0.025, n - 1) * x.std(axis=1, ddof=1) / math.sqrt(n)
            worst[(name, n)] = float(((m - half <= mu) & (mu <= m + half)).mean())
    bad = {k: v for k, v in worst.items() if v < FLOOR}
    assert not bad, bad
    assert t_interval([0.1, 0.2, 0.3]) == pytest.approx((0.2, 0.2 - 0.24841, 0.2 + 0.24841), abs=1e-4)
    assert math.isnan(t_interval([0.5])[1])


def test_the_group_design_decides_about_as_often_as_a_fixed_one_with_fewer_seeds():
    rng = np.random.default_rng(3)
    draw = rng.normal(0.168, 0.127, (STUDIES, 40))
    group = simulate(GroupDesign((10, 20, 30, 40)), draw, MARGIN, 0.168)
    fixed = fixed_operating(40, draw, MARGIN, 0.168)
    assert group.decided >= fixed.decided - 0.03 and group.mean_seeds < 0.75 * fixed.mean_seeds


def test_collapses_are_flagged():
    d = [0.10, 0.12, 0.08, 0.11, 0.09, 0.13, -0.70, 0.10]
    assert collapses(d) == [6] and collapses(d[:6]) == [] and collapses([0.1] * 8) == []
