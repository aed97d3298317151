"""Every kind of tree file error: reported at file:line, all at once, with nothing built."""

from __future__ import annotations

from pathlib import Path

import pytest

from autobag_bt.tree.loader import TreeError, TreeFileError, load_tree, validate_file

from .probes import FIXTURES, marked_line

ERRORS = FIXTURES / "errors"


def load_fails(path: Path, probes, **kwargs) -> TreeFileError:
    """Load a bad file: it must raise, list the same errors as validate_file, and build nothing."""
    with pytest.raises(TreeFileError) as info:
        load_tree(path, **kwargs)
    assert info.value.errors == validate_file(path, **kwargs)
    assert probes.built == 0 and probes.ticked == 0
    return info.value


def find(exc: TreeFileError, path: Path, marker: str, *phrases: str) -> TreeError:
    """Return the one error at the marked line of ``path`` whose message has every phrase."""
    line = marked_line(path, marker)
    hits = [e for e in exc.errors if e.file == str(path) and e.line == line and all(p in e.message for p in phrases)]
    assert len(hits) == 1, f"no single error at {path.name}:{line} with {phrases}; got:\n{exc}"
    assert f"{path}:{line}:" in str(exc)
    assert str(hits[0]).startswith(f"{path}:{line}:{hits[0].column}: ")
    return hits[0]


def test_yaml_syntax_error_names_the_parsers_line(probes):
    path = ERRORS / "syntax.yaml"
    exc = load_fails(path, probes)
    error = find(exc, path, "syntax", "YAML syntax error", "mapping values are not allowed")
    assert error.column > 1


def test_unknown_node_type_says_did_you_mean(probes):
    path = ERRORS / "unknown_type.yaml"
    exc = load_fails(path, probes)
    error = find(exc, path, "type", "unknown node type 'ProbLeaf'", "Did you mean 'ProbeLeaf'?")
    assert error.key == "type"
    assert len(exc.errors) == 1


def test_missing_required_parameter(probes):
    path = ERRORS / "params.yaml"
    error = find(
        load_fails(path, probes), path, "missing", "node 'No gain' (ProbeLeaf)", "missing required parameter 'gain'"
    )
    assert error.key == "gain"


def test_unknown_parameter_says_did_you_mean(probes):
    path = ERRORS / "params.yaml"
    error = find(load_fails(path, probes), path, "unknown", "unknown parameter 'gian' (did you mean 'gain'?)")
    assert error.key == "gian"


def test_string_for_float_is_ill_typed(probes):
    path = ERRORS / "params.yaml"
    find(load_fails(path, probes), path, "str-for-float", "parameter 'gain'", "expected float, got str '0.5'")


def test_bool_for_int_is_ill_typed(probes):
    path = ERRORS / "params.yaml"
    find(load_fails(path, probes), path, "bool-for-int", "parameter 'count'", "expected int, got bool True")


def test_out_of_range(probes):
    path = ERRORS / "params.yaml"
    find(load_fails(path, probes), path, "range", "node 'Too big' (ProbeLeaf)", "1.5 is above the maximum 1.0")


def test_not_in_choices(probes):
    path = ERRORS / "params.yaml"
    find(load_fails(path, probes), path, "choices", "is not one of", "(did you mean 'handle_or_boundary'?)")


def test_all_parameter_errors_come_together(probes):
    exc = load_fails(ERRORS / "params.yaml", probes)
    assert len(exc.errors) == 6
    assert [e.line for e in exc.errors] == sorted(e.line for e in exc.errors)
    assert str(exc).count("\n") == 5


@pytest.mark.parametrize(
    ("marker", "phrases"),
    [
        ("decorator-none", ("node 'Guard without child' (ProbeGuard)", "needs exactly one child under 'child:'")),
        ("decorator-two", ("node 'Two under children' (Inverter)", "exactly one child under 'child:', got 2")),
        ("composite-none", ("node 'Empty selector' (Selector)", "needs at least 1 child")),
        ("leaf-child", ("node 'Leaf with child' (ProbeLeaf)", "an action takes no children")),
        ("children-for-child", ("node 'Decorator with a list' (Retry)", "not 'children:' (a list)")),
        ("child-for-children", ("node 'Composite with child' (Sequence)", "under 'children:' (a list), not 'child:'")),
    ],
)
def test_wrong_child_count(probes, marker, phrases):
    path = ERRORS / "children.yaml"
    find(load_fails(path, probes), path, marker, *phrases)


def test_wrong_child_counts_are_all_reported(probes):
    assert len(load_fails(ERRORS / "children.yaml", probes).errors) == 6


def test_duplicate_node_name_points_at_both_lines(probes):
    path = ERRORS / "duplicate_names.yaml"
    exc = load_fails(path, probes)
    error = find(exc, path, "second", "duplicate node name 'Same'")
    assert f"first at {path}:{marked_line(path, 'first')}," in error.message
    assert f"again at {path}:{marked_line(path, 'second')};" in error.message


def test_subtree_used_twice_without_name_is_a_duplicate(probes):
    path = ERRORS / "duplicate_names.yaml"
    exc = load_fails(path, probes)
    error = find(exc, path, "use-2", "duplicate node name 'Probe'", "give each use of the subtree its own 'name:'")
    node, use_1 = marked_line(path, "subtree-node"), marked_line(path, "use-1")
    assert f"first at {path}:{node} (subtree 'probe_once' used at {path}:{use_1})" in error.message
    assert f"subtree 'probe_once' used at {path}:{marked_line(path, 'use-2')}" in error.message
    assert len(exc.errors) == 2


def test_include_cycle_shows_the_chain(probes):
    a, b = ERRORS / "cycle_a.yaml", ERRORS / "cycle_b.yaml"
    exc = load_fails(a, probes)
    error = find(exc, b, "cycle", f"include cycle: {a} -> {b} -> {a}")
    assert error.key == "include"
    assert len(exc.errors) == 1


def test_missing_include(probes):
    path = ERRORS / "missing_include.yaml"
    find(load_fails(path, probes), path, "missing", "included file 'no_such_file.yaml' not found")


def test_unknown_subtree_reference(probes):
    path = ERRORS / "references.yaml"
    find(load_fails(path, probes), path, "subtree", "unknown subtree 'a_prob' (did you mean 'a_probe'?)")


def test_unknown_parameter_reference(probes):
    path = ERRORS / "references.yaml"
    error = find(
        load_fails(path, probes), path, "param", "unknown parameter reference '$GAINS' (did you mean '$GAIN'?)"
    )
    assert error.key == "gain"


def test_unknown_top_level_key_and_missing_tree(probes):
    path = ERRORS / "top_level.yaml"
    exc = load_fails(path, probes)
    find(exc, path, "key", "unknown top-level key 'tre' (did you mean 'tree'?)")
    assert any(e.line == 1 and "missing 'tree:'" in e.message for e in exc.errors)


def test_wrong_version(probes):
    path = ERRORS / "wrong_version.yaml"
    find(load_fails(path, probes), path, "version", "unsupported version 2")


def test_missing_version(probes, tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("tree: {type: ProbeLeaf, gain: 0.5}\n")
    exc = load_fails(path, probes)
    assert [(e.line, e.key) for e in exc.errors] == [(1, "version")]


@pytest.mark.parametrize(
    ("marker", "phrase"),
    [
        ("anchor", "YAML anchor '&g' is not supported"),
        ("python-tag", "explicit YAML tag '!!python/object/apply:os.system' is not allowed"),
        ("local-tag", "explicit YAML tag '!half' is not allowed"),
        ("alias", "YAML alias '*g' is not supported"),
        ("duplicate-key", "duplicate key 'gain'"),
    ],
)
def test_unsafe_yaml_is_rejected(probes, marker, phrase):
    path = ERRORS / "unsafe.yaml"
    find(load_fails(path, probes), path, marker, phrase)


def test_unsafe_yaml_gives_no_follow_on_errors(probes):
    assert len(load_fails(ERRORS / "unsafe.yaml", probes).errors) == 5


def test_unknown_override(probes):
    exc = load_fails(FIXTURES / "valid" / "main.yaml", probes, parameters={"THRESHOLDS": 1.0})
    assert [str(e) for e in exc.errors] == [
        "<parameters>: unknown parameter 'THRESHOLDS' (did you mean 'THRESHOLD'?): overrides must name a "
        "parameter defined in the tree's 'parameters:' blocks (GAIN, TINY, MODE, THRESHOLD)"
    ]


def test_ill_typed_override_is_reported_where_it_is_used(probes):
    path = FIXTURES / "valid" / "main.yaml"
    exc = load_fails(path, probes, parameters={"THRESHOLD": "high"})
    assert len(exc.errors) == 1
    error = exc.errors[0]
    assert (error.file, error.key) == (str(path), "threshold")
    assert "(= $THRESHOLD, overridden by the caller): expected float, got str 'high'" in error.message


def test_missing_file():
    errors = validate_file("no/such/tree.yaml")
    assert [str(e) for e in errors] == ["no/such/tree.yaml: tree file not found"]


def test_a_directory_given_as_the_tree_file_says_so(tmp_path):
    assert [str(e) for e in validate_file(tmp_path)] == [f"{tmp_path}: is a directory, not a tree file"]


def test_a_directory_given_as_an_include_says_so(probes, tmp_path):
    (tmp_path / "lib").mkdir()
    main = tmp_path / "main.yaml"
    main.write_text("version: 1\ninclude: [lib]\ntree: {type: ProbeLeaf, gain: 0.5}\n")
    assert [e.message for e in validate_file(main)] == ["included path 'lib' is a directory, not a tree file"]


TAGGED = """\
version: 1
include: !t [a.yaml]
parameters: {P: !t 1, L: [0.5, !t 2]}
subtrees: {s: !t {type: ProbeLeaf, gain: 0.5}, r: {subtree: !t s}}
tree:
  type: Sequence
  memory: true
  name: !t tagged name
  children:
    - {type: !t ProbeLeaf}
    - {type: ProbeLeaf, name: A, gain: !t 0.5, tiny: $P}
    - !t {type: ProbeLeaf}
    - {type: Inverter, name: B, child: !t {type: ProbeLeaf}}
    - {type: Sequence, name: C, memory: true, children: !t [{type: ProbeLeaf}]}
"""


def test_a_tagged_value_is_reported_once_and_never_as_a_python_class(probes, tmp_path):
    # Each tag is an error of its own; nothing follows from it ("got a _Invalid" did).
    path = tmp_path / "tagged.yaml"
    path.write_text(TAGGED)
    exc = load_fails(path, probes)
    assert all("explicit YAML tag '!t' is not allowed" in e.message for e in exc.errors), str(exc)
    assert len(exc.errors) == TAGGED.count("!t")
    whole = tmp_path / "document.yaml"
    whole.write_text("!t {version: 1, tree: {type: ProbeLeaf, gain: 0.5}}\n")
    assert [e.message[:26] for e in validate_file(whole)] == ["explicit YAML tag '!t' is "]


@pytest.mark.parametrize(("written", "hint"), [("inf", ".inf"), ("-Infinity", "-.inf"), ("INF", ".inf")])
def test_infinity_spelt_the_python_way_hints_at_the_yaml_one(probes, tmp_path, written, hint):
    path = tmp_path / "inf.yaml"
    path.write_text(f"version: 1\ntree: {{type: ProbeLeaf, gain: 0.5, tiny: {written}}}\n")
    (error,) = validate_file(path)
    assert error.message.endswith(f"expected float, got str {written!r} (YAML 1.2 writes infinity as {hint})")
    (error,) = validate_file(FIXTURES / "valid" / "main.yaml", parameters={"THRESHOLD": written})
    assert f"(YAML 1.2 writes infinity as {hint})" in error.message
    path.write_text("version: 1\ntree: {type: ProbeLeaf, gain: 0.5, label: inf}\n")  # a string port: no hint
    assert validate_file(path) == []
