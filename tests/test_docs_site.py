"""The docs site: every page of docs/ is reachable, and ``mkdocs build --strict`` passes.

The nav test reads mkdocs.yml with PyYAML alone, so it runs everywhere; the builds need the
``docs`` extra (mkdocs, mkdocs-material, mkdocstrings[python]) and skip, saying so, without it.
CI installs that extra and also runs the strict build from ``tools/dev.py test``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.scripts import load_script

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

_needs_mkdocs = pytest.mark.skipif(
    any(
        importlib.util.find_spec(name) is None
        for name in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")
    ),
    reason="mkdocs, mkdocs-material or mkdocstrings[python] is missing (pip install -e .[docs])",
)
_needs_markdown = pytest.mark.skipif(
    importlib.util.find_spec("markdown") is None,
    reason="Markdown is not installed (pip install -e .[docs])",
)


def _hooks():
    """tools/docs_hooks.py as a module (tools/ is no package)."""
    return load_script("tools/docs_hooks.py")


def _config() -> dict:
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))


def _nav_pages(nav: list) -> list[str]:
    """The .md paths of a MkDocs nav (nested lists of {title: path or list})."""
    pages: list[str] = []
    for item in nav:
        entries = item.values() if isinstance(item, dict) else [item]
        for entry in entries:
            if isinstance(entry, list):
                pages += _nav_pages(entry)
            elif isinstance(entry, str) and entry.endswith(".md"):
                pages.append(entry)
    return pages


def _gitignore_regex(pattern: str) -> re.Pattern[str]:
    """A not_in_nav line (gitignore syntax, as MkDocs reads it) as a regex over docs-relative
    paths. Covers the forms mkdocs.yml uses: a leading ``/`` anchors it at docs/, ``**/`` is
    any number of folders, ``*`` stays within a folder."""
    anchored = pattern.startswith("/")
    body = pattern.lstrip("/")
    out = ""
    i = 0
    while i < len(body):
        if body.startswith("**/", i):
            out += "(?:.*/)?"
            i += 3
        elif body[i] == "*":
            out += "[^/]*"
            i += 1
        else:
            out += re.escape(body[i])
            i += 1
    return re.compile(("" if anchored else "(?:.*/)?") + out + r"\Z")


def _pages() -> set[str]:
    return {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}


def _not_in_nav(config: dict) -> list[re.Pattern[str]]:
    lines = (config.get("not_in_nav") or "").splitlines()
    return [_gitignore_regex(line.strip()) for line in lines if line.strip()]


def test_gitignore_regex_reads_the_patterns_as_mkdocs_does():
    data = _gitignore_regex("/data/**/*.md")
    assert data.match("data/agents/main-job-report.md")
    assert data.match("data/x.md")
    assert not data.match("model.md")
    assert not data.match("sub/data/x.md")  # anchored at docs/
    assert _gitignore_regex("*.md").match("sub/page.md")  # unanchored: any folder


def test_every_docs_page_is_in_the_nav_or_deliberately_left_out():
    config = _config()
    nav = _nav_pages(config["nav"])
    assert len(nav) == len(set(nav)), f"pages listed twice in the nav: {nav}"
    pages = _pages()
    missing = sorted(set(nav) - pages)
    assert not missing, f"the nav lists pages that docs/ does not hold: {missing}"
    left_out = _not_in_nav(config)
    both = sorted(p for p in nav if any(r.match(p) for r in left_out))
    assert not both, f"pages both in the nav and in not_in_nav: {both}"
    orphans = sorted(p for p in pages - set(nav) if not any(r.match(p) for r in left_out))
    assert not orphans, (
        f"docs/ pages neither in mkdocs.yml's nav nor matched by its not_in_nav: {orphans}"
    )
    # the topic pages are all in the nav; not_in_nav holds only the generated data reports
    assert {p for p in pages if "/" not in p} <= set(nav)
    # and the strict build enforces the same rule on its own
    assert config["validation"]["omitted_files"] == "warn"


def _build(config_file: Path, site_dir: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    # NO_MKDOCS_2_WARNING: Material prints an end-of-life banner on every build otherwise
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config_file)]
    return subprocess.run(
        [*cmd, "--site-dir", str(site_dir)],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@_needs_mkdocs
def test_the_site_builds_strictly_with_every_page(tmp_path):
    site = tmp_path / "site"
    result = _build(ROOT / "mkdocs.yml", site, ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "WARNING" not in result.stderr, result.stderr
    for page in _pages():
        built = site / page.removesuffix(".md") / "index.html"
        if page == "index.md":
            built = site / "index.html"
        assert built.is_file(), f"docs/{page} was not built ({built} is missing)"
    # the start page holds the README (pymdownx.snippets) and the figures are served
    start = (site / "index.html").read_text(encoding="utf-8")
    assert "Quick start" in start
    assert (site / "figures" / "env_frame.png").is_file()
    # the API pages hold the docstrings: a heading per object, its arguments in a table
    physics = (site / "api" / "physics" / "index.html").read_text(encoding="utf-8")
    assert 'id="aerobat_gym.physics.simulator.Simulator.reset"' in physics
    assert "(N,) or scalar pitch, rad (default 0)." in physics  # an Args: entry of reset
    agents = (site / "api" / "agents" / "index.html").read_text(encoding="utf-8")
    assert 'id="agents.model_io.load_ppo"' in agents
    assert 'id="agents.stats.NormStats"' in agents
    for page in site.joinpath("api").rglob("index.html"):
        html = page.read_text(encoding="utf-8")
        assert not re.search(r":(?:class|meth|func|mod|data|attr):<code>", html), page


@_needs_markdown
def test_sphinx_roles_in_docstrings_render_as_their_target():
    strip = _hooks().strip_sphinx_roles
    assert strip("see :class:<code>~aerobat_gym.physics.Simulator</code>.") == (
        "see <code>Simulator</code>."
    )
    assert strip(":meth:<code>AerobatParams.replace</code>") == "<code>AerobatParams.replace</code>"
    assert strip("(:mod:<code>.aero</code>)") == "(<code>.aero</code>)"
    # plain code and an unknown role are left alone
    assert strip("<code>:class:</code> and :foo:<code>x</code>") == (
        "<code>:class:</code> and :foo:<code>x</code>"
    )


@_needs_mkdocs
def test_code_links_point_at_the_repository_and_broken_links_fail(tmp_path):
    # a small project with the real hook: a page links to a code file outside docs/, to a
    # folder, to another page, and (in a second page) to a file that does not exist
    hook = ROOT / "tools" / "docs_hooks.py"
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "mod.py").write_text("x = 1\n", encoding="utf-8")
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text(
        "# Home\n\n[mod](../pkg/mod.py#L1), [pkg](../pkg/), [other](other.md) and "
        "`[code span](../pkg/mod.py)`\n",
        encoding="utf-8",
    )
    (docs / "other.md").write_text("# Other\n", encoding="utf-8")
    config = tmp_path / "mkdocs.yml"
    base = (
        "site_name: probe\nrepo_url: https://example.org/owner/repo\n"
        f"hooks:\n  - {hook}\nnav:\n  - index.md\n  - other.md\n"
    )
    config.write_text(base, encoding="utf-8")
    site = tmp_path / "site"
    result = _build(config, site, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    html = (site / "index.html").read_text(encoding="utf-8")
    assert 'href="https://example.org/owner/repo/blob/main/pkg/mod.py#L1"' in html
    assert 'href="https://example.org/owner/repo/tree/main/pkg"' in html
    assert 'href="other/"' in html
    assert "<code>[code span](../pkg/mod.py)</code>" in html  # code is not rewritten

    (docs / "other.md").write_text("# Other\n\n[gone](../pkg/gone.py)\n", encoding="utf-8")
    result = _build(config, tmp_path / "site2", tmp_path)
    assert result.returncode != 0
    assert "../pkg/gone.py" in result.stderr, result.stderr

    config.write_text(
        base.replace("repo_url: https://example.org/owner/repo\n", ""), encoding="utf-8"
    )
    result = _build(config, tmp_path / "site3", tmp_path)
    assert result.returncode != 0
    assert "needs repo_url" in result.stderr, result.stderr
