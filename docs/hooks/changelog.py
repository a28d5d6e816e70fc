"""MkDocs hook: the site's changelog page is the repository's CHANGELOG.md (one source), its links made relative
to docs/ (the file links docs pages as ``docs/x.md``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def on_page_read_source(page: Any, config: Any) -> str | None:
    if page.file.src_uri != "changelog.md":
        return None
    return (ROOT / "CHANGELOG.md").read_text().replace("](docs/", "](")
