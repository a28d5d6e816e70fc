"""The figures the docs repeat, one source each (docs/figures/figures.toml), written into the pages themselves so
that GitHub, which shows a page raw, shows the number too: a page marks a figure as
``<!--figure:<name>-->text<!--/figure-->``. ``python docs/hooks/figures.py`` writes every marked span's text from
the registry; as an MkDocs hook it fails the build on a span that differs from the registry or names no figure
(the site builds ``--strict``), and ``tests/test_docs_site.py`` fails on the same."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
FIGURES = DOCS / "figures" / "figures.toml"
SPAN = re.compile(r"<!--figure:([a-z0-9_]+)-->(.*?)<!--/figure-->", re.DOTALL)
PLACEHOLDER = re.compile(r"\{\{\s*figure\.([a-z0-9_]+)\s*\}\}")
"""The old spelling, which GitHub shows raw: no page may carry it."""


def figures() -> dict[str, dict[str, Any]]:
    return tomllib.loads(FIGURES.read_text())


def problems(markdown: str, where: str) -> list[str]:
    """Each marked span that names no figure or differs from the registry, and each old placeholder."""
    known = figures()
    out = [f"{where}: a {{{{ figure.{n} }}}} placeholder (GitHub shows it raw): mark the span instead"
           for n in PLACEHOLDER.findall(markdown)]
    for name, text in SPAN.findall(markdown):
        if name not in known:
            out.append(f"{where}: no figure {name!r} in {FIGURES.name}")
        elif text != str(known[name]["text"]):
            out.append(f"{where}: figure {name!r} says {text!r}, the registry {known[name]['text']!r}")
    return out


def render(markdown: str) -> str:
    """Every marked span's text from the registry."""
    known = figures()
    return SPAN.sub(lambda m: f"<!--figure:{m[1]}-->{known[m[1]]['text']}<!--/figure-->" if m[1] in known else m[0],
                    markdown)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    if found := problems(markdown, page.file.src_uri):
        raise ValueError("; ".join(found))
    return markdown


if __name__ == "__main__":
    for page in sorted(DOCS.rglob("*.md")):
        text = page.read_text()
        text = PLACEHOLDER.sub(lambda m: f"<!--figure:{m[1]}-->{figures()[m[1]]['text']}<!--/figure-->", text)
        if (new := render(text)) != page.read_text():
            page.write_text(new)
            sys.stdout.write(f"rendered {page.relative_to(DOCS.parent)}\n")
