"""Evaluation sweeps: seeded trials per tier, in parallel, summarised as the paper's Table I.

Each trial runs in its own worker process (a simulator is single-threaded; one process a
core) and writes its own run directory ``OUT/tier<T>/seed<NNN>/``. The summary, per
tier: Open Bag, #Placed and #Contained (mean +- std), n >= 1 and n = 2 successes,
failure modes (A)-(E), actions and wall time per trial; and over all trials, how each
primitive ended (done, missed grasp, dropped, planning error, ...: which primitive keeps
failing, read from each run's ``log.jsonl``). It is written as
``OUT/summary.json`` and ``OUT/summary.md`` after every finished trial, so an
interrupted sweep keeps what it measured.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import dataclasses
import json
import multiprocessing
import os
import statistics
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autobag_bt.runlog import jsonable
from autobag_bt.runner import ENDED_STATUSES
from autobag_bt.trial import TrialConfig, TrialSetupError, run_trial

MODES = ("A", "B", "C", "D", "E")


def primitive_outcomes(log: Path) -> dict[str, dict[str, int]]:
    """How each primitive a run sent ended: ``{kind: {outcome status: count}}``.

    Args:
        log: A run's ``log.jsonl``; a missing file gives ``{}``.
    """
    counts: dict[str, Counter[str]] = {}
    if not log.exists():
        return {}
    for line in log.read_text().splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by a crash
            continue
        if e.get("event") != "action":
            continue
        kind = e.get("primitive", {}).get("kind", "?")
        status = (e.get("outcome") or {}).get("status", "none")
        counts.setdefault(kind, Counter())[status] += 1
    return {k: dict(v) for k, v in counts.items()}


def _one(cfg: TrialConfig) -> dict[str, Any]:
    """Worker: run one trial silently, return its result.json content (errors included)."""
    t0 = time.time()
    try:
        result, _ = run_trial(cfg, status=None)
        out = result.to_dict()
    except TrialSetupError:
        raise
    except Exception as e:  # a crashed trial is a data point, not the end of the sweep
        out = {"status": "error", "message": f"{type(e).__name__}: {e}"}
    except KeyboardInterrupt:  # Ctrl-C outside the runner (loading, closing): the sweep ends
        out = {"status": "interrupted", "message": "Ctrl-C outside the trial's run"}
    return _sweep_record(cfg, out, round(time.time() - t0, 2))


def _sweep_record(cfg: TrialConfig, out: dict[str, Any], wall_s: float | None) -> dict[str, Any]:
    """A trial's ``result.json`` body (or status and message) with what the sweep adds.

    Tier and seed where it lacks them, how each primitive ended by its run log (as far
    as the log got), and the wall time (None: unknown, e.g. a worker that died).
    """
    out.setdefault("tier", cfg.backend_options.get("tier"))
    out.setdefault("seed", cfg.seed)
    if cfg.out is not None:
        out["primitives"] = primitive_outcomes(Path(cfg.out) / "log.jsonl")
    out["wall_s"] = wall_s
    return out


def _unfinished(cfg: TrialConfig, status: str, why: str, wall_s: float | None = None) -> dict[str, Any]:
    """The sweep's record of a trial that ended before its runner could write a result."""
    return _sweep_record(cfg, {"status": status, "message": why}, wall_s)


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
        setup: What the sweep ran (tree, backend, perception, tree parameter overrides,
            backend options, tiers, seeds, jobs), so a summary says which variant it measured.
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
        sets = ", ".join(f"`{k}={v}`" for k, v in st.get("parameters", {}).items()) or "none"
        opts = ", ".join(f"`{k}={v}`" for k, v in st.get("backend_options", {}).items()) or "none"
        return (
            f"Tree `{st.get('tree')}`, backend `{st.get('backend')}`, perception `{st.get('perception')}`; "
            f"tree overrides {sets}; backend options {opts}; tiers {st.get('tiers')}, "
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

    def rows(self) -> list[dict[str, Any]]:
        """One row a tier of the paper's measures."""
        rows = []
        for tier, ts in self.by_tier().items():
            n = len(ts)
            # only trials that ran to their end are judged; interrupted, timed-out and crashed ones are errors
            judged = [t for t in ts if "open_bag" in t and t.get("status") in ENDED_STATUSES]
            modes = Counter(t.get("failure_mode") for t in judged if t.get("failure_mode"))
            # failed trials none of (A)-(E) describes (the tree stopped on its own; judge.failure_mode)
            other = sum(1 for t in judged if not t.get("failure_mode") and not t.get("success_n2"))
            rows.append(
                {
                    "tier": tier,
                    "trials": n,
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
        head = (
            "| tier | trials | Open Bag | #Placed | #Contained | n>=1 | n=2 | modes A/B/C/D/E | errors "
            "| actions | wall s |\n|---|---|---|---|---|---|---|---|---|---|---|"
        )
        lines = [head]
        for r in self.rows():
            n = r["trials"]
            modes = "/".join(str(r["failure_modes"][m]) for m in MODES)
            if r["other_failures"]:
                modes += f" (+{r['other_failures']} in no mode)"
            lines.append(
                f"| {r['tier']} | {n} | {r['open_bag']}/{n} | {r['placed']} | {r['contained']} | "
                f"{r['success_n1']}/{n} | {r['success_n2']}/{n} | {modes} | {r['errors']} | "
                f"{r['actions']} | {r['wall_s']} |"
            )
        if self.errors:
            lines += [
                "",
                "Open Bag, n>=1 and n=2 count over all trials (an error, a trial that did not run to its end, "
                "counts as no success); #Placed, #Contained, actions and the modes are over the judged trials only.",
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
        _write_atomic(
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
        _write_atomic(
            out / "summary.md",
            f"# Evaluation ({len(self.trials)}/{self.expected} trials{cut})\n\n{self.setup_line()}{self.markdown()}",
        )


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so a crash never leaves half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def evaluate(
    base: TrialConfig,
    *,
    tiers: Iterable[int],
    seeds: Iterable[int],
    jobs: int = 2,
    out: Path,
    progress: Any = "stderr",
    worker: Callable[[TrialConfig], dict[str, Any]] | None = None,
) -> Summary:
    """Run ``tiers x seeds`` trials of ``base``, ``jobs`` at a time.

    Args:
        base: Trial template (tree, backend, perception, options).
        tiers: Tiers to run (passed as backend option ``tier``).
        seeds: Seeds per tier.
        jobs: Worker processes; 1 runs the trials in this process, one after another.
        out: Sweep directory.
        progress: Stream for one line per finished trial; ``"stderr"`` is whatever
            ``sys.stderr`` is at the call (a default bound at import would keep writing to
            a stream that was since replaced and closed); ``None``: silent.
        worker: What runs one trial and returns its ``result.json`` content (a
            module-level function: worker processes import it; tests substitute one);
            None: this module's ``_one``, looked up at the call.

    Returns:
        The summary (also written to ``out``).

    Raises:
        TrialSetupError: If the first trial's set-up is rejected (bad tree, backend, ...).
    """
    tiers, seeds = list(tiers), list(seeds)  # each is walked more than once
    if progress == "stderr":
        progress = sys.stderr
    worker = worker or _one
    configs = [
        dataclasses.replace(
            base,
            seed=seed,
            out=out / f"tier{tier}" / f"seed{seed:03d}",
            backend_options={**base.backend_options, "tier": tier},
        )
        for tier in tiers
        for seed in seeds
    ]
    summary = Summary(
        expected=len(configs),
        setup={
            "tree": base.tree,
            "backend": base.backend,
            "perception": base.perception,
            "parameters": dict(base.parameters),
            "backend_options": {k: v for k, v in base.backend_options.items() if k != "tier"},
            "tiers": tiers,
            "seeds": seeds,
            "jobs": jobs,
        },
    )
    t0 = time.time()

    def record(trial: dict[str, Any]) -> None:
        # Ctrl-C or SIGTERM reached the trial: the sweep ends (the summary on disk says so).
        summary.interrupted = summary.interrupted or trial.get("status") == "interrupted"
        summary.trials.append(trial)
        summary.write(out)
        if progress is not None:
            print(
                f"[{len(summary.trials)}/{len(configs)} {time.time() - t0:6.0f} s] tier {trial.get('tier')} "
                f"seed {trial.get('seed')}: {trial.get('status')}, n>=1 {trial.get('success_n1')}, "
                f"mode {trial.get('failure_mode')}, {trial.get('actions')} actions, {trial['wall_s'] or 0:.0f} s",
                file=progress,
                flush=True,
            )

    if jobs <= 1:  # in this process, one after another
        for c in configs:
            t1 = time.time()
            try:
                trial = worker(c)
            except KeyboardInterrupt:  # before a runner could catch it (loading the backend)
                trial = _unfinished(c, "interrupted", "Ctrl-C before the trial could run", round(time.time() - t1, 2))
            record(trial)
            if summary.interrupted:
                break
        return summary
    ctx = multiprocessing.get_context("spawn")  # fresh interpreter per worker: no inherited GL/physics state
    pending = deque(configs)
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        # At most ``jobs`` trials are in the pool at a time: a queued one could not be
        # cancelled, and after Ctrl-C each worker would go on to run it to its end.
        running: dict[concurrent.futures.Future[dict[str, Any]], TrialConfig] = {}

        broken = False

        def submit_next() -> None:
            nonlocal broken
            if summary.interrupted or broken or not pending:
                return
            c = pending.popleft()
            try:
                running[pool.submit(worker, c)] = c
            except concurrent.futures.process.BrokenProcessPool:  # broke since the last result
                broken = True
                pending.appendleft(c)  # recorded as not run with the rest, below

        for _ in range(jobs):
            submit_next()
        while running:
            try:
                done, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
            except KeyboardInterrupt:  # Ctrl-C in this process: the workers' trials end as interrupted
                if summary.interrupted:  # a second Ctrl-C: stop waiting for them
                    raise
                # A terminal sends Ctrl-C to the workers too: their trials end as interrupted.
                summary.interrupted = True
                summary.write(out)
                continue  # record the trials in flight as they end; submit nothing more
            for fut in done:
                c = running.pop(fut)
                try:
                    trial = fut.result()
                except KeyboardInterrupt:  # raised in the worker and passed back
                    trial = _unfinished(c, "interrupted", "Ctrl-C in the worker")
                except concurrent.futures.process.BrokenProcessPool as e:
                    # A worker died (a native crash, the OOM killer) and took the pool with
                    # it: every trial in it ends here. Each is recorded as an error (its wall
                    # time unknown), so the summary says which seeds did not finish.
                    broken = True
                    trial = _unfinished(c, "error", f"did not finish: a worker process died ({e})")
                record(trial)  # an interrupted one ends the sweep once those in flight end
                submit_next()
        if broken:  # the rest never started: recorded too, so no seed goes missing
            for c in pending:
                record(_unfinished(c, "error", "not run: a worker process died and the pool with it"))
    return summary
