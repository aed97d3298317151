"""Self-supervised data collection (``autobag-bt collect``): run a data-collection tree, write a perception dataset.

The paper's robot drives each training bag into diverse states with its primitives and
photographs every state under regular and UV light (Method, "Self-Supervised Learning for
Perception"). Here a data-collection tree (``trees/collect.yaml``) is the policy; its
:class:`~autobag_bt.tree.leaves.capture.CaptureSample` leaves hand each state to a sink
that labels the UV frame (:class:`~autobag_bt.perception.uv.UVPerception`) and sends the
sample to the process that writes the dataset (:mod:`autobag_bt.perception.dataset`).

The work is a series of *episodes*, one a (bag, seed): reset the bag with that seed into
an initial state of tier ``tiers[seed % len(tiers)]`` (the backend's ``tier`` option),
run the tree, which takes ``steps`` primitives and keeps ``steps + 1`` states. Episodes
run ``jobs`` at a time, one worker process each; each bag gets episodes of seeds ``seed, seed + 1, ...`` until it has
``pairs_per_bag`` samples. The parent process alone writes the dataset, so samples never
interleave, and a finished episode is listed in ``episodes.jsonl`` only after its
samples are on disk.

Resuming: run the same command again. The samples listed in ``manifest.jsonl`` are kept;
an episode not in ``episodes.jsonl`` (cut by a crash, Ctrl-C or a kill) runs again from
its reset, and its samples already written are skipped by name, so nothing is lost,
duplicated or half-written. Ctrl-C (or SIGTERM) stops every worker's robot, keeps every
sample already captured and exits.

Each episode's tree log goes to ``episodes/<bag>/s<seed>/`` (``log.jsonl``,
``result.json``), as a trial's does. At the end, where the backend gave ground truth,
``label_quality.json`` says how well the UV labels match it (:func:`label_quality`).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import multiprocessing.managers
import os
import queue
import signal
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import yaml
from tqdm import tqdm

from autobag_bt.perception.dataset import (
    HELD_OUT_BAGS,
    INFO,
    MANIFEST,
    Dataset,
    DatasetError,
    DatasetWriter,
    Sample,
)
from autobag_bt.perception.label_quality import LabelQuality
from autobag_bt.perception.registry import load_model
from autobag_bt.perception.service import PerceptionService
from autobag_bt.perception.uv import UVPerception
from autobag_bt.robot import options as opts
from autobag_bt.robot.backend import Observation, OutcomeStatus
from autobag_bt.robot.capabilities import AppearanceRandomiser, GroundTruth
from autobag_bt.robot.executor import ActionRecord, PrimitiveExecutor
from autobag_bt.robot.registry import backend_class
from autobag_bt.tree.context import Context
from autobag_bt.tree.leaves.capture import CaptureSample
from autobag_bt.tree.loader import TreeFileError, load_tree
from autobag_bt.trial.compose import TrialSetupError, backend_and_config, check_model_name
from autobag_bt.trial.loop import TrialLoop
from autobag_bt.trial.rundir import OutputDirError, check_writable_dir
from autobag_bt.trial.runlog import RunLog
from autobag_bt.trial.signals import interrupts_deferred, sigterm_as_keyboard_interrupt

LABEL_QUALITY = "label_quality.json"
"""The UV labels' quality against ground truth, written into a dataset directory at the end of a collection."""

EPISODES = "episodes.jsonl"
"""The ledger of finished episodes in a dataset directory (one JSON object a line)."""

TRAINING_BAGS = ("train1", "train2", "train3", "train4")
"""The paper's four training bags (Experiments: 500 images each)."""

MAX_RENDERS = 16
"""Most renders of one state (each with a randomised appearance beyond the first)."""

_SETTINGS = (
    "purpose",
    "tree",
    "tree_sha256",
    "backend",
    "backend_options",
    "perception",
    "renders",
    "parameters",
    "tiers",
)
"""What a resumed collection must share with the one that made the directory."""


@dataclass(frozen=True)
class CollectConfig:
    """A data collection.

    Attributes:
        out: Dataset directory: new, empty, or one this command made (then it resumes).
        tree: The data-collection tree.
        backend: Registered backend name.
        perception: Model the tree's leaves see through (``uv``: the UV labelling, as
            on the paper's robot).
        bags: Bags to collect, each its own backend configuration (``bag`` option).
        pairs_per_bag: Samples to collect of each bag (>= 1).
        jobs: Episodes run at once, one worker process each (>= 1).
        seed: Seed of each bag's first episode; the next ones count up.
        renders: Renders of each state (1 to :data:`MAX_RENDERS`); beyond the first,
            each has a randomised appearance (a backend with
            :class:`~autobag_bt.robot.capabilities.AppearanceRandomiser` only).
        parameters: Overrides of the tree's ``parameters:`` (e.g. ``steps``).
        backend_options: Backend options (``bag`` is set per bag, ``seed`` per episode).
        evaluation: Collect a held-out evaluation set: the only way to collect the
            held-out bags (:data:`~autobag_bt.perception.dataset.HELD_OUT_BAGS`); training
            refuses such a set.
        episode_time_limit: Wall-time limit of one episode's tree (s, > 0), or ``None``.
        tiers: Initial-state tiers the episodes start from, in turn by seed; ``None``:
            the backend's own choice (the simulator draws one from the seed). The default
            leaves out tier 3: the simulator fails to make a tier-3 state for many seeds
            (docs/sim.md), a minute lost each time, and the collection's Compress and Fold
            reach crumpled states themselves.
    """

    out: Path
    tree: str = "trees/collect.yaml"
    backend: str = "mujoco"
    perception: str = "uv"
    bags: tuple[str, ...] = TRAINING_BAGS
    pairs_per_bag: int = 500
    jobs: int = 1
    seed: int = 0
    renders: int = 1
    parameters: dict[str, Any] = field(default_factory=dict)
    backend_options: dict[str, Any] = field(default_factory=dict)
    evaluation: bool = False
    episode_time_limit: float | None = None
    tiers: tuple[int, ...] | None = (1, 2)

    def settings(self) -> dict[str, Any]:
        """What ``dataset.json`` records of the collection (and a resumed one must repeat)."""
        tree = Path(self.tree)
        return {
            "purpose": "evaluation" if self.evaluation else "training",
            "tree": str(self.tree),
            "tree_sha256": hashlib.sha256(tree.read_bytes()).hexdigest() if tree.is_file() else None,
            "backend": self.backend,
            "backend_options": {k: _jsonable(v) for k, v in sorted(self.backend_options.items())},
            "perception": self.perception,
            "renders": self.renders,
            "parameters": {k: _jsonable(v) for k, v in sorted(self.parameters.items())},
            "seed": self.seed,
            "tiers": list(self.tiers) if self.tiers is not None else None,
        }


def _jsonable(value: Any) -> Any:
    return value if isinstance(value, str | int | float | bool | type(None)) else str(value)


@dataclass(frozen=True)
class Episode:
    """One episode: reset ``bag`` with ``seed`` into a state of ``tier`` (``None``: the backend's), run the tree."""

    bag: str
    seed: int
    tier: int | None = None


@dataclass
class CollectResult:
    """What a collection did.

    Attributes:
        out: The dataset directory.
        counts: Samples of each bag in the dataset at the end.
        written: Samples this run wrote.
        episodes: Episodes this run finished.
        interrupted: Ctrl-C or SIGTERM ended it early.
        wall_s: Seconds this run took.
        label_quality: :func:`label_quality` of the whole dataset, or ``None`` if no sample has ground truth.
    """

    out: Path
    counts: dict[str, int]
    written: int
    episodes: int
    interrupted: bool
    wall_s: float
    label_quality: dict[str, Any] | None = None

    @property
    def pairs_per_hour(self) -> float:
        """Samples written per hour of this run."""
        return 3600.0 * self.written / self.wall_s if self.wall_s > 0 else 0.0


def check_collect(cfg: CollectConfig) -> dict[str, Any]:
    """Check everything about a collection that can be checked without a backend; return its settings.

    Raises:
        TrialSetupError: For input the user can fix; nothing has been written then.
    """
    if not cfg.bags:
        raise TrialSetupError("--bags: no bag given; valid: one or more bag names, e.g. train1,train2")
    if len(set(cfg.bags)) != len(cfg.bags):
        raise TrialSetupError(f"--bags {','.join(cfg.bags)}: a bag is named twice")
    held_out = sorted(set(cfg.bags) & HELD_OUT_BAGS)
    if held_out and not cfg.evaluation:
        raise TrialSetupError(
            f"--bags: {', '.join(held_out)} is held out from training; collect it only as an evaluation set "
            "(--evaluation, which training refuses)"
        )
    for name, value, least, most in (
        ("--pairs-per-bag", cfg.pairs_per_bag, 1, 1_000_000),
        ("--jobs", cfg.jobs, 1, 256),
        ("--renders", cfg.renders, 1, MAX_RENDERS),
        ("--seed", cfg.seed, 0, 2**31 - 1),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or not least <= value <= most:
            raise TrialSetupError(f"{name} {value!r} is out of range; valid: an integer from {least} to {most}")
    limit = cfg.episode_time_limit
    if limit is not None and not (isinstance(limit, int | float) and 0 < limit < float("inf")):
        raise TrialSetupError(f"--episode-time-limit {limit!r} is out of range; valid: a number of seconds > 0")
    try:
        root = load_tree(cfg.tree, parameters=cfg.parameters or None)
    except TreeFileError as e:
        raise TrialSetupError(str(e)) from e
    except OSError as e:
        raise TrialSetupError(f"{cfg.tree}: {e.strerror or e}") from e
    if not any(isinstance(n, CaptureSample) for n in root.iterate()):
        raise TrialSetupError(f"{cfg.tree}: the tree has no CaptureSample leaf, so it would collect nothing")
    check_model_name(cfg.perception)
    for key, flag in (("seed", "--seed"), ("bag", "--bags"), ("tier", "--tiers")):
        if key in cfg.backend_options:
            raise TrialSetupError(f"--option {key}: give it with {flag}")
    if cfg.tiers is not None and (not cfg.tiers or len(set(cfg.tiers)) != len(cfg.tiers)):
        raise TrialSetupError(f"--tiers {cfg.tiers!r}: valid: distinct tiers, e.g. 1,2")
    backend_cls, config_cls = backend_and_config(cfg.backend)
    for bag in cfg.bags:
        for tier in cfg.tiers or (None,):
            tiered = {} if tier is None else {"tier": tier}
            try:
                opts.from_options(config_cls, {**cfg.backend_options, "bag": bag, "seed": cfg.seed, **tiered})
            except opts.OptionError as e:
                raise TrialSetupError(str(e).replace("option bag", "--bags").replace("option tier", "--tiers")) from e
    can_randomise = isinstance(backend_cls, type) and issubclass(backend_cls, AppearanceRandomiser)
    if cfg.renders > 1 and not can_randomise:
        raise TrialSetupError(
            f"--renders {cfg.renders}: backend '{cfg.backend}' cannot render a state again with another "
            "appearance (a real camera sees each state once); valid: --renders 1"
        )
    settings = cfg.settings()
    _check_out(Path(cfg.out), settings)
    return settings


def _check_out(out: Path, settings: dict[str, Any]) -> None:
    """``out`` is new, empty, or a dataset this command made with the same settings (then it resumes)."""
    try:
        check_writable_dir(out, f"--out {out}")
    except OutputDirError as e:
        raise TrialSetupError(str(e)) from e
    if not out.exists() or not any(out.iterdir()):
        return
    info_path = out / INFO
    if not info_path.is_file():
        raise TrialSetupError(
            f"--out {out}: holds files but no {INFO}, so it is not a dataset to resume; give a new or empty directory"
        )
    try:
        info = json.loads(info_path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise TrialSetupError(f"{info_path}: cannot be read ({e}); give a new or empty directory") from e
    collection = info.get("collection", {})
    for key in _SETTINGS:
        if key in collection and collection[key] != settings[key]:
            raise TrialSetupError(
                f"--out {out}: {key} was {collection[key]!r} when it was collected, now {settings[key]!r}; "
                "resume with the same settings, or give a new directory"
            )


class QueueSink:
    """The sink of a worker's episode: labels each new state and sends its renders to the writer.

    Args:
        messages: The queue the parent process reads.
        backend: The episode's backend (for the extra renders, where it can make them).
        episode: The episode.
        renders: Renders of each state.
    """

    def __init__(
        self,
        messages: Any,
        backend: Any,
        episode: Episode,
        renders: int,
    ) -> None:
        self.messages = messages
        self.backend = backend
        self.episode = episode
        self.renders = renders
        self.labeller = UVPerception()
        self.kept: set[int] = set()

    def capture(self, observation: Observation, actions: Sequence[ActionRecord]) -> int:
        """Label and send the state unless it was sent already (see :class:`~autobag_bt.tree.context.SampleSink`)."""
        moved = [r for r in actions if r.outcome is not None and r.outcome.status is not OutcomeStatus.REFUSED]
        step = len(moved)
        if step in self.kept:
            return 0
        history = [r.primitive.kind for r in moved]
        cal = self.backend.calibration  # the metric normalisers, so training can ask the tree's questions
        calibration = {"max_area_px": cal.max_area_px, "max_rim_hull_px": cal.max_rim_hull_px}
        frames: list[tuple[Observation, dict[str, Any]]] = [(observation, {})]
        for index in range(1, self.renders):  # the same state, other looks, each seeded by its sample's name
            seed = int(np.random.SeedSequence([self.episode.seed, step, index]).generate_state(1)[0])
            frame, look = self.backend.observe_randomised(seed)
            frames.append((frame, {"look": look, "look_seed": seed}))
        for index, (frame, extra) in enumerate(frames):
            if frame.uv is None:
                raise ValueError("the backend gave no UV frame: data collection needs UV lights")
            sample = Sample(
                bag=self.episode.bag,
                seed=self.episode.seed,
                step=step,
                render=index,
                history=history,
                rgb=frame.rgb,
                uv=frame.uv,
                labels=self.labeller.segment(frame),
                truth=frame.labels,
                extra={"tier": self.episode.tier, "calibration": calibration, **extra},
            )
            with interrupts_deferred():  # a Ctrl-C mid-call would leave the queue's connection out of step
                self.messages.put(("sample", sample))
        self.kept.add(step)
        return len(frames)


# ----------------------------------------------------------------------------- worker side


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _Worker:
    """One worker process's state: the episode's backend, the perception model."""

    def __init__(self, cfg: CollectConfig, messages: Any) -> None:
        self.cfg = cfg
        self.messages = messages
        self.backend_cls = backend_class(cfg.backend)
        self.model = load_model(cfg.perception)
        self._backend: Any = None

    def backend(self, episode: Episode) -> Any:
        """A backend configured for the episode's bag and tier (the previous one closed: one scene at a time)."""
        self.close()
        tier = {} if episode.tier is None else {"tier": episode.tier}
        config = opts.from_options(self.backend_cls.Config, {**self.cfg.backend_options, "bag": episode.bag, **tier})
        self._backend = self.backend_cls(config)
        return self._backend

    def run(self, episode: Episode) -> dict[str, Any]:
        """Run one episode; return its ledger line."""
        cfg = self.cfg
        t0 = time.time()
        line: dict[str, Any] = {"bag": episode.bag, "seed": episode.seed, "tier": episode.tier}
        backend = self.backend(episode)
        try:
            backend.reset(seed=episode.seed)
        except KeyboardInterrupt:
            return {**line, "status": "interrupted", "wall_s": round(time.time() - t0, 1)}
        except Exception as e:  # e.g. no state of the drawn tier for this seed: the next seed goes on
            return {**line, "status": "reset_failed", "message": f"{type(e).__name__}: {e}"}
        sink = QueueSink(self.messages, backend, episode, cfg.renders)
        executor = PrimitiveExecutor(backend)
        try:
            ctx = Context(
                backend=backend,
                perception=PerceptionService(self.model),
                executor=executor,
                rng=np.random.default_rng(episode.seed),
                observe_uv=True,
                observe_ground_truth=isinstance(backend, GroundTruth),
                sink=sink,
            )
            root = load_tree(cfg.tree, parameters=cfg.parameters or None)
            log = RunLog(Path(cfg.out) / "episodes" / episode.bag / f"s{episode.seed:04d}", images=False)
            loop = TrialLoop(root, ctx, log=log, time_limit=cfg.episode_time_limit, out=None)
            result = loop.run(extra={"bag": episode.bag, "seed": episode.seed, "tier": episode.tier, "tree": cfg.tree})
        finally:
            executor.close()
        status = result.status.value
        line.update(
            status=status,
            states=len(sink.kept),
            primitives=len([r for r in executor.records if r.outcome is not None]),
            wall_s=round(time.time() - t0, 1),
        )
        if result.message:
            line["message"] = result.message
        return line

    def close(self) -> None:
        """Close the backend (its robot stopped)."""
        if self._backend is not None:
            self._backend.close()
            self._backend = None


def _worker_main(cfg: CollectConfig, jobs: Any, messages: Any, wid: int) -> None:
    """A worker process: run the episodes it is given until told to stop (``None``).

    The parent stops a worker with SIGINT, which the worker takes as Ctrl-C even where it
    was started with SIGINT ignored (a background job of a shell).
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)
    worker = _Worker(cfg, messages)
    try:
        while True:
            episode = jobs.get()
            if episode is None:
                break
            with interrupts_deferred():
                messages.put(("start", wid, episode))
            try:
                line = worker.run(episode)
            except KeyboardInterrupt:
                with interrupts_deferred():
                    messages.put(("end", wid, {"bag": episode.bag, "seed": episode.seed, "status": "interrupted"}))
                break
            with interrupts_deferred():
                messages.put(("end", wid, line))
            if line["status"] == "interrupted":
                break
    except KeyboardInterrupt:
        pass
    finally:
        worker.close()


# ----------------------------------------------------------------------------- parent side


def _read_ledger(out: Path) -> set[tuple[str, int]]:
    """Episodes the ledger lists as finished (a torn last line is ignored)."""
    path = out / EPISODES
    done: set[tuple[str, int]] = set()
    if not path.exists():
        return done
    for text in path.read_text().splitlines():
        try:
            line = json.loads(text)
        except json.JSONDecodeError:
            continue
        if line.get("status") != "interrupted":
            done.add((str(line["bag"]), int(line["seed"])))
    return done


class _Ledger:
    def __init__(self, out: Path) -> None:
        path = out / EPISODES
        torn = path.exists() and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
        self._file = open(path, "a", buffering=1)  # noqa: SIM115 - closed in close()
        if torn:
            self._file.write("\n")

    def write(self, line: dict[str, Any]) -> None:
        self._file.write(json.dumps(line, sort_keys=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


class _Scheduler:
    """Which episode runs next: the bag furthest from its target, its next unfinished seed."""

    def __init__(self, cfg: CollectConfig, counts: Counter[str], done: set[tuple[str, int]]) -> None:
        self.cfg = cfg
        self.counts = counts
        self.done = done
        self.per_episode = (int(self._steps()) + 1) * cfg.renders
        self.next_seed = dict.fromkeys(cfg.bags, cfg.seed)
        self.running: Counter[str] = Counter()

    def _steps(self) -> int:
        root_params = self.cfg.parameters.get("steps")
        if root_params is not None:
            return int(root_params)
        from_file = _tree_parameters(self.cfg.tree).get("steps", 10)
        return int(from_file) if isinstance(from_file, int | float) else 10

    def expected(self, bag: str) -> int:
        return self.counts[bag] + self.running[bag] * self.per_episode

    def next(self) -> Episode | None:
        """The next episode to start, or ``None`` when every bag has (or will have) its samples."""
        target = self.cfg.pairs_per_bag
        open_bags = [b for b in self.cfg.bags if self.expected(b) < target]
        if not open_bags:
            return None
        bag = min(open_bags, key=lambda b: (self.expected(b), self.cfg.bags.index(b)))
        seed = self.next_seed[bag]
        while (bag, seed) in self.done:
            seed += 1
        self.next_seed[bag] = seed + 1
        self.running[bag] += 1
        tiers = self.cfg.tiers
        return Episode(bag, seed, None if tiers is None else tiers[seed % len(tiers)])

    def ended(self, episode: Episode) -> None:
        self.running[episode.bag] -= 1


def _tree_parameters(tree: str) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(Path(tree).read_text())
    except (OSError, yaml.YAMLError):
        return {}
    params = doc.get("parameters", {}) if isinstance(doc, dict) else {}
    return params if isinstance(params, dict) else {}


class _Collection:
    """The parent's side: the dataset writer, the ledger, the counts and the progress bar."""

    def __init__(self, cfg: CollectConfig, settings: dict[str, Any], status: TextIO | None) -> None:
        self.cfg = cfg
        out = Path(cfg.out)
        try:
            self.writer = DatasetWriter(out, info={"collection": settings, "bags": list(cfg.bags)})
        except DatasetError as e:
            raise TrialSetupError(str(e)) from e
        self.counts: Counter[str] = Counter(e.bag for e in Dataset(out).entries)
        self.sched = _Scheduler(cfg, self.counts, _read_ledger(out))
        self.ledger = _Ledger(out)
        start = sum(min(self.counts[b], cfg.pairs_per_bag) for b in cfg.bags)
        self.bar = tqdm(
            total=cfg.pairs_per_bag * len(cfg.bags),
            initial=start,
            unit="pair",
            file=status,
            disable=status is None,
            dynamic_ncols=True,
            smoothing=0.1,
        )
        self.written = 0
        self.episodes = 0

    def put(self, message: tuple[Any, ...]) -> None:
        """Take one message of a worker (the in-process worker calls this directly)."""
        kind = message[0]
        if kind == "sample":
            sample: Sample = message[1]
            if self.counts[sample.bag] >= self.cfg.pairs_per_bag:
                return
            if self.writer.write(sample):
                self.counts[sample.bag] += 1
                self.written += 1
                self.bar.update(1)
                self.bar.set_postfix_str(" ".join(f"{b}:{self.counts[b]}" for b in self.cfg.bags), refresh=False)

    def ended(self, episode: Episode, line: dict[str, Any]) -> bool:
        """An episode ended; list it unless it was interrupted (then it runs again on resume). Return whether listed."""
        self.sched.ended(episode)
        if line.get("status") == "interrupted":
            return False
        self.ledger.write(line)
        self.episodes += 1
        return True

    def close(self) -> None:
        self.bar.close()
        self.ledger.close()
        self.writer.close()


def _run_inline(cfg: CollectConfig, run: _Collection) -> bool:
    """Run the episodes one after the other in this process; return whether interrupted."""
    worker = _Worker(cfg, run)
    try:
        while (episode := run.sched.next()) is not None:
            try:
                line = worker.run(episode)
            except KeyboardInterrupt:
                run.ended(episode, {"status": "interrupted"})
                return True
            if not run.ended(episode, line):
                return True
    finally:
        worker.close()
    return False


def _run_pool(cfg: CollectConfig, run: _Collection) -> bool:
    """Run ``cfg.jobs`` worker processes, this process writing what they send; return whether interrupted."""
    mp = multiprocessing.get_context("spawn")  # fresh interpreter per worker: no inherited GL or physics state
    manager = multiprocessing.managers.SyncManager(ctx=mp)
    manager.start(_ignore_sigint)  # the queues outlive a Ctrl-C, so the samples in them are kept
    jobs_q, messages = manager.Queue(), manager.Queue()
    workers: dict[int, Any] = {}
    current: dict[int, Episode] = {}  # what each worker runs, from its "start" message
    pending = 0  # episodes on the job queue that no worker took yet
    interrupted = False

    def give() -> None:
        nonlocal pending
        episode = run.sched.next()
        if episode is not None:
            with interrupts_deferred():
                jobs_q.put(episode)
            pending += 1

    def handle(message: tuple[Any, ...]) -> None:
        nonlocal pending
        if message[0] == "start":
            current[message[1]] = message[2]
            pending -= 1
        elif message[0] == "end":
            wid, line = message[1], message[2]
            episode = current.pop(wid, None) or Episode(line["bag"], line["seed"], line.get("tier"))
            if run.ended(episode, line):
                give()
        else:
            run.put(message)

    def crashed() -> None:
        for wid, p in workers.items():
            if not p.is_alive() and wid in current:  # it died mid-episode: the episode is not run again
                episode = current.pop(wid)
                run.sched.done.add((episode.bag, episode.seed))
                run.ended(
                    episode, {"bag": episode.bag, "seed": episode.seed, "status": "crashed", "exitcode": p.exitcode}
                )
                give()

    try:
        for _ in range(cfg.jobs):
            give()
        for wid in range(pending):
            p = mp.Process(target=_worker_main, args=(cfg, jobs_q, messages, wid), daemon=True)
            p.start()
            workers[wid] = p
        while pending > 0 or current:
            try:
                with interrupts_deferred():  # Ctrl-C lands between calls, never inside one
                    message = messages.get(timeout=1.0)
                handle(message)
            except queue.Empty:
                crashed()
                if not any(p.is_alive() for p in workers.values()):
                    raise RuntimeError("every collection worker died; see the messages above") from None
    except KeyboardInterrupt:
        interrupted = True
        for p in workers.values():  # each worker stops its robot and ends its episode
            if p.is_alive() and p.pid is not None:
                os.kill(p.pid, signal.SIGINT)
    finally:
        for _ in workers:
            jobs_q.put(None)
        deadline = time.time() + 60.0
        for p in workers.values():
            p.join(timeout=max(0.1, deadline - time.time()))
            if p.is_alive():
                p.terminate()
        while True:  # what the workers captured before they stopped is kept
            try:
                handle(messages.get_nowait())
            except (queue.Empty, EOFError, OSError):
                break
        manager.shutdown()
    return interrupted


def label_quality(root: Path) -> dict[str, Any] | None:
    """How well a dataset's UV labels match its ground truth: per-class IoU over every sample, and per bag.

    Also written to ``DATA/label_quality.json``. ``None`` (nothing written) when no
    sample has ground truth (a real robot's collection).
    """
    data = Dataset(root)
    quality = LabelQuality()
    with_truth = [e for e in data.entries if "truth" in e.files]
    for entry in with_truth:
        sample = data.load(entry)
        assert sample.truth is not None
        quality.add(sample.labels, sample.truth, group=entry.bag)
    if not with_truth:
        return None
    report = {"samples": len(with_truth), **quality.report()}
    tmp = Path(root) / (LABEL_QUALITY + ".tmp")
    tmp.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, Path(root) / LABEL_QUALITY)
    return report


def collect(cfg: CollectConfig, *, status: TextIO | None = sys.stderr) -> CollectResult:
    """Run a collection (or resume one) and return what it did.

    With ``jobs == 1`` the episodes run in this process; otherwise in ``jobs`` worker
    processes (the backend must then be installed, found by its entry point).

    Args:
        cfg: The collection.
        status: Stream of the progress bar (``None``: silent).

    Raises:
        TrialSetupError: For input the user can fix (:func:`check_collect`); nothing
            has been written then.
    """
    settings = check_collect(cfg)
    t0 = time.time()
    run = _Collection(cfg, settings, status)
    restore = sigterm_as_keyboard_interrupt()
    try:
        interrupted = _run_inline(cfg, run) if cfg.jobs == 1 else _run_pool(cfg, run)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        restore()
        run.close()
    wall = time.time() - t0
    return CollectResult(
        out=Path(cfg.out),
        counts={b: run.counts[b] for b in cfg.bags},
        written=run.written,
        episodes=run.episodes,
        interrupted=interrupted,
        wall_s=wall,
        label_quality=None if interrupted else label_quality(Path(cfg.out)),
    )


__all__ = [
    "EPISODES",
    "LABEL_QUALITY",
    "MANIFEST",
    "TRAINING_BAGS",
    "CollectConfig",
    "CollectResult",
    "Episode",
    "QueueSink",
    "check_collect",
    "collect",
    "label_quality",
]
