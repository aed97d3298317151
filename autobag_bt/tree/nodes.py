"""The node-type registry: every name a tree file may use, with its typed parameters.

Our leaves and decorators declare their parameters as py_trees typed input ports
(:class:`py_trees.ports.PortsMixin` with ``INPUT_PORTS``), using :class:`ParamInfo`, a
:class:`~py_trees.ports.PortInformation` that also knows its bounds and choices. That
one declaration serves three readers:

* the YAML loader (:mod:`autobag_bt.tree.loader`), which validates a file against it before
  building anything;
* py_trees' own BehaviorTree.CPP / Groot2 XML parser
  (:func:`py_trees.parsers.behaviour_tree_xml.parse_behaviour_tree_xml`), since every
  ``PortsMixin`` class is in py_trees' ports registry under its class name;
* ``autobag-bt nodes`` and ``docs/nodes.md``, generated from this registry.

py_trees' stock composites and decorators are registered here too, with their
constructor arguments described the same way, so one validator covers every node.
"""

from __future__ import annotations

import difflib
import enum
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import py_trees
import py_trees.ports
import py_trees.ports_utils
from py_trees.ports import PortInformation


@dataclass(frozen=True)
class ParamInfo(PortInformation):
    """A typed parameter (input port) with optional bounds.

    Attributes:
        minimum: Smallest allowed value (inclusive), numbers only.
        maximum: Largest allowed value (inclusive), numbers only.
        choices: Allowed values, strings only.
        unit: Unit for documentation, e.g. ``"m"``, ``"rad"``.

    """

    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    unit: str = ""

    def check(self, value: Any) -> str | None:
        """Check a value against type and bounds.

        Args:
            value: Candidate value (already parsed from the file).

        Returns:
            ``None`` if valid, else a message saying what is wrong and what is allowed.

        """
        t = self.data_type
        if typing.get_origin(t) is not None:  # list[float] etc.: isinstance cannot take them
            ok = py_trees.ports_utils.is_instance_of_type(value, t)
            return None if ok else f"expected {_type_name(t)}, got {type(value).__name__} {value!r}"
        if t is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if t in (int, float) and isinstance(value, bool) or not isinstance(value, t):
            return f"expected {_type_name(t)}, got {type(value).__name__} {value!r}"
        if self.choices is not None and value not in self.choices:
            close = difflib.get_close_matches(str(value), self.choices, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            return f"{value!r} is not one of {', '.join(map(repr, self.choices))}{hint}"
        if self.minimum is not None and value < self.minimum:
            return f"{value!r} is below the minimum {self.minimum}"
        if self.maximum is not None and value > self.maximum:
            return f"{value!r} is above the maximum {self.maximum}"
        return None

    def coerce(self, value: Any) -> Any:
        """Return ``value`` in the declared type (ints accepted for floats)."""
        if self.data_type is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        return value


def _type_name(t: Any) -> str:
    return getattr(t, "__name__", str(t))


class NodeKind(str, enum.Enum):
    """Structural role of a node type."""

    COMPOSITE = "composite"
    DECORATOR = "decorator"
    CONDITION = "condition"
    ACTION = "action"
    LEAF = "leaf"


@dataclass(frozen=True)
class NodeType:
    """One name usable as ``type:`` in a tree file.

    Attributes:
        name: The type name.
        kind: Composite, decorator, condition or action.
        factory: Class (or callable) that builds it.
        params: Parameters by name.
        doc: First paragraph of the class docstring.
        min_children: Fewest children (0 for leaves, 1 for decorators).
        max_children: Most children (``None``: unbounded).
        ports: Whether the node is a ``PortsMixin`` (parameters go through ports).

    """

    name: str
    kind: NodeKind
    factory: Callable[..., py_trees.behaviour.Behaviour]
    params: dict[str, ParamInfo]
    doc: str = ""
    min_children: int = 0
    max_children: int | None = 0
    ports: bool = False


NODE_TYPES: dict[str, NodeType] = {}
"""Every registered node type by name."""


def _first_paragraph(obj: Any) -> str:
    doc = (obj.__doc__ or "").strip()
    return " ".join(doc.split("\n\n")[0].split())


def register_node(kind: NodeKind, name: str | None = None) -> Callable[[type], type]:
    """Class decorator: register a ``PortsMixin`` leaf or decorator as a node type.

    The type is also registered in py_trees' ports registry under the same name, so
    BehaviorTree.CPP XML files can use it as a tag.

    Args:
        kind: Its structural role.
        name: Type name in tree files; defaults to the class name.

    Returns:
        The decorator, which returns the class unchanged.
    """

    def wrap(cls: type) -> type:
        is_decorator = issubclass(cls, py_trees.decorators.Decorator)
        type_name = name or cls.__name__
        if type_name != cls.__name__:
            py_trees.ports.register_ports_class(type_name, cls)
        NODE_TYPES[type_name] = NodeType(
            name=type_name,
            kind=kind,
            factory=cls,
            params=dict(cls.INPUT_PORTS),  # type: ignore[attr-defined]
            doc=_first_paragraph(cls),
            min_children=1 if is_decorator else 0,
            max_children=1 if is_decorator else 0,
            ports=True,
        )
        return cls

    return wrap


def register_composite(params: dict[str, ParamInfo] | None = None, name: str | None = None) -> Callable[[type], type]:
    """Class decorator: register a composite of this package (a ``py_trees`` ``Composite``) as a node type.

    A composite is built as py_trees' own are: ``factory(name=..., children=[...],
    **params)``; it takes one child or more.

    Args:
        params: Its constructor's parameters (beside ``name`` and ``children``) by name.
        name: Type name in tree files; defaults to the class name.

    Returns:
        The decorator, which returns the class unchanged.
    """

    def wrap(cls: type) -> type:
        if not issubclass(cls, py_trees.composites.Composite):
            raise TypeError(f"{cls.__name__} is not a py_trees Composite; register leaves with register_node")
        type_name = name or cls.__name__
        NODE_TYPES[type_name] = NodeType(
            name=type_name,
            kind=NodeKind.COMPOSITE,
            factory=cls,
            params=dict(params or {}),
            doc=_first_paragraph(cls),
            min_children=1,
            max_children=None,
        )
        return cls

    return wrap


def _builtin(
    name: str,
    factory: Callable[..., py_trees.behaviour.Behaviour],
    kind: NodeKind,
    params: dict[str, ParamInfo] | None = None,
    doc: str | None = None,
) -> None:
    children = {NodeKind.COMPOSITE: (1, None), NodeKind.DECORATOR: (1, 1)}.get(kind, (0, 0))
    NODE_TYPES[name] = NodeType(
        name=name,
        kind=kind,
        factory=factory,
        params=params or {},
        doc=doc if doc is not None else _first_paragraph(factory),
        min_children=children[0],
        max_children=children[1],
    )


_MEMORY = ParamInfo(
    bool,
    required=True,
    description="Resume at the running child (true) or re-tick from the first child every tick (false). "
    "Required: py_trees has no default, and neither do we.",
)

PARALLEL_POLICIES: dict[str, Callable[[], py_trees.common.ParallelPolicy.Base]] = {
    "success_on_all": py_trees.common.ParallelPolicy.SuccessOnAll,
    "success_on_one": py_trees.common.ParallelPolicy.SuccessOnOne,
}


def _parallel(name: str, children: list[py_trees.behaviour.Behaviour], policy: str) -> py_trees.behaviour.Behaviour:
    """Parallel: tick every child each tick; the policy decides success."""
    return py_trees.composites.Parallel(name=name, policy=PARALLEL_POLICIES[policy](), children=children)


def _oneshot(name: str, child: py_trees.behaviour.Behaviour, policy: str) -> py_trees.behaviour.Behaviour:
    pol = {
        "on_completion": py_trees.common.OneShotPolicy.ON_COMPLETION,
        "on_successful_completion": py_trees.common.OneShotPolicy.ON_SUCCESSFUL_COMPLETION,
    }[policy]
    return py_trees.decorators.OneShot(name=name, child=child, policy=pol)


def _register_builtins() -> None:
    C, D = NodeKind.COMPOSITE, NodeKind.DECORATOR  # noqa: N806
    _builtin(
        "Sequence",
        py_trees.composites.Sequence,
        C,
        {"memory": _MEMORY},
        doc="Tick children in order; fail at the first FAILURE, succeed when all succeed (py_trees).",
    )
    _builtin(
        "Selector",
        py_trees.composites.Selector,
        C,
        {"memory": _MEMORY},
        doc="Tick children in priority order; succeed at the first SUCCESS, fail when all fail (py_trees).",
    )
    _builtin(
        "Parallel",
        _parallel,
        C,
        {
            "policy": ParamInfo(
                str,
                required=False,
                default_value="success_on_all",
                choices=tuple(PARALLEL_POLICIES),
                description="When the parallel succeeds.",
            )
        },
        doc="Parallel: tick every child each tick; the policy decides success (py_trees.composites.Parallel).",
    )
    count = {"minimum": 1, "maximum": 10_000}
    _builtin(
        "Retry",
        py_trees.decorators.Retry,
        D,
        {"num_failures": ParamInfo(int, required=True, description="Failures before giving up.", **count)},
        doc="Re-run the child after each FAILURE, up to num_failures times (py_trees.decorators.Retry).",
    )
    _builtin(
        "Repeat",
        py_trees.decorators.Repeat,
        D,
        {"num_success": ParamInfo(int, required=True, description="Successes before succeeding.", **count)},
        doc="Re-run the child after each SUCCESS until num_success; fail on its first FAILURE "
        "(py_trees.decorators.Repeat).",
    )
    _builtin(
        "Timeout",
        py_trees.decorators.Timeout,
        D,
        {"duration": ParamInfo(float, required=True, minimum=0.0, unit="s", description="Time limit.")},
        doc="Fail and halt the child if it runs longer than duration (py_trees.decorators.Timeout).",
    )
    _builtin(
        "OneShot",
        _oneshot,
        D,
        {
            "policy": ParamInfo(
                str,
                required=False,
                default_value="on_successful_completion",
                choices=("on_completion", "on_successful_completion"),
                description="When the child counts as done for good.",
            )
        },
        doc="OneShot: run the child until it completes once, then keep returning that result.",
    )
    for simple, doc in (
        ("Inverter", "SUCCESS becomes FAILURE and FAILURE becomes SUCCESS."),
        ("SuccessIsFailure", "SUCCESS becomes FAILURE (with Retry: loop again after the child succeeded)."),
        ("FailureIsSuccess", "FAILURE becomes SUCCESS."),
        ("FailureIsRunning", "FAILURE becomes RUNNING."),
        ("RunningIsFailure", "RUNNING becomes FAILURE."),
        ("RunningIsSuccess", "RUNNING becomes SUCCESS."),
        ("SuccessIsRunning", "SUCCESS becomes RUNNING."),
    ):
        _builtin(simple, getattr(py_trees.decorators, simple), D, doc=f"{doc} (py_trees.decorators.{simple})")
    for leaf, doc in (("Success", "always succeeds"), ("Failure", "always fails"), ("Running", "always runs")):
        _builtin(leaf, getattr(py_trees.behaviours, leaf), NodeKind.LEAF, doc=f"{leaf}: {doc} (py_trees.behaviours).")


_register_builtins()


class UnknownNodeTypeError(LookupError):
    """A tree names a type nobody registered."""


def get_node_type(name: str) -> NodeType:
    """Look a node type up by name.

    Raises:
        UnknownNodeTypeError: With a "did you mean" and how to list the known ones.

    """
    if name in NODE_TYPES:
        return NODE_TYPES[name]
    close = difflib.get_close_matches(name, NODE_TYPES, n=1)
    hint = f" Did you mean '{close[0]}'?" if close else ""
    raise UnknownNodeTypeError(f"unknown node type '{name}'.{hint} Run 'autobag-bt nodes' for the list.")


def all_node_types() -> dict[str, NodeType]:
    """Every node type, leaves included."""
    return dict(NODE_TYPES)
