"""A sweep's summary: the paper's Table I columns per method, bag and tier, and how each primitive ended.

Written as ``summary.json`` and ``summary.md`` after every finished trial, so an
interrupted sweep keeps what it measured.
"""

from __future__ import annotations

import json
import statistics
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autobag_bt.trial.judge import FailureMode
from autobag_bt.trial.result import RunStatus
from autobag_bt.trial.runlog import jsonable, write_atomic
from autobag_bt.trial.tables import no_state

MODES = tuple(m.value for m in FailureMode)
ENDED = frozenset(s.value for s in RunStatus if s.ended)
"""``result.json`` statuses of runs that ended on their own, the judged ones."""


def _mean_std(xs: list[float]) -> str:
    if not xs:
        return "-"
    sd = statistics.pstdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.1f} +- {sd:.1f}"


@dataclass
class Summary:
    """Results of a sweep.

    Attributes:
        trials: Every trial's ``result.json`` content (plus ``wall_s``), in finishing order.
        expected: Trials planned.
        setup: What the sweep ran (methods and their trees, backend, perception, tree
            parameter overrides, backend options, bags, tiers, seeds, jobs), so a summary
            says which variant it measured.
        interrupted: Ctrl-C or SIGTERM ended the sweep before every planned trial ran.
    """

    trials: list[dict[str, Any]] = field(default_factory=list)
    expected: int = 0
    setup: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False

    def setup_line(self) -> str:
        """:attr:`setup` as one Markdown line (empty without a setup)."""
        if not self.setup:
            return ""
        st = self.setup
        trees = {k: (v.get("tree") if isinstance(v, dict) else v) for k, v in (st.get("methods") or {}).items()}
        if not trees:  # a summary written before sweeps had methods
            tree = f"Tree `{st.get('tree')}`"
        elif len(trees) == 1:
            tree = f"Tree `{next(iter(trees.values()))}`"
        else:
            tree = "Trees " + ", ".join(f"{k} `{v}`" for k, v in trees.items())
        bags = f"bags {st.get('bags')}, " if st.get("bags") else ""
        sets = ", ".join(f"`{k}={v}`" for k, v in st.get("parameters", {}).items()) or "none"
        opts = ", ".join(f"`{k}={v}`" for k, v in st.get("backend_options", {}).items()) or "none"
        return (
            f"{tree}, backend `{st.get('backend')}`, perception `{st.get('perception')}`; "
            f"tree overrides {sets}; backend options {opts}; {bags}tiers {st.get('tiers')}, "
            f"seeds {st.get('seeds')}, {st.get('jobs')} at a time.\n\n"
        )

    @property
    def errors(self) -> int:
        """Trials that did not run to their end (crashed, interrupted, timed out) or were not judged."""
        return sum(r["errors"] for r in self.rows())

    def by_tier(self) -> dict[Any, list[dict[str, Any]]]:
        """Trials grouped by tier."""
        out: dict[Any, list[dict[str, Any]]] = {}
        for t in sorted(self.trials, key=lambda t: (str(t.get("tier")), t.get("seed") or 0)):
            out.setdefault(t.get("tier"), []).append(t)
        return out

    def methods(self) -> list[str]:
        """The sweep's methods in its order (the setup's), then any other a trial names."""
        named = list(self.setup.get("methods") or {})
        return named + sorted({str(t.get("method")) for t in self.trials if "method" in t} - set(named))

    def by_cell(self) -> dict[tuple[Any, Any, Any], list[dict[str, Any]]]:
        """Trials grouped by (method, bag, tier): methods in the sweep's order, bags and tiers sorted."""
        order = {m: i for i, m in enumerate(self.methods())}
        out: dict[tuple[Any, Any, Any], list[dict[str, Any]]] = {}

        def key(t: dict[str, Any]) -> tuple[Any, ...]:
            m = t.get("method")
            return (order.get(str(m), len(order)), str(m), str(t.get("bag")), str(t.get("tier")), t.get("seed") or 0)

        for t in sorted(self.trials, key=key):
            out.setdefault((t.get("method"), t.get("bag"), t.get("tier")), []).append(t)
        return out

    def several(self) -> bool:
        """Whether the trials span more than one method or bag (the table then names them)."""
        return len({(t.get("method"), t.get("bag")) for t in self.trials}) > 1

    def rows(self) -> list[dict[str, Any]]:
        """One row a (method, bag, tier) of the paper's measures."""
        rows = []
        for (method, bag, tier), ts in self.by_cell().items():
            n = len(ts)
            without_state = sum(no_state(t) for t in ts)
            # only trials that ran to their end are judged; interrupted, timed-out and crashed ones are errors
            judged = [t for t in ts if "open_bag" in t and t.get("status") in ENDED]
            modes = Counter(t.get("failure_mode") for t in judged if t.get("failure_mode"))
            # failed trials none of (A)-(E) describes (the tree stopped on its own; judge.failure_mode)
            other = sum(1 for t in judged if not t.get("failure_mode") and not t.get("success_n2"))
            rows.append(
                {
                    "method": method,
                    "bag": bag,
                    "tier": tier,
                    "trials": n,
                    "no_state": without_state,
                    "started": n - without_state,
                    "open_bag": sum(bool(t.get("open_bag")) for t in judged),
                    "placed": _mean_std([t["placed"] for t in judged]),
                    "contained": _mean_std([t["contained"] for t in judged]),
                    "success_n1": sum(bool(t.get("success_n1")) for t in judged),
                    "success_n2": sum(bool(t.get("success_n2")) for t in judged),
                    "failure_modes": {m: modes.get(m, 0) for m in MODES},
                    "other_failures": other,
                    "errors": len(ts) - len(judged),
                    "actions": _mean_std([t["actions"] for t in judged]),
                    "wall_s": _mean_std([t["wall_s"] for t in ts if t.get("wall_s") is not None]),
                }
            )
        return rows

    def primitive_rows(self) -> list[dict[str, Any]]:
        """Over all trials, one row a primitive kind: how many were sent and how they ended."""
        total: dict[str, Counter[str]] = {}
        for t in self.trials:
            for kind, by_status in (t.get("primitives") or {}).items():
                total.setdefault(kind, Counter()).update(by_status)
        return [{"primitive": k, "sent": sum(v.values()), **dict(v)} for k, v in sorted(total.items())]

    def markdown(self) -> str:
        """The summary as a Markdown table (the paper's Table I columns and more)."""
        several = self.several()
        head = (
            ("| method | bag " if several else "")
            + "| tier | trials | Open Bag | #Placed | #Contained | n>=1 | n=2 | modes A/B/C/D/E | errors "
            + "| actions | wall s |\n|---|---|---|---|---|---|---|---|---|---|---|"
            + ("---|---|" if several else "")
        )
        lines = [head]
        for r in self.rows():
            n, k = r["started"], r["no_state"]
            more = f" (+{k} no state)" if k else ""
            modes = "/".join(str(r["failure_modes"][m]) for m in MODES)
            if r["other_failures"]:
                modes += f" (+{r['other_failures']} in no mode)"
            lines.append(
                (f"| {r['method']} | {r['bag']} " if several else "")
                + f"| {r['tier']} | {r['trials']} | {r['open_bag']}/{n}{more} | {r['placed']} | {r['contained']} | "
                f"{r['success_n1']}/{n}{more} | {r['success_n2']}/{n}{more} | {modes} | {r['errors']} | "
                f"{r['actions']} | {r['wall_s']} |"
            )
        if self.errors:
            lines += [
                "",
                "Open Bag, n>=1 and n=2 count over the trials that started (an error after the start, a trial "
                "that did not run to its end, counts as no success; `+k no state`: k more trials whose reset found "
                "no initial state, counted in errors); #Placed, #Contained, actions and the modes are over the "
                "judged trials only.",
            ]
        prims = self.primitive_rows()
        if prims:
            statuses = sorted({k for r in prims for k in r} - {"primitive", "sent"}, key=lambda s: (s != "done", s))
            lines += [
                "",
                "How each primitive ended, all trials:",
                "",
                "| primitive | sent | " + " | ".join(statuses) + " |",
                "|---|---|" + "---|" * len(statuses),
            ]
            for r in prims:
                lines.append(
                    f"| {r['primitive']} | {r['sent']} | " + " | ".join(str(r.get(s, 0)) for s in statuses) + " |"
                )
        return "\n".join(lines) + "\n"

    def write(self, out: Path) -> None:
        """Write summary.json and summary.md."""
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(
            out / "summary.json",
            json.dumps(
                jsonable(
                    {
                        "expected": self.expected,
                        "interrupted": self.interrupted,
                        "setup": self.setup,
                        "rows": self.rows(),
                        "primitives": self.primitive_rows(),
                        "trials": self.trials,
                    }
                ),
                indent=2,
                default=str,
            ),
        )
        cut = ", interrupted" if self.interrupted else ""
        write_atomic(
            out / "summary.md",
            f"# Evaluation ({len(self.trials)}/{self.expected} trials{cut})\n\n{self.setup_line()}{self.markdown()}",
        )
