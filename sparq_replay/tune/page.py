"""The study's report: replay score against online score per candidate (with intervals), and the search's trace
(each candidate's replay score in the order Optuna proposed it, with the best so far); offline HTML, PNG, SVG."""

from __future__ import annotations

from pathlib import Path

import altair as alt
import polars as pl

from sparq_replay.report.charts import save_chart
from sparq_replay.tune.measure import StudyOutcome


def tune_chart(outcome: StudyOutcome) -> alt.VConcatChart:
    """The two panels of ``tune.html`` from a study's outcome (``measure.write_tables``)."""
    rows, rho = outcome.rows, outcome.rho
    keep = ("candidate", "label", "settings", "replay", "replay_low", "replay_high", "online", "online_low",
            "online_high", "pruned_at")
    df = pl.DataFrame([{k: r.get(k) for k in keep} for r in rows], infer_schema_length=None)
    title = (f"replay against online, {rho.n} candidates: Spearman rho {rho.mean:+.2f} [{rho.low:+.2f}, "
             f"{rho.high:+.2f}]" if rho.mean == rho.mean else "replay against online (too few candidates online for rho)")
    both = df.filter(pl.col("online").is_not_null() & pl.col("online").is_not_nan()
                     & pl.col("replay").is_not_null() & pl.col("replay").is_not_nan())
    base = alt.Chart(both).encode(
        x=alt.X("replay:Q", title="replay score (held-out success; an estimate of a replay)",
                scale=alt.Scale(zero=False)),
        y=alt.Y("online:Q", title="online score (held-out success, mean over seeds)", scale=alt.Scale(zero=False)))
    tooltip = ["label", "settings", "replay", "online", "pruned_at"]
    points = base.mark_point(filled=True, size=70).encode(color=alt.Color("label:N", title="candidate"),
                                                          tooltip=tooltip)
    xbars = base.mark_rule(opacity=0.4).encode(x="replay_low:Q", x2="replay_high:Q")
    ybars = base.mark_rule(opacity=0.4).encode(y="online_low:Q", y2="online_high:Q")
    scatter = (xbars + ybars + points).properties(title=title, width=520, height=320)
    trace_df = df.filter(pl.col("candidate") >= 0).sort("candidate").with_columns(
        pl.col("replay").fill_nan(None).cum_max().alias("best so far"))
    trace_base = alt.Chart(trace_df).encode(x=alt.X("candidate:Q", title="candidate (order proposed)"))
    trace = (trace_base.mark_point().encode(y=alt.Y("replay:Q", title="replay score", scale=alt.Scale(zero=False)),
                                            tooltip=tooltip)
             + trace_base.mark_line(interpolate="step-after").encode(y="best so far:Q")).properties(
        title="the search: each candidate's replay score, and the best so far", width=520, height=200)
    return alt.vconcat(scatter, trace)


def write_page(folder: Path, outcome: StudyOutcome) -> list[Path]:
    return save_chart(tune_chart(outcome), Path(folder) / "tune")
