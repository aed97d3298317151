"""The same leaves load from BehaviorTree.CPP XML (py_trees' parser) and behave the same."""

import py_trees
from py_trees.common import Status

from autobag_bt.cli import main
from autobag_bt.tree.loader import load_tree, validate_file
from tests.doubles import ScriptedBackend, bag_states, make_context

XML = "trees/stage2.xml"


def run_xml(transitions):
    root = load_tree(XML)
    backend = ScriptedBackend(bag_states(), "upward", transitions=transitions)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(context=make_context(backend))
    for _ in range(50):
        tree.tick()
        if root.status != Status.RUNNING:
            break
    return root, backend


def test_stage_2_from_xml_runs_rotate_and_dilate_until_ready():
    root, backend = run_xml({"Rotate": "upward", "Dilate": ["upward", "ready"]})
    assert backend.kinds() == ["Rotate", "Dilate", "Rotate", "Dilate"]
    assert root.status == Status.SUCCESS
    dilate = next(n for n in root.iterate() if type(n).__name__ == "DilateAction")
    assert dilate.get_input("distance") == 0.10  # port default from the paper's parameters


def test_stage_2_from_xml_skips_dilate_when_rotate_left_the_opening_ready():
    root, backend = run_xml({"Rotate": "ready", "Dilate": "upward"})
    assert backend.kinds() == ["Rotate"]
    assert root.status == Status.SUCCESS


def test_xml_port_values_come_from_attributes():
    ready = next(n for n in load_tree(XML).iterate() if type(n).__name__ == "OpeningReady")
    assert ready.get_input("min_hull_area") == 0.45 and ready.get_input("max_elongation") == 2.88


def test_bad_xml_is_a_tree_file_error(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text('<root main_tree_to_execute="T"><BehaviorTree ID="T"><Shak name="x"/></BehaviorTree></root>')
    errors = validate_file(bad)
    assert len(errors) == 1 and str(bad) in str(errors[0])
    assert main(["validate", str(bad)]) == 2
    assert main(["validate", XML]) == 0
