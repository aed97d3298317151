"""Typed, validated backend configurations: one frozen dataclass per backend.

A backend declares its settings as a dataclass whose fields are made with
:func:`option` (type, default, unit, range or choices, one line of help), in the style of
lerobot's ``config_<robot>.py``. The same declaration gives:

* :func:`from_options`: a configuration from ``--option KEY=VALUE`` pairs (or keyword
  arguments), each value converted to its field's type and checked before anything is
  built; a bad one raises :class:`OptionError` naming the key and its valid range;
* :func:`check`: the same range checks for a configuration made in code (call it from
  the dataclass's ``__post_init__``);
* :func:`describe`: the table ``--option help`` prints;
* :func:`to_dict`: the configuration as recorded in ``result.json`` and ``summary.json``.

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``tuple[int, int]`` (written
``WxH``), each optionally ``| None``. A field with ``cli=False`` is set in code only.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

_META = "autobag_bt.option"


class OptionError(ValueError):
    """A backend option that is unknown, of the wrong type or out of its range."""


@dataclasses.dataclass(frozen=True)
class OptionInfo:
    """What :func:`option` records about a field.

    Attributes:
        help: One line of what it sets.
        unit: Unit, e.g. ``"m"``, ``"Pa"`` (empty for none).
        minimum: Smallest value allowed (numbers).
        maximum: Largest value allowed (numbers).
        exclusive_minimum: ``minimum`` itself is not allowed (``> minimum``).
        choices: Allowed values (strings), or ``None``.
        cli: Whether ``--option`` may set it (``False``: in code only).
        valid: The valid values in words where the bounds alone do not say it (a
            ``WxH`` field whose width and height have different limits); its dataclass
            checks them in ``__post_init__``.
    """

    help: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None
    cli: bool = True
    valid: str = ""

    def range_text(self) -> str:
        """The valid values in words, e.g. ``"> 0"``, ``"0 to 60"``, ``"one of 'a', 'b'"``."""
        if self.valid:
            return self.valid
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo, hi = self.minimum, self.maximum
        if lo is not None and hi is not None:
            return f"{'> ' if self.exclusive_minimum else ''}{lo:g} to {hi:g}"
        if lo is not None:
            return f"{'>' if self.exclusive_minimum else '>='} {lo:g}"
        if hi is not None:
            return f"<= {hi:g}"
        return "any"


def option(
    default: Any = dataclasses.MISSING,
    *,
    help: str,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    choices: Sequence[str] | None = None,
    cli: bool = True,
    valid: str = "",
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field with the metadata :func:`from_options`, :func:`check` and :func:`describe` read."""
    info = OptionInfo(
        help=help,
        unit=unit,
        minimum=minimum,
        maximum=maximum,
        exclusive_minimum=exclusive_minimum,
        choices=None if choices is None else tuple(choices),
        cli=cli,
        valid=valid,
    )
    return dataclasses.field(default=default, default_factory=default_factory, metadata={_META: info})


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` (e.g. ``160x120``, any case, spaces allowed around the numbers) as ``(W, H)``.

    Raises:
        ValueError: If ``text`` is not two integers joined by ``x``.
    """
    w, h = (int(p.strip()) for p in text.lower().split("x"))
    return w, h


def _fields(cls: type) -> list[tuple[dataclasses.Field, OptionInfo, Any]]:
    hints = typing.get_type_hints(cls)
    return [(f, f.metadata[_META], hints[f.name]) for f in dataclasses.fields(cls) if _META in f.metadata]


def _base(tp: Any) -> tuple[Any, bool]:
    """The type without ``| None``, and whether ``None`` is allowed."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else tp), len(args) < len(typing.get_args(tp))
    return tp, False


def _type_text(tp: Any) -> str:
    base, optional = _base(tp)
    name = "WxH" if typing.get_origin(base) is tuple else getattr(base, "__name__", str(base))
    return name + (" or none" if optional else "")


def _convert(name: str, value: Any, tp: Any, info: OptionInfo) -> Any:
    """``value`` in the field's type; raises :class:`OptionError` saying what was expected."""
    base, optional = _base(tp)
    if value is None or (optional and isinstance(value, str) and value.lower() in ("none", "null")):
        if optional:
            return None
        raise OptionError(f"option {name}: expected {_type_text(tp)}, got nothing")
    want = f"option {name}: expected {_type_text(tp)}"
    valid = f" ({info.range_text()})" if info.range_text() != "any" else ""
    if base is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.lower() in ("1", "true", "yes", "on", "0", "false", "no", "off"):
            return value.lower() in ("1", "true", "yes", "on")
        raise OptionError(f"{want} (true or false), got {value!r}")
    if base is int:
        if isinstance(value, bool):
            raise OptionError(f"{want}{valid}, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        try:
            return int(str(value))
        except ValueError:
            raise OptionError(f"{want}{valid}, got {value!r}") from None
    if base is float:
        if isinstance(value, bool):
            raise OptionError(f"{want}{valid}, got {value!r}")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise OptionError(f"{want}{valid}, got {value!r}") from None
    if base is str:
        if not isinstance(value, str):
            raise OptionError(f"{want}{valid}, got {type(value).__name__} {value!r}")
        return value
    if typing.get_origin(base) is tuple:
        try:
            w, h = parse_size(value) if isinstance(value, str) else (int(str(p).strip()) for p in value)
        except (TypeError, ValueError):
            raise OptionError(f"{want} as two integers, e.g. 160x120, got {value!r}") from None
        return (w, h)
    raise TypeError(f"option {name}: unsupported field type {tp!r}")  # a bug in the config class


def _check_value(name: str, value: Any, tp: Any, info: OptionInfo) -> None:
    if value is None:
        return
    if info.choices is not None and value not in info.choices:
        close = difflib.get_close_matches(str(value), info.choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise OptionError(f"option {name}: {value!r} is not {info.range_text()}{hint}")
    numbers = value if isinstance(value, tuple) else (value,)
    for v in numbers:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        bad = not math.isfinite(v)
        if info.minimum is not None:
            bad = bad or v < info.minimum or (info.exclusive_minimum and v == info.minimum)
        if info.maximum is not None:
            bad = bad or v > info.maximum
        if bad:
            unit = f" {info.unit}" if info.unit else ""
            shown = "x".join(str(x) for x in value) if isinstance(value, tuple) else repr(value)
            each = " each" if isinstance(value, tuple) and not info.valid else ""
            raise OptionError(f"option {name}: {shown} is out of range; valid:{each} {info.range_text()}{unit}")


def check(config: Any) -> None:
    """Check every field of ``config`` against its declared range or choices.

    Raises:
        OptionError: For the first field out of range, naming it and the valid range.
    """
    for f, info, tp in _fields(type(config)):
        _check_value(f.name, getattr(config, f.name), tp, info)


def from_options(cls: type, options: Mapping[str, Any]) -> Any:
    """A ``cls`` configuration from option values (strings or typed values).

    Raises:
        OptionError: An unknown key (with the known ones and a "did you mean"), a key set
            in code only, a value of the wrong type or out of range.
    """
    known = {f.name: (f, info, tp) for f, info, tp in _fields(cls)}
    values: dict[str, Any] = {}
    for key, raw in options.items():
        if key not in known or not known[key][1].cli:
            settable = sorted(k for k, (_, i, _t) in known.items() if i.cli)
            if key in known:
                raise OptionError(f"option {key} is set in code, not with --option; options: {', '.join(settable)}")
            close = difflib.get_close_matches(key, settable, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise OptionError(
                f"unknown option {key!r}.{hint} Options: {', '.join(settable)} (--option help describes them)"
            )
        _, info, tp = known[key]
        value = _convert(key, raw, tp, info)
        _check_value(key, value, tp, info)
        values[key] = value
    return cls(**values)


def describe(cls: type) -> str:
    """One line per option: name, type and unit, default, valid range, help."""
    rows = []
    for f, info, tp in _fields(cls):
        if not info.cli:
            continue
        default = f.default if f.default is not dataclasses.MISSING else "-"
        if isinstance(default, tuple):
            default = "x".join(str(x) for x in default)
        unit = f" ({info.unit})" if info.unit else ""
        rows.append(f"  {f.name}: {_type_text(tp)}{unit}, default {default}, valid {info.range_text()}. {info.help}")
    return "\n".join(rows)


def to_dict(config: Any) -> dict[str, Any]:
    """``config`` as plain JSON-friendly values (nested dataclasses as dicts, tuples as lists)."""
    return dataclasses.asdict(config)
