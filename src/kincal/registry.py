"""Registries: the one list of names of each kind of variant kincal switches on.

A :class:`Registry` maps a name to a small frozen description of what the code needs to know
about that variant (a convention's model class, an error model's residual rows, a joint-error
term's options and checks, a method's convention and conversion, a program dialect's parser).
The module that owns the concept holds the registry and registers its built-in entries at
import; a new variant is one module that defines its entry and one ``register`` call. The
public name constants (``ERROR_MODELS``, ``TERM_KINDS``, ``METHODS``) are :class:`Names` views
of the registries, so they follow later registrations and every list of names (CLI choices,
file validation, error hints) has one source.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Generic, TypeVar

__all__ = ["Names", "Registry"]

T = TypeVar("T")


class Names(Sequence[str]):
    """The names of a :class:`Registry`, in registration order.

    A read-only, tuple-like view: it indexes, slices (to a tuple), iterates, joins and compares
    equal to the tuple of the names, and it follows registrations made after it was taken.
    """

    __slots__ = ("_entries",)

    def __init__(self, entries: Mapping[str, object]):
        self._entries = entries

    def __getitem__(self, index):
        return tuple(self._entries)[index]

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __contains__(self, name) -> bool:
        return name in self._entries

    def __eq__(self, other) -> bool:
        if isinstance(other, (Names, tuple, list)):
            return tuple(self) == tuple(other)
        return NotImplemented

    __hash__ = None  # it changes with its registry

    def __add__(self, other) -> tuple[str, ...]:
        return tuple(self) + tuple(other)

    def __radd__(self, other) -> tuple[str, ...]:
        return tuple(other) + tuple(self)

    def __repr__(self) -> str:
        return repr(tuple(self))


class Registry(Mapping[str, T], Generic[T]):
    """A name → entry mapping, filled by :meth:`register`, read like a dict.

    Parameters
    ----------
    what : str
        What an entry is, for messages (``"error model"``).
    key : str
        The entry attribute that names it (``"name"``, ``"kind"``).
    """

    def __init__(self, what: str, key: str = "name"):
        self.what = what
        self.key = key
        self._entries: dict[str, T] = {}
        self.names = Names(self._entries)

    def register(self, entry: T) -> T:
        """Add ``entry`` under its name; returns it.

        Raises
        ------
        ValueError
            The name is registered already (a second entry would silently change the first's behaviour).
        """
        name = getattr(entry, self.key)
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.what} needs a non-empty string {self.key}, got {name!r}")
        if name in self._entries:
            raise ValueError(f"{self.what} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> T:
        """Remove the entry ``name`` and return it (tests that register a toy entry clean up with it)."""
        return self._entries.pop(name)

    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.what!r}: {', '.join(self._entries)})"
