"""``autobag-bt``: validate, draw, run and list behaviour trees.

Exit codes: 0 ok (for ``run``: the tree ended in SUCCESS; for ``evaluate``: every trial
was judged), 1 run failure (the tree ended in FAILURE, was interrupted, timed out or the
backend failed; a sweep with a trial not judged or stopped by Ctrl-C), 2 bad input (a
tree file error, an unknown backend or perception model, a bad option), 3 no trial ran
(``run``: the reset failed or something crashed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import py_trees

from autobag_bt import __version__
from autobag_bt.tree.catalogue import catalogue_markdown, catalogue_text, parameters_markdown
from autobag_bt.tree.display import dot_graph
from autobag_bt.tree.loader import TreeFileError, load_tree, validate_file
from autobag_bt.tree.loader.source import resolve_plain_scalar
from autobag_bt.trial.compose import TrialConfig, TrialSetupError, run_trial
from autobag_bt.trial.result import RunStatus
from autobag_bt.trial.sweep import evaluate

EXIT_OK, EXIT_RUN_FAILURE, EXIT_BAD_INPUT, EXIT_TRIAL_ERROR = 0, 1, 2, 3


class BadInputError(Exception):
    """Input the user can fix; printed without a traceback, exit 2."""


def _load(path: str, overrides: dict[str, Any] | None = None) -> py_trees.behaviour.Behaviour:

    try:
        return load_tree(path, parameters=overrides or None)
    except TreeFileError as e:
        raise BadInputError(str(e)) from e
    except OSError as e:
        raise BadInputError(f"{path}: {e.strerror or e}") from e


def _parse_sets(items: list[str]) -> dict[str, Any]:
    """Parse NAME=VALUE pairs; values are read as YAML 1.2 scalars, as in tree files."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BadInputError(f"--set expects NAME=VALUE, got '{item}'")
        out[key] = resolve_plain_scalar(value)
    return out


def cmd_validate(args: argparse.Namespace) -> int:
    """Validate tree files; print every error with file:line."""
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
    """Write the tree as Graphviz DOT (stdout), or PNG/SVG/DOT by the output's suffix."""
    graph = dot_graph(_load(args.file))
    if args.output is None:
        sys.stdout.write(graph.to_string())
        return EXIT_OK
    out = Path(args.output)
    fmt = out.suffix.lstrip(".").lower() or "dot"
    if fmt not in ("dot", "gv", "png", "svg", "pdf"):
        raise BadInputError(f"-o {out}: unknown format '{fmt}' (use .dot, .png, .svg or .pdf)")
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
    options: dict[str, Any] = dict(_parse_sets(args.option))
    if args.bag is not None:
        options["bag"] = args.bag
    if getattr(args, "tier", None) is not None:
        options["tier"] = args.tier
    return options


def cmd_run(args: argparse.Namespace) -> int:
    """Run a tree on a backend and write the run directory."""
    cfg = TrialConfig(
        tree=args.file,
        backend=args.backend,
        perception=args.perception,
        seed=args.seed,
        out=Path(args.out) if args.out else None,
        time_limit=args.time_limit,
        parameters=_parse_sets(args.set),
        backend_options=_backend_options(args),
    )
    try:
        result, out = run_trial(cfg)
    except TrialSetupError as e:
        raise BadInputError(str(e)) from e
    print(f"run directory: {out}  (result.json, log.jsonl, steps/, trial.mp4)")
    if result.status is RunStatus.ERROR:  # no trial ran to its end (the reset failed, a crash)
        print(f"autobag-bt run: the trial could not run: {result.message}", file=sys.stderr)
        return EXIT_TRIAL_ERROR
    return EXIT_OK if result.status is RunStatus.SUCCESS else EXIT_RUN_FAILURE


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run seeded trials per tier in parallel and summarise them in the paper's terms."""
    base = TrialConfig(
        tree=args.file,
        backend=args.backend,
        perception=args.perception,
        time_limit=args.time_limit,
        parameters=_parse_sets(args.set),
        backend_options=_backend_options(args),
    )
    try:
        summary = evaluate(
            base,
            tiers=args.tiers,
            seeds=range(args.first_seed, args.first_seed + args.seeds),
            jobs=args.jobs,
            out=Path(args.out),
        )
    except TrialSetupError as e:
        raise BadInputError(str(e)) from e
    print(summary.markdown())
    print(f"summary: {Path(args.out) / 'summary.md'}")
    if summary.interrupted:
        print(
            f"autobag-bt evaluate: interrupted after {len(summary.trials)} of {summary.expected} trials",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILURE
    return EXIT_OK if summary.errors == 0 else EXIT_RUN_FAILURE


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used to document the CLI)."""
    p = argparse.ArgumentParser(
        prog="autobag-bt",
        description="AutoBag (Chen et al., ICRA 2023) as a py_trees behaviour tree.",
        epilog="Exit codes: 0 ok, 1 run failure, 2 bad input, 3 no trial ran (run).",
    )
    p.add_argument("--version", action="version", version=f"autobag-bt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    v = sub.add_parser(
        "validate", help="check tree files; print every error as file:line", description=cmd_validate.__doc__
    )
    v.add_argument("files", nargs="+", metavar="FILE")
    v.set_defaults(func=cmd_validate)

    d = sub.add_parser("dot", help="draw a tree (Graphviz DOT, PNG or SVG)", description=cmd_dot.__doc__)
    d.add_argument("file", metavar="FILE")
    d.add_argument("-o", "--output", help="out.dot | out.png | out.svg (default: DOT on stdout)")
    d.set_defaults(func=cmd_dot)

    n = sub.add_parser("nodes", help="list node types and their parameters", description=cmd_nodes.__doc__)
    n.add_argument("--markdown", action="store_true", help="print the catalogue as Markdown (docs/nodes.md)")
    n.add_argument("--parameters", action="store_true", help="print the paper parameters as Markdown")
    n.set_defaults(func=cmd_nodes)

    r = sub.add_parser("run", help="run a tree on a backend", description=cmd_run.__doc__)
    r.add_argument("file", metavar="FILE")
    r.add_argument("--backend", default="mujoco", help="registered backend name (default: mujoco)")
    r.add_argument("--seed", type=int, default=None, help="seed of the scene and of sampled grasp points")
    r.add_argument("--out", metavar="RUN_DIR", help="run directory (default: runs/<date-time>)")
    r.add_argument("--perception", default=None, help="segmentation model name, e.g. 'oracle' (simulation only)")
    r.add_argument("--bag", default=None, help="bag name for the simulator (train1..train4, test)")
    r.add_argument("--tier", type=int, choices=(1, 2, 3), default=None, help="initial-state tier (simulator)")
    r.add_argument("--time-limit", type=float, default=None, metavar="S", help="wall-time limit in seconds")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a tree parameter")
    r.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="backend constructor option")
    r.set_defaults(func=cmd_run)

    e = sub.add_parser(
        "evaluate", help="seeded trials per tier, summarised as the paper's table", description=cmd_evaluate.__doc__
    )
    e.add_argument("file", metavar="FILE")
    e.add_argument("--backend", default="mujoco", help="registered backend name (default: mujoco)")
    e.add_argument("--perception", default=None, help="segmentation model name, e.g. 'oracle'")
    e.add_argument("--bag", default=None, help="bag name (train1..train4, test)")
    e.add_argument("--tiers", type=int, nargs="+", default=[1, 2, 3], choices=(1, 2, 3), help="tiers (default: 1 2 3)")
    e.add_argument("--seeds", type=int, default=10, help="trials per tier (default: 10)")
    e.add_argument("--first-seed", type=int, default=0, help="first seed (default: 0)")
    e.add_argument("--jobs", type=int, default=2, help="trials run at once, one process each (default: 2)")
    e.add_argument("--time-limit", type=float, default=None, metavar="S", help="wall-time limit per trial (s)")
    e.add_argument("--out", default="runs/evaluate", metavar="DIR", help="one run directory per trial + summary")
    e.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a tree parameter")
    e.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="backend constructor option")
    e.set_defaults(func=cmd_evaluate)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``autobag-bt``."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except BadInputError as e:
        print(f"autobag-bt {args.command}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
