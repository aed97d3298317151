"""Reading YAML safely, keeping the line and column of every key and value.

PyYAML's event stream (libyaml's C parser when available) is turned into plain Python
data here, without PyYAML's constructors, so that

* nothing in a file can name Python code: explicit tags (``!!python/object``, ``!foo``,
  even ``!!str``) are errors;
* anchors and aliases (``&x`` / ``*x``) are errors: reuse is what ``subtrees:`` and
  ``parameters:`` are for, and an alias would silently duplicate node names;
* duplicate keys in a mapping are errors (YAML libraries usually keep the last one);
* plain scalars follow the YAML 1.2 core schema, not PyYAML's YAML 1.1 one: ``1e-05``
  is a float, ``on``/``no``/``y`` are strings, ``010`` is the integer 10, ``1:20`` is a string.

Mappings come back as :class:`YMap` (a ``dict``) and sequences as :class:`YList` (a
``list``), which carry the :class:`Mark` of themselves, of each key and of each value.
"""

from __future__ import annotations

import math
import re
from typing import Any, NamedTuple

import yaml

from autobag_bt.tree.loader.errors import TreeError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class Mark(NamedTuple):
    """A place in a file: 1-based line and column."""

    file: str
    line: int
    column: int

    def error(self, key: str, message: str) -> TreeError:
        """Return a :class:`TreeError` at this place."""
        return TreeError(self.file, self.line, self.column, key, message)

    def short(self) -> str:
        """Return ``file:line``."""
        return f"{self.file}:{self.line}"


class YMap(dict):
    """A YAML mapping (keys are always strings) that knows where it and its entries are.

    Attributes:
        mark: Where the mapping starts.
        key_marks: Where each key is.
        value_marks: Where each value starts.

    """

    def __init__(self, mark: Mark) -> None:
        super().__init__()
        self.mark = mark
        self.key_marks: dict[str, Mark] = {}
        self.value_marks: dict[str, Mark] = {}


class YList(list):
    """A YAML sequence that knows where it and its items are.

    Attributes:
        mark: Where the sequence starts.
        item_marks: Where each item starts.

    """

    def __init__(self, mark: Mark) -> None:
        super().__init__()
        self.mark = mark
        self.item_marks: list[Mark] = []


class _Empty:
    """The value of a file with no YAML document in it."""


EMPTY = _Empty()
"""Returned by :func:`read_yaml` for a file without a document."""


class _Invalid:
    """Stands in for a value already reported (an alias, a tagged node)."""

    def __repr__(self) -> str:
        return "<invalid>"


INVALID = _Invalid()
"""Stands in for a value whose error is already reported; later checks skip it silently."""

_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
_TRUE = re.compile(r"^(?:true|True|TRUE)$")
_FALSE = re.compile(r"^(?:false|False|FALSE)$")
_INT = re.compile(r"^[-+]?[0-9]+$")
_INT_OCT = re.compile(r"^0o[0-7]+$")
_INT_HEX = re.compile(r"^0x[0-9a-fA-F]+$")
_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")
_INF = re.compile(r"^([-+]?)\.(?:inf|Inf|INF)$")
_NAN = re.compile(r"^\.(?:nan|NaN|NAN)$")


def resolve_plain_scalar(text: str) -> Any:
    """Return the value of an unquoted scalar under the YAML 1.2 core schema.

    Args:
        text: The scalar as written.

    Returns:
        ``None``, a ``bool``, ``int``, ``float`` or the text itself.

    """
    if _NULL.match(text):
        return None
    if _TRUE.match(text):
        return True
    if _FALSE.match(text):
        return False
    if _INT.match(text):
        return int(text)
    if _INT_OCT.match(text):
        return int(text[2:], 8)
    if _INT_HEX.match(text):
        return int(text[2:], 16)
    if _FLOAT.match(text):
        return float(text)
    inf = _INF.match(text)
    if inf:
        return -math.inf if inf.group(1) == "-" else math.inf
    if _NAN.match(text):
        return math.nan
    return text


def _tag_as_written(tag: str) -> str:
    prefix = "tag:yaml.org,2002:"
    return "!!" + tag[len(prefix) :] if tag.startswith(prefix) else tag


class _Composer:
    """Turn a YAML event stream into :class:`YMap` / :class:`YList` / scalars."""

    def __init__(self, events: Any, file: str, errors: list[TreeError]) -> None:
        self._events = iter(events)
        self._file = file
        self._errors = errors

    def _mark(self, event: Any) -> Mark:
        return Mark(self._file, event.start_mark.line + 1, event.start_mark.column + 1)

    def _next(self) -> Any:
        return next(self._events)

    def document(self) -> Any:
        self._next()  # StreamStartEvent
        event = self._next()
        if isinstance(event, yaml.StreamEndEvent):
            return EMPTY
        value = self._node(self._next())  # after DocumentStartEvent
        self._next()  # DocumentEndEvent
        event = self._next()
        if not isinstance(event, yaml.StreamEndEvent):
            self._errors.append(
                self._mark(event).error("", "a tree file holds one YAML document; found a second one ('---')")
            )
        return value

    def _check_properties(self, event: Any) -> bool:
        """Report anchors and tags; return whether the node is still usable (has no tag)."""
        mark = self._mark(event)
        if getattr(event, "anchor", None) is not None and not isinstance(event, yaml.AliasEvent):
            self._errors.append(
                mark.error(
                    "",
                    f"YAML anchor '&{event.anchor}' is not supported in tree files; "
                    "reuse nodes with 'subtrees:' and values with 'parameters:'",
                )
            )
        if getattr(event, "tag", None) is not None:
            self._errors.append(
                mark.error(
                    "",
                    f"explicit YAML tag '{_tag_as_written(event.tag)}' is not allowed: tree files hold plain "
                    "data only (mappings, lists, strings, numbers, booleans)",
                )
            )
            return False
        return True

    def _node(self, event: Any) -> Any:
        if isinstance(event, yaml.AliasEvent):
            self._errors.append(
                self._mark(event).error(
                    "",
                    f"YAML alias '*{event.anchor}' is not supported in tree files; "
                    "reuse nodes with 'subtrees:' and values with 'parameters:'",
                )
            )
            return INVALID
        usable = self._check_properties(event)
        value = self._compose(event)
        return value if usable else INVALID

    def _compose(self, event: Any) -> Any:
        if isinstance(event, yaml.ScalarEvent):
            return resolve_plain_scalar(event.value) if not event.style else event.value
        if isinstance(event, yaml.SequenceStartEvent):
            items = YList(self._mark(event))
            while not isinstance(event := self._next(), yaml.SequenceEndEvent):
                items.item_marks.append(self._mark(event))
                items.append(self._node(event))
            return items
        # MappingStartEvent
        mapping = YMap(self._mark(event))
        while not isinstance(key_event := self._next(), yaml.MappingEndEvent):
            key_mark = self._mark(key_event)
            key: str | None = None
            if isinstance(key_event, yaml.ScalarEvent):
                self._check_properties(key_event)
                key = key_event.value
            else:
                self._node(key_event)  # consume it
                self._errors.append(key_mark.error("", "mapping keys must be plain names, not lists or mappings"))
            value_event = self._next()
            value_mark = self._mark(value_event)
            value = self._node(value_event)
            if key is None:
                continue
            if key in mapping:
                first = mapping.key_marks[key]
                self._errors.append(key_mark.error(key, f"duplicate key '{key}' (first at line {first.line})"))
                continue
            mapping[key] = value
            mapping.key_marks[key] = key_mark
            mapping.value_marks[key] = value_mark
        return mapping


def read_yaml(path: str, shown: str | None = None) -> tuple[Any, list[TreeError]]:
    """Read one YAML file into line-tracked plain data.

    Args:
        path: The file to read.
        shown: The name to use in marks and errors (default: ``path``).

    Returns:
        ``(value, errors)``: the document (a :class:`YMap`, :class:`YList`, scalar, or
        :data:`EMPTY` for a file without a document; ``None`` when it could not be read
        or parsed) and the problems found. A document is returned alongside errors about
        tags, anchors or duplicate keys, so that later checks can report more.

    """
    shown = path if shown is None else shown
    errors: list[TreeError] = []
    try:
        with open(path, encoding="utf-8") as stream:
            text = stream.read()
    except UnicodeDecodeError as exc:
        return None, [TreeError(shown, 0, 0, "", f"not UTF-8 text: {exc}")]
    except OSError as exc:
        return None, [TreeError(shown, 0, 0, "", f"cannot read the file: {exc.strerror or exc}")]
    try:
        value = _Composer(yaml.parse(text, Loader=_Loader), shown, errors).document()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = " ".join(p for p in (exc.context, exc.problem) if p) or "invalid YAML"
        line, column = (mark.line + 1, mark.column + 1) if mark is not None else (0, 0)
        return None, [*errors, TreeError(shown, line, column, "", f"YAML syntax error: {problem}")]
    except yaml.YAMLError as exc:
        return None, [*errors, TreeError(shown, 0, 0, "", f"YAML error: {exc}")]
    except RecursionError:
        return None, [*errors, TreeError(shown, 0, 0, "", "YAML nesting too deep")]
    return value, errors
