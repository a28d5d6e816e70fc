"""MkDocs hook: the docstrings' Sphinx roles (``:class:`~a.b.C```), which mkdocstrings leaves as literal text, become
links to the object where the page documents it, else plain code (``C``). One pass over each rendered page."""

from __future__ import annotations

import re
from typing import Any

ROLE = re.compile(r":(?:class|func|meth|data|mod|attr|exc|obj):<code>~?([\w.]+)</code>")


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    ids = set(re.findall(r'id="([\w.]+)"', html))

    def link(match: re.Match[str]) -> str:
        target = match.group(1)
        name = target.rsplit(".", 1)[-1]
        found = target if target in ids else next((i for i in sorted(ids) if i.endswith("." + name)), None)
        return f'<a href="#{found}"><code>{name}</code></a>' if found else f"<code>{name}</code>"

    return ROLE.sub(link, html)
