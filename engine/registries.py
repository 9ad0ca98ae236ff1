"""Finding what registers itself by being there: the modules of a package that define an
entry (``JUDGE = JudgeEntry(...)``, ``METRIC = Metric(...)``, a screen's ``SCREEN``), and the
entry points of installed packages that name one. The judge, metric and screen registries
are built on these two functions, so each extension point is one file."""

from __future__ import annotations

import importlib
import pkgutil
from importlib import metadata
from types import ModuleType
from typing import Iterator, TypeVar

T = TypeVar("T")


def package_modules(package: str, skip: frozenset[str] | set[str] = frozenset()) -> Iterator[tuple[str, ModuleType]]:
    """(name, module) of each module of ``package`` (imported), but those in ``skip`` and those
    whose name starts with ``_`` (a package's private helpers)."""
    found = importlib.import_module(package)
    for info in pkgutil.iter_modules(found.__path__):
        if info.name not in skip and not info.name.startswith("_"):
            yield info.name, importlib.import_module(f"{package}.{info.name}")


def entry_point_objects(group: str, kind: type[T], error: type[Exception], what: str) -> Iterator[T]:
    """The objects the ``group`` entry points of installed packages name, each a ``kind``; a
    plugin that fails to load or names something else raises ``error`` naming it (a broken
    plugin must not hide the others silently). ``what`` names the entries in messages."""
    for point in metadata.entry_points(group=group):
        try:
            entry = point.load()
        except Exception as err:
            raise error(f"{what} plugin '{point.name}' ({point.value}) failed to load: {err}") from err
        if not isinstance(entry, kind):
            raise error(f"{what} plugin '{point.name}' ({point.value}) is not a {kind.__name__}")
        yield entry
