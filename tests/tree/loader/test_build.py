"""Building trees from valid files: structure, names, port values, ticking."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.tree.loader import TreeFileError, load_tree, read_tree_spec, validate_file

from .probes import FIXTURES, ProbeCheck, ProbeGuard, ProbeLeaf

MAIN = FIXTURES / "valid" / "main.yaml"


def shape(node: py_trees.behaviour.Behaviour) -> tuple:
    """(class name, node name, children shapes) of a built tree."""
    return (type(node).__name__, node.name, tuple(shape(c) for c in node.children))


def inputs(node) -> dict:
    """Every input port value a ports node reads."""
    return {port: node.get_input(port) for port in node.INPUT_PORTS if port != "value"}


def by_name(root: py_trees.behaviour.Behaviour) -> dict:
    return {node.name: node for node in root.iterate()}


def test_valid_file_has_no_errors(probes):
    assert validate_file(MAIN) == []


def test_structure_and_subtree_instance_names(probes):
    root = load_tree(MAIN)
    assert shape(root) == (
        "Sequence",
        "Root",
        (
            ("ProbeLeaf", "Expand", ()),
            ("ProbeCheck", "Area small", ()),
            ("ProbeGuard", "first", (("ProbeLeaf", "first/Probe", ()),)),
            ("ProbeGuard", "second", (("ProbeLeaf", "second/Probe", ()),)),
            ("Retry", "Retry", (("ProbeLeaf", "Defaults", ()),)),
        ),
    )
    assert root.memory is True
    assert by_name(root)["Retry"].num_failures == 2
    assert probes.built == 7 and probes.ticked == 0


def test_ports_deliver_file_values_and_defaults(probes):
    nodes = by_name(load_tree(MAIN))
    assert inputs(nodes["Expand"]) == {
        "gain": 0.55,
        "count": 4,
        "mode": "handle_or_boundary",
        "enabled": False,
        "label": "v1.2.3",
        "tiny": 1e-05,
        "offset": -3,
    }
    assert type(nodes["Expand"].get_input("tiny")) is float
    defaults = {port: info.default_value for port, info in ProbeLeaf.INPUT_PORTS.items() if port != "gain"}
    assert inputs(nodes["Defaults"]) == {"gain": 1.0, **defaults}
    assert type(nodes["Defaults"].get_input("gain")) is float  # `gain: 1` in the file
    assert nodes["first/Probe"].get_input("gain") == 0.25  # $GAIN from common.yaml
    assert nodes["first"].get_input("limit") == 4
    assert nodes["Area small"].get_input("threshold") == 0.5


def test_built_tree_ticks_with_blackboard_references(probes):
    root = load_tree(MAIN)
    writer = py_trees.blackboard.Client(name="test")
    writer.register_key("/area", access=py_trees.common.Access.WRITE)
    writer.register_key("/expand_result", access=py_trees.common.Access.READ)
    writer.set("/area", 0.1)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(timeout=1.0)
    tree.tick()
    assert root.status == Status.SUCCESS
    assert [name for name, _ in ProbeLeaf.seen] == ["Expand", "first/Probe", "second/Probe", "Defaults"]
    assert ProbeGuard.seen == [("first", 4), ("second", 4)]
    assert writer.get("/expand_result") == 0.55  # output port wired by "{expand_result}"

    writer.set("/area", 0.9)  # above the threshold: the condition fails, so does the sequence
    py_trees.tests.tick_tree(root, 1, 1)
    assert by_name(root)["Area small"].status == Status.FAILURE
    assert root.status == Status.FAILURE


def test_overrides_replace_file_parameters(probes):
    nodes = by_name(load_tree(MAIN, parameters={"GAIN": 0.75, "THRESHOLD": 2}))
    assert nodes["first/Probe"].get_input("gain") == 0.75
    assert nodes["second/Probe"].get_input("gain") == 0.75
    assert nodes["Area small"].get_input("threshold") == 2.0


def test_override_is_checked_against_the_port(probes):
    with pytest.raises(TreeFileError, match=r"parameter 'gain' \(= \$GAIN, overridden by the caller\): 3.0 is above"):
        load_tree(MAIN, parameters={"GAIN": 3.0})
    assert probes.built == 0


def test_read_tree_spec_builds_nothing(probes):
    spec = read_tree_spec(MAIN)
    assert sorted(node.name for node in spec.iterate()) == sorted(node.name for node in load_tree(MAIN).iterate())
    expand = next(node for node in spec.iterate() if node.name == "Expand")
    assert expand.params["gain"] == 0.55 and expand.references == {"result": "/expand_result"}
    assert spec.children[2].via[0][0] == "guarded_probe"
    assert probes.built == 7  # only the load_tree() call built


def write_leaf(tmp_path, **params) -> str:
    lines = ["version: 1", "tree:", "  type: ProbeLeaf", "  name: Leaf"]
    lines += [f"  {key}: {value}" for key, value in params.items()]
    path = tmp_path / "leaf.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("port", "yaml_value", "expected"),
    [
        ("gain", "0.55", 0.55),
        ("gain", "0", 0.0),
        ("gain", "1", 1.0),
        ("tiny", "1e-05", 1e-05),
        ("tiny", "-1.5E+3", -1500.0),
        ("tiny", "0.30000000000000004", 0.1 + 0.2),
        ("tiny", "1e300", 1e300),
        ("tiny", "-0.0", -0.0),
        ("tiny", ".inf", float("inf")),
        ("offset", "-3", -3),
        ("offset", "0x1F", 31),
        ("offset", "012", 12),  # YAML 1.2: decimal, not octal
        ("enabled", "true", True),
        ("enabled", "False", False),
        ("mode", "handle_or_boundary", "handle_or_boundary"),
        ("label", "a.b.c", "a.b.c"),
        ("label", "'1.5'", "1.5"),
        ("label", "on", "on"),  # YAML 1.2: a string, not a bool
        ("label", "x/y", "x/y"),
        ("label", "'  padded '", "  padded "),
        ("label", "''", ""),
        ("label", "'$$HOME'", "$HOME"),
        ("label", "1:20", "1:20"),  # YAML 1.2: a string, not sexagesimal 80
    ],
)
def test_port_constants_round_trip(probes, tmp_path, port, yaml_value, expected):
    params = {"gain": "0.5", port: yaml_value}
    leaf = load_tree(write_leaf(tmp_path, **params))
    value = leaf.get_input(port)
    assert value == expected and type(value) is type(expected)
    assert str(value) == str(expected)  # also keeps the sign of -0.0


def test_string_that_ports_cannot_carry_is_an_error(probes, tmp_path):
    errors = validate_file(write_leaf(tmp_path, gain="0.5", label="a__DOT__b"))
    assert len(errors) == 1 and "cannot be passed as a py_trees port constant" in errors[0].message


def test_nan_is_rejected(probes, tmp_path):
    errors = validate_file(write_leaf(tmp_path, gain=".nan"))
    assert [(e.line, e.key) for e in errors] == [(5, "gain")]


def test_absolute_blackboard_reference(probes, tmp_path):
    path = tmp_path / "check.yaml"
    path.write_text("version: 1\ntree: {type: ProbeCheck, value: '{/perception/area}', threshold: 0.5}\n")
    check = load_tree(path)
    assert isinstance(check, ProbeCheck)
    writer = py_trees.blackboard.Client(name="test")
    writer.register_key("/perception/area", access=py_trees.common.Access.WRITE)
    writer.set("/perception/area", 0.25)
    assert check.get_input("value") == 0.25
    check.tick_once()
    assert check.status == Status.SUCCESS


@pytest.mark.parametrize(
    ("node", "phrase"),
    [
        ("{type: ProbeCheck, value: '{bad key}', threshold: 0.5}", "malformed blackboard reference"),
        ("{type: Retry, num_failures: '{n}', child: {type: ProbeLeaf, gain: 0.5}}", "takes a constant"),
        ("{type: ProbeLeaf, gain: 0.5, result: 0.5}", "'result' is an output port"),
        ("{type: ProbeLeaf, name: 'a: b', gain: 0.5}", "must not contain ':'"),
    ],
)
def test_reference_and_name_errors(probes, tmp_path, node, phrase):
    path = tmp_path / "t.yaml"
    path.write_text(f"version: 1\ntree: {node}\n")
    errors = validate_file(path)
    assert len(errors) == 1 and errors[0].line == 2 and phrase in errors[0].message


def test_dot_graph_shows_every_node(probes):
    root = load_tree(MAIN)
    graph = py_trees.display.dot_tree(root)
    labels = [node.get_label().strip('"') for node in graph.get_nodes() if node.get_label()]
    for node in root.iterate():
        assert sum(label == node.name or label.endswith(" " + node.name) for label in labels) == 1, node.name
