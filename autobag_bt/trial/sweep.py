"""Evaluation sweeps: seeded trials per tier, in parallel.

Each trial runs in its own worker process (a simulator is single-threaded; one process a
core) and writes its own run directory ``OUT/tier<T>/seed<NNN>/``; what each primitive
did is read back from its ``log.jsonl``. The sweep's table is
:class:`~autobag_bt.trial.summary.Summary`, written after every finished trial.

Before the first trial starts, the sweep checks its directory (new or empty, or
``overwrite``: see :mod:`autobag_bt.trial.rundir`; a sweep cannot be resumed) and each
tier's trial set-up (:func:`~autobag_bt.trial.compose.check_trial`: the tree, the
perception model, the backend options), so bad input ends it before anything runs.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import dataclasses
import json
import multiprocessing
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from autobag_bt.robot import options as opts
from autobag_bt.trial.compose import TrialConfig, TrialSetupError, check_trial, run_trial
from autobag_bt.trial.result import RunStatus
from autobag_bt.trial.rundir import OutputDirError, check_sweep_dir, clear_sweep_dir
from autobag_bt.trial.summary import Summary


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
        out = {"status": RunStatus.ERROR.value, "message": f"{type(e).__name__}: {e}"}
    except KeyboardInterrupt:  # Ctrl-C outside the runner (loading, closing): the sweep ends
        out = {"status": RunStatus.INTERRUPTED.value, "message": "Ctrl-C outside the trial's run"}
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


def _unfinished(cfg: TrialConfig, status: RunStatus, why: str, wall_s: float | None = None) -> dict[str, Any]:
    """The sweep's record of a trial that ended before its runner could write a result."""
    return _sweep_record(cfg, {"status": status.value, "message": why}, wall_s)


def evaluate(
    base: TrialConfig,
    *,
    tiers: Iterable[int],
    seeds: Iterable[int],
    jobs: int = 2,
    out: Path,
    progress: Any = "stderr",
    worker: Callable[[TrialConfig], dict[str, Any]] | None = None,
    overwrite: bool = False,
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
        overwrite: Replace a previous sweep in ``out`` (its summaries and run
            directories) instead of refusing a non-empty directory.

    Returns:
        The summary (also written to ``out``).

    Raises:
        TrialSetupError: Before any trial runs or anything is written: no tiers or
            seeds, a sweep directory that cannot be written or holds an earlier sweep
            (without ``overwrite``), or a tier's trial set-up rejected (bad tree,
            perception model, backend, option).
    """
    tiers, seeds = list(tiers), list(seeds)  # each is walked more than once
    if not tiers or not seeds:
        raise TrialSetupError(f"nothing to run: {len(tiers)} tiers x {len(seeds)} seeds (give at least one of each)")
    for key in ("tier", "seed"):
        if key in base.backend_options:
            raise TrialSetupError(
                f"--option {key}: a sweep sets each trial's tier and seed; use --tiers, --seeds and --first-seed"
            )
    bad_seeds = [s for s in seeds if isinstance(s, bool) or not isinstance(s, int) or s < 0]
    if bad_seeds:
        raise TrialSetupError(f"seed {bad_seeds[0]!r} is out of range; valid: an integer >= 0")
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
    try:
        check_sweep_dir(out, overwrite=overwrite)
    except OutputDirError as e:
        raise TrialSetupError(str(e)) from e
    per_tier: dict[Any, TrialConfig] = {}
    for c in configs:
        per_tier.setdefault(c.backend_options["tier"], c)
    plans = {tier: check_trial(c, check_out=False) for tier, c in per_tier.items()}
    if overwrite:
        try:
            clear_sweep_dir(out)
        except OSError as e:
            raise TrialSetupError(f"--out {out}: cannot clear it: {e}") from e
    first = plans[tiers[0]]
    summary = Summary(
        expected=len(configs),
        setup={
            "tree": base.tree,
            "backend": base.backend,
            "perception": base.perception,
            "parameters": dict(base.parameters),
            "backend_options": {k: v for k, v in first.options.items() if k not in ("tier", "seed")},
            # the whole configuration the first trial ran with (the others differ in tier and seed)
            "backend_config": opts.to_dict(first.config),
            "tiers": tiers,
            "seeds": seeds,
            "jobs": jobs,
        },
    )
    t0 = time.time()

    def record(trial: dict[str, Any]) -> None:
        # Ctrl-C or SIGTERM reached the trial: the sweep ends (the summary on disk says so).
        summary.interrupted = summary.interrupted or trial.get("status") == RunStatus.INTERRUPTED.value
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
                trial = _unfinished(
                    c, RunStatus.INTERRUPTED, "Ctrl-C before the trial could run", round(time.time() - t1, 2)
                )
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
                    trial = _unfinished(c, RunStatus.INTERRUPTED, "Ctrl-C in the worker")
                except concurrent.futures.process.BrokenProcessPool as e:
                    # A worker died (a native crash, the OOM killer) and took the pool with
                    # it: every trial in it ends here. Each is recorded as an error (its wall
                    # time unknown), so the summary says which seeds did not finish.
                    broken = True
                    trial = _unfinished(c, RunStatus.ERROR, f"did not finish: a worker process died ({e})")
                record(trial)  # an interrupted one ends the sweep once those in flight end
                submit_next()
        if broken:  # the rest never started: recorded too, so no seed goes missing
            for c in pending:
                record(_unfinished(c, RunStatus.ERROR, "not run: a worker process died and the pool with it"))
    return summary
