"""The documentation site builds with ``mkdocs build --strict``: a broken link, a missing picture or a page
outside the nav fails it, and the API reference renders the public surface from the docstrings."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_site_builds_strict_with_the_api_reference(tmp_path):
    mkdocs = Path(sys.executable).with_name("mkdocs")
    site = tmp_path / "site"
    done = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(site)], cwd=ROOT, capture_output=True,
                          text=True, env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"}, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    api = (site / "api" / "index.html").read_text()
    import re

    import sparq_replay

    for name in sparq_replay.__all__:  # every public name, under the name a user imports
        assert name in api, name
    assert not re.search(r":(class|func|meth|data|mod|attr|exc):<code>", api), "a Sphinx role left as literal text"
    assert re.search(r'<span class="nf">decide</span><span class="p">\(</span><span class="n">ctx</span>'
                     r'<span class="p">:</span> <span class="n">StepContext', api), "signatures show their types"
    assert (site / "getting-started" / "index.html").exists() and (site / "architecture" / "index.html").exists()
    assert "0.3.0" in (site / "changelog" / "index.html").read_text()  # the site shows CHANGELOG.md


def test_every_docs_page_is_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = [p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")]
    assert pages and all(p in nav for p in pages), [p for p in pages if p not in nav]


def test_the_citation_and_the_licence_say_what_the_package_says():
    import tomllib

    import yaml

    import sparq_replay

    root = Path(__file__).resolve().parents[1]
    cff = yaml.safe_load((root / "CITATION.cff").read_text())
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    assert cff["cff-version"] == "1.2.0" and cff["message"] and cff["authors"]
    assert str(cff["version"]) == project["version"] == sparq_replay.__version__
    assert cff["license"] == project["license"]["text"] == "MIT"
    assert "Selective Progress-Aware Querying" in cff["preferred-citation"]["title"]
    assert (root / "LICENSE").read_text().startswith("MIT License")


def test_every_repeated_figure_has_one_source():
    """docs/figures/figures.toml is the one source of each figure the docs repeat: pages name it
    (``{{ figure.<name> }}``, filled by the site's hook), the README carries its text verbatim, and no page carries a
    distinctive figure's text (8 characters or more) literally, where it could go stale."""
    sys.path.insert(0, str(ROOT / "docs" / "hooks"))
    try:
        import figures as hook
    finally:
        sys.path.pop(0)
    known = hook.figures()
    readme = (ROOT / "README.md").read_text()
    assert [n for n, f in known.items() if f.get("readme") and f["text"] not in readme] == []
    used: set[str] = set()
    for page in (ROOT / "docs").rglob("*.md"):
        text = page.read_text()
        used |= set(hook.PLACEHOLDER.findall(text))
        hook.fill(text, page.name)  # an unknown name raises
        literal = [n for n, f in known.items() if len(f["text"]) >= 8 and f["text"] in text]
        assert literal == [], f"{page.relative_to(ROOT)} writes {literal} literally: use {{{{ figure.<name> }}}}"
    assert used | {n for n, f in known.items() if f.get("readme")} == set(known), "a figure nothing uses"
