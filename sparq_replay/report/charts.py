"""altair charts, saved so they open offline: HTML with the Vega JavaScript inlined (vl-convert), PNG, SVG."""

from __future__ import annotations

from pathlib import Path

import altair as alt
import polars as pl
import pyarrow as pa

from sparq_replay.db import connect
from sparq_replay.errors import InputError
from sparq_replay.report.sources import Source

NOT_ONLINE = "hindsight: non-causal (it knows the whole log), not achievable online"
REPLAY_NOTE = ("replay estimates of online runs, not online runs: sparq-replay validate measures their error "
               "(docs/fidelity.md)")
ONLINE_NOTE = "online runs of the log's config, not replay estimates"


def save_chart(chart: alt.TopLevelMixin, stem: Path) -> list[Path]:
    """Write ``stem``.html (self-contained, no CDN), .png and .svg; returns the paths."""
    paths = [stem.with_suffix(".html"), stem.with_suffix(".png"), stem.with_suffix(".svg")]
    chart.save(str(paths[0]), format="html", inline=True)
    chart.save(str(paths[1]), format="png", scale_factor=2)
    chart.save(str(paths[2]), format="svg")
    return paths


def frontier_chart(summary: pa.Table, source: Source = Source.REPLAY) -> alt.LayerChart:
    """Held-out success against queries spent, per policy, with 95 % CI bands and the Pareto front marked.
    ``source``: 'replay' (a frontier's cells), 'online' (a sequential online frontier's runs: anytime-valid bands)
    or 'online-fixed' (a fixed design's runs)."""
    source = Source(source)
    online = source.online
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
                 "budget_pct_steps", "seeds",
                 *[c for c in ("replay", "action_gap", "boundary_share", "unsure_share")  # those with a value
                   if c in df.columns and df[c].dtype != pl.Null and df[c].is_not_null().any()]],
    )
    front = alt.Chart(df.filter(pl.col("pareto"))).mark_point(shape="diamond", size=220, filled=False,
                                                               color="black", strokeWidth=2).encode(
        x=x, y="success_rate:Q", tooltip=["policy", "budget_pct", "success_rate"])
    layers = [lines, band, front]
    if "validated_bias" in df.columns and df["validated_bias"].is_not_null().any():
        corrected = df.filter(pl.col("validated_bias").is_not_null()).with_columns(
            (pl.col("success_rate") - pl.col("validated_bias")).alias("corrected"))
        layers.append(alt.Chart(corrected).mark_point(shape="triangle-down", size=90, filled=True, opacity=0.8).encode(
            x=x, y="corrected:Q", color=alt.Color("label:N"),
            tooltip=["policy", "budget_pct", "success_rate", "validated_bias", "validated_bias_ci_low",
                     "validated_bias_ci_high", "validated_seeds", "validated_verdict"]))
    return alt.layer(*layers).properties(
        width=560, height=340,
        title=alt.TitleParams(f"Success vs. budget {'online' if online else 'in the replay'} "
                              f"({source.success_interval}; diamonds: Pareto front)",
                              subtitle=[ONLINE_NOTE if online else _replay_subtitle(df),
                                        *([] if online else [NOT_ONLINE + " (dashed)"])] + (
                                  ["triangles: minus the replay bias validate measured against online runs"]
                                  if len(layers) > 3 else [])),
    )


def _replay_subtitle(df: pl.DataFrame) -> str:
    """Which replay made a replayed front, and where its measured error is."""
    from sparq_replay.report.notes import replay_sentence

    modes = df["replay"].drop_nulls().unique().to_list() if "replay" in df.columns else []
    return replay_sentence(modes[0]) if len(modes) == 1 else REPLAY_NOTE


def _success_band(rows: pl.DataFrame, *keys: str) -> pl.DataFrame:
    """Per group: mean held-out success over seeds, its min and max (the band) and the number of seeds."""
    return rows.group_by(*keys).agg(
        pl.col("success_rate").mean().alias("success"), pl.col("success_rate").min().alias("lo"),
        pl.col("success_rate").max().alias("hi"), pl.len().alias("seeds"))


def learning_curves_chart(evals: pl.DataFrame) -> alt.LayerChart:
    """Figure 2a: held-out success against timesteps per policy (mean over seeds, band = min..max)."""
    agg = _success_band(evals, "policy", "step").sort("policy", "step")
    base = alt.Chart(agg).encode(x=alt.X("step:Q", title="timesteps"), color=alt.Color("policy:N"))
    band = base.mark_area(opacity=0.18).encode(y="lo:Q", y2="hi:Q")
    line = base.mark_line(point=True).encode(
        y=alt.Y("success:Q", title="held-out success", scale=alt.Scale(domain=[0, 1])),
        tooltip=["policy", "step", "success", "lo", "hi", "seeds"])
    return alt.layer(line, band).properties(width=460, height=300, title=alt.TitleParams(
        "(a) Learning curves", subtitle="mean over seeds; band: min to max over seeds"))


def query_usage_chart(episodes: pl.DataFrame, bins: int = 25) -> alt.LayerChart:
    """Figure 2b: queries per episode against timesteps per policy (mean over seeds, band = min..max)."""
    width = max(1, int(episodes["start_step"].max() or 0) // bins + 1)
    per_run = (episodes.with_columns((pl.col("start_step") // width * width).alias("step"))
               .group_by("policy", "run_id", "step").agg(pl.col("queries").mean().alias("q")))
    agg = per_run.group_by("policy", "step").agg(
        pl.col("q").mean().alias("queries"), pl.col("q").min().alias("lo"), pl.col("q").max().alias("hi")
    ).sort("policy", "step")
    base = alt.Chart(agg).encode(x=alt.X("step:Q", title="timesteps"), color=alt.Color("policy:N"))
    band = base.mark_area(opacity=0.18).encode(y="lo:Q", y2="hi:Q")
    line = base.mark_line(point=True).encode(y=alt.Y("queries:Q", title="queries per episode"),
                                             tooltip=["policy", "step", "queries", "lo", "hi"])
    return alt.layer(line, band).properties(width=460, height=300, title=alt.TitleParams(
        "(b) Queries per episode", subtitle=f"episodes binned by start step ({width} steps); band over seeds"))


def replay_beside_online_chart(evals: pl.DataFrame, curves: pl.DataFrame) -> alt.FacetChart:
    """Figure 2a with a frontier's replay beside it: per policy, the online runs' held-out success (solid) and the
    replay cells' at each budget (dashed), each a mean over its seeds with a min..max band."""
    online = _success_band(evals, "policy", "step").with_columns(pl.lit("online").alias("source"))
    replay = _success_band(curves.filter(pl.col("policy").is_in(online["policy"].unique().implode())),
                           "policy", "budget_pct", "step").with_columns(
        pl.format("replay {}%", pl.col("budget_pct").round(2)).alias("source")).drop("budget_pct")
    both = pl.concat([online.select(replay.columns), replay]).sort("policy", "source", "step")
    base = alt.Chart(both).encode(x=alt.X("step:Q", title="timesteps"), color=alt.Color("source:N", title=None))
    band = base.mark_area(opacity=0.12).encode(y="lo:Q", y2="hi:Q")
    line = base.mark_line(point=True).encode(
        y=alt.Y("success:Q", title="held-out success", scale=alt.Scale(domain=[0, 1])),
        strokeDash=alt.condition(alt.datum.source == "online", alt.value([1, 0]), alt.value([5, 3])),
        tooltip=["policy", "source", "step", "success", "lo", "hi", "seeds"])
    return alt.layer(line, band, data=both).properties(width=260, height=200).facet(
        facet=alt.Facet("policy:N", title=None), columns=2).properties(title=alt.TitleParams(
        "Online runs beside the replay of one log", subtitle="mean over seeds; band: min to max over seeds"))


def write_paper_figures(runs: Path, out: Path, frontier: Path | None = None,
                        run_ids: tuple[str, ...] | None = None) -> list[Path]:
    """Figures 2a and 2b from the complete online runs under ``runs`` (only ``run_ids`` if given: one cohort),
    saved under ``out``; with ``frontier`` (a frontier results folder), also ``figure2a-replay``: each policy's
    online curve beside its replay cells'."""
    con = connect(runs)
    complete = "run_id IN (SELECT run_id FROM runs WHERE status = 'complete')"
    if run_ids is not None:
        complete += " AND run_id IN (" + ", ".join("'" + r.replace("'", "''") + "'" for r in run_ids) + ")"
    evals = con.sql(f"SELECT policy, seed, step, success_rate FROM evals WHERE {complete}").pl()
    episodes = con.sql(f"SELECT policy, run_id, start_step, queries FROM episodes WHERE {complete}").pl()
    if evals.height == 0 or episodes.height == 0:
        raise InputError(f"no complete runs with evaluations in {runs}")
    out.mkdir(parents=True, exist_ok=True)
    paths = [*save_chart(learning_curves_chart(evals), out / "figure2a"),
             *save_chart(query_usage_chart(episodes), out / "figure2b")]
    if frontier is not None:
        file = Path(frontier) / "curves.parquet"
        if not file.exists():
            raise InputError(f"{frontier} holds no curves.parquet: not a frontier results folder with its curves")
        curves = pl.read_parquet(file)
        if curves.height == 0:
            raise InputError(f"{file} holds no evaluations yet")
        paths += save_chart(replay_beside_online_chart(evals, curves), out / "figure2a-replay")
    return paths

