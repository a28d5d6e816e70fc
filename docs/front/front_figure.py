"""The front page's picture: on the quick log, each policy's replay estimate beside its online runs, at 5 and 10 %
budgets (the error map's paper-reward, no_oracle-base points: 6 seeds a side, ``docs/fidelity/error-map.parquet``).

    python docs/front/front_figure.py        # writes docs/front/frontier-replay-online.png
"""

from __future__ import annotations

from pathlib import Path

import altair as alt
import polars as pl

HERE = Path(__file__).parent


def main() -> None:
    points = pl.read_parquet(HERE.parent / "fidelity" / "error-map.parquet").filter(
        pl.col("reward").str.starts_with("paper") & (pl.col("base") == "no_oracle"))
    long = pl.concat([
        points.select("policy", "budget_pct", "error", "error_low", "error_high", "seeds",
                      pl.col("replay").alias("success"), pl.lit("replay estimate").alias("source")),
        points.select("policy", "budget_pct", "error", "error_low", "error_high", "seeds",
                      pl.col("online").alias("success"), pl.lit("online runs").alias("source")),
    ]).with_columns((pl.col("budget_pct").cast(pl.Int64).cast(pl.Utf8) + " % budget").alias("budget"))
    x = alt.X("policy:N", title=None, sort=["random", "always", "sparq"])
    y = alt.Y("success:Q", title="held-out success (mean of 6 seeds)", scale=alt.Scale(domain=[0.6, 1.0]))
    wide = points.with_columns((pl.col("budget_pct").cast(pl.Int64).cast(pl.Utf8) + " % budget").alias("budget"))
    rule = alt.Chart(wide).mark_rule(color="#999", strokeWidth=2).encode(
        x=x, y=alt.Y("online:Q", scale=alt.Scale(domain=[0.6, 1.0])), y2="replay:Q")
    sources = alt.Scale(domain=["replay estimate", "online runs"], range=["#e45756", "#4c78a8"])
    dots = alt.Chart(long).mark_point(size=140, filled=True).encode(
        x=x, y=y, color=alt.Color("source:N", title=None, scale=sources),
        shape=alt.Shape("source:N", title=None, scale=alt.Scale(domain=sources.domain, range=["square", "circle"])),
        tooltip=["policy", "budget_pct", "source", alt.Tooltip("success:Q", format=".3f"),
                 alt.Tooltip("error:Q", title="replay − online", format="+.3f"),
                 alt.Tooltip("error_low:Q", format="+.3f"), alt.Tooltip("error_high:Q", format="+.3f"), "seeds"])
    panels = [alt.layer(rule.transform_filter(alt.datum.budget == b), dots.transform_filter(alt.datum.budget == b))
              .properties(width=230, height=260, title=b) for b in ("5 % budget", "10 % budget")]
    chart = alt.hconcat(*panels).properties(
        title=alt.TitleParams("The quick log: the replay's estimate beside the same policy run online",
                              subtitle=["Online runs are the truth; here the replay is optimistic by +0.06 to +0.20, "
                                        "and across rewards and base logs",
                                        "its error runs from −0.36 to +0.20 (docs/fidelity.md): larger than the "
                                        "differences between policies."]))
    chart.save(str(HERE / "frontier-replay-online.png"), format="png", scale_factor=2)


if __name__ == "__main__":
    main()
