"""Named variants of a method: one registry per choice a case file makes.

A :class:`Registry` maps a name to its implementation (a function, a flag a kernel is compiled
for, a class).  A method that has an author takes its first author and year as its name
(``Ihmsen2014``); the short descriptive names case files used first stay valid as aliases
(``particle-diagonal``).  config.py builds each key's allowed values from its registry
(:meth:`Registry.choices`), so the list of variants has one source.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal


class Registry(Mapping):
    """Name -> implementation of one kind of variant, with aliases.

    ``reg[name]`` accepts a name or an alias and raises ValueError naming the known ones;
    iterating gives the names (not the aliases)."""

    def __init__(self, kind: str, entries: dict[str, Any], aliases: dict[str, str] | None = None):
        self.kind = kind
        self._entries = dict(entries)
        self.aliases = dict(aliases or {})
        unknown = {a: n for a, n in self.aliases.items() if n not in self._entries}
        if unknown:
            raise ValueError(f"{kind}: aliases of unregistered names {unknown}")

    def name(self, key: str) -> str:
        """The registered name of ``key`` (itself, or what the alias stands for)."""
        key = self.aliases.get(key, key)
        if key not in self._entries:
            raise ValueError(f"unknown {self.kind} {key!r}; known: {', '.join(self.choices())}")
        return key

    def __getitem__(self, key: str) -> Any:
        return self._entries[self.name(key)]

    def __contains__(self, key: object) -> bool:
        return key in self._entries or key in self.aliases

    def __iter__(self):
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def choices(self) -> tuple[str, ...]:
        """Every accepted name: the registered ones, then the aliases."""
        return tuple(self._entries) + tuple(self.aliases)

    def literal(self, *extra: str):
        """``typing.Literal`` of :meth:`choices` (and ``extra``), for a config field."""
        return Literal[self.choices() + extra]
