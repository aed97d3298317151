"""A sweep's summary: the paper's Table I columns per method, bag and tier, and how each primitive ended.

Written as ``summary.json`` and ``summary.md`` after every finished trial, so an
interrupted sweep keeps what it measured.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autobag_bt.trial.runlog import jsonable, write_atomic
from autobag_bt.trial.tables import MODES, Cell, mean_std, pm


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

    def cells(self) -> list[Cell]:
        """One :class:`~autobag_bt.trial.tables.Cell` a (method, bag, tier), in :meth:`by_cell` order.

        The same aggregation as ``table.md`` and ``results.csv``, so the two files agree.
        """
        out = []
        for (method, bag, tier), ts in self.by_cell().items():
            c = Cell(str(method), str(bag), tier)
            for t in ts:
                c.add(t)
            out.append(c)
        return out

    def rows(self) -> list[dict[str, Any]]:
        """One row a (method, bag, tier) of the paper's measures (means ± sample std over the judged trials)."""
        return [
            {
                "method": c.method,
                "bag": c.bag,
                "tier": c.tier,
                "trials": c.trials,
                "no_state": c.no_state,
                "started": c.started,
                "open_bag": c.open_bag,
                "placed": pm(*mean_std(c.placed)),
                "contained": pm(*mean_std(c.contained)),
                "success_n1": c.success_n1,
                "success_n2": c.success_n2,
                "failure_modes": dict(c.modes),
                "other_failures": c.no_mode,
                "errors": c.errors,
                "actions": pm(*mean_std(c.actions)),
                "wall_s": pm(*mean_std(c.wall_s)),
            }
            for c in self.cells()
        ]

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
