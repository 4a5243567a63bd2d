"""mkdocs hooks (``mkdocs.yml``): the root Markdown files as site pages, their links mapped onto the site.

Every page is written to read on GitHub, with its links relative to its place in the
repository: ``docs/calibration.md`` from the README, ``../CONTRIBUTING.md`` from
``docs/design.md``. The site's ``docs_dir`` is ``docs/``, and the README (the home page),
``REPRODUCTION.md`` and ``CONTRIBUTING.md`` live beside it, so these hooks add the three as
pages and rewrite each link that names a file the site has to that file's place on the
site. A link to anything else is left as written, and ``mkdocs build --strict`` fails on it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent
# repository path -> the page's path on the site (relative to docs/)
ROOT_PAGES = {"README.md": "index.md", "REPRODUCTION.md": "REPRODUCTION.md", "CONTRIBUTING.md": "CONTRIBUTING.md"}
LINK = re.compile(r"(\]\()([^)\s]+)(\))")  # the target of [text](target) and ![alt](target)
URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")  # https:, mailto:, ...


def on_files(files, config):
    for name, uri in ROOT_PAGES.items():
        files.append(File.generated(config, uri, content=(ROOT / name).read_text()))
    return files


def _repo_path(site_path: str) -> str:
    """Where the page at ``site_path`` (relative to docs/) lies in the repository."""
    return next((name for name, uri in ROOT_PAGES.items() if uri == site_path), f"docs/{site_path}")


def _site_path(repo_path: str) -> str | None:
    """Where the repository's file ``repo_path`` lies on the site; ``None``: not on it."""
    if repo_path in ROOT_PAGES:
        return ROOT_PAGES[repo_path]
    return repo_path.removeprefix("docs/") if repo_path.startswith("docs/") else None


def on_page_markdown(markdown, page, config, files):
    page_dir = posixpath.dirname(page.file.src_uri)
    repo_dir = posixpath.dirname(_repo_path(page.file.src_uri))

    def mapped(match: re.Match) -> str:
        target = match.group(2)
        if target.startswith(("#", "/")) or URL.match(target):
            return match.group(0)
        path, hash_, anchor = target.partition("#")
        site = _site_path(posixpath.normpath(posixpath.join(repo_dir, path)))
        if site is None:
            return match.group(0)
        link = posixpath.relpath(site, page_dir or ".") + ("/" if path.endswith("/") else "")
        return f"{match.group(1)}{link}{hash_}{anchor}{match.group(3)}"

    return LINK.sub(mapped, markdown)


# A Sphinx role in a docstring (":class:`~torchrl.envs.EnvBase`") reaches the page as the
# role's name before a code span, because mkdocstrings reads the docstrings as Markdown.
# The docstrings keep their roles (TorchRL writes its docstrings so, and IDEs read them);
# on the site the role's name goes and a "~" target shows its last component, as Sphinx does.
SPHINX_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|data|mod|exc|obj|const|ref):(<code>)(~?)([^<]*)(</code>)")


def _role_as_code(match: re.Match) -> str:
    target = match.group(3).rsplit(".", 1)[-1] if match.group(2) else match.group(3)
    return f"{match.group(1)}{target}{match.group(4)}"


def on_page_content(html, page, config, files):
    return SPHINX_ROLE.sub(_role_as_code, html)
