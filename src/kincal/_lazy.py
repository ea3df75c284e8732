"""Package faces that load their names on first use (PEP 562).

A package's ``__init__`` lists its public API in ``__all__``; importing each name eagerly would make
``import kincal.<package>.<module>`` load the whole package (numpy and the models for
``kincal robots``, matplotlib for every command). A lazy face keeps both: the names are there for
``from kincal.robots import load_robot`` and for the API reference, and nothing loads until used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping

__all__ = ["lazy_face"]


def lazy_face(package: str, homes: Mapping[str, str], namespace: dict,
              modules: Iterable[str] = ()) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package`` whose public ``name`` lives in ``package.homes[name]``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    homes : mapping of str to str
        Public name -> the submodule (relative to ``package``) that defines it.
    namespace : dict
        The package's ``globals()``: a name, once loaded, is stored there so later lookups are plain.
    modules : iterable of str, optional
        Submodules that are public names themselves (``kincal.io.calfile``): ``getattr`` imports
        them, as ``import package.name`` would.

    Returns
    -------
    __getattr__, __dir__ : callable
        The module-level hooks to assign in the package's ``__init__``.
    """
    submodules = frozenset(modules)
    clash = submodules & set(homes)
    if clash:
        raise ValueError(f"{package}: {sorted(clash)} are both submodules and names defined in a submodule")

    def __getattr__(name: str):
        if name in submodules:
            value = importlib.import_module(f"{package}.{name}")
        else:
            try:
                module = homes[name]
            except KeyError:
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
            value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(homes) | submodules)

    return __getattr__, __dir__
