"""``autobag-bt``: validate, draw, run and list behaviour trees; train and measure perception; calibrate the camera.

Exit codes: 0 ok (for ``run``: the tree ended in SUCCESS; for ``evaluate``: every trial
was judged), 1 run failure (the tree ended in FAILURE, was interrupted, timed out or the
backend failed; a sweep with a trial not judged or stopped by Ctrl-C), 2 bad input (a
tree file error, an unknown backend or perception model, a bad option or argument, an
output path that cannot be written or holds an earlier run), 3 no trial ran (``run``:
the reset failed or something crashed). Bad input is found before anything runs or is
written.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import py_trees

from autobag_bt import __version__, plugins
from autobag_bt.perception.dataset import Dataset, DatasetError
from autobag_bt.perception.dataset import split as split_by_state
from autobag_bt.robot import calibration as calib
from autobag_bt.robot import options as opts
from autobag_bt.robot.registry import UnknownBackendError, backend_class
from autobag_bt.tree.catalogue import catalogue_markdown, catalogue_text, parameters_markdown
from autobag_bt.tree.display import dot_graph
from autobag_bt.tree.loader import TreeFileError, load_tree, validate_file
from autobag_bt.tree.loader.source import YList, YMap, read_yaml, resolve_plain_scalar
from autobag_bt.trial.collect import TRAINING_BAGS, CollectConfig, collect
from autobag_bt.trial.compose import DEFAULT_PERCEPTION, TrialConfig, TrialSetupError, run_trial
from autobag_bt.trial.result import RunStatus
from autobag_bt.trial.rundir import OutputDirError, check_output_file
from autobag_bt.trial.sweep import evaluate, parse_methods

EXIT_OK, EXIT_RUN_FAILURE, EXIT_BAD_INPUT, EXIT_TRIAL_ERROR = 0, 1, 2, 3
DOT_FORMATS = ("dot", "gv", "png", "svg", "pdf")
"""Formats ``autobag-bt dot -o`` writes, by the output's suffix."""


class BadInputError(Exception):
    """Input the user can fix; printed without a traceback, exit 2."""


def _load(path: str, overrides: dict[str, Any] | None = None) -> py_trees.behaviour.Behaviour:

    try:
        return load_tree(path, parameters=overrides or None)
    except TreeFileError as e:
        raise BadInputError(str(e)) from e
    except OSError as e:
        raise BadInputError(f"{path}: {e.strerror or e}") from e


def _pairs(items: list[str], flag: str, metavar: str, read: Callable[[str], Any]) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` items of ``flag``, each value read by ``read``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BadInputError(f"{flag} expects {metavar}, got '{item}'")
        out[key] = read(value)
    return out


def _parse_sets(items: list[str]) -> dict[str, Any]:
    """``--set NAME=VALUE`` pairs; values are read as YAML 1.2 scalars, as in tree files."""
    return _pairs(items, "--set", "NAME=VALUE", resolve_plain_scalar)


def _option_value(text: str) -> str:
    """An ``--option`` value as written, but YAML's ``.inf``/``.nan`` spelt as Python's ``inf``/``nan``.

    The backend's ``Config`` converts each value by its field's type; read as YAML first,
    ``resolution=0x100`` would be the hex integer 256.
    """
    value = resolve_plain_scalar(text)
    return str(value) if isinstance(value, float) and not math.isfinite(value) else text


def _parse_options(items: list[str]) -> dict[str, str]:
    """``--option KEY=VALUE`` pairs (:func:`_option_value`)."""
    return _pairs(items, "--option", "KEY=VALUE", _option_value)


def _parse_perception_options(items: list[str]) -> dict[str, str]:
    """``--perception-option KEY=VALUE`` pairs, values as written (the model's factory converts them)."""
    return _pairs(items, "--perception-option", "KEY=VALUE", str)


def _int_at_least(least: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``least``, refused in words naming the range."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {least}, got '{text}'") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{value} is out of range; valid: an integer >= {least}")
        return value

    return parse


_non_negative_int, _positive_int = _int_at_least(0), _int_at_least(1)


def _frame_size(text: str) -> tuple[int, int]:
    """An argparse type: ``WxH`` in whole pixels, as ``(W, H)`` (the range is checked by the command)."""
    try:
        return opts.parse_size(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH in whole pixels, e.g. 320x240, got '{text}'") from None


def _positive_number(unit: str) -> Callable[[str], float]:
    """An argparse type: a finite number of ``unit`` > 0, refused in words naming the range."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number of {unit} > 0, got '{text}'") from None
        if not (value > 0 and math.isfinite(value)):  # NaN fails the comparison
            raise argparse.ArgumentTypeError(f"{text} is out of range; valid: a finite number of {unit} > 0")
        return value

    return parse


_seconds, _mebibytes = _positive_number("seconds"), _positive_number("MiB")


def cmd_validate(args: argparse.Namespace) -> int:
    """Validate tree files; print every error as file:line:column: message."""
    bad = 0
    for f in args.files:
        errors = validate_file(f)
        if errors:
            bad += 1
            for err in errors:
                print(err, file=sys.stderr)
        else:
            print(f"{f}: ok")
    return EXIT_BAD_INPUT if bad else EXIT_OK


def cmd_dot(args: argparse.Namespace) -> int:
    """Write the tree as Graphviz DOT (stdout), or DOT, PNG, SVG or PDF by the output's suffix."""
    out = Path(args.output) if args.output is not None else None
    fmt = "dot"
    if out is not None:  # checked before the tree is loaded
        fmt = out.suffix.lstrip(".").lower() or "dot"
        if fmt not in DOT_FORMATS:
            raise BadInputError(f"-o {out}: unknown format '{fmt}' (use {', '.join('.' + f for f in DOT_FORMATS)})")
        try:
            check_output_file(out, f"-o {out}")
        except OutputDirError as e:
            raise BadInputError(str(e)) from e
    graph = dot_graph(_load(args.file))
    if out is None:
        sys.stdout.write(graph.to_string())
        return EXIT_OK
    if fmt in ("dot", "gv"):
        out.write_text(graph.to_string())
    else:
        try:
            graph.write(str(out), format=fmt)
        except FileNotFoundError as e:
            raise BadInputError(f"rendering {fmt} needs Graphviz's 'dot' (apt-get install graphviz): {e}") from e
    print(out)
    return EXIT_OK


def cmd_nodes(args: argparse.Namespace) -> int:
    """List node types with their parameters."""
    if args.parameters:
        sys.stdout.write(parameters_markdown())
    else:
        sys.stdout.write(catalogue_markdown() if args.markdown else catalogue_text())
    return EXIT_OK


def _backend_options(args: argparse.Namespace) -> dict[str, Any]:
    options: dict[str, Any] = dict(_parse_options(args.option))
    if args.bag is not None:
        options["bag"] = args.bag
    if args.tier is not None:
        options["tier"] = args.tier
    return options


def _option_help(args: argparse.Namespace) -> bool:
    """Print the backend's options if ``--option help`` was given; return whether it was.

    Otherwise the tree FILE, optional only for ``--option help``, must have been given.
    """
    if "help" not in args.option:
        if args.file is None:
            args.parser.error("the following arguments are required: FILE")
        return False
    try:
        config = backend_class(args.backend).Config
    except UnknownBackendError as e:
        raise BadInputError(str(e)) from e
    print(f"Options of backend '{args.backend}' (--option KEY=VALUE; --bag, --tier and --seed set three of them):")
    print(opts.describe(config))
    return True


def cmd_run(args: argparse.Namespace) -> int:
    """Run a tree on a backend and write the run directory."""
    if _option_help(args):
        return EXIT_OK
    cfg = TrialConfig(
        tree=args.file,
        backend=args.backend,
        perception=args.perception,
        perception_options=_parse_perception_options(args.perception_option),
        seed=args.seed,
        out=Path(args.out) if args.out else None,
        time_limit=args.time_limit,
        parameters=_parse_sets(args.set),
        backend_options=_backend_options(args),
        overwrite=args.overwrite,
    )
    try:
        result, out = run_trial(cfg)
    except TrialSetupError as e:
        raise BadInputError(str(e)) from e
    except Exception as e:  # a crash once the trial ran: the robot was stopped and result.json says "error"
        traceback.print_exc()
        print(f"autobag-bt run: the trial crashed: {type(e).__name__}: {e}", file=sys.stderr)
        return EXIT_TRIAL_ERROR
    print(f"run directory: {out}  (result.json, log.jsonl, steps/, trial.mp4)")
    if result.status is RunStatus.ERROR:  # no trial ran to its end (the reset failed, a crash)
        print(f"autobag-bt run: the trial could not run: {result.message}", file=sys.stderr)
        return EXIT_TRIAL_ERROR
    return EXIT_OK if result.status is RunStatus.SUCCESS else EXIT_RUN_FAILURE


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run seeded trials of each method (tree) on each bag and tier in parallel; write the paper's tables."""
    args.file = args.files[0] if args.files else None  # for --option help, which needs no tree
    if _option_help(args):
        return EXIT_OK
    if args.bag is not None and args.bags is not None:
        raise BadInputError("--bag and --bags: give one (--bags train1,test runs each)")
    base = TrialConfig(
        tree=args.file,
        backend=args.backend,
        perception=args.perception,
        perception_options=_parse_perception_options(args.perception_option),
        time_limit=args.time_limit,
        parameters=_parse_sets(args.set),
        backend_options=_backend_options(args),
    )
    out = Path(args.out)
    try:
        summary = evaluate(
            base,
            methods=parse_methods(args.files),
            bags=args.bags,
            tiers=args.tiers,
            seeds=range(args.first_seed, args.first_seed + args.seeds),
            jobs=args.jobs,
            out=out,
            overwrite=args.overwrite,
            resume=args.resume,
            ray=args.ray,
        )
    except TrialSetupError as e:
        raise BadInputError(str(e)) from e
    print(summary.markdown())
    if (out / "summary.md").is_file():
        print(f"summary: {out / 'summary.md'}; the paper's tables: {out / 'table.md'}, {out / 'results.csv'}, ", end="")
        print(f"{out / 'results.png'}")
    if summary.interrupted:
        print(
            f"autobag-bt evaluate: interrupted after {len(summary.trials)} of {summary.expected} trials "
            f"(continue with --resume)",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILURE
    return EXIT_OK if summary.errors == 0 else EXIT_RUN_FAILURE


def _bag_list(text: str) -> tuple[str, ...]:
    bags = tuple(b.strip() for b in text.split(",") if b.strip())
    if not bags:
        raise argparse.ArgumentTypeError(f"{text!r}: valid: comma-separated bag names, e.g. train1,train2")
    return bags


def _tier_list(text: str) -> tuple[int, ...] | None:
    if text == "any":
        return None
    try:
        tiers = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: valid: comma-separated tiers 1, 2, 3, or 'any'") from None
    if not tiers or any(t not in (1, 2, 3) for t in tiers) or len(set(tiers)) != len(tiers):
        raise argparse.ArgumentTypeError(f"{text!r}: valid: distinct comma-separated tiers 1, 2, 3, or 'any'")
    return tiers


def cmd_collect(args: argparse.Namespace) -> int:
    """Run a data-collection tree and write (or resume) a perception dataset of regular and UV frames."""
    if _option_help(args):
        return EXIT_OK
    cfg = CollectConfig(
        out=Path(args.out),
        tree=args.file,
        backend=args.backend,
        perception=args.perception,
        bags=args.bags,
        pairs_per_bag=args.pairs_per_bag,
        jobs=args.jobs,
        seed=args.seed,
        renders=args.renders,
        parameters=_parse_sets(args.set),
        backend_options=dict(_parse_options(args.option)),
        evaluation=args.evaluation,
        episode_time_limit=args.episode_time_limit,
        tiers=args.tiers,
    )
    try:
        result = collect(cfg)
    except TrialSetupError as e:
        raise BadInputError(str(e)) from e
    counts = ", ".join(f"{b} {n}" for b, n in result.counts.items())
    print(
        f"dataset: {result.out}  ({counts}); this run wrote {result.written} samples from {result.episodes} "
        f"episodes in {result.wall_s:.0f} s ({result.pairs_per_hour:.0f} pairs/h)"
    )
    quality = result.label_quality
    if quality is not None:
        iou = ", ".join(f"{k} {v:.3f}" for k, v in quality["iou"].items() if v is not None)
        print(f"UV labels against ground truth, IoU over {quality['samples']} samples: {iou}")
    if result.interrupted:
        print("autobag-bt collect: interrupted; run the same command again to resume", file=sys.stderr)
        return EXIT_RUN_FAILURE
    return EXIT_OK


def _learning() -> tuple[Any, Any, Any]:
    """The torch-based perception modules ``(train, evaluate, learned)``, imported on first use.

    Torch is the optional ``learn`` extra: the other commands neither need it nor pay
    the second its import takes.
    """
    try:
        from autobag_bt.perception import evaluate, learned, train
    except ModuleNotFoundError as e:
        raise BadInputError(f"needs {e.name}: pip install 'autobag-bt[learn]' (torch==2.13.0, CPU build)") from e
    return train, evaluate, learned


def cmd_train(args: argparse.Namespace) -> int:
    """Train the perception U-Net on a collected dataset; write MODEL_DIR (checkpoint, best model, figures)."""
    training, _, _ = _learning()
    cfg = training.TrainConfig(
        data=Path(args.data),
        out=Path(args.out),
        epochs=args.epochs,
        seed=args.seed,
        width=args.width,
        depth=args.depth,
        batch_size=args.batch_size,
        lr=args.lr,
        augment=args.augment,
        loss=args.loss,
        select=args.select,
        input_size=args.input_size,
        init=None if args.init is None else Path(args.init),
        threads=args.threads,
        resume=args.resume,
    )
    try:
        card = training.train(cfg)
    except training.TrainingError as e:
        raise BadInputError(str(e)) from e
    except KeyboardInterrupt:
        print(
            f"autobag-bt train: interrupted; {args.out} holds the last finished epoch: continue with --resume",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILURE
    mean = card["val_rim_handle_mean"]
    print(
        f"model: {Path(args.out) / 'model.pt'} (epoch {card['best_epoch']} of {card['training']['epochs']}, "
        f"validation rim+handle IoU {'n/a' if mean is None else f'{mean:.3f}'}, "
        f"{card['training']['train_seconds']:.0f} s)"
    )
    return EXIT_OK


def cmd_eval_perception(args: argparse.Namespace) -> int:
    """Per-class IoU of a trained model on a dataset, against its UV labels (and the simulator's truth if kept)."""
    if args.json is not None:
        try:
            check_output_file(Path(args.json), f"--json {args.json}")
        except OutputDirError as e:
            raise BadInputError(str(e)) from e
    try:
        data = Dataset(Path(args.data))
    except DatasetError as e:
        raise BadInputError(str(e)) from e
    if not len(data):
        raise BadInputError(f"{args.data}: the dataset has no complete sample")
    _, evaluation, learned = _learning()
    try:
        model = learned.UNetPerception(args.model, threads=args.threads)
    except (LookupError, ValueError) as e:
        raise BadInputError(str(e)) from e
    trained_on = model.card.get("training", {})
    split = args.split
    if split == "auto":
        same = trained_on.get("data") == str(Path(args.data).resolve())
        split = "val" if same else "all"
    fraction = trained_on.get("val_fraction", 0.2)
    train_entries, val_entries = split_by_state(data.entries, fraction)
    entries = {"all": data.entries, "val": val_entries, "train": train_entries}[split]
    if not entries:
        raise BadInputError(f"{args.data}: no samples in the '{split}' split")
    reports = evaluation.evaluate_dataset(model.predict, data, entries)
    print(f"model {model.weights} (sha256 {model.sha256[:12]}) on {args.data}, split '{split}': {len(entries)} frames")
    for ref, report in reports.items():
        what = "UV labels" if ref == "labels" else "simulator ground truth"
        print(report.table(f"against the {what}:"))
    if args.json is not None:
        body = {
            "model": model.describe(),
            "data": str(Path(args.data).resolve()),
            "split": split,
            "frames": len(entries),
            "bags": sorted({e.bag for e in entries}),
            **{f"against_{ref}": r.to_dict() for ref, r in reports.items()},
        }
        Path(args.json).write_text(json.dumps(body, indent=2, sort_keys=True) + "\n")
        print(f"written: {args.json}")
    return EXIT_OK


def _calibrate_numbers(text: str, flag: str, metavar: str, sep: str, counts: tuple[int, ...]) -> list[float]:
    """The numbers of ``flag``'s value, ``sep``-separated, as many as one of ``counts``."""
    try:
        values = [float(t) for t in text.split(sep)]
    except ValueError:
        values = []
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise BadInputError(f"{flag} expects {metavar}, got '{text}'")
    return values


def _calibrate_point(values: list[Any], where: str) -> tuple[float, float, float, float]:
    if len(values) != 4 or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise BadInputError(f"{where}: expected 4 numbers u, v, x, y, got {values!r}")
    return float(values[0]), float(values[1]), float(values[2]), float(values[3])


def _calibrate_read_points(
    path: str,
) -> tuple[list[tuple[float, float, float, float]], list[str], tuple[int, int] | None]:
    """Rows ``u, v, x, y`` of a points file, where each is (``FILE:LINE``), and the size the YAML gives.

    CSV: one point a line, ``#`` comments and blank lines skipped, an optional header
    ``u,v,x,y``. YAML (``.yaml``/``.yml``): a list of ``[u, v, x, y]`` or ``{u:, v:, x:, y:}``,
    or a mapping with that list under ``points:`` and optionally ``width:`` and ``height:``.
    """
    if not Path(path).is_file():
        raise BadInputError(f"--points {path}: no such file")
    rows: list[tuple[float, float, float, float]] = []
    where: list[str] = []
    size = None
    if Path(path).suffix.lower() in (".yaml", ".yml"):
        data, errors = read_yaml(path)
        if errors:
            raise BadInputError(str(errors[0]))
        items = data
        if isinstance(data, YMap):
            unknown = set(data) - {"points", "width", "height"}
            if unknown:
                key = sorted(unknown)[0]
                raise BadInputError(f"{data.key_marks[key].short()}: {key}: unknown key; known: points, width, height")
            items = data.get("points")
            if ("width" in data) != ("height" in data):
                raise BadInputError(f"{data.mark.short()}: give both width: and height: (px), or neither")
            if "width" in data:
                w, h = data["width"], data["height"]
                if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (w, h)):
                    raise BadInputError(
                        f"{data.value_marks['width'].short()}: width, height: expected whole pixels >= 1"
                    )
                size = (w, h)
        if not isinstance(items, YList):
            line = data.mark.short() if isinstance(data, (YMap, YList)) else path
            raise BadInputError(f"{line}: expected a list of [u, v, x, y] points (or a 'points:' list)")
        for i, (item, mark) in enumerate(zip(items, items.item_marks, strict=True)):
            if isinstance(item, YMap) and set(item) == {"u", "v", "x", "y"}:
                item = [item[k] for k in ("u", "v", "x", "y")]
            rows.append(
                _calibrate_point(list(item) if isinstance(item, list) else [item], f"{mark.short()}: points[{i}]")
            )
            where.append(mark.short())
        return rows, where, size
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise BadInputError(f"--points {path}: cannot read the file: {getattr(e, 'strerror', None) or e}") from None
    header_allowed = True
    for n, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = [f.strip() for f in text.replace(";", ",").split(",")]
        if header_allowed and [f.lower() for f in fields] == ["u", "v", "x", "y"]:
            header_allowed = False
            continue
        header_allowed = False
        try:
            values: list[Any] = [float(f) for f in fields]
        except ValueError:
            values = fields
        if len(values) != 4 or not all(isinstance(v, float) for v in values):
            raise BadInputError(f"{path}:{n}: expected 4 numbers u, v, x, y, got '{text}'")
        rows.append(_calibrate_point(values, f"{path}:{n}"))
        where.append(f"{path}:{n}")
    return rows, where, size


def _calibrate_distance(text: str | None, flag: str) -> float | None:
    """A distance (m) > 0 given to ``flag``, or ``None`` if not given."""
    if text is None:
        return None
    (value,) = _calibrate_numbers(text, flag, "a distance in metres > 0, e.g. 0.005", ",", (1,))
    if value <= 0:
        raise BadInputError(f"{flag} expects a distance in metres > 0, got '{text}'")
    return value


def _calibrate_from_points(args: argparse.Namespace) -> tuple[calib.Calibration, list[str]]:
    """The calibration of ``--points`` and where each point was given (``FILE:LINE``)."""
    for flag, value in (("--board", args.board), ("--square", args.square), ("--board-origin", args.board_origin)):
        if value is not None:
            raise BadInputError(f"{flag} goes with --image, not --points")
    ransac = _calibrate_distance(args.ransac, "--ransac")
    size = None
    if args.size is not None:
        w, h = _calibrate_numbers(args.size, "--size", "WxH in whole pixels, e.g. 640x480", "x", (2,))
        if not (w.is_integer() and h.is_integer() and w >= 1 and h >= 1):
            raise BadInputError(f"--size expects WxH in whole pixels, e.g. 640x480, got '{args.size}'")
        size = (int(w), int(h))
    rows, where, file_size = _calibrate_read_points(args.points)
    if size is not None and file_size is not None and size != file_size:
        raise BadInputError(
            f"--size {args.size} contradicts {args.points}'s width and height {file_size[0]}x{file_size[1]}"
        )
    size = size or file_size
    if size is None:
        raise BadInputError("--points needs the image size the pixels were measured in: --size WxH")
    pts = np.array(rows, dtype=float).reshape(-1, 4)
    for (u, v, _, _), at in zip(pts, where, strict=True):
        if not (-0.5 <= u <= size[0] - 0.5 and -0.5 <= v <= size[1] - 0.5):
            raise BadInputError(f"{at}: pixel ({u:g}, {v:g}) is outside the {size[0]}x{size[1]} image")
    try:
        cal = calib.fit_homography(pts[:, :2], pts[:, 2:], *size, ransac_threshold_m=ransac)
    except calib.CalibrationError as e:
        raise BadInputError(f"--points {args.points}: {e}") from e
    return cal, where


def _calibrate_from_image(args: argparse.Namespace) -> tuple[calib.Calibration, list[str]]:
    """The calibration of ``--image`` and the name of each of its corners."""
    missing = [
        f
        for f, v in (("--board", args.board), ("--square", args.square), ("--board-origin", args.board_origin))
        if v is None
    ]
    if missing:
        raise BadInputError(f"--image needs {', '.join(missing)}")
    for flag, value in (("--size", args.size), ("--ransac", args.ransac)):
        if value is not None:
            raise BadInputError(f"{flag} goes with --points, not --image")
    cols_f, rows_f = _calibrate_numbers(args.board, "--board", "COLSxROWS inner corners, e.g. 9x6", "x", (2,))
    if not (cols_f.is_integer() and rows_f.is_integer()):
        raise BadInputError(f"--board expects COLSxROWS inner corners, e.g. 9x6, got '{args.board}'")
    cols, rows = int(cols_f), int(rows_f)
    try:
        calib.check_board(cols, rows)
    except calib.CalibrationError as e:
        raise BadInputError(f"--board {args.board}: {str(e).split(': ', 1)[-1]}") from e
    square = _calibrate_distance(args.square, "--square")
    origin = _calibrate_numbers(args.board_origin, "--board-origin", "X,Y[,YAW] (m, m, degrees)", ",", (2, 3))
    if not Path(args.image).is_file():
        raise BadInputError(f"--image {args.image}: no such file")
    bgr = cv2.imread(args.image, cv2.IMREAD_COLOR)
    if bgr is None:
        raise BadInputError(f"--image {args.image}: not an image OpenCV can read")
    yaw = math.radians(origin[2]) if len(origin) == 3 else 0.0
    try:
        cal = calib.calibrate_chessboard(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), cols, rows, square, origin[:2], yaw)
    except calib.CalibrationError as e:
        raise BadInputError(f"--image {args.image}: {e}") from e
    return cal, [f"corner {i} (column {i % cols}, row {i // cols})" for i in range(len(cal.pixels))]


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit the camera's table-plane homography from measured points or a chessboard image; write it as JSON."""
    if (args.points is None) == (args.image is None):
        raise BadInputError("give --points FILE, or --image IMG with --board, --square and --board-origin")
    max_error = _calibrate_distance(args.max_error, "--max-error")
    out = Path(args.out)
    if out.exists() and not out.is_dir() and not args.overwrite:
        raise BadInputError(f"--out {out}: the file exists; give --overwrite to replace it")
    try:
        check_output_file(out, f"--out {out}")
    except OutputDirError as e:
        raise BadInputError(str(e)) from e
    cal, where = _calibrate_from_points(args) if args.points is not None else _calibrate_from_image(args)
    print(cal.summary())
    if cal.max_error_m > max_error:
        errors = np.where(cal.inliers, cal.errors_m(), 0.0)
        worst = int(np.argmax(errors))
        raise BadInputError(
            f"max reprojection error {cal.max_error_m * 1000:.2f} mm exceeds --max-error {max_error * 1000:g} mm "
            f"(worst: {where[worst]}, {errors[worst] * 1000:.2f} mm); nothing written"
        )
    calib.save_calibration(cal, out)
    print(f"written: {out}")
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """Write a self-contained HTML page of a run directory, or of a sweep and each of its trials."""
    from autobag_bt.trial.report import ReportError, write_report

    try:
        page, what, videos = write_report(
            Path(args.dir),
            Path(args.out) if args.out is not None else None,
            video_limit=args.video_limit * 1024 * 1024,
            progress=True,
            max_page=int(args.max_page_mib * 1024 * 1024),
        )
    except ReportError as e:
        raise BadInputError(str(e)) from e
    ways = ", ".join(f"{n} {how}" for how, n in videos.items() if n)
    print(f"{what} report: {page}  (video: {ways or 'none'})")
    return EXIT_OK


TIME_LIMIT_HELP = (
    "wall-time limit in seconds (> 0){each} of the trial after the reset: the span result.json reports as "
    "duration_s (the reset's own time is reset_s); a trial that reaches it ends as 'timeout'"
)
OPTION_HELP = (
    "backend option, repeatable; '--option help' lists the backend's options with type, unit, default and range"
)

PERCEPTION_OPTION_HELP = (
    "perception model option, repeatable; for 'unet': model=MODEL_DIR (default: the shipped model), threads=N"
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser (also used to document the CLI).

    Args:
        command: The command about to be parsed, if known: then a plugin command other
            than it is listed without importing its module (``autobag-bt run`` does not
            pay for ``virtual-yumi``'s imports). ``None``: every plugin is loaded (help).
    """
    p = argparse.ArgumentParser(
        prog="autobag-bt",
        description="AutoBag (Chen et al., ICRA 2023) as a py_trees behaviour tree.",
        epilog="Exit codes: 0 ok, 1 run failure, 2 bad input, 3 no trial ran (run).",
    )
    p.add_argument("--version", action="version", version=f"autobag-bt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    v = sub.add_parser(
        "validate",
        help="check tree files; print every error as file:line:column: message",
        description=cmd_validate.__doc__,
    )
    v.add_argument("files", nargs="+", metavar="FILE")
    v.set_defaults(func=cmd_validate)

    d = sub.add_parser("dot", help="draw a tree (Graphviz DOT, PNG, SVG or PDF)", description=cmd_dot.__doc__)
    d.add_argument("file", metavar="FILE")
    d.add_argument(
        "-o",
        "--output",
        metavar="OUT",
        help="out.dot | out.gv | out.png | out.svg | out.pdf, by suffix (default: DOT on stdout); "
        "PNG, SVG and PDF need Graphviz's 'dot'",
    )
    d.set_defaults(func=cmd_dot)

    n = sub.add_parser("nodes", help="list node types and their parameters", description=cmd_nodes.__doc__)
    what = n.add_mutually_exclusive_group()
    what.add_argument("--markdown", action="store_true", help="print the catalogue as Markdown (docs/nodes.md)")
    what.add_argument("--parameters", action="store_true", help="print the paper parameters as Markdown")
    n.set_defaults(func=cmd_nodes)

    r = sub.add_parser("run", help="run a tree on a backend", description=cmd_run.__doc__)
    r.add_argument("file", metavar="FILE", nargs="?", help="the tree (optional with --option help)")
    r.add_argument("--backend", default="mujoco", help="registered backend name (default: mujoco)")
    r.add_argument(
        "--seed",
        type=_non_negative_int,
        default=None,
        help="seed (>= 0) of the scene and of sampled grasp points (default: 0)",
    )
    r.add_argument("--out", metavar="RUN_DIR", help="run directory, new or empty (default: a new runs/<date-time>)")
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the previous run in RUN_DIR: deletes its result.json, log.jsonl, steps/, tree.dot and "
        "trial.mp4 (refused if RUN_DIR holds anything else)",
    )
    r.add_argument(
        "--perception",
        default=DEFAULT_PERCEPTION,
        help=f"segmentation model name (default: {DEFAULT_PERCEPTION}, the shipped model; 'oracle': the simulator's "
        "ground truth)",
    )
    r.add_argument("--perception-option", action="append", default=[], metavar="KEY=VALUE", help=PERCEPTION_OPTION_HELP)
    r.add_argument("--bag", default=None, help="bag name for the simulator (train1..train4, test)")
    r.add_argument("--tier", type=int, choices=(1, 2, 3), default=None, help="initial-state tier (simulator)")
    r.add_argument("--time-limit", type=_seconds, default=None, metavar="S", help=TIME_LIMIT_HELP.format(each=""))
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a tree parameter")
    r.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help=OPTION_HELP)
    r.set_defaults(func=cmd_run, parser=r)

    e = sub.add_parser(
        "evaluate",
        help="seeded trials of each tree per bag and tier, summarised as the paper's Tables I and II",
        description=cmd_evaluate.__doc__,
    )
    e.add_argument(
        "files",
        metavar="TREE",
        nargs="*",
        help="the methods: tree files, each PATH (named by its file stem) or NAME=PATH; every method runs the "
        "same seeded trials (optional with --option help)",
    )
    e.add_argument("--backend", default="mujoco", help="registered backend name (default: mujoco)")
    e.add_argument(
        "--perception",
        default=DEFAULT_PERCEPTION,
        help=f"segmentation model name (default: {DEFAULT_PERCEPTION}, the shipped model; 'oracle': ground truth)",
    )
    e.add_argument("--perception-option", action="append", default=[], metavar="KEY=VALUE", help=PERCEPTION_OPTION_HELP)
    e.add_argument("--bag", default=None, help="one bag (train1..train4, test); as --bags BAG")
    e.add_argument(
        "--bags",
        type=_bag_list,
        default=None,
        metavar="B1,B2",
        help="bags, comma-separated, e.g. train1,test (Table I: a training bag, Table II: test; default: the "
        "backend's own)",
    )
    e.add_argument("--tiers", type=int, nargs="+", default=[1, 2, 3], choices=(1, 2, 3), help="tiers (default: 1 2 3)")
    e.add_argument(
        "--seeds", type=_positive_int, default=10, help="trials per method, bag and tier, >= 1 (default: 10)"
    )
    e.add_argument("--first-seed", type=_non_negative_int, default=0, help="first seed, >= 0 (default: 0)")
    e.add_argument(
        "--jobs",
        type=_positive_int,
        default=None,
        help="trials run at once, one process (or Ray task) each, >= 1 (default: 2; with --ray the cluster's CPUs)",
    )
    e.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run each trial as a Ray task (the 'ray' extra): 'local' starts Ray on this machine, 'auto' joins the "
        "running cluster, else a cluster address; DIR must be on a file system every node sees (default: a local "
        "process pool)",
    )
    e.add_argument(
        "--time-limit", type=_seconds, default=None, metavar="S", help=TIME_LIMIT_HELP.format(each=" per trial")
    )
    e.add_argument(
        "--out",
        default="runs/evaluate",
        metavar="DIR",
        help="sweep directory, new or empty: summary.md, summary.json, table.md, results.csv, results.png and "
        "DIR/<method>/<bag>/tier<T>/seed<NNN>/ per trial (default: runs/evaluate)",
    )
    again = e.add_mutually_exclusive_group()
    again.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the previous sweep in DIR: deletes its outputs and run directories (refused if DIR holds "
        "anything else)",
    )
    again.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in DIR (same trees, bags, tiers, seeds and options): keeps the trials with a "
        "finished result.json, reruns the others",
    )
    e.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a tree parameter")
    e.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help=OPTION_HELP)
    e.set_defaults(func=cmd_evaluate, parser=e, tier=None)  # the sweep sets each trial's tier

    c = sub.add_parser(
        "collect", help="collect a perception dataset with a data-collection tree", description=cmd_collect.__doc__
    )
    c.add_argument("file", metavar="FILE", nargs="?", help="the tree, e.g. trees/collect.yaml")
    c.add_argument("--out", required=True, metavar="DATA", help="dataset directory: new, empty, or one to resume")
    c.add_argument("--backend", default="mujoco", help="registered backend name (default: mujoco)")
    c.add_argument(
        "--perception", default="uv", help="model the tree sees through (default: uv, the UV-frame labelling)"
    )
    c.add_argument(
        "--bags",
        type=_bag_list,
        default=TRAINING_BAGS,
        metavar="B1,B2",
        help=f"bags to collect (default: {','.join(TRAINING_BAGS)}; the test bag only with --evaluation)",
    )
    c.add_argument("--pairs-per-bag", type=_positive_int, default=500, help="samples per bag, >= 1 (default: 500)")
    c.add_argument("--jobs", type=_positive_int, default=1, help="episodes at once, one process each (default: 1)")
    c.add_argument("--seed", type=_non_negative_int, default=0, help="first episode seed of each bag (default: 0)")
    c.add_argument(
        "--renders",
        type=_positive_int,
        default=1,
        help="renders of each state, randomised beyond the first (default: 1)",
    )
    c.add_argument(
        "--evaluation",
        action="store_true",
        help="a held-out evaluation set (may hold the test bag; training refuses it)",
    )
    c.add_argument(
        "--tiers",
        type=_tier_list,
        default=(1, 2),
        metavar="T1,T2",
        help="initial-state tiers of the episodes, in turn by seed (default: 1,2; 'any': the backend's choice)",
    )
    c.add_argument(
        "--episode-time-limit", type=_seconds, default=None, metavar="S", help="wall-time limit of an episode"
    )
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a tree parameter (steps)")
    c.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help=OPTION_HELP)
    c.set_defaults(func=cmd_collect, parser=c)

    t = sub.add_parser("train", help="train the perception U-Net on a collected dataset", description=cmd_train.__doc__)
    t.add_argument("data", metavar="DATA", help="dataset directory (autobag-bt collect)")
    t.add_argument("--out", required=True, metavar="MODEL_DIR", help="model directory, new or empty unless --resume")
    t.add_argument("--epochs", type=_positive_int, default=None, help="epochs in all, >= 1 (default: 30)")
    t.add_argument("--seed", type=_non_negative_int, default=None, help="seed of weights, shuffling, augmentation")
    t.add_argument("--width", type=_positive_int, default=None, help="U-Net channels at full resolution (default 8)")
    t.add_argument("--depth", type=_positive_int, default=None, help="U-Net down-sampling levels (default 4)")
    t.add_argument("--batch-size", type=_positive_int, default=None, help="frames a batch (default: the paper's 8)")
    t.add_argument("--lr", type=float, default=None, help="Adam learning rate (default: the paper's 5e-4)")
    t.add_argument(
        "--augment",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="random flips and brightness/contrast jitter of training frames (default: on)",
    )
    t.add_argument(
        "--loss",
        choices=("dice", "dice+ce"),
        default=None,
        help="training loss: dice (the paper's soft Dice, default) or dice+ce (plus pixel cross-entropy)",
    )
    t.add_argument(
        "--select",
        choices=("iou", "decisions"),
        default=None,
        help="which epoch model.pt keeps: iou (validation rim + handle IoU, default) or decisions (the tree's "
        "opening questions' balanced agreement on validation; needs data whose samples record their bag's "
        "calibration)",
    )
    t.add_argument(
        "--input-size",
        type=_frame_size,
        default=None,
        metavar="WxH",
        help="frame size the network is trained at, W 16-1280, H 16-960; other frames are resized "
        "(default: the dataset's frame size)",
    )
    t.add_argument(
        "--init",
        metavar="MODEL",
        default=None,
        help="start from this model's weights (directory or model.pt; fine-tuning), taking its width and depth; "
        "not with --resume",
    )
    t.add_argument("--threads", type=_non_negative_int, default=0, help="torch CPU threads; 0: every core (default)")
    t.add_argument(
        "--resume", action="store_true", help="continue from MODEL_DIR/checkpoint.pt (its settings, up to --epochs)"
    )
    t.set_defaults(func=cmd_train)

    ev = sub.add_parser(
        "eval-perception", help="per-class IoU of a trained model on a dataset", description=cmd_eval_perception.__doc__
    )
    ev.add_argument("model", metavar="MODEL", help="model directory (autobag-bt train) or its model.pt")
    ev.add_argument("data", metavar="DATA", help="dataset directory")
    ev.add_argument(
        "--split",
        choices=("auto", "val", "train", "all"),
        default="auto",
        help="which samples: the validation or training bag states of the model's split, or all; "
        "auto (default): val if DATA is the model's training data, else all",
    )
    ev.add_argument("--json", metavar="OUT", default=None, help="also write the report as JSON to OUT")
    ev.add_argument("--threads", type=_non_negative_int, default=1, help="torch CPU threads (default 1; 0: every core)")
    ev.set_defaults(func=cmd_eval_perception)

    cal = sub.add_parser(
        "calibrate",
        help="fit the overhead camera's table-plane calibration (points or a chessboard image)",
        description=cmd_calibrate.__doc__,
        epilog="Table coordinates: metres, origin at the table's centre, x along its width, y along its depth. "
        "Exit 2, nothing written, on bad input or an error above --max-error.",
    )
    src = cal.add_argument_group("input (one of)")
    src.add_argument(
        "--points",
        metavar="FILE",
        help="measured points: CSV rows u,v,x,y (px, px, m, m; '#' comments, optional header), or YAML: a list of "
        "[u, v, x, y] (or a mapping with points:, width:, height:); at least 4, not on one line",
    )
    src.add_argument("--image", metavar="IMG", help="an image of a printed chessboard lying flat on the table")
    cal.add_argument("--size", metavar="WxH", help="with --points: the image size (px) the pixels were measured in")
    cal.add_argument("--board", metavar="COLSxROWS", help="with --image: inner corners of the board, e.g. 9x6")
    cal.add_argument("--square", metavar="M", help="with --image: side (m) of one printed square, measured")
    cal.add_argument(
        "--board-origin",
        metavar="X,Y[,YAW]",
        help="with --image: table position (m) of the board's first inner corner (at its black corner square, rows "
        "of COLS corners running right, the print seen from above) and the yaw (degrees, default 0) of its rows from "
        "the table's x axis; write --board-origin=X,Y when X is negative",
    )
    cal.add_argument("--ransac", metavar="M", help="with --points: fit with RANSAC, leaving out points off by over M m")
    cal.add_argument(
        "--max-error",
        default="0.005",
        metavar="M",
        help="largest reprojection error (m on the table) accepted (default: 0.005)",
    )
    cal.add_argument("--out", default="calibration.json", metavar="FILE", help="output (default: calibration.json)")
    cal.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    cal.set_defaults(func=cmd_calibrate)

    rep = sub.add_parser(
        "report",
        help="write a self-contained HTML page of a run (or a sweep and its trials)",
        description=cmd_report.__doc__,
        epilog="The page needs no other file: images are data URIs (JPEG for rendered frames, else PNG), the tree "
        "inline SVG, the video embedded as WebM when small enough (else trial.mp4 is linked by its relative path). "
        "Exit 2, nothing written, for a path that is no run or sweep directory or an unreadable result.json / "
        "summary.json.",
    )
    rep.add_argument("dir", metavar="DIR", help="a run directory (autobag-bt run) or a sweep directory (evaluate)")
    rep.add_argument(
        "--out",
        metavar="FILE",
        default=None,
        help="the page (default: DIR/report.html); a sweep's trial pages go to each run directory's report.html",
    )
    rep.add_argument(
        "--video-limit",
        type=_non_negative_int,
        default=16,
        metavar="MIB",
        help="largest video (MiB, as WebM) embedded in a page; a larger one is linked (default: 16; 0: always link)",
    )
    rep.add_argument(
        "--max-page-mib",
        type=_mebibytes,
        default=20.0,
        metavar="MIB",
        help="size cap of a trial page (MiB, > 0): a page over it links its video, then embeds its step images at "
        "half size, and says so (default: 20)",
    )
    rep.set_defaults(func=cmd_report)
    _plugin_commands(sub, command)
    return p


COMMANDS_GROUP = "autobag_bt.commands"
"""Entry-point group of commands a backend package adds (``autobag-bt virtual-yumi``).

An entry point names a module with ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int`` (an exit code); ``run`` raises ``ValueError`` for bad input, which
is printed as one line with exit 2."""


def _plugin_commands(sub: Any, command: str | None) -> None:
    for name, ep in sorted(plugins.registered(COMMANDS_GROUP).items()):
        if command is not None and command != name:  # not the one asked for: its name is enough
            sub.add_parser(name, help=f"a command of {ep.value}")
            continue
        try:
            module = ep.load()
        except ImportError as e:  # the package is installed without its extra: say so when it is asked for
            c = sub.add_parser(name, help=f"(unavailable: {e})")
            c.set_defaults(func=functools.partial(_unavailable, name, str(e)))
            continue
        c = sub.add_parser(
            name, help=module.HELP, description=module.__doc__.split("\n\n")[0] if module.__doc__ else None
        )
        module.add_arguments(c)
        c.set_defaults(func=functools.partial(_plugin_run, module))


def _unavailable(name: str, why: str, args: argparse.Namespace) -> int:
    raise BadInputError(f"command {name} cannot load: {why}; install the extra that provides it")


def _plugin_run(module: Any, args: argparse.Namespace) -> int:
    try:
        return int(module.run(args))
    except ValueError as e:
        raise BadInputError(str(e)) from e


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``autobag-bt``."""
    words = sys.argv[1:] if argv is None else argv
    args = build_parser(words[0] if words and not words[0].startswith("-") else None).parse_args(argv)
    try:
        return int(args.func(args))
    except BadInputError as e:
        print(f"autobag-bt {args.command}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
