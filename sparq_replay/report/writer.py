"""A report of findings, below both ``explain`` and ``validate``: each finding one sentence with its number and
interval, a chart and the chart's data, written as HTML that opens offline (charts as inline SVG, no script
needed), as Markdown (PNG beside it), and every figure as a Vega-Lite JSON spec with its data inlined."""

from __future__ import annotations

import html
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import altair as alt
import vl_convert as vlc

from sparq_replay.log.atomic import atomic_path, write_json, write_text


@dataclass(frozen=True)
class Finding:
    """One measured statement."""

    key: str
    title: str
    sentence: str
    chart: alt.TopLevelMixin | None = None
    numbers: dict[str, Any] = field(default_factory=dict)


def write_report(findings: list[Finding], folder: Path, title: str, preamble: str) -> dict[str, Path]:
    """Write report.html, report.md, findings.json and figures/<key>.{json,svg,png}; returns the main paths."""
    figures = folder / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    parts_html, parts_md = [], [f"# {title}\n", preamble + "\n"]
    for f in findings:
        svg = ""
        if f.chart is not None:
            spec = f.chart.to_dict()
            write_text(figures / f"{f.key}.json", json.dumps(spec, indent=1, default=str))
            svg = vlc.vegalite_to_svg(spec)
            write_text(figures / f"{f.key}.svg", svg)
            png = vlc.vegalite_to_png(spec, scale=2)
            with atomic_path(figures / f"{f.key}.png") as tmp:
                tmp.write_bytes(png)
        parts_html.append(f'<section id="{f.key}"><h2>{html.escape(f.title)}</h2>'
                          f'<p class="finding">{html.escape(f.sentence)}</p><div class="chart">{svg}</div></section>')
        parts_md.append(f"## {f.title}\n\n{f.sentence}\n" + (f"\n![{f.key}](figures/{f.key}.png)\n" if svg else ""))
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto;line-height:1.4}}
.finding{{font-size:1.05em;background:#f4f6f8;padding:.6em .8em;border-left:4px solid #4c78a8}}
.chart svg{{max-width:100%;height:auto}}</style></head>
<body><h1>{html.escape(title)}</h1><p>{html.escape(preamble)}</p>
{''.join(parts_html)}
</body></html>
"""
    paths = {"html": folder / "report.html", "md": folder / "report.md", "json": folder / "findings.json"}
    write_text(paths["html"], page)
    write_text(paths["md"], "\n".join(parts_md))
    write_json(paths["json"], [{"key": f.key, "title": f.title, "sentence": f.sentence, "numbers": f.numbers}
                               for f in findings])
    return paths
