"""Lazy public names of a package (PEP 562): ``from PACKAGE import NAME`` imports NAME's module on
first use, so that importing a package root stays fast and has no side effects."""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Mapping


class _LazyPackage(types.ModuleType):
    """A package module whose public names resolve on first access.

    The import system binds every loaded submodule as an attribute of its package; where a submodule
    has the name of a public export (``certifier.certify``, the module of the function ``certify``)
    that binding is skipped, so ``from certifier import certify`` is always the function. Import such
    a module by its full name (``from certifier.certify import CertifyOptions``), not as an attribute.
    """

    _lazy_exports: Mapping[str, str] = {}

    def __getattr__(self, name: str):
        module = self._lazy_exports.get(name)
        if module is None:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        types.ModuleType.__setattr__(self, name, value)
        return value

    def __setattr__(self, name: str, value) -> None:
        if name in self._lazy_exports and isinstance(value, types.ModuleType):
            return  # the import system binding a submodule named like an export: keep the export
        super().__setattr__(name, value)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(self._lazy_exports))


def lazy_package(name: str, exports: Mapping[str, str], submodules: tuple[str, ...] = ()) -> None:
    """Give package ``name`` the public ``exports`` (public name -> module that defines it) and the
    public ``submodules`` (imported by ``from PACKAGE import SUBMODULE`` as usual)."""
    package = sys.modules[name]
    package.__class__ = _LazyPackage
    package._lazy_exports = dict(exports)
    package.__all__ = sorted([*exports, *submodules])
