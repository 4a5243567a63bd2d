"""Lazy package attributes (PEP 562): a package lists what it exports, each imported on first use.

Importing a name's module (torch, TorchRL) costs seconds; a recipe's ``--help`` needs none of
them. The four packages' ``__init__`` keep the table of what comes from where and hand it here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping, Sequence

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, namespace: MutableMapping[str, object], modules: Mapping[str, Sequence[str]]
) -> tuple[dict[str, str], Callable[[str], object], Callable[[], list[str]]]:
    """(name -> module, ``__getattr__``, ``__dir__``) for a package whose ``modules`` map a module to its names.

    ``__getattr__`` imports a name's module on first use and keeps the name in ``namespace``
    (the package's ``globals()``), so later lookups are plain attribute reads.

    Examples:
        >>> namespace = {"__all__": ["sqrt"]}
        >>> exports, getattr_, dir_ = lazy_exports("demo", namespace, {"math": ("sqrt",)})
        >>> getattr_("sqrt")(9.0), "sqrt" in namespace
        (3.0, True)
    """
    exports = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name: str) -> object:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *namespace.get("__all__", ())})  # type: ignore[arg-type]

    return exports, __getattr__, __dir__
