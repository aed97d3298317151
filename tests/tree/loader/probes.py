"""Test-only ports nodes for the loader tests (registered per test by the ``probes`` fixture)."""

from __future__ import annotations

import re
from pathlib import Path

import py_trees
from py_trees.ports import BehaviourWithPorts, PortInformation, PortsMixin

from autobag_bt.tree.nodes import NodeKind, ParamInfo

FIXTURES = Path(__file__).parent / "fixtures"


class Counted:
    """Counts constructions and ticks of every probe class, to show nothing was built or ran."""

    built = 0
    ticked = 0


class ProbeLeaf(BehaviourWithPorts):
    """A leaf whose ports cover every scalar type, with bounds and choices."""

    INPUT_PORTS = {
        "gain": ParamInfo(float, required=True, minimum=0.0, maximum=1.0, description="A fraction."),
        "count": ParamInfo(int, required=False, default_value=3, minimum=1, maximum=10),
        "mode": ParamInfo(str, required=False, default_value="fast", choices=("fast", "slow", "handle_or_boundary")),
        "enabled": ParamInfo(bool, required=False, default_value=True),
        "label": ParamInfo(str, required=False, default_value="none"),
        "tiny": ParamInfo(float, required=False, default_value=0.5),
        "offset": ParamInfo(int, required=False, default_value=0),
    }
    OUTPUT_PORTS = {"result": PortInformation(float, required=False)}
    seen: list[tuple[str, dict]] = []

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name=name, **kwargs)
        Counted.built += 1

    def update(self) -> py_trees.common.Status:
        Counted.ticked += 1
        values = {port: self.get_input(port) for port in self.INPUT_PORTS}
        ProbeLeaf.seen.append((self.name, values))
        self._set_output("result", values["gain"])
        return py_trees.common.Status.SUCCESS


class ProbeCheck(BehaviourWithPorts):
    """A condition: SUCCESS while ``value < threshold``; ``value`` usually comes from the blackboard."""

    INPUT_PORTS = {
        "value": ParamInfo(float, required=True, description="Measured value."),
        "threshold": ParamInfo(float, required=True, minimum=-10.0, maximum=10.0),
    }
    OUTPUT_PORTS = {}

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name=name, **kwargs)
        Counted.built += 1

    def update(self) -> py_trees.common.Status:
        Counted.ticked += 1
        ok = self.get_input("value") < self.get_input("threshold")
        return py_trees.common.Status.SUCCESS if ok else py_trees.common.Status.FAILURE


class ProbeGuard(PortsMixin, py_trees.decorators.Decorator):
    """A ports decorator passing its child's status through; ``limit`` is only recorded."""

    INPUT_PORTS = {"limit": ParamInfo(int, required=False, default_value=2, minimum=0)}
    OUTPUT_PORTS = {}
    seen: list[tuple[str, int]] = []

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, **kwargs) -> None:
        super().__init__(name=name, child=child, **kwargs)
        Counted.built += 1

    def update(self) -> py_trees.common.Status:
        Counted.ticked += 1
        ProbeGuard.seen.append((self.name, self.get_input("limit")))
        return self.decorated.status


PROBES = {ProbeLeaf: NodeKind.ACTION, ProbeCheck: NodeKind.CONDITION, ProbeGuard: NodeKind.DECORATOR}


def marked_line(path: Path, marker: str) -> int:
    """Return the 1-based line of ``path`` carrying the comment ``# <- marker``."""
    pattern = re.compile(rf"#\s*<-\s*{re.escape(marker)}\b")
    lines = [i for i, text in enumerate(path.read_text().splitlines(), start=1) if pattern.search(text)]
    assert len(lines) == 1, f"marker {marker!r} found {len(lines)} times in {path}"
    return lines[0]
