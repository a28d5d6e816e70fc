"""MkDocs hook: ``{{ figure.<name> }}`` in a page becomes that figure's text from docs/figures/figures.toml, the
one source of every figure the docs repeat. An unknown name fails the build (the site builds ``--strict``)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

FIGURES = Path(__file__).resolve().parents[1] / "figures" / "figures.toml"
PLACEHOLDER = re.compile(r"\{\{\s*figure\.([a-z0-9_]+)\s*\}\}")


def figures() -> dict[str, dict[str, Any]]:
    return tomllib.loads(FIGURES.read_text())


def fill(markdown: str, where: str) -> str:
    known = figures()

    def one(match: re.Match[str]) -> str:
        name = match[1]
        if name not in known:
            raise ValueError(f"{where}: no figure {name!r} in {FIGURES.name}")
        return str(known[name]["text"])

    return PLACEHOLDER.sub(one, markdown)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    return fill(markdown, page.file.src_uri)
