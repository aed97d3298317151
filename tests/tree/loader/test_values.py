"""Value checks for port types beyond the scalars the probe nodes use: enums and lists."""

from __future__ import annotations

import enum

from py_trees.ports import PortInformation

from autobag_bt.tree.loader.values import check_value, constant_key, survives_port_constant
from autobag_bt.tree.nodes import ParamInfo


class Side(enum.Enum):
    LEFT = "left"
    RIGHT = "right"


def test_enum_by_member_name():
    value, problem = check_value(PortInformation(Side, required=False, default_value=Side.LEFT), "right", as_port=True)
    assert (value, problem) == (Side.RIGHT, None)
    _, problem = check_value(PortInformation(Side), "middle", as_port=True)
    assert problem == "'middle' is not one of 'LEFT', 'RIGHT'"


def test_float_list_accepts_ints_and_checks_items():
    info = ParamInfo(list[float], required=False, default_value=[0.0], minimum=0.0)
    assert check_value(info, [1, 0.5], as_port=True) == ([1.0, 0.5], None)
    assert check_value(info, [0.5, -1.0], as_port=True)[1] == "item 1: -1.0 is below the minimum 0.0"
    assert check_value(info, [0.5, True], as_port=True)[1] == "item 1: expected float, got bool True"
    assert check_value(info, 0.5, as_port=True)[1].startswith("expected list[float] (a YAML list)")


def test_string_list_with_a_comma_cannot_be_a_port_constant():
    info = PortInformation(list[str])
    assert survives_port_constant(["a", "b.c"], list[str])
    assert check_value(info, ["a,b"], as_port=True)[1].startswith(
        "['a,b'] cannot be passed as a py_trees port constant"
    )
    assert check_value(info, ["a,b"], as_port=False) == (["a,b"], None)


def test_constant_key_matches_py_trees_xml_encoding():
    # py_trees' XML parser writes a direct value "0.55" in namespace "/" as "/__const_0__DOT__55".
    assert constant_key(0.55) == "/__const_0__DOT__55"
    assert constant_key(True) == "/__const_true"
    assert constant_key("a.b") == "/__const_a__DOT__b"
