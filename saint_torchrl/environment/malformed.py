"""The package's error for a file that is not what it should be, and what such a file looks like.

Every loader of the package (policy files and checkpoints in :mod:`saint_torchrl.method.training`,
scenario metadata and networks in :mod:`saint_torchrl.environment.scenarios`) raises
:class:`MalformedFileError` with one line: the file, what it looks like and what to do. Torch-free
and in the lowest layer, so that every layer may raise it and callers (and tests) can tell a bad
file from a bug.
"""

from __future__ import annotations

import codecs
import json
import os
import zipfile
from pathlib import Path

__all__ = ["EMPTY", "TORCH_FILE", "MalformedFileError", "describe_file"]

EMPTY = "is empty (0 bytes)"
TORCH_FILE = "is a torch file"
# torch.save's legacy (pre-zip) format opens with a pickle (b"\x80" and its protocol) of this magic number
_LEGACY_TORCH_MAGIC = b"\x8a\nl\xfc\x9cF\xf9 j\xa8P\x19"
_ZIP_MAGIC = b"PK\x03\x04"
_HEAD = 1 << 16  # bytes read to tell text from binary
_JSON_LIMIT = 1 << 24  # a JSON file larger than this is called a text file rather than parsed


class MalformedFileError(ValueError):
    """A file the package reads is not what it should be.

    The message is one line naming the file, what it looks like and what to do; a
    ``ValueError``, so code that caught the package's earlier ``ValueError`` still does.

    Examples:
        >>> error = MalformedFileError("policy.pt is a text file, not a torch file; pass a policy.pt of this package")
        >>> isinstance(error, ValueError)
        True
    """


def describe_file(path: str | os.PathLike) -> str:
    """What the bytes of ``path`` look like, as the rest of a sentence that starts with its name.

    One of :data:`EMPTY`, :data:`TORCH_FILE` (a zip holding a ``data.pkl``, or the legacy
    format), ``"is a zip archive but not a torch file (it holds ...)"``, ``"is truncated or
    not a torch file (a damaged zip archive: ...)"``, ``"is a JSON file"``, ``"is an XML
    file"``, ``"is a text file"`` or ``"holds binary data (it starts with ...)"``. Reading
    errors (a missing file, no permission) propagate.

    Examples:
        >>> import tempfile
        >>> with tempfile.NamedTemporaryFile("w", suffix=".pt", delete=False) as handle:
        ...     _ = handle.write('{"config": {}}')
        >>> describe_file(handle.name)
        'is a JSON file'
        >>> os.unlink(handle.name)
    """
    path = Path(path)
    with path.open("rb") as handle:
        head = handle.read(_HEAD)
    if not head:
        return EMPTY
    if head.startswith(b"\x80") and _LEGACY_TORCH_MAGIC in head[:32]:
        return TORCH_FILE
    if head.startswith(_ZIP_MAGIC):
        return _describe_zip(path)
    if b"\x00" in head or not _is_utf8(head, whole=len(head) < _HEAD):
        return f"holds binary data (it starts with {head[:8].hex(' ')})"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(b"<"):
        return "is an XML file"
    if text[:1] in b'{["' and path.stat().st_size <= _JSON_LIMIT:
        try:
            json.loads(path.read_bytes().decode("utf-8-sig"))
        except ValueError:  # JSONDecodeError, UnicodeDecodeError: text that is not JSON
            pass
        else:
            return "is a JSON file"
    return "is a text file"


def _describe_zip(path: Path) -> str:
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, EOFError, ValueError) as error:
        return f"is truncated or not a torch file (a damaged zip archive: {error})"
    # torch.save writes <archive name>/data.pkl beside the tensors' storages
    if any(name.endswith("/data.pkl") for name in names):
        return TORCH_FILE
    shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
    return f"is a zip archive but not a torch file (it holds {shown or 'nothing'})"


def _is_utf8(head: bytes, *, whole: bool) -> bool:
    """Whether ``head`` decodes as UTF-8; unless it is the ``whole`` file, a character may be cut at its end."""
    try:
        codecs.getincrementaldecoder("utf-8")().decode(head, final=whole)
    except UnicodeDecodeError:
        return False
    return True
