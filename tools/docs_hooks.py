"""MkDocs hook: links from a docs page to a code file become links to that file on repo_url.

A page cites code by relative path (``[params](../aerobat_gym/params.py)``), which reads right
on a repository host but is no page of the site. Before MkDocs validates a page's links, this
hook rewrites each ``<a href>`` whose target lies in the repository, outside ``docs_dir``, and
exists on disk, to ``{repo_url}/blob/main/<path>`` (``tree/`` for a folder). Any other link is
left to MkDocs: one that resolves to nothing stays a warning, and ``--strict`` fails on it.

The docstrings that the API pages render (mkdocstrings, Google style) name code with Sphinx
roles (``:class:`~aerobat_gym.physics.Simulator` ``), which Markdown renders as the role's text
followed by inline code. After a page renders, :func:`strip_sphinx_roles` drops the role and,
for a ``~`` target, keeps the last dotted name, as Sphinx shows it.

Configured in mkdocs.yml (``hooks:``); imports nothing beyond MkDocs and Markdown, which the
``docs`` extra installs.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit, urlunsplit
from xml.etree.ElementTree import Element

from markdown import Extension, Markdown
from markdown.treeprocessors import Treeprocessor

#: The branch the rewritten links point at (the one edit_uri names).
BRANCH = "main"

#: A Sphinx role as Markdown renders it: ``:class:`` then the target as inline code.
_SPHINX_ROLE = re.compile(r":(?:attr|class|data|exc|func|meth|mod|obj):<code>(~?)([^<]*)</code>")


def strip_sphinx_roles(html: str) -> str:
    """``html`` with each rendered Sphinx role reduced to its target as inline code
    (``:class:<code>~a.b.C</code>`` becomes ``<code>C</code>``, ``:mod:<code>.aero</code>``
    becomes ``<code>.aero</code>``)."""

    def target(match: re.Match[str]) -> str:
        tilde, name = match.groups()
        return f"<code>{name.rsplit('.', 1)[-1] if tilde else name}</code>"

    return _SPHINX_ROLE.sub(target, html)


class _CodeLinks(Treeprocessor):
    """Rewrites the page's links to repository files outside docs_dir (state set per page)."""

    def __init__(self, md: Markdown | None = None) -> None:
        super().__init__(md)
        self.repo_root: Path | None = None
        self.docs_dir: Path | None = None
        self.repo_url = ""
        self.page_dir: Path | None = None

    def repository_url(self, href: str) -> str | None:
        """The repository URL for ``href`` when it names an existing file or folder of the
        repository outside docs_dir, else None (MkDocs then judges the link)."""
        if self.repo_root is None or self.docs_dir is None or self.page_dir is None:
            return None
        scheme, netloc, path, query, fragment = urlsplit(href)
        if scheme or netloc or not path or path.startswith("/"):
            return None
        target = (self.page_dir / path).resolve()
        if not target.exists() or not target.is_relative_to(self.repo_root):
            return None
        if target.is_relative_to(self.docs_dir):
            return None
        rel = target.relative_to(self.repo_root).as_posix()
        kind = "tree" if target.is_dir() else "blob"
        url = posixpath.join(self.repo_url.rstrip("/"), kind, BRANCH, rel)
        return urlunsplit(("", "", url, query, fragment))

    def run(self, root: Element) -> Element | None:
        for element in root.iter("a"):
            href = element.get("href")
            if href is not None and (url := self.repository_url(href)) is not None:
                element.set("href", url)
        return None


class _CodeLinksExtension(Extension):
    def __init__(self, processor: _CodeLinks) -> None:
        super().__init__()
        self.processor = processor

    def extendMarkdown(self, md: Markdown) -> None:
        # MkDocs's link check ("relpath") has priority 0; a higher priority runs first.
        md.treeprocessors.register(self.processor, "aerobat_code_links", 1)


_PROCESSOR = _CodeLinks()


def on_config(config: Any) -> Any:
    if not config.repo_url:
        raise ValueError("tools/docs_hooks.py needs repo_url in mkdocs.yml; it is empty")
    _PROCESSOR.repo_root = Path(config.config_file_path).resolve().parent
    _PROCESSOR.docs_dir = Path(config.docs_dir).resolve()
    _PROCESSOR.repo_url = config.repo_url
    config.markdown_extensions.append(_CodeLinksExtension(_PROCESSOR))
    return config


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    # Each page renders right after this event, so the processor resolves its links from here.
    _PROCESSOR.page_dir = Path(page.file.abs_src_path).resolve().parent
    return markdown


def on_page_content(html: str, page: Any, **kwargs: Any) -> str:
    return strip_sphinx_roles(html)
