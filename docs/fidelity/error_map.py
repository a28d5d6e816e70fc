"""The error map's table and chart (docs/fidelity.md), from the validations that ``error_map.sh`` wrote.

    python docs/fidelity/error_map.py --data <the DATA folder of error_map.sh> [--out docs/fidelity]

Prints a markdown table (reward, base log, policy, budget: online, replay, replay - online with its interval and
seeds, the mean action gap), the share of points within +-0.05, and Spearman's rank correlation between the
action gap and |replay - online| with its bootstrap interval; writes ``error-map.png`` / ``.svg`` and
``error-map.parquet``. Only finished validations are read; the others are named as missing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import altair as alt
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.report.charts import save_chart
from sparq_replay.stats.intervals import format_interval, format_number
from sparq_replay.validate.trust import BAND, rank_correlation, trust_points

REWARDS = {"quick": "paper's shaping", "quick-sparse-1k": "no shaping (1,000 steps)", "aim-1k": "aim observed (1,000 steps)"}
BASES = {"no_oracle-s0": "no_oracle", "random-s0": "random 10 %", "always-s0": "always 10 %"}


def points(data: Path, replay: str = "logged") -> tuple[list[dict], list[str]]:
    out, missing = [], []
    for name, reward in REWARDS.items():
        for suffix, base in BASES.items():
            folder = data / "results" / f"validate-{name}-{suffix}"
            summary, cells = folder / "summary.parquet", folder / f"replay-{replay}" / "frontier.parquet"
            if not (summary.exists() and cells.exists()):
                missing.append(folder.name)
                continue
            out += trust_points(pq.read_table(summary).to_pylist(), pq.read_table(cells).to_pylist(),
                                {"reward": reward, "base": base}, replay=replay)
    return out, missing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--replay", default="logged", help="the replay mode measured (logged, chain, ...)")
    args = parser.parse_args()
    rows, missing = points(args.data, args.replay)
    if missing:
        print(f"not finished (left out): {', '.join(missing)}")
    if not rows:
        raise SystemExit("no finished validation under " + str(args.data))
    print("| reward | base log | policy @ budget | online | replay | replay - online [95% CI] | seeds | action gap |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        err = format_interval(r["error"], r["error_low"], r["error_high"], signed=True)
        bold = "" if r["close"] else "**"
        print(f"| {r['reward']} | {r['base']} | {r['policy']} @ {r['budget_pct']:g} % | {format_number(r['online'])} "
              f"| {format_number(r['replay'])} | {bold}{err}{bold} | {r['seeds']} | {format_number(r['action_gap'], 3)} |")
    close = sum(r["close"] for r in rows)
    shown = sum(r["shown_close"] for r in rows)
    print(f"\n{close} of {len(rows)} points have |replay - online| <= {BAND:g}; {shown} have their whole interval "
          f"within +-{BAND:g}.")
    corr = rank_correlation([r["action_gap"] for r in rows], [abs(r["error"]) for r in rows])
    print(f"Spearman's rho between the action gap and |replay - online|: {format_number(corr.rho, 2)} "
          f"[{format_number(corr.low, 2)}, {format_number(corr.high, 2)}] over {corr.points} points.")
    for reward in REWARDS.values():
        sub = [r for r in rows if r["reward"] == reward]
        if len(sub) >= 3:
            c = rank_correlation([r["action_gap"] for r in sub], [abs(r["error"]) for r in sub])
            print(f"  {reward}: rho {format_number(c.rho, 2)} [{format_number(c.low, 2)}, {format_number(c.high, 2)}]"
                  f" over {c.points} points")
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "" if args.replay == "logged" else f"-{args.replay}"
    pq.write_table(pa.Table.from_pylist(rows), args.out / f"error-map{suffix}.parquet")
    df = pl.DataFrame(rows).with_columns((pl.col("policy") + " @ " + pl.col("budget_pct").cast(pl.Utf8) + " %")
                                         .alias("cell"))
    base = alt.Chart(df).encode(
        x=alt.X("action_gap:Q", title="mean action gap of the replay cells (its own diagnostic)"),
        color=alt.Color("reward:N"))
    chart = alt.layer(
        base.mark_rule(opacity=0.4).encode(y=alt.Y("error_low:Q", title="replay - online, final held-out success"),
                                           y2="error_high:Q"),
        base.mark_point(size=70, filled=True).encode(
            y="error:Q", shape=alt.Shape("base:N", title="base log"),
            tooltip=["reward", "base", "cell", "online", "replay", "error", "seeds", "action_gap"]),
        alt.Chart(pl.DataFrame({"y": [-BAND, BAND]})).mark_rule(strokeDash=[4, 4], color="gray").encode(y="y:Q"),
    ).properties(width=520, height=320, title=alt.TitleParams(
        "The replay's error against its action gap", subtitle=[
            f"each point: one (reward, base log, policy, budget), 6 seeds a side; dashed: +-{BAND:g}",
            f"Spearman's rho (gap, |error|) = {format_number(corr.rho, 2)} over {corr.points} points"]))
    for p in save_chart(chart, args.out / f"error-map{suffix}"):
        print(f"wrote {p}")


if __name__ == "__main__":
    main()
