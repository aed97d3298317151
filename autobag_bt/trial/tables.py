"""A sweep's results in the paper's format: Tables I and II beside the real robot's numbers.

From the trial records of a sweep (one ``result.json`` body a trial, with its method,
bag, tier and seed), :func:`write_tables` writes

* ``table.md``: Table I (each training bag, every tier and method) and Table II (the
  test bag), a row a cell (method, tier) with Open Bag, #Placed and #Contained (mean ±
  std), n>=1 and n=2 successes, the failure modes A-E and the errors, and under each row
  the paper's real-robot row for that method and tier where it has one
  (:mod:`autobag_bt.trial.paper_tables`);
* ``results.csv``: the same cells, one line each, every number in its own column;
* ``results.png``: n>=1 and n=2 rates per tier and method, the sweep's bars beside the
  paper's, drawn with OpenCV (no plotting library is a dependency).

Open Bag, n>=1 and n=2 count over the trials of a cell that started (an error after the
start counts as no success); a trial whose reset failed (no initial state of its tier for
its seed, ``result.json``'s ``error`` with a message starting
:data:`~autobag_bt.trial.result.RESET_FAILED`) never started and is in no denominator, but
every count says how many such trials the cell has: ``3/8 (+2 no state)`` is 3 of the 8
trials that started, and 2 more without a state. #Placed, #Contained and the modes are
over the judged trials; the errors are every trial not judged, those without a state
included (``3 (2 no state)``). ``summary.md`` counts the same way; unlike it (population
std), the std here is the sample standard deviation (n - 1), as the paper's own rows are.

:func:`load_records` reads a sweep directory back, in the layout
``<method>/<bag>/tier<T>/seed<NNN>/`` or the earlier ``tier<T>/seed<NNN>/``.
"""

from __future__ import annotations

import csv
import io
import json
import re
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from autobag_bt.trial import paper_tables as paper
from autobag_bt.trial.judge import FailureMode
from autobag_bt.trial.result import RESET_FAILED, RunStatus
from autobag_bt.trial.runlog import write_atomic

MODES = tuple(m.value for m in FailureMode)
ENDED = frozenset(s.value for s in RunStatus if s.ended)
TABLE_FILES = ("table.md", "results.csv", "results.png")
"""What :func:`write_tables` writes in a sweep directory."""
DEFAULT_BAG = "default"
"""The bag label of trials whose backend names no bag."""
TIER_DIR = re.compile(r"^tier(\d+)$")
"""A sweep's tier level, ``tier<T>``."""
SEED_DIR = re.compile(r"^seed(\d+)$")
"""A sweep's trial level, ``seed<NNN>``."""


@dataclass
class Cell:
    """The trials of one method on one bag in one tier, in the paper's measures.

    Attributes:
        method: The sweep's method name.
        bag: The bag.
        tier: The tier.
        trials: Trials in the cell, those without a state included.
        no_state: Trials whose reset failed (no initial state of the tier for the seed):
            no trial started, so they are in no count's denominator (:attr:`started`).
        judged: Trials that ran to their end (the judge's measures are over these).
        open_bag: Trials that reached insertion.
        placed: #Placed of each judged trial.
        contained: #Contained of each judged trial.
        success_n1: Trials with at least one object contained when lifted.
        success_n2: Trials with every object contained when lifted.
        modes: Judged trials each failure mode (A-E) ended.
        no_mode: Failed judged trials that no mode describes.
        actions: Counted actions of each judged trial.
        wall_s: Wall time of each trial that records one.
        seeds: The cell's seeds.
    """

    method: str
    bag: str
    tier: int
    trials: int = 0
    no_state: int = 0
    judged: int = 0
    open_bag: int = 0
    placed: list[float] = field(default_factory=list)
    contained: list[float] = field(default_factory=list)
    success_n1: int = 0
    success_n2: int = 0
    modes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(MODES, 0))
    no_mode: int = 0
    actions: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)

    @property
    def started(self) -> int:
        """Trials that started (had an initial state): the denominator of Open Bag, n>=1 and n=2."""
        return self.trials - self.no_state

    @property
    def errors(self) -> int:
        """Trials not judged: without a state (:attr:`no_state`), or a crash, a timeout, Ctrl-C after the start."""
        return self.trials - self.judged

    @property
    def table(self) -> str | None:
        """The paper's table this cell sits in: ``"I"`` (training bag), ``"II"`` (test bag), or None."""
        return paper.table_of_bag(self.bag)

    @property
    def paper(self) -> paper.PaperRow | None:
        """The paper's real-robot row for this cell's method, table and tier, or None."""
        return paper.paper_row(self.table, self.tier, paper.paper_method(self.method))

    def add(self, trial: dict[str, Any]) -> None:
        """Count one trial record in."""
        self.trials += 1
        if isinstance(trial.get("seed"), int):
            self.seeds.append(trial["seed"])
        if trial.get("wall_s") is not None:
            self.wall_s.append(float(trial["wall_s"]))
        if no_state(trial):
            self.no_state += 1
            return
        if not ("open_bag" in trial and trial.get("status") in ENDED):
            return
        self.judged += 1
        self.open_bag += bool(trial.get("open_bag"))
        self.placed.append(float(trial.get("placed") or 0))
        self.contained.append(float(trial.get("contained") or 0))
        self.actions.append(float(trial.get("actions") or 0))
        self.success_n1 += bool(trial.get("success_n1"))
        self.success_n2 += bool(trial.get("success_n2"))
        mode = trial.get("failure_mode")
        if mode in self.modes:
            self.modes[mode] += 1
        elif not trial.get("success_n2"):
            self.no_mode += 1


def no_state(trial: dict[str, Any]) -> bool:
    """Whether a trial record is of a trial whose reset failed: no initial state, so no trial started."""
    message = trial.get("message")
    return (
        trial.get("status") == RunStatus.ERROR.value and isinstance(message, str) and message.startswith(RESET_FAILED)
    )


def rate(count: int, c: Cell) -> float | None:
    """``count`` over the trials of ``c`` that started; None when none started."""
    return count / c.started if c.started else None


def mean_std(xs: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation (None where undefined: no value; one value has no std)."""
    if not xs:
        return None, None
    return statistics.mean(xs), (statistics.stdev(xs) if len(xs) > 1 else None)


def pm(mean: float | None, std: float | None) -> str:
    """``mean ± std`` to one decimal (``-`` for no value; the mean alone where std is undefined)."""
    if mean is None:
        return "-"
    return f"{mean:.1f}" if std is None else f"{mean:.1f} ± {std:.1f}"


def cells(records: Iterable[dict[str, Any]], methods: Sequence[str] = ()) -> list[Cell]:
    """The records grouped into cells: Table I's bags, Table II's, others; then tier, then method.

    Args:
        records: Trial records, each with ``method``, ``bag``, ``tier`` and ``seed``.
        methods: The sweep's method order; methods not in it follow, by name.

    Returns:
        The cells, in the order of :func:`markdown`'s rows and ``results.csv``'s lines.
    """
    by_key: dict[tuple[str, str, int], Cell] = {}
    for t in records:
        key = (str(t.get("method")), str(t.get("bag") or DEFAULT_BAG), int(t.get("tier") or 0))
        by_key.setdefault(key, Cell(*key)).add(t)
    order = {m: i for i, m in enumerate(methods)}
    return sorted(
        by_key.values(),
        key=lambda c: (c.table or "III", c.bag, c.tier, order.get(c.method, len(order)), c.method),
    )


def _of(count: int, c: Cell) -> str:
    """A count over the cell's started trials, and its trials without a state: ``3/8 (+2 no state)``."""
    return f"{count}/{c.started}" + (f" (+{c.no_state} no state)" if c.no_state else "")


def _errors_text(c: Cell) -> str:
    return f"{c.errors}" + (f" ({c.no_state} no state)" if c.no_state else "")


def _modes_text(c: Cell) -> str:
    text = "/".join(str(c.modes[m]) for m in MODES)
    return text + (f" (+{c.no_mode} in no mode)" if c.no_mode else "")


def _table_title(bag: str) -> str:
    table = paper.table_of_bag(bag)
    if table == "I":
        return f"Table I: training bag `{bag}`"
    if table == "II":
        return f"Table II: test bag `{bag}`"
    return f"Bag `{bag}` (in neither of the paper's tables)"


def markdown(records: Iterable[dict[str, Any]], methods: Sequence[str] = (), setup_line: str = "") -> str:
    """``table.md``: a table a bag in the paper's columns, each sweep row above the paper's row for it."""
    all_cells = cells(records, methods)
    lines = ["# Results in the paper's format", ""]
    if setup_line:
        lines += [setup_line.strip(), ""]
    lines += [
        "Each `sim` row is this sweep's cell; the `paper` row under it is the real robot's (Chen et al., "
        "ICRA 2023, Tables I and II, 6 trials a cell) for the same method and tier, where the paper has one. "
        "Open Bag, n>=1 and n=2 count over the trials that started (an error after the start counts as no "
        "success); `(+k no state)` after a count says that k more trials of the cell never started (the reset "
        "found no initial state of the tier for the seed) and are in no denominator. #Placed, #Contained and "
        "the failure modes count over the judged trials; Errors are the trials not judged, those without a state "
        "included (`3 (2 no state)`); ± is the sample std.",
    ]
    head = (
        "| Tier | Method | | Open Bag | #Placed | #Contained | n>=1 Succ. | n=2 Succ. | Modes A/B/C/D/E | Errors |\n"
        "|---|---|---|---|---|---|---|---|---|---|"
    )
    for bag in sorted({c.bag for c in all_cells}, key=lambda b: (paper.table_of_bag(b) or "III", b)):
        lines += ["", f"## {_table_title(bag)}", "", head]
        for c in (c for c in all_cells if c.bag == bag):
            lines.append(
                f"| {c.tier} | {c.method} | sim | {_of(c.open_bag, c)} | {pm(*mean_std(c.placed))} | "
                f"{pm(*mean_std(c.contained))} | {_of(c.success_n1, c)} | {_of(c.success_n2, c)} | "
                f"{_modes_text(c)} | {_errors_text(c)} |"
            )
            p = c.paper
            if p is not None:
                lines.append(
                    f"| | {p.method} | paper | {p.open_bag}/{p.trials} | {pm(*p.placed)} | {pm(*p.contained)} | "
                    f"{p.success_n1}/{p.trials} | {p.success_n2}/{p.trials} | | |"
                )
    return "\n".join(lines) + "\n"


CSV_FIELDS = (
    "table",
    "bag",
    "tier",
    "method",
    "paper_method",
    "trials",
    "started",
    "no_state",
    "judged",
    "errors",
    "open_bag",
    "placed_mean",
    "placed_std",
    "contained_mean",
    "contained_std",
    "success_n1",
    "success_n2",
    "rate_n1",
    "rate_n2",
    *(f"mode_{m}" for m in MODES),
    "no_mode",
    "paper_trials",
    "paper_open_bag",
    "paper_placed_mean",
    "paper_placed_std",
    "paper_contained_mean",
    "paper_contained_std",
    "paper_success_n1",
    "paper_success_n2",
)
"""``results.csv``'s columns; a number the cell lacks (no paper row, no std of one trial, a rate of no started
trial) is empty. ``rate_n1`` and ``rate_n2`` are over ``started``; ``errors`` includes ``no_state``."""


def _num(x: float | None) -> str:
    return "" if x is None else f"{x:.4g}"


def csv_text(records: Iterable[dict[str, Any]], methods: Sequence[str] = ()) -> str:
    """``results.csv``: one line a cell (:data:`CSV_FIELDS`)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    for c in cells(records, methods):
        pm, sm = mean_std(c.placed)
        cm, sc = mean_std(c.contained)
        row: dict[str, Any] = {
            "table": c.table or "",
            "bag": c.bag,
            "tier": c.tier,
            "method": c.method,
            "paper_method": paper.paper_method(c.method) or "",
            "trials": c.trials,
            "started": c.started,
            "no_state": c.no_state,
            "judged": c.judged,
            "errors": c.errors,
            "open_bag": c.open_bag,
            "placed_mean": _num(pm),
            "placed_std": _num(sm),
            "contained_mean": _num(cm),
            "contained_std": _num(sc),
            "success_n1": c.success_n1,
            "success_n2": c.success_n2,
            "rate_n1": _num(rate(c.success_n1, c)),
            "rate_n2": _num(rate(c.success_n2, c)),
            **{f"mode_{m}": c.modes[m] for m in MODES},
            "no_mode": c.no_mode,
        }
        p = c.paper
        if p is not None:
            row |= {
                "paper_trials": p.trials,
                "paper_open_bag": p.open_bag,
                "paper_placed_mean": p.placed[0],
                "paper_placed_std": p.placed[1],
                "paper_contained_mean": p.contained[0],
                "paper_contained_std": p.contained[1],
                "paper_success_n1": p.success_n1,
                "paper_success_n2": p.success_n2,
            }
        w.writerow(row)
    return buf.getvalue()


# BGR colours: n>=1 blue, n=2 orange; the paper's bars in lighter shades of the same.
_SIM_N1, _PAPER_N1, _SIM_N2, _PAPER_N2 = (180, 119, 31), (232, 199, 174), (14, 127, 255), (120, 187, 255)
_BAR, _GAP, _PLOT_H, _TOP, _BOTTOM, _LEFT = 16, 18, 220, 50, 70, 50


def _panel(cs: list[Cell], title: str) -> np.ndarray:
    """One panel: a group of four bars a method (sim n>=1, paper n>=1, sim n=2, paper n=2).

    The sim's rates are over the trials that started; under the method, ``n=`` says how many
    those were and ``+k no state`` how many more had no initial state.
    """
    group = 4 * _BAR + _GAP
    width = max(_LEFT + len(cs) * group + _GAP, 260)
    img = np.full((_TOP + _PLOT_H + _BOTTOM, width, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, title, (8, 22), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    base = _TOP + _PLOT_H
    for pct in (0, 25, 50, 75, 100):
        y = base - int(_PLOT_H * pct / 100)
        cv2.line(img, (_LEFT - 4, y), (width - 6, y), (225, 225, 225) if pct else (0, 0, 0), 1)
        cv2.putText(img, f"{pct}%", (4, y + 4), font, 0.35, (80, 80, 80), 1, cv2.LINE_AA)
    for i, c in enumerate(cs):
        x0 = _LEFT + _GAP // 2 + i * group
        p = c.paper
        rates = [
            (rate(c.success_n1, c), _SIM_N1),
            (p.success_n1 / p.trials if p else None, _PAPER_N1),
            (rate(c.success_n2, c), _SIM_N2),
            (p.success_n2 / p.trials if p else None, _PAPER_N2),
        ]
        for j, (r, colour) in enumerate(rates):
            x = x0 + j * _BAR
            if r is None:  # the paper has no such row, or no trial of the cell started
                cv2.putText(img, "-", (x + 4, base - 4), font, 0.4, (120, 120, 120), 1, cv2.LINE_AA)
                continue
            top = base - max(int(round(_PLOT_H * r)), 1)
            cv2.rectangle(img, (x + 1, top), (x + _BAR - 2, base), colour, -1)
        label = c.method if len(c.method) <= 12 else c.method[:11] + "."
        cv2.putText(img, label, (x0, base + 16), font, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, f"n={c.started}", (x0, base + 32), font, 0.35, (90, 90, 90), 1, cv2.LINE_AA)
        if c.no_state:
            cv2.putText(img, f"+{c.no_state} no state", (x0, base + 48), font, 0.35, (90, 90, 90), 1, cv2.LINE_AA)
    return img


def _legend(width: int) -> np.ndarray:
    img = np.full((30, width, 3), 255, np.uint8)
    x = 8
    for text, colour in (
        ("sim n>=1", _SIM_N1),
        ("paper n>=1", _PAPER_N1),
        ("sim n=2", _SIM_N2),
        ("paper n=2", _PAPER_N2),
    ):
        cv2.rectangle(img, (x, 9), (x + 14, 23), colour, -1)
        cv2.putText(img, text, (x + 18, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        x += 30 + 8 * len(text)
    return img


def figure(records: Iterable[dict[str, Any]], methods: Sequence[str] = ()) -> np.ndarray:
    """``results.png`` as a BGR image: a row of tier panels a bag, the sweep's rates beside the paper's."""
    all_cells = cells(records, methods)
    rows = []
    for bag in sorted({c.bag for c in all_cells}, key=lambda b: (paper.table_of_bag(b) or "III", b)):
        table = paper.table_of_bag(bag)
        name = f"Table {table}, " if table else ""
        panels = [
            _panel([c for c in all_cells if c.bag == bag and c.tier == tier], f"{name}{bag}, tier {tier}")
            for tier in sorted({c.tier for c in all_cells if c.bag == bag})
        ]
        rows.append(np.hstack(panels))
    if not rows:
        rows = [np.full((60, 260, 3), 255, np.uint8)]
    width = max(r.shape[1] for r in rows)
    padded = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    return np.vstack([_legend(width), *padded])


def write_tables(
    out: Path, records: Sequence[dict[str, Any]], methods: Sequence[str] = (), setup_line: str = ""
) -> None:
    """Write ``table.md``, ``results.csv`` and ``results.png`` in ``out`` (each atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "table.md", markdown(records, methods, setup_line))
    write_atomic(out / "results.csv", csv_text(records, methods))
    ok, png = cv2.imencode(".png", figure(records, methods))
    if ok:
        tmp = out / "results.png.tmp"
        tmp.write_bytes(png.tobytes())
        tmp.replace(out / "results.png")


def _read_result(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def load_records(sweep: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """A sweep directory's trial records and its method order.

    ``summary.json``'s trials where it has them; otherwise each ``result.json`` of the
    ``<method>/<bag>/tier<T>/seed<NNN>/`` layout, or of the earlier ``tier<T>/seed<NNN>/``
    one (whose method is the tree's file stem and bag ``summary.json``'s, else
    :data:`DEFAULT_BAG`). Records of the earlier layout get ``method`` and ``bag``.
    """
    summary = _read_result(sweep / "summary.json") or {}
    setup = summary.get("setup") or {}
    methods = list(setup.get("methods") or {})
    old_method = Path(str(setup.get("tree") or "autobag")).stem
    old_bag = (setup.get("backend_config") or {}).get("bag") or DEFAULT_BAG
    trials = summary.get("trials")
    if isinstance(trials, list) and trials:
        records = [t for t in trials if isinstance(t, dict)]
        for t in records:
            t.setdefault("method", old_method)
            t.setdefault("bag", old_bag)
        return records, methods or [old_method]
    records = []
    for method, bag, tier, seed, run in trial_dirs(sweep):
        data = _read_result(run / "result.json")
        if data is not None:
            m, b = (old_method, old_bag) if method is None else (method, bag)
            records.append({**data, "method": m, "bag": b, "tier": tier, "seed": seed})
    order = methods or sorted({r["method"] for r in records}, key=lambda m: (m != "autobag", m))
    return records, order


def trial_dirs(sweep: Path) -> list[tuple[str | None, str | None, int, int, Path]]:
    """The run directories of a sweep: ``(method, bag, tier, seed, path)``, sorted.

    Both layouts: ``<method>/<bag>/tier<T>/seed<NNN>/`` and the earlier
    ``tier<T>/seed<NNN>/`` (method and bag None).
    """
    found = []
    for run in [*sweep.glob("*/*/tier*/seed*"), *sweep.glob("tier*/seed*")]:
        tier, seed = TIER_DIR.match(run.parent.name), SEED_DIR.match(run.name)
        if tier is None or seed is None or not run.is_dir():
            continue
        rel = run.relative_to(sweep).parts
        method, bag = (rel[0], rel[1]) if len(rel) == 4 else (None, None)
        found.append((method, bag, int(tier[1]), int(seed[1]), run))
    return sorted(found, key=lambda f: (str(f[0]), str(f[1]), f[2], f[3]))
