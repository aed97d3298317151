"""Errors found in tree files, each with the place it was found.

The loader collects every problem in a file set before it builds anything, and raises
them together as one :class:`TreeFileError`. Each :class:`TreeError` names the file, the
1-based line and column and the key concerned, so that ``str()`` reads like a compiler
diagnostic that editors can jump to::

    trees/x.yaml:12:7: node 'Shake to expand' (Shake): unknown parameter 'amplitud' (did you mean 'amplitude'?)
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class TreeError:
    """One problem in a tree file.

    Attributes:
        file: The file as the user named it (relative paths stay relative), or a
            pseudo-file such as ``"<parameters>"`` for overrides given in code.
        line: 1-based line, or 0 where there is no line (overrides, unreadable files).
        column: 1-based column, or 0 where unknown.
        key: The key the problem is about (e.g. ``"amplitud"``, ``"tree"``, ``"include"``),
            or ``""``.
        message: What is wrong and, where possible, how to fix it.

    """

    file: str
    line: int
    column: int
    key: str
    message: str

    def location(self) -> str:
        """Return ``file:line:column`` (as much of it as is known)."""
        if self.line <= 0:
            return self.file
        if self.column <= 0:
            return f"{self.file}:{self.line}"
        return f"{self.file}:{self.line}:{self.column}"

    def __str__(self) -> str:
        return f"{self.location()}: {self.message}"


class TreeFileError(Exception):
    """A tree file set is invalid; nothing was built.

    Args:
        errors: Every problem found, in file order then line order.

    Attributes:
        errors: The problems, as given.

    """

    def __init__(self, errors: Iterable[TreeError]) -> None:
        self.errors: list[TreeError] = list(errors)
        super().__init__("\n".join(str(e) for e in self.errors))

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest candidate, or ``""``."""
    close = difflib.get_close_matches(word, list(candidates), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def chain(items: Sequence[str], *, keep: int = 3) -> str:
    """Return ``items`` joined by ``" -> "``, the middle of a long chain elided.

    Args:
        items: The chain, outermost first.
        keep: Items kept at each end of a chain longer than ``2 * keep + 1``.

    """
    items = list(items)
    if len(items) <= 2 * keep + 1:
        return " -> ".join(items)
    hidden = len(items) - 2 * keep
    return " -> ".join([*items[:keep], f"... ({hidden} more)", *items[-keep:]])
