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
    address = "http://127.0.0.1:8123/sparq/"  # a deployment's address (a test value: the project has no host)
    done = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(site)], cwd=ROOT, capture_output=True,
                          text=True, env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin",
                                          "SPARQ_REPLAY_SITE_URL": address}, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f'<link rel="canonical" href="{address}getting-started/"' in (site / "getting-started" / "index.html"
                                                                         ).read_text()  # the site has its site_url
    assert f"<loc>{address}tutorial/</loc>" in (site / "sitemap.xml").read_text()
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


def _figures_hook():
    sys.path.insert(0, str(ROOT / "docs" / "hooks"))
    try:
        import figures as hook
    finally:
        sys.path.pop(0)
    return hook


def test_every_repeated_figure_has_one_source():
    """docs/figures/figures.toml is the one source of each figure the docs repeat: a page marks it
    (``<!--figure:<name>-->text<!--/figure-->``, written from the registry, so GitHub shows the number), every
    marked span says what the registry says, no page carries an unrendered placeholder, and no page (the README
    neither: it links the Results pages) carries a distinctive figure's text (8 characters or more) unmarked."""
    hook = _figures_hook()
    known = hook.figures()
    readme = (ROOT / "README.md").read_text()
    assert [n for n, f in known.items() if len(f["text"]) >= 8 and f["text"] in readme] == []
    used: set[str] = set()
    for page in (ROOT / "docs").rglob("*.md"):
        text = page.read_text()
        assert hook.problems(text, page.name) == []
        used |= {name for name, _ in hook.SPAN.findall(text)}
        unmarked = hook.SPAN.sub("", text)
        literal = [n for n, f in known.items() if len(f["text"]) >= 8 and f["text"] in unmarked]
        assert literal == [], f"{page.relative_to(ROOT)} writes {literal} unmarked: mark it <!--figure:<name>-->"
    assert used == set(known), "a figure nothing uses"


def test_the_figure_check_fails_on_a_planted_contradiction_and_a_raw_placeholder():
    """A page that states a registered figure otherwise than the registry, or carries the raw placeholder that
    GitHub would show, is found (the check above cannot pass vacuously)."""
    hook = _figures_hook()
    name, figure = next(iter(hook.figures().items()))
    good = f"took <!--figure:{name}-->{figure['text']}<!--/figure--> here"
    assert hook.problems(good, "page.md") == []
    planted = good.replace(str(figure["text"]), str(figure["text"]) + "0")
    assert any("the registry" in p for p in hook.problems(planted, "page.md"))
    assert any("placeholder" in p for p in hook.problems(f"took {{{{ figure.{name} }}}} here", "page.md"))
    assert hook.render(planted) == good
