"""Typed backend options: conversion, ranges, choices, None, code-only fields, help and the record."""

import dataclasses

import pytest

from autobag_bt.robot import options as opts
from autobag_bt.robot.options import OptionError, option


@dataclasses.dataclass(frozen=True)
class Toy:
    name: str = option("a", help="which one", choices=("a", "b"))
    count: int = option(3, help="how many", minimum=1, maximum=5)
    gain: float | None = option(None, help="a gain", unit="N/m", minimum=0.0, exclusive_minimum=True)
    on: bool = option(False, help="a switch")
    size: tuple[int, int] = option((4, 3), help="a size", unit="px", minimum=1, maximum=10)
    secret: float = option(1.0, help="set in code", cli=False, minimum=0.0)

    def __post_init__(self) -> None:
        opts.check(self)


def test_values_are_converted_to_their_fields_types():
    toy = opts.from_options(Toy, {"count": "4", "gain": "2e-3", "on": "yes", "size": "8x6", "name": "b"})
    assert toy == Toy(name="b", count=4, gain=2e-3, on=True, size=(8, 6))
    assert opts.from_options(Toy, {"count": 2.0, "on": 0, "size": [2, 2], "gain": "none"}).gain is None
    for text, value in (("true", True), ("on", True), ("1", True), ("False", False), ("off", False), ("0", False)):
        assert opts.from_options(Toy, {"on": text}).on is value


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("count", "9", "option count: 9 is out of range; valid: 1 to 5"),
        ("count", "1.5", "option count: expected int (1 to 5), got '1.5'"),
        ("count", True, "option count: expected int (1 to 5), got True"),
        ("gain", "0", "option gain: 0.0 is out of range; valid: > 0 N/m"),
        ("gain", "nan", "option gain: nan is out of range; valid: > 0 N/m"),
        ("gain", "", "option gain: expected float or none (> 0), got ''"),
        ("on", "maybe", "option on: expected bool (true or false), got 'maybe'"),
        ("size", "8x", "option size: expected WxH as two integers, e.g. 160x120, got '8x'"),
        ("size", "0x4", "option size: 0x4 is out of range; valid: each 1 to 10 px"),
        ("name", "c", "option name: 'c' is not one of 'a', 'b'"),
        ("name", 1, "option name: expected str (one of 'a', 'b'), got int 1"),
        ("secret", "2", "option secret is set in code, not with --option; options: count, gain, name, on, size"),
        ("cuont", "2", "unknown option 'cuont'. Did you mean 'count'? Options: count, gain, name, on, size"),
    ],
)
def test_a_bad_value_names_the_option_and_its_valid_range(key, value, message):
    with pytest.raises(OptionError) as refused:
        opts.from_options(Toy, {key: value})
    assert str(refused.value).startswith(message)


def test_a_configuration_made_in_code_is_checked_too():
    with pytest.raises(OptionError, match="option count: 0 is out of range; valid: 1 to 5"):
        Toy(count=0)
    with pytest.raises(OptionError, match="option secret: -1.0 is out of range"):
        Toy(secret=-1.0)


def test_help_lists_each_command_line_option_and_the_record_holds_them_all():
    lines = opts.describe(Toy).splitlines()
    assert [line.split(":")[0].strip() for line in lines] == ["name", "count", "gain", "on", "size"]
    assert "  gain: float or none (N/m), default None, valid > 0. a gain" in lines
    assert "  size: WxH (px), default 4x3, valid 1 to 10. a size" in lines
    assert opts.to_dict(Toy()) == {"name": "a", "count": 3, "gain": None, "on": False, "size": (4, 3), "secret": 1.0}
