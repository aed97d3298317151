"""Parameter values: type checks, blackboard references and py_trees port constants.

A value given in a tree file reaches a ports node (:class:`py_trees.ports.PortsMixin`)
the way py_trees' BehaviorTree.CPP XML parser passes attribute values: as a *constant
key*, ``/__const_<text>`` with every ``.`` in the text replaced by ``__DOT__``, which
``setup_ports()`` decodes and converts back with
:func:`py_trees.ports_utils.convert_str_to_type`. :func:`check_value` proves, before
anything is built, that the text of each value converts back to exactly that value.
"""

from __future__ import annotations

import enum
import math
import re
from typing import Any, get_args, get_origin

from py_trees.ports import CONST_PREFIX, DOT_REPLACEMENT, PortInformation, decode_const_value
from py_trees.ports_utils import convert_str_to_type, is_instance_of_type

from autobag_bt.tree.nodes import ParamInfo

_KEY_PART = r"[A-Za-z_][A-Za-z0-9_]*"
_REFERENCE = re.compile(rf"^\{{(/?{_KEY_PART}(?:/{_KEY_PART})*)\}}$")
_INFINITY_WORD = re.compile(r"^([-+]?)(?:inf|infinity)$", re.IGNORECASE)


def looks_like_reference(value: Any) -> bool:
    """Whether a value is written like a blackboard reference, ``"{...}"``."""
    return isinstance(value, str) and value.startswith("{") and value.endswith("}")


def reference_key(value: str) -> str | None:
    """Return the absolute blackboard key of a ``"{key}"`` reference, or ``None`` if malformed.

    ``{area}`` is the key ``/area``; ``{/perception/area}`` is absolute already.
    """
    match = _REFERENCE.match(value)
    if match is None:
        return None
    key = match.group(1)
    return key if key.startswith("/") else "/" + key


def type_name(data_type: Any) -> str:
    """Return a readable name for a port's data type (``float``, ``list[float]``)."""
    if get_origin(data_type) is not None:
        return str(data_type).replace("typing.", "")
    return getattr(data_type, "__name__", str(data_type))


def _is_enum(data_type: Any) -> bool:
    return isinstance(data_type, type) and issubclass(data_type, enum.Enum)


def _encode_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, list | tuple):
        return ",".join(_encode_text(v) for v in value)
    return str(value)


def constant_key(value: Any) -> str:
    """Return the py_trees constant key that carries ``value`` into a port.

    Args:
        value: A checked parameter value.

    Returns:
        ``/__const_<text>`` with dots encoded, as py_trees' XML parser writes it.

    """
    return "/" + CONST_PREFIX + _encode_text(value).replace(".", DOT_REPLACEMENT)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list | tuple):
        return isinstance(b, list | tuple) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def survives_port_constant(value: Any, data_type: Any) -> bool:
    """Whether ``value`` comes out of ``setup_ports()`` unchanged when passed as a constant."""
    text = decode_const_value(constant_key(value))
    try:
        converted, result = convert_str_to_type(text, data_type)
    except (ValueError, TypeError):
        return False
    return converted and _same(result, value)


def _check_scalar(info: PortInformation, value: Any) -> tuple[Any, str | None]:
    data_type = info.data_type
    if _is_enum(data_type) and isinstance(value, str):
        members = {m.name.lower(): m for m in data_type}
        if value.lower() not in members:
            return value, f"{value!r} is not one of {', '.join(repr(m.name) for m in data_type)}"
        value = members[value.lower()]
    if isinstance(info, ParamInfo):  # our ports know their bounds and choices
        problem = info.check(value)
        if problem is not None:
            return value, problem
        return info.coerce(value), None
    if data_type is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if (data_type in (int, float) and isinstance(value, bool)) or not is_instance_of_type(value, data_type):
        return value, f"expected {type_name(data_type)}, got {type(value).__name__} {value!r}"
    return value, None


def _check_sequence(info: PortInformation, value: Any) -> tuple[Any, str | None]:
    data_type = info.data_type
    origin = get_origin(data_type)
    if not isinstance(value, list):
        return value, f"expected {type_name(data_type)} (a YAML list), got {type(value).__name__} {value!r}"
    args = get_args(data_type)
    item_type = args[0] if args else Any
    items = []
    for i, item in enumerate(value):
        if item_type is float and isinstance(item, int) and not isinstance(item, bool):
            item = float(item)
        if isinstance(item_type, type) and (
            (item_type in (int, float) and isinstance(item, bool)) or not isinstance(item, item_type)
        ):
            return value, f"item {i}: expected {type_name(item_type)}, got {type(item).__name__} {item!r}"
        minimum = info.minimum if isinstance(info, ParamInfo) else None
        maximum = info.maximum if isinstance(info, ParamInfo) else None
        if minimum is not None and item < minimum:
            return value, f"item {i}: {item!r} is below the minimum {minimum}"
        if maximum is not None and item > maximum:
            return value, f"item {i}: {item!r} is above the maximum {maximum}"
        items.append(item)
    return (tuple(items) if origin is tuple else items), None


def _has_nan(value: Any) -> bool:
    if isinstance(value, float):
        return math.isnan(value)
    if isinstance(value, list | tuple):
        return any(_has_nan(v) for v in value)
    return False


def _infinity_hint(value: Any, data_type: Any) -> str:
    """How YAML 1.2 spells infinity, if a number was meant and ``inf`` was written (a string to YAML)."""
    args = get_args(data_type)
    numeric = data_type in (int, float) or (get_origin(data_type) in (list, tuple) and args and args[0] in (int, float))
    for v in value if isinstance(value, list | tuple) else [value]:
        match = _INFINITY_WORD.match(v) if numeric and isinstance(v, str) else None
        if match:
            return f" (YAML 1.2 writes infinity as {match.group(1)}.inf)"
    return ""


def check_value(info: PortInformation, value: Any, *, as_port: bool) -> tuple[Any, str | None]:
    """Check a parameter value against its declaration.

    Args:
        info: The parameter (a :class:`~autobag_bt.tree.nodes.ParamInfo` or plain
            :class:`~py_trees.ports.PortInformation`).
        value: The value from the file (parameter references already resolved).
        as_port: Whether it will be passed as a py_trees port constant (then it must
            survive the string round trip).

    Returns:
        ``(value, None)`` with the value in the declared type (ints become floats for
        float parameters), or ``(value, message)`` saying what is wrong.

    """
    if value is None:
        return value, f"needs a {type_name(info.data_type)} value, got nothing (YAML null)"
    if _has_nan(value):
        return value, "nan is not a valid parameter value"
    if get_origin(info.data_type) in (list, tuple):
        value, problem = _check_sequence(info, value)
    else:
        value, problem = _check_scalar(info, value)
    if problem is not None:
        return value, problem + _infinity_hint(value, info.data_type)
    if as_port and not survives_port_constant(value, info.data_type):
        return value, (
            f"{value!r} cannot be passed as a py_trees port constant "
            f"(strings must not contain '{DOT_REPLACEMENT}'; list items must not contain ',' or ';')"
        )
    return value, None
