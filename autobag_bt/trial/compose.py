"""One trial from a configuration: load the tree, make the backend, run, judge, log.

Shared by ``autobag-bt run`` and ``autobag-bt evaluate`` (which runs many of these in
worker processes). Problems the user can fix raise :class:`TrialSetupError` before
anything moves or is written: :func:`check_trial` finds them all (the output directory,
the tree, the perception model's name, the backend and its options) in well under a
second, and :func:`run_trial` starts with it.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.perception.registry import load_model, registered_models
from autobag_bt.perception.segmentation import SegmentationModel
from autobag_bt.perception.service import PerceptionService
from autobag_bt.robot import options as opts
from autobag_bt.robot.capabilities import GroundTruth, TrialInfo
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.registry import UnknownBackendError, backend_class
from autobag_bt.tree.context import Context
from autobag_bt.tree.leaves.actions import InsertNextObjectAction, InsertObjectsAction
from autobag_bt.tree.loader import TreeFileError, load_tree
from autobag_bt.trial import thresholds
from autobag_bt.trial.judge import VERDICT_FIELDS, Judge
from autobag_bt.trial.loop import TrialLoop
from autobag_bt.trial.result import RESET_FAILED, RunResult, RunStatus
from autobag_bt.trial.rundir import DEFAULT_RUNS, OutputDirError, check_run_dir, check_writable_dir, make_run_dir
from autobag_bt.trial.runlog import RunLog
from autobag_bt.trial.signals import sigterm_as_keyboard_interrupt


class TrialSetupError(ValueError):
    """Bad input: a tree file error, an unknown backend or model, a rejected option."""


DEFAULT_PERCEPTION = "unet"
"""The perception model a trial sees through unless told otherwise: the shipped U-Net."""


@dataclass(frozen=True)
class TrialConfig:
    """What a trial runs.

    Attributes:
        tree: Tree file.
        backend: Registered backend name.
        perception: Perception model name; default the shipped U-Net (``unet``). The
            oracle must be asked for: it measures the controller apart from perception.
        perception_options: Keyword options of the model's factory (e.g. ``model`` for
            ``unet``: a model directory), strings as given on the command line.
        seed: Seed of the scene and of sampled grasp points (an integer >= 0).
        out: Run directory, new or empty; default a new ``runs/<date-time>``.
        time_limit: Wall-time limit (s, > 0) of the trial after the reset: from the tree's
            set-up to its end, the span ``result.json`` reports as ``duration_s`` (the
            reset's own time is ``reset_s``). ``None``: no limit.
        parameters: Overrides of the tree's ``parameters:``.
        backend_options: Backend options (e.g. ``bag``, ``tier``): strings or typed
            values, converted and checked by the backend's ``Config``.
        overwrite: Replace a previous run in ``out`` (its files only, see
            :mod:`autobag_bt.trial.rundir`) instead of refusing a non-empty directory.
    """

    tree: str
    backend: str = "mujoco"
    perception: str = DEFAULT_PERCEPTION
    perception_options: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    out: Path | None = None
    time_limit: float | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    backend_options: dict[str, Any] = field(default_factory=dict)
    overwrite: bool = False


@dataclass(frozen=True)
class TrialPlan:
    """What :func:`check_trial` found valid: the tree, built but not set up, and the backend's configuration.

    Attributes:
        root: The tree's root behaviour.
        backend_class: The registered backend class.
        config: Its configuration (``backend_class.Config``), checked.
        options: The options that were set (with the seed), in their configured types.
    """

    root: Any
    backend_class: Any
    config: Any
    options: dict[str, Any]


def objects_to_insert(root: Any) -> int:
    """Objects the tree inserts: the ``count`` of its insertion leaves; the paper's two if it has none.

    The judge's n = 2 ("all objects contained") is over these, so ``--set objects=1`` is
    judged as a one-object trial.
    """
    leaves = (InsertObjectsAction, InsertNextObjectAction)
    counts = [int(n.get_input("count")) for n in root.iterate() if isinstance(n, leaves)]
    return max(counts, default=PAPER.protocol.objects)


def _no_trial(backend: Any, out: Path, extra: dict[str, Any], error: BaseException) -> RunResult:
    """Write and return the result of a trial whose reset failed or was interrupted.

    No trial ran: a backend that judges gets the paper's measures as unknown (null), and
    what it knows of the attempt (the tier check of its last state) is kept.
    """
    if isinstance(backend, GroundTruth):
        extra.update(dict.fromkeys(VERDICT_FIELDS))
    try:
        check = backend.trial_info().get("tier_check") if isinstance(backend, TrialInfo) else None
    except Exception:  # the result must still be written
        check = None
    if check is not None:
        extra["tier_check"] = check
    if isinstance(error, KeyboardInterrupt):
        status, why = RunStatus.INTERRUPTED, "Ctrl-C or SIGTERM before the trial ran: no trial ran"
    else:
        status, why = RunStatus.ERROR, f"{RESET_FAILED}: {type(error).__name__}: {error}"
    result = RunResult(status, 0, 0, 0, 0.0, message=why, extra=extra)
    try:
        log = RunLog(out, images=False)
        log.close()
        log.write_json("result.json", result.to_dict())  # last, as a run's (TrialLoop.run)
    except Exception:
        if isinstance(error, KeyboardInterrupt):  # an unwritable run directory must not hide the Ctrl-C
            raise error from None
        raise
    return result


def check_model_name(name: str) -> None:
    """Check that a perception model of that name is registered.

    Raises:
        TrialSetupError: If none is; the message lists the registered ones.
    """
    if name not in registered_models():
        try:
            load_model(name)  # raises, saying which models are registered
        except LookupError as e:
            raise TrialSetupError(str(e)) from e


def backend_and_config(name: str) -> tuple[Any, Any]:
    """The registered backend class of that name and its ``Config`` class.

    Raises:
        TrialSetupError: If no backend has that name, or its class has no ``Config``.
    """
    try:
        backend_cls = backend_class(name)
        return backend_cls, backend_cls.Config
    except UnknownBackendError as e:
        raise TrialSetupError(str(e)) from e
    except AttributeError:
        raise TrialSetupError(
            f"backend '{name}' has no Config: a backend class carries its options as a Config "
            "dataclass of autobag_bt.robot.options.option fields (see sim/config.py)"
        ) from None


def check_trial(cfg: TrialConfig, *, check_out: bool = True) -> TrialPlan:
    """Check everything about a trial that can be checked without building its backend.

    Args:
        cfg: The trial.
        check_out: Check ``cfg.out`` (a sweep checks its own directory instead).

    Returns:
        The loaded tree and the backend's checked configuration.

    Raises:
        TrialSetupError: The first problem found: the seed or time limit out of range,
            an output directory that cannot be written or holds an earlier run (without
            ``overwrite``), a tree file error, no or an unknown perception model, an
            unknown backend, or an option it rejects. Nothing has been written.
    """
    if cfg.seed is not None and (isinstance(cfg.seed, bool) or not isinstance(cfg.seed, int) or cfg.seed < 0):
        raise TrialSetupError(f"seed {cfg.seed!r} is out of range; valid: an integer >= 0")
    limit = cfg.time_limit
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int | float) or not limit > 0):
        raise TrialSetupError(f"time limit {limit!r} is out of range; valid: a number of seconds > 0")
    if limit is not None and math.isinf(limit):
        raise TrialSetupError("time limit inf is out of range; valid: a number of seconds > 0 (leave it out for none)")
    if check_out:
        try:
            if cfg.out is None:
                check_writable_dir(DEFAULT_RUNS, f"the default run directory {DEFAULT_RUNS}/<date-time>")
            else:
                check_run_dir(Path(cfg.out), overwrite=cfg.overwrite)
        except OutputDirError as e:
            raise TrialSetupError(str(e)) from e
    try:
        root = load_tree(cfg.tree, parameters=cfg.parameters or None)
    except TreeFileError as e:
        raise TrialSetupError(str(e)) from e
    check_model_name(cfg.perception)
    make_model(cfg)  # a missing or unreadable model file is bad input too, found before the backend is built
    if "seed" in cfg.backend_options:
        raise TrialSetupError("--option seed: give the seed with --seed, which seeds the grasp sampling too")
    options = dict(cfg.backend_options)
    if cfg.seed is not None:
        options["seed"] = cfg.seed
    backend_cls, config_cls = backend_and_config(cfg.backend)
    try:
        config = opts.from_options(config_cls, options)
    except opts.OptionError as e:
        raise TrialSetupError(str(e)) from e
    return TrialPlan(root, backend_cls, config, {k: getattr(config, k) for k in options})


def make_model(cfg: TrialConfig) -> SegmentationModel:
    """The trial's perception model, made by its registered factory with ``cfg.perception_options``.

    Raises:
        TrialSetupError: If no model has that name, or its factory refuses the options
            (an unknown option, a missing or unreadable model file).
    """
    try:
        return load_model(cfg.perception or "", **cfg.perception_options)
    except TypeError as e:
        raise TrialSetupError(f"--perception-option: perception model '{cfg.perception}' refused them: {e}") from e
    except (LookupError, ValueError, OSError) as e:
        raise TrialSetupError(f"perception model '{cfg.perception}': {e}") from e


def run_trial(cfg: TrialConfig, *, status: TextIO | None = sys.stderr) -> tuple[RunResult, Path]:
    """Run one trial and write its run directory.

    Args:
        cfg: The trial.
        status: Stream for the status line (``None``: silent).

    Returns:
        The result (also in ``RUN_DIR/result.json``) and the run directory.

    Raises:
        TrialSetupError: For input the user can fix (:func:`check_trial`); nothing has
            moved or been written then.
    """
    plan = check_trial(cfg)
    model = make_model(cfg)
    try:
        backend = plan.backend_class(plan.config)
    except (TypeError, ValueError, KeyError) as e:  # e.g. a film the bag's geometry does not allow
        raise TrialSetupError(f"backend '{cfg.backend}' rejected its configuration: {e}") from e
    try:
        out = make_run_dir(Path(cfg.out) if cfg.out is not None else None, overwrite=cfg.overwrite)
    except OutputDirError as e:
        backend.close()
        raise TrialSetupError(str(e)) from e
    root, config = plan.root, plan.config
    executor = PrimitiveExecutor(backend)
    extra: dict[str, Any] = {
        "tree": str(cfg.tree),
        "backend": cfg.backend,
        "seed": cfg.seed,
        "perception": cfg.perception,
        **({"perception_model": model.describe()} if callable(getattr(model, "describe", None)) else {}),
        **plan.options,
        "backend_config": opts.to_dict(config),
        "time_limit_s": cfg.time_limit,  # bounds duration_s: the trial after the reset
        "parameters": dict(cfg.parameters),  # --set overrides of the tree's parameters
        # what the tree decides on, as it ran: a report needs no tree file (which may have moved or changed)
        "thresholds": thresholds.run_record(root),
    }
    restore = sigterm_as_keyboard_interrupt()  # SIGTERM from the reset to the run's end: as Ctrl-C
    try:
        failed: BaseException | None = None
        t0 = time.time()
        try:
            backend.reset(seed=cfg.seed)
        except (Exception, KeyboardInterrupt) as e:  # e.g. no state of the requested tier for this seed
            failed = e
        extra["reset_s"] = round(time.time() - t0, 3)
        try:
            if failed is None:
                if isinstance(backend, TrialInfo):  # what the backend knows of this trial
                    extra.update(backend.trial_info())
                ctx = Context(
                    backend=backend,
                    perception=PerceptionService(model),
                    executor=executor,
                    rng=np.random.default_rng(0 if cfg.seed is None else cfg.seed),
                )
                judge = Judge(backend, objects=objects_to_insert(root)) if isinstance(backend, GroundTruth) else None
                runner = TrialLoop(root, ctx, log=RunLog(out), time_limit=cfg.time_limit, judge=judge, out=status)
        except KeyboardInterrupt as e:  # between the reset and the run: no trial ran
            failed = e
        if failed is not None:
            return _no_trial(backend, out, extra, failed), out
        result = runner.run(extra=extra)
    finally:
        restore()
        executor.close()
        backend.close()
    return result, out
