"""Checking a tree file set against the node registry, before anything is built.

:func:`check_file_set` reads the files, checks every node of every tree and subtree
against :mod:`autobag_bt.tree.nodes`, expands subtree references and checks node names for
uniqueness. It returns a :class:`NodeSpec` tree (plain data: what to build, with
checked values) and every problem found; :mod:`autobag_bt.tree.loader.build` turns a spec
without problems into behaviours.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from autobag_bt.tree.loader.errors import TreeError, chain, did_you_mean
from autobag_bt.tree.loader.files import MAX_DEPTH, Definition, Scope, TreeFile, read_file_set
from autobag_bt.tree.loader.source import EMPTY, INVALID, Mark, YList, YMap
from autobag_bt.tree.loader.values import check_value, looks_like_reference, reference_key, type_name
from autobag_bt.tree.nodes import NodeType, UnknownNodeTypeError, get_node_type

NODE_KEYS = ("type", "name", "child", "children")
"""Keys of a node mapping that are not parameters."""

REFERENCE_KEYS = ("subtree", "name")
"""Keys of a subtree reference."""

OVERRIDES_FILE = "<parameters>"
"""Pseudo-file named in errors about ``parameters=`` overrides given in code."""


@dataclass
class NodeSpec:
    """One node to build, checked.

    Attributes:
        type_name: The ``type:`` as written.
        node_type: Its registry entry (``None`` only in specs that have errors).
        name: The node's name in the built tree (subtree instance prefixes applied).
        params: Parameters given in the file, by name, in their declared types
            (``$NAME`` references resolved). Parameters left out are not here.
        references: Ports wired to blackboard keys (``"{key}"`` values), port name to
            absolute key.
        children: Child specs, in order.
        mark: Where the node's mapping starts (its ``type:`` key).
        name_mark: Where its name is written (``mark`` if it has the default name).
        via: The subtree uses this node was reached through, outermost first, as
            ``(subtree name, where it is used)``.

    """

    type_name: str
    node_type: NodeType | None
    name: str
    params: dict[str, Any] = field(default_factory=dict)
    references: dict[str, str] = field(default_factory=dict)
    children: list[Any] = field(default_factory=list)
    mark: Mark = Mark("", 0, 0)
    name_mark: Mark = Mark("", 0, 0)
    via: tuple[tuple[str, Mark], ...] = ()

    def iterate(self) -> Iterator[NodeSpec]:
        """Yield this node and its descendants, depth first."""
        yield self
        for child in self.children:
            yield from child.iterate()

    def where(self) -> str:
        """Return where the node is written, with the subtree uses that led to it."""
        uses = ", ".join(f"subtree '{name}' used at {mark.short()}" for name, mark in reversed(self.via))
        return f"{self.name_mark.short()} ({uses})" if uses else self.name_mark.short()


@dataclass
class _Reference:
    subtree: str
    name: str | None
    mark: Mark


_MISSING = object()


def _a(noun: str) -> str:
    return f"an {noun}" if noun[0] in "aeiou" else f"a {noun}"


def _describe(value: Any) -> str:
    if isinstance(value, YMap):
        return "a mapping"
    if isinstance(value, YList):
        return "a list"
    return f"{type(value).__name__} {value!r}"


class _Checker:
    def __init__(self, scope: Scope, overrides: Mapping[str, Any], errors: list[TreeError]) -> None:
        self.scope = scope
        self.overrides = overrides
        self.errors = errors
        self.templates: dict[int, NodeSpec | _Reference | None] = {}
        self.too_deep = False  # the expanded tree passed MAX_DEPTH (reported once)

    def error(self, mark: Mark, key: str, message: str) -> None:
        self.errors.append(mark.error(key, message))

    # -- nodes -------------------------------------------------------------------------

    def node(self, value: Any, mark: Mark, key: str, depth: int = 1) -> NodeSpec | _Reference | None:
        if value is INVALID:
            return None
        if depth > MAX_DEPTH:
            self.error(mark, key, f"nodes nest more than {MAX_DEPTH} levels deep in this file")
            return None
        if not isinstance(value, YMap):
            self.error(mark, key, f"a node is a mapping with 'type:' (or 'subtree:'), got {_describe(value)}")
            return None
        if "subtree" in value:
            return self.reference(value)
        if "type" not in value:
            self.error(value.mark, "type", "node has no 'type:' (or 'subtree:' for a subtree reference)")
            self.children(value, None, "node", depth)
            return None
        type_name_ = value["type"]
        type_mark = value.value_marks["type"]
        if not isinstance(type_name_, str):
            if type_name_ is not INVALID:
                self.error(type_mark, "type", f"'type' is a node type name, got {_describe(type_name_)}")
            self.children(value, None, "node", depth)
            return None
        node_type: NodeType | None
        try:
            node_type = get_node_type(type_name_)
        except UnknownNodeTypeError as exc:
            self.error(type_mark, "type", str(exc))
            node_type = None
        name = self.name(value, type_name_)
        label = f"node '{name}' ({type_name_})"
        params: dict[str, Any] = {}
        references: dict[str, str] = {}
        if node_type is not None:
            params, references = self.params(value, node_type, label)
        children = self.children(value, node_type, label, depth)
        type_key_mark = value.key_marks["type"]
        name_mark = value.value_marks.get("name", type_key_mark) if name != type_name_ else type_key_mark
        return NodeSpec(type_name_, node_type, name, params, references, children, type_key_mark, name_mark)

    def name(self, value: YMap, default: Any) -> Any:
        if "name" not in value:
            return default
        name = value["name"]
        mark = value.value_marks["name"]
        if name is INVALID:
            return default
        if not isinstance(name, str) or not name.strip():
            self.error(mark, "name", f"'name' is a non-empty string, got {_describe(name)}")
            return default
        if ":" in name or any(ord(c) < 32 for c in name):
            self.error(
                mark,
                "name",
                f"node name {name!r} must not contain ':' (Graphviz dot graphs read it as a port) "
                "or control characters",
            )
        return name

    def reference(self, value: YMap) -> _Reference | None:
        subtree = value["subtree"]
        mark = value.value_marks["subtree"]
        for key in value:
            if key not in REFERENCE_KEYS:
                hint = " (a node has either 'type:' or 'subtree:')" if key == "type" else ""
                self.error(
                    value.key_marks[key],
                    key,
                    f"subtree reference '{subtree}': unknown key '{key}'{hint}; "
                    "a reference takes only 'subtree:' and 'name:'",
                )
        if not isinstance(subtree, str):
            if subtree is not INVALID:
                self.error(mark, "subtree", f"'subtree' is a subtree name, got {_describe(subtree)}")
            return None
        if subtree not in self.scope.subtrees:
            known = ", ".join(self.scope.subtrees) or "none"
            self.error(
                mark,
                "subtree",
                f"unknown subtree '{subtree}'{did_you_mean(subtree, self.scope.subtrees)}; defined: {known}",
            )
            return None
        return _Reference(subtree, self.name(value, None), value.key_marks["subtree"])

    def resolve(self, raw: Any, mark: Mark, key: str, label: str) -> tuple[Any, str]:
        if raw is INVALID:
            return _MISSING, ""
        if isinstance(raw, YMap):
            self.error(mark, key, f"{label}: parameter '{key}' is a plain value or a list, not a mapping")
            return _MISSING, ""
        if isinstance(raw, YList):
            return (_MISSING, "") if INVALID in raw else (list(raw), "")
        if not (isinstance(raw, str) and raw.startswith("$")):
            return raw, ""
        if raw.startswith("$$"):
            return raw[1:], ""
        name = raw[1:]
        if name in self.overrides:
            return self.overrides[name], f" (= ${name}, overridden by the caller)"
        definition = self.scope.parameters.get(name)
        if definition is None:
            hint = did_you_mean(raw, [f"${n}" for n in self.scope.parameters]) or " (write '$$' for a literal '$')"
            self.error(mark, key, f"{label}: parameter '{key}': unknown parameter reference '{raw}'{hint}")
            return _MISSING, ""
        if definition.value is INVALID:
            return _MISSING, ""
        return definition.value, f" (= ${name} from {definition.mark.short()})"

    def params(self, value: YMap, node_type: NodeType, label: str) -> tuple[dict[str, Any], dict[str, str]]:
        infos = node_type.params
        outputs = dict(getattr(node_type.factory, "OUTPUT_PORTS", {})) if node_type.ports else {}
        params: dict[str, Any] = {}
        references: dict[str, str] = {}
        for key, raw in value.items():
            if key in NODE_KEYS:
                continue
            key_mark, value_mark = value.key_marks[key], value.value_marks[key]
            if key not in infos and key not in outputs:
                listed = ", ".join([*infos, *outputs]) or "none"
                self.error(
                    key_mark,
                    key,
                    f"{label}: unknown parameter '{key}'{did_you_mean(key, [*infos, *outputs, *NODE_KEYS])}; "
                    f"{node_type.name} takes: {listed}",
                )
                continue
            resolved, origin = self.resolve(raw, value_mark, key, label)
            if resolved is _MISSING:
                continue
            if looks_like_reference(resolved):
                blackboard_key = reference_key(resolved)
                if not node_type.ports:
                    self.error(
                        value_mark,
                        key,
                        f"{label}: parameter '{key}'{origin}: {node_type.name} takes a constant, "
                        f"not a blackboard reference {resolved!r}",
                    )
                elif blackboard_key is None:
                    self.error(
                        value_mark,
                        key,
                        f"{label}: parameter '{key}'{origin}: malformed blackboard reference {resolved!r} "
                        "(write '{name}' or '{/namespace/name}', names of letters, digits and '_')",
                    )
                else:
                    references[key] = blackboard_key
                continue
            if key in outputs:
                self.error(
                    value_mark,
                    key,
                    f"{label}: '{key}' is an output port: wire it to a blackboard key, e.g. '{{{key}}}'",
                )
                continue
            checked, problem = check_value(infos[key], resolved, as_port=node_type.ports)
            if problem is not None:
                self.error(value_mark, key, f"{label}: parameter '{key}'{origin}: {problem}")
            else:
                params[key] = checked
        for key, info in infos.items():
            if key not in value and info.required and not info.has_default:
                about = f": {info.description}" if info.description else ""
                self.error(
                    value.key_marks["type"],
                    key,
                    f"{label}: missing required parameter '{key}' ({type_name(info.data_type)}{about})",
                )
        return params, references

    def children(self, value: YMap, node_type: NodeType | None, label: str, depth: int) -> list[Any]:
        raw: list[tuple[Any, Mark, str]] = []
        for key in ("child", "children"):
            if key not in value:
                continue
            items = value[key]
            if isinstance(items, YList):
                raw.extend((item, mark, key) for item, mark in zip(items, items.item_marks, strict=True))
            elif items is not None and items is not INVALID:
                raw.append((items, value.value_marks[key], key))
        specs = [spec for item, mark, key in raw if (spec := self.node(item, mark, key, depth + 1)) is not None]
        if node_type is not None and INVALID not in (value.get("child"), value.get("children")):
            self.child_count(value, node_type, label)
        return specs

    def child_count(self, value: YMap, node_type: NodeType, label: str) -> None:
        kind = node_type.kind.value
        minimum, maximum = node_type.min_children, node_type.max_children
        has_child, has_children = "child" in value, "children" in value
        type_mark = value.key_marks["type"]

        def count(key: str) -> int:
            items = value[key]
            return len(items) if isinstance(items, YList) else (0 if items is None else 1)

        if maximum == 0:
            for key in ("child", "children"):
                if key in value:
                    self.error(value.key_marks[key], key, f"{label}: {_a(kind)} takes no children")
            return
        if has_child and has_children:
            self.error(
                value.key_marks["children"], "children", f"{label}: give either 'child:' or 'children:', not both"
            )
            return
        if maximum == 1:
            if has_children:
                n = count("children")
                if n == 1:
                    message = "takes its one child under 'child:' (a node mapping), not 'children:' (a list)"
                else:
                    message = f"takes exactly one child under 'child:', got {n} under 'children:'"
                self.error(value.key_marks["children"], "children", f"{label}: {_a(kind)} {message}")
            elif not has_child or value["child"] is None:
                self.error(type_mark, "child", f"{label}: {_a(kind)} needs exactly one child under 'child:'")
            elif isinstance(value["child"], YList):
                self.error(
                    value.value_marks["child"],
                    "child",
                    f"{label}: 'child:' takes one node (a mapping), got a list of {count('child')}",
                )
            return
        if has_child:
            self.error(
                value.key_marks["child"],
                "child",
                f"{label}: {_a(kind)} lists its children under 'children:' (a list), not 'child:'",
            )
            return
        if not has_children or count("children") == 0:
            self.error(type_mark, "children", f"{label}: {_a(kind)} needs at least {minimum} child under 'children:'")
            return
        if not isinstance(value["children"], YList):
            self.error(value.value_marks["children"], "children", f"{label}: 'children:' is a list of nodes")
            return
        n = count("children")
        if n < minimum or (maximum is not None and n > maximum):
            most = "" if maximum is None else f" and at most {maximum}"
            self.error(
                value.key_marks["children"], "children", f"{label}: needs at least {minimum}{most} children, got {n}"
            )

    # -- subtrees ----------------------------------------------------------------------

    def check_subtree_cycles(self) -> None:
        state: dict[str, int] = {}  # 1: on the stack, 2: done
        stack: list[str] = []

        def references(template: Any) -> Iterator[_Reference]:
            if isinstance(template, _Reference):
                yield template
            elif isinstance(template, NodeSpec):
                for child in template.children:
                    yield from references(child)

        def refs_of(name: str) -> Iterator[_Reference]:
            return references(self.templates.get(id(self.scope.subtrees[name])))

        # Depth first without recursion: a chain of subtree uses may be as long as the
        # file set defines subtrees.
        for start in self.scope.subtrees:
            if start in state:
                continue
            state[start] = 1
            stack.append(start)
            pending = [refs_of(start)]
            while pending:
                ref = next(pending[-1], None)
                if ref is None:
                    pending.pop()
                    state[stack.pop()] = 2
                elif state.get(ref.subtree) == 1:
                    cycle = stack[stack.index(ref.subtree) :] + [ref.subtree]
                    self.error(ref.mark, "subtree", f"subtree cycle: {' -> '.join(cycle)}")
                elif ref.subtree not in state and ref.subtree in self.scope.subtrees:
                    state[ref.subtree] = 1
                    stack.append(ref.subtree)
                    pending.append(refs_of(ref.subtree))

    def expand(
        self, template: Any, via: tuple[tuple[str, Mark], ...], active: tuple[str, ...], depth: int = 1
    ) -> NodeSpec | None:
        if template is None or self.too_deep:
            return None
        if depth > MAX_DEPTH or len(via) > MAX_DEPTH:
            self.too_deep = True
            uses = chain([f"{name} ({mark.short()})" for name, mark in via])
            what = f"{MAX_DEPTH} levels deep" if depth > MAX_DEPTH else f"{MAX_DEPTH} subtree uses deep"
            self.error(
                via[-1][1] if via else template.mark,
                "subtree",
                f"the tree nests more than {what} after subtree expansion; subtree uses: {uses or 'none'}",
            )
            return None
        if isinstance(template, _Reference):
            definition = self.scope.subtrees.get(template.subtree)
            if definition is None or template.subtree in active:  # unknown or a cycle: reported already
                return None
            instance = self.expand(
                self.templates.get(id(definition)),
                (*via, (template.subtree, template.mark)),
                (*active, template.subtree),
                depth,
            )
            if instance is not None and template.name is not None:
                for node in instance.iterate():
                    if node is not instance:
                        node.name = f"{template.name}/{node.name}"
                instance.name = template.name
            return instance
        children = [c for child in template.children if (c := self.expand(child, via, active, depth + 1)) is not None]
        return dataclasses.replace(template, children=children, via=via)

    def check_names(self, root: NodeSpec) -> None:
        seen: dict[str, NodeSpec] = {}
        for node in root.iterate():
            first = seen.setdefault(node.name, node)
            if first is node:
                continue
            hint = (
                "give each use of the subtree its own 'name:' (its nodes are then named '<name>/<node>')"
                if node.via or first.via
                else "give one of them another 'name:'"
            )
            self.error(
                node.via[0][1] if node.via else node.name_mark,
                "name",
                f"duplicate node name '{node.name}': first at {first.where()}, again at {node.where()}; "
                f"node names must be unique in the whole tree: {hint}",
            )


def _check_overrides(scope: Scope, overrides: Mapping[str, Any], errors: list[TreeError]) -> None:
    for name in overrides:
        if name not in scope.parameters:
            defined = ", ".join(scope.parameters) or "none"
            errors.append(
                TreeError(
                    OVERRIDES_FILE,
                    0,
                    0,
                    name,
                    f"unknown parameter '{name}'{did_you_mean(name, scope.parameters)}: overrides must name a "
                    f"parameter defined in the tree's 'parameters:' blocks ({defined})",
                )
            )


def _sorted(errors: list[TreeError], files: list[TreeFile]) -> list[TreeError]:
    rank = {f.shown: i for i, f in enumerate(files)}
    unique = list(dict.fromkeys(errors))
    return sorted(unique, key=lambda e: (rank.get(e.file, len(rank)), e.line, e.column))


def check_file_set(
    path: str | os.PathLike[str], overrides: Mapping[str, Any] | None = None
) -> tuple[NodeSpec | None, list[TreeError]]:
    """Read and check a tree file and its includes.

    Args:
        path: The root tree file.
        overrides: Values replacing those of the files' ``parameters`` blocks.

    Returns:
        ``(spec, errors)``: the expanded root node spec (``None`` if there is no tree to
        expand) and every problem found, in file then line order. The spec is fit to
        build only when ``errors`` is empty.

    """
    overrides = dict(overrides or {})
    try:
        return _check(os.fspath(path), overrides)
    except RecursionError:  # a last resort: the depth limits should keep every walk well inside it
        message = f"the tree's includes or subtrees nest too deep to check (at most {MAX_DEPTH} levels)"
        return None, [TreeError(os.fspath(path), 0, 0, "", message)]


def _check(path: str, overrides: dict[str, Any]) -> tuple[NodeSpec | None, list[TreeError]]:
    file_set = read_file_set(path)
    root, files, scope, errors = file_set.root, file_set.files, file_set.scope, file_set.errors
    if not file_set.complete:  # names the unread files define would be reported as unknown
        return None, _sorted(errors, files)
    _check_overrides(scope, overrides, errors)
    checker = _Checker(scope, overrides, errors)
    definitions: list[Definition] = [d for f in files for d in f.subtrees.values()]
    for definition in definitions:
        checker.templates[id(definition)] = checker.node(definition.value, definition.value_mark, definition.name)
    root_template = None
    for tree_file in files:
        if tree_file.tree is not None and tree_file.tree is not EMPTY:
            template = checker.node(tree_file.tree, tree_file.tree_mark or Mark(tree_file.shown, 1, 1), "tree")
            if tree_file is root:
                root_template = template
    if root.document_mark is not None and root.tree is None:
        errors.append(root.document_mark.error("tree", "missing 'tree:' (the root node of the tree)"))
    checker.check_subtree_cycles()
    spec = checker.expand(root_template, (), ())
    if spec is not None:
        checker.check_names(spec)
    return spec, _sorted(errors, files)
