"""Generated blocks of a Markdown page: the text between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``.

The reports (``recipes/report.py``, ``recipes/safety_report.py``) regenerate their tables in
place, so a page's prose around them stays as written. Torch-free.

Examples:
    >>> replace_block("a\\n<!-- t:begin -->\\nold\\n<!-- t:end -->\\nb", "t", "new")
    'a\\n<!-- t:begin -->\\nnew\\n<!-- t:end -->\\nb'
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["block_markers", "read_block", "replace_block", "write_block"]


def block_markers(name: str) -> tuple[str, str]:
    """The markers around the generated block ``name``."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_block(document: str, name: str, text: str, where: str | Path = "the document") -> str:
    """``document`` with its block ``name`` holding ``text``.

    Raises:
        ValueError: the document has no such block (naming ``where`` and the markers).
    """
    begin, end = block_markers(name)
    if begin not in document or end not in document:
        raise ValueError(f"{where} has no {begin} ... {end} block to fill")
    head, rest = document.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{text}\n{end}{tail}"


def read_block(document: str, name: str) -> str:
    """The text of block ``name`` (what :func:`replace_block` put there)."""
    begin, end = block_markers(name)
    if begin not in document or end not in document:
        raise ValueError(f"no {begin} ... {end} block")
    return document.split(f"{begin}\n", 1)[1].split(f"\n{end}", 1)[0]


def write_block(path: str | Path, name: str, text: str) -> None:
    """Fills block ``name`` of the file at ``path`` (a new file holds just the block)."""
    path = Path(path)
    begin, end = block_markers(name)
    document = path.read_text() if path.is_file() else f"{begin}\n{end}\n"
    path.write_text(replace_block(document, name, text, path))
