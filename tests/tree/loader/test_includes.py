"""Includes and subtrees: one scope, conflicts, overrides, nesting, cycles."""

from __future__ import annotations

from pathlib import Path

from autobag_bt.tree.loader import load_tree, validate_file


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


LIB_A = """\
version: 1
parameters:
  GAIN: 0.25
subtrees:
  probe:
    type: ProbeLeaf
    name: Probe
    gain: $GAIN
"""

LIB_B = """\
version: 1
parameters:
  GAIN: 0.75
"""


def test_include_paths_are_relative_to_the_including_file(probes, tmp_path):
    write(tmp_path / "lib" / "a.yaml", LIB_A)
    write(tmp_path / "lib" / "b.yaml", "version: 1\ninclude: [a.yaml]\n")
    main = write(tmp_path / "main.yaml", "version: 1\ninclude: [lib/b.yaml]\ntree: {subtree: probe}\n")
    leaf = load_tree(main)
    assert (leaf.name, leaf.get_input("gain")) == ("Probe", 0.25)


def test_two_includes_defining_one_name_conflict(probes, tmp_path):
    write(tmp_path / "a.yaml", LIB_A)
    write(tmp_path / "b.yaml", LIB_B)
    main = write(tmp_path / "main.yaml", "version: 1\ninclude: [a.yaml, b.yaml]\ntree: {subtree: probe}\n")
    errors = validate_file(main)
    assert len(errors) == 1
    assert (errors[0].file, errors[0].line, errors[0].key) == (str(tmp_path / "b.yaml"), 3, "GAIN")
    assert (
        f"defined in both {tmp_path / 'a.yaml'}:3 and {tmp_path / 'b.yaml'}:3; define it in {main}" in errors[0].message
    )


def test_own_definition_overrides_includes(probes, tmp_path):
    write(tmp_path / "a.yaml", LIB_A)
    write(tmp_path / "b.yaml", LIB_B)
    main = write(
        tmp_path / "main.yaml",
        "version: 1\ninclude: [a.yaml, b.yaml]\nparameters: {GAIN: 0.5}\n"
        "subtrees:\n  probe: {type: ProbeLeaf, name: Mine, gain: $GAIN}\ntree: {subtree: probe}\n",
    )
    leaf = load_tree(main)
    assert (leaf.name, leaf.get_input("gain")) == ("Mine", 0.5)


def test_diamond_include_is_not_a_conflict(probes, tmp_path):
    write(tmp_path / "common.yaml", LIB_A)
    write(tmp_path / "left.yaml", "version: 1\ninclude: [common.yaml]\n")
    write(tmp_path / "right.yaml", "version: 1\ninclude: [common.yaml]\n")
    main = write(tmp_path / "main.yaml", "version: 1\ninclude: [left.yaml, right.yaml]\ntree: {subtree: probe}\n")
    assert validate_file(main) == []


def test_nested_subtree_instances_prefix_names(probes, tmp_path):
    main = write(
        tmp_path / "main.yaml",
        """\
version: 1
subtrees:
  inner:
    type: ProbeGuard
    name: Guard
    child: {type: ProbeLeaf, name: Leaf, gain: 0.5}
  outer:
    type: Sequence
    name: Outer
    memory: true
    children:
      - subtree: inner
        name: in
tree:
  type: Selector
  memory: false
  children:
    - {subtree: outer, name: A}
    - {subtree: outer, name: B}
""",
    )
    root = load_tree(main)
    names = [node.name for node in root.iterate()]
    assert sorted(names) == sorted(["Selector", "A", "A/in", "A/in/Leaf", "B", "B/in", "B/in/Leaf"])


def test_subtree_cycle_shows_the_chain(probes, tmp_path):
    main = write(
        tmp_path / "main.yaml",
        """\
version: 1
subtrees:
  a: {type: ProbeGuard, child: {subtree: b}}
  b: {type: Inverter, child: {subtree: a}}
tree: {subtree: a}
""",
    )
    errors = validate_file(main)
    assert [(e.line, e.message) for e in errors] == [(4, "subtree cycle: a -> b -> a")]


def test_included_files_are_validated_whole(probes, tmp_path):
    write(
        tmp_path / "lib.yaml",
        "version: 1\nsubtrees:\n  unused: {type: ProbeLeaf, gain: 2.0}\ntree: {type: ProbeLeaf}\n",
    )
    main = write(tmp_path / "main.yaml", "version: 1\ninclude: [lib.yaml]\ntree: {type: ProbeLeaf, gain: 0.5}\n")
    errors = validate_file(main)
    assert [(e.file, e.line, e.key) for e in errors] == [
        (str(tmp_path / "lib.yaml"), 3, "gain"),
        (str(tmp_path / "lib.yaml"), 4, "gain"),
    ]


def test_one_document_per_file(probes, tmp_path):
    main = write(tmp_path / "main.yaml", "version: 1\ntree: {type: ProbeLeaf, gain: 0.5}\n---\nversion: 1\n")
    assert [(e.line, e.message) for e in validate_file(main)] == [
        (3, "a tree file holds one YAML document; found a second one ('---')")
    ]


def test_empty_file(probes, tmp_path):
    main = write(tmp_path / "main.yaml", "# nothing\n")
    errors = validate_file(main)
    assert len(errors) == 1 and "got an empty file" in errors[0].message
