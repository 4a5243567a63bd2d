"""The site's own Sphinx extension (``docs/conf.py``): its navigation, its home page, its folder pages.

- The navigation (``NAV`` in ``conf.py``) goes into the home page as hidden toctrees, so the
  README shows on GitHub with no Sphinx directive in it.
- ``index.html`` sends a browser to the home page, ``README.html``.
- A class whose TorchRL base hides its constructor's signature shows its ``__init__``'s, and
  an ``Args:`` entry that the signature lacks fails the build.
- A link to a folder of results (``[docs/reproduction/](docs/reproduction/)``, as GitHub
  lists a folder) goes to a page of that folder's files, each copied to the site. A link to
  a folder that does not exist under ``docs/`` fails the build as any broken link does.
"""

from __future__ import annotations

import html
import inspect
import posixpath
import re
import shutil
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx import addnodes
from sphinx.application import Sphinx
from sphinx.transforms.post_transforms import SphinxPostTransform
from sphinx.util import logging
from sphinx.util.inspect import signature as sphinx_signature
from sphinx.util.inspect import stringify_signature

logger = logging.getLogger(__name__)
PARAM = re.compile(r"^:param (?:[^:]+ )?(\*{0,2}\w+):")  # napoleon's rendering of one Args: entry


def toctrees(nav: dict[str, list[str]]) -> str:
    """The hidden toctrees of ``nav``, one per section, as MyST Markdown.

    Examples:
        >>> print(toctrees({"Guide": ["Start <docs/start>"]}))
        <BLANKLINE>
        ```{toctree}
        :hidden:
        :caption: Guide
        <BLANKLINE>
        Start </docs/start>
        ```
        <BLANKLINE>
    """
    blocks = []
    for caption, pages in nav.items():
        # "/docs/..." is from the source root, whichever page holds the toctree
        entries = "\n".join(_absolute(entry) for entry in pages)
        blocks.append(f"\n```{{toctree}}\n:hidden:\n:caption: {caption}\n\n{entries}\n```\n")
    return "".join(blocks)


def _absolute(entry: str) -> str:
    title, _, target = entry.rpartition(" <")
    return f"{title} </{target}" if title else f"/{entry}"


def _add_navigation(app: Sphinx, docname: str, source: list[str]) -> None:
    if docname == app.config.root_doc:
        source[0] += toctrees(app.config.site_nav)


def folder_of(srcdir: Path, docname: str, target: str) -> str | None:
    """The folder under ``docs/`` that the link ``target`` on page ``docname`` names, else ``None``.

    Examples:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> (root / "docs" / "reproduction" / "figures").mkdir(parents=True)
        >>> folder_of(root, "REPRODUCTION", "docs/reproduction/")
        'docs/reproduction'
        >>> folder_of(root, "docs/guide/results", "../reproduction/figures")
        'docs/reproduction/figures'
        >>> folder_of(root, "REPRODUCTION", "docs/missing/") is None
        True
        >>> folder_of(root, "REPRODUCTION", "tests/") is None  # not on the site
        True
    """
    path = posixpath.normpath(posixpath.join(posixpath.dirname(docname), target.split("#")[0]))
    if not path.startswith("docs/") or not (srcdir / path).is_dir():
        return None
    return path


class FolderLinks(SphinxPostTransform):
    """Links to folders of results become links to their folder pages (before MyST's resolver fails them)."""

    default_priority = 8  # MyST's reference resolver is 9

    def run(self, **kwargs: Any) -> None:
        for node in list(self.document.findall(addnodes.pending_xref)):
            if node.get("reftype") != "myst" or node.get("refdomain") == "doc":
                continue
            refdoc = node.get("refdoc", self.env.docname)
            folder = folder_of(Path(self.env.srcdir), refdoc, node["reftarget"])
            if folder is None:
                continue
            uri = posixpath.relpath(f"{folder}/index.html", posixpath.dirname(refdoc) or ".")
            reference = nodes.reference("", "", internal=True, refuri=uri)
            reference += node.children
            node.replace_self(reference)


def _folder_listing(folder: Path, srcdir: Path) -> str:
    rows = []
    for entry in sorted(folder.iterdir()):
        href = f"{entry.name}/index.html" if entry.is_dir() else entry.name
        label = f"{entry.name}/" if entry.is_dir() else f"{entry.name} ({entry.stat().st_size:,} bytes)"
        rows.append(f'<li><a href="{html.escape(href)}">{html.escape(label)}</a></li>')
    name = html.escape(folder.relative_to(srcdir).as_posix())
    return f"<h1><code>{name}/</code></h1>\n<ul>\n" + "\n".join(rows) + "\n</ul>\n"


def _folder_pages(app: Sphinx):
    """A page for every folder under ``docs/`` that holds no page, listing its files."""
    if app.builder.format != "html":
        return
    srcdir = Path(app.srcdir)
    for folder in sorted(p for p in (srcdir / "docs").rglob("*") if p.is_dir()):
        if any(folder.glob("*.md")) or folder.name.startswith(("_", ".")):
            continue
        pagename = f"{folder.relative_to(srcdir).as_posix()}/index"
        context = {"title": folder.relative_to(srcdir).as_posix(), "body": _folder_listing(folder, srcdir)}
        yield pagename, context, "page.html"


def _copy_folders(app: Sphinx, exception: Exception | None) -> None:
    if exception is not None or app.builder.format != "html":
        return
    srcdir, outdir = Path(app.srcdir), Path(app.outdir)
    for folder in sorted(p for p in (srcdir / "docs").rglob("*") if p.is_dir()):
        if any(folder.glob("*.md")) or folder.name.startswith(("_", ".")):
            continue
        for entry in folder.iterdir():
            if entry.is_file():
                target = outdir / entry.relative_to(srcdir)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(entry, target)
    home = f"{app.config.root_doc}.html"
    (outdir / "index.html").write_text(
        f'<!DOCTYPE html><meta charset="utf-8"><meta http-equiv="refresh" content="0; url={home}">'
        f'<link rel="canonical" href="{home}"><a href="{home}">{app.config.project}</a>\n'
    )


def _params_in_signature(app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """A docstring's ``Args:`` entry that its signature lacks fails the build (napoleon does not check)."""
    if what not in ("function", "method", "class"):
        return
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        return
    kinds = {p.kind for p in signature.parameters.values()}
    if inspect.Parameter.VAR_KEYWORD in kinds:
        return
    for line in lines:
        match = PARAM.match(line)
        if match and match.group(1).lstrip("*") not in signature.parameters:
            logger.warning("%s: Args: names %r, which the signature lacks", name, match.group(1), type="site")


def _init_signature(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, signature: str | None, return_annotation: str | None
) -> tuple[str, str | None] | None:
    """A class's ``__init__`` signature where TorchRL's metaclass or ``__new__`` hides it as ``(*args, **kwargs)``."""
    if what != "class" or signature != "(*args, **kwargs)":
        return None
    init = next((klass.__dict__["__init__"] for klass in obj.__mro__ if "__init__" in klass.__dict__), None)
    if init is None or not getattr(init, "__module__", "").startswith("saint_torchrl"):
        return None
    return stringify_signature(sphinx_signature(init, bound_method=True), show_return_annotation=False), None


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_config_value("site_nav", {}, "env")
    app.connect("source-read", _add_navigation)
    app.add_post_transform(FolderLinks)
    app.connect("autodoc-process-docstring", _params_in_signature)
    app.connect("autodoc-process-signature", _init_signature)
    app.connect("html-collect-pages", _folder_pages)
    app.connect("build-finished", _copy_folders)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
