"""The file set of a tree: the root file, its includes, and the names they define.

Every file has the same top level (``version``, ``include``, ``parameters``,
``subtrees``, ``tree``). Names are resolved in one scope, the root file's: its own
``parameters`` and ``subtrees`` plus everything its includes define (recursively).
A file's own definitions override those of its includes; two includes that define the
same name differently are an error, resolved by defining the name in the including file.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Any

from autobag_bt.tree.loader.errors import TreeError, chain, did_you_mean
from autobag_bt.tree.loader.source import EMPTY, INVALID, Mark, YList, YMap, read_yaml

FORMAT_VERSION = 1
"""The tree file format this loader reads (``version: 1``)."""

TOP_LEVEL_KEYS = ("version", "include", "parameters", "subtrees", "tree")

NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
"""Parameter and subtree names: letters, digits and ``_``, not starting with a digit."""

MAX_DEPTH = 100
"""How deep a tree may nest: files in an include chain, subtree uses inside subtree uses,
and node levels after subtree expansion, each at most this many. Real trees nest about ten
deep; the limit keeps every tool that walks a tree (the checker, py_trees' ticking and
drawing) well inside Python's recursion limit."""


@dataclass
class Definition:
    """A named parameter value or subtree body.

    Attributes:
        name: The name.
        value: The parameter value, or the subtree's root node mapping.
        mark: Where the name is written.
        value_mark: Where the value starts.

    """

    name: str
    value: Any
    mark: Mark
    value_mark: Mark


@dataclass
class TreeFile:
    """One file of a tree's file set.

    Attributes:
        shown: The path as shown in messages (relative to the root file's directory as given).
        real: The resolved path (identity of the file).
        includes: The files it includes, in order (without those closing a cycle).
        parameters: Its own ``parameters`` block.
        subtrees: Its own ``subtrees`` block.
        tree: Its ``tree`` node mapping, if any.
        tree_mark: Where ``tree`` is written.
        document_mark: Where the file's top-level mapping starts (``None`` if the file
            could not be read as one).

    """

    shown: str
    real: str
    includes: list[TreeFile] = field(default_factory=list)
    parameters: dict[str, Definition] = field(default_factory=dict)
    subtrees: dict[str, Definition] = field(default_factory=dict)
    tree: Any = None
    tree_mark: Mark | None = None
    document_mark: Mark | None = None


@dataclass
class Scope:
    """The names visible to the nodes of a tree.

    Attributes:
        parameters: Parameter definitions by name.
        subtrees: Subtree definitions by name.

    """

    parameters: dict[str, Definition] = field(default_factory=dict)
    subtrees: dict[str, Definition] = field(default_factory=dict)


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, str | int | float | bool)


class _Reader:
    def __init__(self) -> None:
        self.errors: list[TreeError] = []
        self.files: dict[str, TreeFile] = {}
        self.too_deep = False  # an include chain was cut at MAX_DEPTH files

    def read(self, shown: str, stack: list[TreeFile]) -> TreeFile:
        real = os.path.realpath(shown)
        tree_file = TreeFile(shown=shown, real=real)
        self.files[real] = tree_file
        data, errors = read_yaml(real, shown)
        self.errors.extend(errors)
        if data is None or data is INVALID:  # unreadable, or a tagged document (reported)
            return tree_file
        if not isinstance(data, YMap):
            got = "an empty file" if data is EMPTY else f"a {type(data).__name__}"
            self.errors.append(
                TreeError(shown, 1, 1, "", f"a tree file is a mapping with 'version: {FORMAT_VERSION}'; got {got}")
            )
            return tree_file
        tree_file.document_mark = data.mark
        for key in data:
            if key not in TOP_LEVEL_KEYS:
                self.errors.append(
                    data.key_marks[key].error(
                        key,
                        f"unknown top-level key '{key}'{did_you_mean(key, TOP_LEVEL_KEYS)}; "
                        f"allowed: {', '.join(TOP_LEVEL_KEYS)}",
                    )
                )
        self._version(data, shown)
        if "include" in data:
            self._includes(data, tree_file, [*stack, tree_file])
        if "parameters" in data:
            tree_file.parameters = self._parameters(data)
        if "subtrees" in data:
            tree_file.subtrees = self._subtrees(data)
        if "tree" in data:
            tree_file.tree = data["tree"]
            tree_file.tree_mark = data.value_marks["tree"]
        return tree_file

    def _version(self, data: YMap, shown: str) -> None:
        if "version" not in data:
            self.errors.append(
                data.mark.error("version", f"missing 'version: {FORMAT_VERSION}' (the tree file format version)")
            )
            return
        version = data["version"]
        if version is INVALID:
            return
        if isinstance(version, bool) or version != FORMAT_VERSION:
            self.errors.append(
                data.value_marks["version"].error(
                    "version", f"unsupported version {version!r}: this loader reads 'version: {FORMAT_VERSION}'"
                )
            )

    def _includes(self, data: YMap, tree_file: TreeFile, stack: list[TreeFile]) -> None:
        entries = data["include"]
        if entries is None or entries is INVALID:
            return
        if isinstance(entries, str):
            entries_list: list[tuple[Any, Mark]] = [(entries, data.value_marks["include"])]
        elif isinstance(entries, YList):
            entries_list = list(zip(entries, entries.item_marks, strict=True))
        else:
            self.errors.append(data.value_marks["include"].error("include", "'include' takes a list of file paths"))
            return
        base = os.path.dirname(tree_file.shown)
        for entry, mark in entries_list:
            if entry is INVALID:
                continue
            if not isinstance(entry, str) or not entry:
                self.errors.append(mark.error("include", f"an include is a file path, got {entry!r}"))
                continue
            shown = os.path.normpath(os.path.join(base, entry))
            real = os.path.realpath(shown)
            if os.path.isdir(real):
                self.errors.append(mark.error("include", f"included path '{entry}' is a directory, not a tree file"))
                continue
            if not os.path.isfile(real):
                self.errors.append(mark.error("include", f"included file '{entry}' not found (looked for {shown})"))
                continue
            on_stack = [f.real for f in stack]
            if real in on_stack:
                cycle = [f.shown for f in stack[on_stack.index(real) :]] + [shown]
                self.errors.append(mark.error("include", f"include cycle: {' -> '.join(cycle)}"))
                continue
            if real not in self.files and len(stack) >= MAX_DEPTH:
                files = chain([f.shown for f in stack] + [shown])
                self.errors.append(mark.error("include", f"includes nest more than {MAX_DEPTH} files deep: {files}"))
                self.too_deep = True
                continue
            included = self.files.get(real) or self.read(shown, stack)
            if included not in tree_file.includes:
                tree_file.includes.append(included)

    def _parameters(self, data: YMap) -> dict[str, Definition]:
        block = data["parameters"]
        if block is None or block is INVALID:
            return {}
        if not isinstance(block, YMap):
            self.errors.append(
                data.value_marks["parameters"].error("parameters", "'parameters' is a mapping of NAME: value")
            )
            return {}
        out: dict[str, Definition] = {}
        for name, value in block.items():
            mark, value_mark = block.key_marks[name], block.value_marks[name]
            if not NAME_PATTERN.match(name):
                self.errors.append(
                    mark.error(
                        name, f"parameter name '{name}' must be letters, digits and '_', not starting with a digit"
                    )
                )
                continue
            if isinstance(value, YList) and INVALID in value:  # a tagged item (reported)
                value = INVALID
            elif isinstance(value, YMap) or (isinstance(value, YList) and not all(map(_is_scalar, value))):
                self.errors.append(
                    value_mark.error(name, f"parameter '{name}' must be a plain value or a list of plain values")
                )
                continue
            if isinstance(value, str) and value.startswith("$"):
                if not value.startswith("$$"):
                    self.errors.append(
                        value_mark.error(
                            name,
                            f"parameter '{name}' = {value!r}: parameters hold values, not references "
                            "(write '$$' for a literal '$')",
                        )
                    )
                    continue
                value = value[1:]
            out[name] = Definition(name, list(value) if isinstance(value, YList) else value, mark, value_mark)
        return out

    def _subtrees(self, data: YMap) -> dict[str, Definition]:
        block = data["subtrees"]
        if block is None or block is INVALID:
            return {}
        if not isinstance(block, YMap):
            self.errors.append(data.value_marks["subtrees"].error("subtrees", "'subtrees' is a mapping of NAME: node"))
            return {}
        out: dict[str, Definition] = {}
        for name, value in block.items():
            mark = block.key_marks[name]
            if not NAME_PATTERN.match(name):
                self.errors.append(
                    mark.error(
                        name, f"subtree name '{name}' must be letters, digits and '_', not starting with a digit"
                    )
                )
                continue
            out[name] = Definition(name, value, mark, block.value_marks[name])
        return out


def _merge_scope(tree_file: TreeFile, memo: dict[str, Scope], errors: list[TreeError]) -> Scope:
    if tree_file.real in memo:
        return memo[tree_file.real]
    scope = Scope()
    memo[tree_file.real] = scope  # guards against cycles (already reported)
    for included in tree_file.includes:
        inner = _merge_scope(included, memo, errors)
        for kind, mine, theirs, own in (
            ("parameter", scope.parameters, inner.parameters, tree_file.parameters),
            ("subtree", scope.subtrees, inner.subtrees, tree_file.subtrees),
        ):
            for name, definition in theirs.items():
                first = mine.get(name)
                if first is None or first.mark == definition.mark:
                    mine[name] = definition
                elif name not in own:
                    errors.append(
                        definition.mark.error(
                            name,
                            f"{kind} '{name}' is defined in both {first.mark.short()} and {definition.mark.short()}; "
                            f"define it in {tree_file.shown} to choose",
                        )
                    )
    scope.parameters.update(tree_file.parameters)
    scope.subtrees.update(tree_file.subtrees)
    return scope


@dataclass
class FileSet:
    """A root tree file and everything it includes, read.

    Attributes:
        root: The root file.
        files: Every file read, root first.
        scope: The root's scope.
        errors: The problems found in the file structure (syntax, top level, includes,
            parameter and subtree blocks).
        complete: ``False`` when the root file could not be found or an include chain was
            cut at :data:`MAX_DEPTH` files: the names the files beyond would define are
            unknown, so checking nodes against the scope would report them as undefined.

    """

    root: TreeFile
    files: list[TreeFile]
    scope: Scope
    errors: list[TreeError]
    complete: bool = True


def read_file_set(path: str) -> FileSet:
    """Read a root tree file and everything it includes.

    Args:
        path: The root file.

    Returns:
        The files, the root's scope and the problems found in the file structure.

    """
    reader = _Reader()
    shown = os.fspath(path)
    if not os.path.isfile(shown):
        root = TreeFile(shown=shown, real=os.path.realpath(shown))
        what = "is a directory, not a tree file" if os.path.isdir(shown) else "tree file not found"
        return FileSet(root, [root], Scope(), [TreeError(shown, 0, 0, "", what)], complete=False)
    root = reader.read(shown, [])
    errors = reader.errors
    scope = _merge_scope(root, {}, errors)
    return FileSet(root, list(reader.files.values()), scope, errors, complete=not reader.too_deep)
