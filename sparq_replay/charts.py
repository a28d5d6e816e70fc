"""altair charts, saved so they open offline: HTML with the Vega JavaScript inlined (vl-convert), PNG, SVG."""

from __future__ import annotations

from pathlib import Path

import altair as alt
import polars as pl
import pyarrow as pa

NOT_ONLINE = "hindsight: non-causal upper bound, not achievable online"


def save_chart(chart: alt.TopLevelMixin, stem: Path) -> list[Path]:
    """Write ``stem``.html (self-contained, no CDN), .png and .svg; returns the paths."""
    paths = [stem.with_suffix(".html"), stem.with_suffix(".png"), stem.with_suffix(".svg")]
    chart.save(str(paths[0]), format="html", inline=True)
    chart.save(str(paths[1]), format="png", scale_factor=2)
    chart.save(str(paths[2]), format="svg")
    return paths


def frontier_chart(summary: pa.Table) -> alt.LayerChart:
    """Held-out success against queries spent, per policy, with 95 % CI bands and the Pareto front marked."""
    df = pl.from_arrow(summary).with_columns(
        pl.when(pl.col("causal")).then(pl.col("policy")).otherwise(pl.col("policy") + " (not achievable online)")
        .alias("label"))
    x = alt.X("budget_pct_steps:Q", title="queries spent (% of the log's steps)")
    base = alt.Chart(df).encode(x=x, color=alt.Color("label:N", title="policy"))
    band = base.mark_area(opacity=0.15).encode(y="success_rate_ci_low:Q", y2="success_rate_ci_high:Q")
    lines = base.mark_line(point=True).encode(
        y=alt.Y("success_rate:Q", title="held-out success (mean over seeds)", scale=alt.Scale(domain=[0, 1])),
        strokeDash=alt.condition("datum.causal", alt.value([1, 0]), alt.value([5, 4])),
        tooltip=["policy", "budget_pct", "success_rate", "success_rate_ci_low", "success_rate_ci_high",
                 "budget_pct_steps", "seeds"],
    )
    front = alt.Chart(df.filter(pl.col("pareto"))).mark_point(shape="diamond", size=220, filled=False,
                                                               color="black", strokeWidth=2).encode(
        x=x, y="success_rate:Q", tooltip=["policy", "budget_pct", "success_rate"])
    return alt.layer(band, lines, front).properties(
        width=560, height=340,
        title=alt.TitleParams("Success vs. budget (95 % bootstrap CI over seeds; diamonds: Pareto front)",
                              subtitle=[NOT_ONLINE + " (dashed)"]),
    )
