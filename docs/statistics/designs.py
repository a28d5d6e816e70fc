"""The designs × cases table of docs/statistics.md and docs/online-frontier.md: for each design, the share of
simulated studies decided, the mean seeds a pair spends, and the joint coverage of its intervals, on normal
differences with the three observed cases, skewed-Beta pairs, and the quick log's own online differences
resampled (``tests/data/quick-online-outcomes.parquet``).

    python docs/statistics/designs.py            # writes docs/statistics/designs.json and prints Markdown
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sparq_replay.stats.group_sequential import GroupDesign, Operating, decided, fixed_operating, simulate  # noqa: E402
from sparq_replay.stats.intervals import MARGIN  # noqa: E402
from sparq_replay.stats.sequential import batch_bounds  # noqa: E402
from tests.test_group_sequential import _beta, real_differences  # noqa: E402

STUDIES = 20_000
ANYTIME_STUDIES = 1_000  # the betting sequence is costly per study; its Monte Carlo error is larger


def anytime(draw: np.ndarray, first: int, step: int, most: int, true_mean: float) -> Operating:
    """The anytime design's rounds (first, first + step, ... up to most) on the same studies."""
    x = np.clip(draw[:, :most], -1, 1)
    low, high = batch_bounds(x, lo=-1.0, hi=1.0)
    looks = np.array(sorted({*range(first, most, step), most}))
    dec = decided(low[:, looks - 1], high[:, looks - 1], MARGIN)
    stop = np.where(dec.any(axis=1), dec.argmax(axis=1), len(looks) - 1)
    covered = np.all((low <= true_mean) & (true_mean <= high), axis=1)
    return Operating(float(dec.any(axis=1).mean()), float(looks[stop].mean()), float(covered.mean()), len(draw))


def cases(rng: np.random.Generator) -> list[tuple[str, np.ndarray, float]]:
    out = [(f"normal {m:+.3f}, sd {s:.3f}", rng.normal(m, s, (STUDIES, 40)), m)
           for m, s in [(0.168, 0.127), (0.116, 0.214), (-0.025, 0.174)]]
    hi, lo = (0.907, 0.07), (0.739, 0.11)
    out.append(("skewed-Beta 0.907 − 0.739", _beta(rng, *hi, (STUDIES, 40)) - _beta(rng, *lo, (STUDIES, 40)),
                hi[0] - lo[0]))
    for name, d in sorted(real_differences().items()):
        out.append((f"real {name} resampled ({len(d)} seeds, mean {d.mean():+.3f}, sd {d.std(ddof=1):.3f})",
                    rng.choice(d, (STUDIES, 40)), float(d.mean())))
    return out


def fixed_n_coverage(rng: np.random.Generator, studies: int = 2000, resamples: int = 1000) -> list[dict]:
    """Coverage of the fixed-n t interval and of the percentile bootstrap (as ``mean_ci``) at n = 3, 5, 10, 20."""
    from scipy.stats import t as student_t

    out = []
    for name, draw, mean in cases(rng):
        for n in (3, 5, 10, 20):
            x = draw[:studies, :n]
            m, s = x.mean(axis=1), x.std(axis=1, ddof=1)
            half = student_t.isf(0.025, n - 1) * s / np.sqrt(n)
            t_cov = float(((m - half <= mean) & (mean <= m + half)).mean())
            idx = rng.integers(0, n, (studies, resamples, n))
            boot = np.take_along_axis(x[:, None, :].repeat(resamples, axis=1), idx, axis=2).mean(axis=2)
            lo, hi = np.quantile(boot, 0.025, axis=1), np.quantile(boot, 0.975, axis=1)
            out.append({"case": name, "n": n, "t": t_cov, "bootstrap": float(((lo <= mean) & (mean <= hi)).mean()),
                        "studies": studies})
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    designs = {"fixed 20": lambda d, m: fixed_operating(20, d, MARGIN, m),
               "fixed 40": lambda d, m: fixed_operating(40, d, MARGIN, m),
               "group OBF 5,10,15,20": lambda d, m: simulate(GroupDesign((5, 10, 15, 20)), d, MARGIN, m),
               "group OBF 10,20,30,40": lambda d, m: simulate(GroupDesign((10, 20, 30, 40)), d, MARGIN, m),
               "group Pocock 10,20,30,40": lambda d, m: simulate(GroupDesign((10, 20, 30, 40), "pocock"), d, MARGIN, m),
               "anytime 3+2 to 40": lambda d, m: anytime(d[:ANYTIME_STUDIES], 3, 2, 40, m)}
    rows = []
    for name, draw, mean in cases(rng):
        for design, run in designs.items():
            op = run(draw, mean)
            rows.append({"case": name, "design": design, "decided": op.decided, "mean_seeds": op.mean_seeds,
                         "coverage": op.coverage, "studies": op.studies})
    fixed_n = fixed_n_coverage(np.random.default_rng(1))
    (Path(__file__).parent / "designs.json").write_text(json.dumps({"designs": rows, "fixed_n": fixed_n}, indent=1))
    print("| case | design | decided | mean seeds | joint coverage | studies |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['design']} | {100 * r['decided']:.0f} % | {r['mean_seeds']:.1f} | "
              f"{r['coverage']:.3f} | {r['studies']:,} |")
    print("\n| case | n | t interval | percentile bootstrap | studies |\n|---|---|---|---|---|")
    for r in fixed_n:
        print(f"| {r['case']} | {r['n']} | {r['t']:.3f} | {r['bootstrap']:.3f} | {r['studies']:,} |")


if __name__ == "__main__":
    main()
