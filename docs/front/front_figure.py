"""The front page's picture: on the quick log, each policy's estimate by the chain replay (the default) and by the
logged replay, beside the same policy run online on the log's cubes (final held-out success, paired by seed).

    python docs/front/front_figure.py                                   # the error map's points (6 seeds a side)
    python docs/front/front_figure.py --validation results/validate20-quick --logged-map   # a validation's points

By default it reads the error map's paper-reward, no_oracle-base points (``docs/chain/error-map-chain.parquet``
and ``error-map-logged.parquet``); with ``--validation`` the chain's (and the logged replay's, where the
validation has it) points of that validation's ``summary.parquet``; ``--logged-map`` adds the error map's logged
points where the validation has none. The subtitle's numbers are computed from the points drawn. Writes
``docs/front/frontier-replay-online.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import altair as alt
import polars as pl

HERE = Path(__file__).parent
NAMES = {"chain": "chain replay (default)", "logged": "logged replay"}


def map_points(mode: str) -> pl.DataFrame:
    return (pl.read_parquet(HERE.parent / "chain" / f"error-map-{mode}.parquet")
            .filter(pl.col("reward").str.starts_with("paper") & (pl.col("base") == "no_oracle"))
            .select("policy", "budget_pct", "online", "replay", "error", "seeds").with_columns(mode=pl.lit(mode)))


def validation_points(folder: Path) -> pl.DataFrame:
    return (pl.read_parquet(folder / "summary.parquet")
            .filter((pl.col("outcome") == "final") & (pl.col("cubes") == "log"))
            .select("policy", "budget_pct", "online", pl.col("replay_mean").alias("replay"),
                    pl.col("diff").alias("error"), pl.col("paired_seeds").alias("seeds"),
                    pl.col("replay").cast(pl.Utf8).alias("mode")))


def figure(points: pl.DataFrame, where: str) -> alt.HConcatChart:
    points = points.with_columns((pl.col("budget_pct").cast(pl.Int64).cast(pl.Utf8) + " % budget").alias("budget"))
    online = points.group_by("policy", "budget", "mode").agg(pl.col("online").first(), pl.col("seeds").first())
    online = online.filter(pl.col("mode") == online["mode"].min()).select(
        "policy", "budget", pl.col("online").alias("success"), "seeds", pl.lit("online runs").alias("source"))
    replays = points.select("policy", "budget", pl.col("replay").alias("success"), "seeds",
                            pl.col("mode").replace_strict(NAMES).alias("source"))
    long = pl.concat([replays, online])
    sources = alt.Scale(domain=[NAMES["chain"], NAMES["logged"], "online runs"], range=["#54a24b", "#e45756", "#4c78a8"])
    shapes = alt.Scale(domain=sources.domain, range=["square", "triangle-up", "circle"])
    x = alt.X("policy:N", title=None, sort=["random", "always", "sparq"])
    y = alt.Y("success:Q", title="held-out success (final, mean over seeds)", scale=alt.Scale(zero=False))
    dots = alt.Chart(long).mark_point(size=150, filled=True, opacity=0.9).encode(
        x=x, y=y, color=alt.Color("source:N", title=None, scale=sources),
        shape=alt.Shape("source:N", title=None, scale=shapes),
        tooltip=["policy", "budget", "source", alt.Tooltip("success:Q", format=".3f"), "seeds"])
    budgets = sorted(points["budget"].unique().to_list(), key=lambda b: float(b.split()[0]))
    panels = [dots.transform_filter(alt.datum.budget == b).properties(width=200, height=260, title=b) for b in budgets]
    err = points.group_by("mode").agg(pl.col("error").abs().mean().alias("mae"), pl.col("error").abs().max().alias("worst"),
                                      pl.col("seeds").min().alias("seeds"), pl.len().alias("n"))
    said = {r["mode"]: r for r in err.to_dicts()}
    lines = [f"{NAMES[m]}: mean |error| {said[m]['mae']:.3f}, worst {said[m]['worst']:.3f} over {said[m]['n']} points "
             f"({said[m]['seeds']}+ seeds a point)" for m in ("chain", "logged") if m in said]
    return alt.hconcat(*panels).resolve_scale(y="shared").properties(title=alt.TitleParams(
        "The quick log: each replay's estimate beside the same policy run online", subtitle=[*lines, where]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation", type=Path)
    parser.add_argument("--logged-map", action="store_true")
    args = parser.parse_args()
    if args.validation is None:
        points = pl.concat([map_points("chain"), map_points("logged")])
        where = "The error map's points on the quick log (docs/results/chain.md); replay numbers are estimates."
    else:
        points = validation_points(args.validation)
        if args.logged_map and "logged" not in points["mode"].to_list():
            points = pl.concat([points, map_points("logged")])
        where = "A validation of the quick log (docs/results/chain.md); replay numbers are estimates."
    figure(points, where).save(str(HERE / "frontier-replay-online.png"), format="png", scale_factor=2)


if __name__ == "__main__":
    main()
