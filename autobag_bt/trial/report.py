"""Self-contained HTML reports of a run directory or a sweep directory (``autobag-bt report``).

A **trial page** (``RUN_DIR/report.html``) is one HTML file that needs nothing else to be
viewed: every image is a data URI (JPEG at :data:`JPEG_QUALITY` for a rendered, photo-like
frame, where that is much smaller than its PNG; PNG, lossless, otherwise), every tree
drawing inline SVG, the CSS inline, and no script or network fetch is used. A page over
``max_page`` bytes (``--max-page-mib``, default 20 MiB) links its video instead of
embedding it, then embeds its step images at half their size, and says so at its top.
From the run log it shows, for the initial frame and for each action, in order:

* the step image (the frame beside its segmentation overlay) with the convex hull the
  tree's opening checks measure (the rim's; the whole bag's for a tree whose checks have
  ``source: bag``, AB-P) and its PCA ellipse (axes included) drawn on the frame, both
  computed from the step's class map (``steps/*_labels.png``) by
  :func:`~autobag_bt.perception.metrics.compute_metrics`;
* S, A_CH and E_CH (as logged: what the tree saw) as bars marked with their thresholds,
  and each flowchart test on them with a pass/fail mark; A_CH and E_CH are of the hull
  each test's nodes measure, named beside each (the log's ``bag_hull`` metrics for the
  bag's; for a log written before those were logged, recomputed from the class map and S);
* the action: its primitive's parameters, its outcome (status, message, data, holding),
  and what the log could not write (``metrics_error``, ``image_error``, ``motion_error``);
* the tree, drawn from the recorded ``tree.dot``, coloured by the node statuses of the
  first tick logged after the action ended (the tick that saw its outcome; the last one
  before it if none followed). Nodes that tick did not visit are drawn dashed and grey.

The thresholds are those the trial decided on: its BagAreaBelow, UpwardOpening and
OpeningReady nodes' inputs, which ``result.json`` records (``thresholds``) when the trial
starts. For a ``result.json`` written before they were recorded, the tree file it names is
found (relative to the run directory or a directory above it, not the current directory:
:func:`find_tree`) and loaded (with the sweep's ``--set`` overrides when reporting a sweep,
or ``result.json``'s ``parameters`` if it has them); where that file cannot be found or
loaded the paper's (:data:`~autobag_bt.params.PAPER`) are used. The page says which.

The video: ``trial.mp4`` is written as MPEG-4 Part 2, which browsers do not play, so it
is transcoded to WebM (VP8) and embedded as a ``data:video/webm`` URI when that is at
most ``video_limit`` bytes; otherwise (too large, or no WebM encoder) the page links
``trial.mp4`` by its path relative to the page, and says why.

A **sweep page** (``SWEEP_DIR/report.html``) shows the sweep's set-up and tables from
``summary.json`` (and ``summary.md`` as written) and a table of every trial found under
``<method>/<bag>/tier<T>/seed<NNN>/`` (or the earlier ``tier<T>/seed<NNN>/``) linking its
trial page, which is written too (progress on stderr).
A trial directory that cannot be reported is listed with the reason, without a link.

Bad input (not a run or a sweep directory, an unreadable ``result.json`` or
``summary.json``, an output that cannot be written) raises :class:`ReportError` before
anything is written.
"""

from __future__ import annotations

import base64
import contextlib
import html
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from autobag_bt import __version__
from autobag_bt.perception.metrics import BagMetrics, compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import BagCalibration
from autobag_bt.trial import thresholds
from autobag_bt.trial.rundir import OutputDirError, check_output_file
from autobag_bt.trial.runlog import VIDEO_FPS, write_atomic
from autobag_bt.trial.tables import trial_dirs

REPORT_NAME = "report.html"
"""The page's default file name, in the reported directory."""
VIDEO_LIMIT = 16 * 1024 * 1024
"""Largest WebM (bytes) embedded as a data URI; a larger video is linked."""
MAX_PAGE = 20 * 1024 * 1024
"""Largest trial page (bytes) written as it is; a larger one links its video, then halves its frames."""
JPEG_QUALITY = 85
"""JPEG quality of a step image embedded as JPEG (chroma not subsampled, so the drawn lines keep their colour)."""
JPEG_SHARE = 0.75
"""A step image is embedded as JPEG where that takes at most this share of its PNG's bytes (a rendered,
photo-like frame); otherwise (a flat synthetic frame, which PNG packs well) as PNG, lossless."""

STATUS_COLOURS = {
    "SUCCESS": "#7ccf7c",
    "FAILURE": "#f08a8a",
    "RUNNING": "#8fb8ff",
    "INVALID": "#d9d9d9",
}
"""Fill of a tree node by the status it had at the tick drawn."""
UNVISITED = {"fillcolor": '"#ffffff"', "color": '"#b0b0b0"', "fontcolor": '"#909090"', "style": '"filled,dashed"'}
"""How a node the tick did not visit is drawn."""
HULL_BGR = (255, 255, 0)
"""Colour (BGR: cyan) of the rim hull drawn on the frame."""
ELLIPSE_BGR = (0, 215, 255)
"""Colour (BGR: amber) of the PCA ellipse and its axes."""


class ReportError(ValueError):
    """Input a report cannot be made from (one line naming the path); nothing was written."""


# ----------------------------------------------------------------------------- reading


def _read_json_object(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise ReportError(f"{path}: cannot be read: {e.strerror or e}") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ReportError(f"{path}: not valid JSON: {e}") from e
    if not isinstance(data, dict):
        raise ReportError(f"{path}: not a JSON object")
    return data


def read_events(log: Path) -> list[dict[str, Any]]:
    """The events of a ``log.jsonl`` in order; a line cut short (a crash) is skipped; no file: ``[]``."""
    if not log.is_file():
        return []
    out = []
    for line in log.read_text(errors="replace").splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(e, dict):
            out.append(e)
    return out


def is_run_dir(path: Path) -> bool:
    """Whether ``path`` is a run directory (it holds ``result.json``)."""
    return (path / "result.json").is_file()


def is_sweep_dir(path: Path) -> bool:
    """Whether ``path`` is a sweep directory (it holds ``summary.json``)."""
    return (path / "summary.json").is_file()


def _number(v: Any) -> float | None:
    """A logged metric as a float (``"inf"`` is how the log writes infinity); ``None`` if it is none."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


# ----------------------------------------------------------------------------- thresholds


@dataclass
class Thresholds:
    """The decision thresholds a page marks, the hull each opening threshold is of, and where they came from.

    Attributes:
        values: S1, A1, E1, A2, E2.
        source: Where they came from, in words.
        notes: What else the page says of them.
        hulls: The hull ``"rim"`` or ``"bag"`` whose A_CH and E_CH the tree's opening
            checks test against A1, E1 (UpwardOpening) and A2, E2 (OpeningReady): their
            ``source``.
    """

    values: dict[str, float]
    source: str
    notes: list[str] = field(default_factory=list)
    hulls: dict[str, str] = field(default_factory=thresholds.rim_hulls)


CHECKOUT = Path(__file__).resolve().parents[2]
"""The directory this ``autobag_bt`` package lies in: a checkout's root, where its ``trees/`` are."""


def find_tree(tree: str, run: Path | None = None) -> tuple[Path | None, str]:
    """The tree file a ``result.json`` names, found wherever the report is made; and where it was found.

    A trial records its tree as it was given (``trees/autobag.yaml``), relative to the
    directory ``run`` or ``evaluate`` ran in. An absolute path is taken as it is; a
    relative one is looked for under the run directory and each directory above it (the
    trial ran in one of them, and wrote its run directory below it), then under the
    current directory, then in this checkout of autobag-bt.

    Returns:
        The file (None if not found) and, in words, where it was found or why not.
    """
    path = Path(tree)
    if path.is_absolute():
        return (path, "") if path.is_file() else (None, f"the tree file {tree} is not found")
    bases: list[tuple[Path, str]] = []
    if run is not None:
        here = run.resolve()
        bases += [(d, f"found under {d}, above the run directory") for d in (here, *here.parents)]
    bases += [(Path.cwd(), "found under the current directory"), (CHECKOUT, f"found in the checkout {CHECKOUT}")]
    for base, where in bases:
        if (base / path).is_file():
            return base / path, where
    return None, f"the tree file {tree} is not found (under the run directory or above it, here, or in {CHECKOUT})"


def _sets_text(sets: Mapping[str, Any]) -> str:
    return f" with {', '.join(f'{k}={v}' for k, v in sets.items())}" if sets else ""


def tree_thresholds(
    result: Mapping[str, Any], overrides: Mapping[str, Any] | None = None, run: Path | None = None
) -> Thresholds:
    """The thresholds of the trial's tree: as ``result.json`` recorded them, else its tree file's, else the paper's.

    A trial records its tree's thresholds when it starts
    (:func:`~autobag_bt.trial.thresholds.run_record`, ``--set`` overrides applied); those
    are used as recorded. A ``result.json`` written before trials recorded them names only
    its tree file: that is found (:func:`find_tree`, which does not depend on the current
    directory), loaded with the overrides, and its condition nodes asked for their inputs;
    the page then says that the file is read as it is now.

    Args:
        result: The trial's ``result.json`` (``thresholds``, ``tree``, and ``parameters`` if recorded).
        overrides: Tree parameter overrides the trial ran with (a sweep's ``--set``), for a
            ``result.json`` that records no thresholds.
        run: The run directory (where a relative tree path is first looked for).
    """
    values = thresholds.paper_values()
    sets = dict(result.get("parameters") or {}) if isinstance(result.get("parameters"), dict) else {}
    tree = result.get("tree")
    recorded = result.get("thresholds")
    if isinstance(recorded, dict) and isinstance(recorded.get("values"), dict):
        notes = [str(n) for n in recorded.get("notes") or [] if n]
        absent = []
        for name in thresholds.THRESHOLD_NAMES:
            v = _number(recorded["values"].get(name))
            if v is None:
                absent.append(name)
            else:
                values[name] = v
        if absent:
            notes.append(f"{', '.join(absent)}: not in result.json's thresholds; the paper's value is shown")
        hulls = thresholds.rim_hulls()
        recorded_hulls = recorded.get("hulls") if isinstance(recorded.get("hulls"), dict) else {}
        hulls.update({k: str(v) for k, v in recorded_hulls.items() if k in hulls and v in ("rim", "bag")})
        if not recorded_hulls:
            notes.append("result.json records no hull of the opening checks: the rim's is assumed")
        return Thresholds(
            values,
            f"result.json: the tree's condition nodes as the trial ran ({tree}{_sets_text(sets)})",
            notes,
            hulls,
        )
    sets.update(overrides or {})
    path, where = find_tree(str(tree), run) if tree else (None, "result.json names no tree")
    if path is None:
        return Thresholds(values, f"the paper's (autobag_bt.params.PAPER): {where}")
    from autobag_bt.tree.loader import load_tree

    try:
        root = load_tree(str(path), parameters=sets or None)
    except Exception as e:  # a tree file changed since the run: the paper's values, said so
        return Thresholds(values, f"the paper's (autobag_bt.params.PAPER): {path} does not load: {e}")
    values, hulls, notes = thresholds.of_tree(root)
    named = f"{tree}, {where}: {path}" if where else str(tree)
    return Thresholds(
        values,
        f"the tree's condition nodes ({named}{_sets_text(sets)}), read from the file as it is now: result.json "
        "records no thresholds",
        notes,
        hulls,
    )


# ----------------------------------------------------------------------------- images


def _data_uri(mime: str, data: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


_JPEG_PARAMS = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
if hasattr(cv2, "IMWRITE_JPEG_SAMPLING_FACTOR"):  # OpenCV >= 4.5.5: 4:4:4, thin coloured lines stay sharp
    _JPEG_PARAMS += [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]


def image_uri(bgr: np.ndarray) -> str:
    """An image as a data URI: JPEG where that is at most :data:`JPEG_SHARE` of the PNG's bytes, else PNG."""
    ok, png = cv2.imencode(".png", bgr)
    if not ok:
        raise ValueError("PNG encoding failed")
    ok, jpg = cv2.imencode(".jpg", bgr, _JPEG_PARAMS)
    if ok and len(jpg) <= JPEG_SHARE * len(png):
        return _data_uri("image/jpeg", jpg.tobytes())
    return _data_uri("image/png", png.tobytes())


def _geometry(labels: np.ndarray, hull: str = "rim") -> BagMetrics:
    """The opening geometry of a class map (the hull and the ellipse do not depend on the calibration)."""
    n = float(labels.size)
    return compute_metrics(Segmentation(labels, 0), BagCalibration(n, n), hull="bag" if hull == "bag" else "rim")


def bag_hull_from_labels(metrics: Mapping[str, Any], labels: np.ndarray | None) -> dict[str, Any] | None:
    """A frame's bag-hull A_CH, E_CH, valid and reason, recomputed from its class map and its logged S.

    For a run log written before the bag hull's metrics were logged (``bag_hull``): S is
    the bag's pixels over the flat bag's area, so the class map and S give that area, the
    bag hull's normaliser; the plausibility limits are the paper's. None without a class
    map or with no bag (S 0).
    """
    s = _number(metrics.get("S"))
    if labels is None or not s or not math.isfinite(s):
        return None
    bag_px = float(np.count_nonzero(labels))
    if not bag_px:
        return None
    flat = bag_px / s
    m = compute_metrics(Segmentation(labels, 0), BagCalibration(flat, flat), hull="bag")
    return {"A_CH": m.hull_area_ratio, "E_CH": m.elongation, "valid": m.valid, "reason": m.reason}


def annotate_step(image: np.ndarray, labels: np.ndarray | None, hull: str = "rim") -> tuple[np.ndarray, str]:
    """The step image with a convex hull and its PCA ellipse drawn on its frame (left) half.

    The step image is a caption bar over ``[frame | overlay]``, each the class map's size
    times an integer scale (:meth:`~autobag_bt.trial.runlog.RunLog.step_image`).

    Args:
        image: The step image (BGR).
        labels: Its class map; ``None``: nothing is drawn.
        hull: Whose hull: ``"rim"`` (the paper's) or ``"bag"`` (the whole bag's, AB-P's).

    Returns:
        The image (a copy, drawn on) and a note on what was drawn.
    """
    out = image.copy()
    if labels is None:
        return out, "no class map (steps/*_labels.png): hull and ellipse not drawn"
    h, w = labels.shape[:2]
    scale = out.shape[1] // (2 * w) if w else 0
    bar = out.shape[0] - h * scale
    if scale < 1 or bar < 0 or out.shape[1] != 2 * w * scale:
        return out, f"the class map ({w}x{h}) does not fit the step image: hull and ellipse not drawn"
    m = _geometry(labels, hull)
    shift = 4
    one = 1 << shift

    def px(p: Any) -> tuple[int, int]:  # a pixel's centre (u, v) to the scaled frame, sub-pixel
        return (round((float(p[0]) + 0.5) * scale * one), round((float(p[1]) + 0.5) * scale * one + bar * one))

    thick = max(1, scale)
    if m.rim_hull is None:
        return out, f"no {hull} pixels: no {hull} hull"
    pts = np.array([px(p) for p in m.rim_hull], np.int32).reshape(-1, 1, 2)
    cv2.polylines(out, [pts], True, HULL_BGR, thick + 1, cv2.LINE_AA, shift)
    if m.opening_centre is None or m.major_axis is None or m.minor_axis is None:
        return out, f"{hull} hull drawn ({len(m.rim_hull)} points, no area): no ellipse"
    c = px(m.opening_centre)
    a, b = m.major_axis_length / 2 * scale, m.minor_axis_length / 2 * scale
    angle = math.degrees(math.atan2(m.major_axis[1], m.major_axis[0]))
    cv2.ellipse(out, c, (round(a * one), round(b * one)), angle, 0, 360, ELLIPSE_BGR, thick, cv2.LINE_AA, shift)
    for axis, length in ((m.major_axis, a), (m.minor_axis, b)):
        d = (round(axis[0] * length * one), round(axis[1] * length * one))
        cv2.line(out, (c[0] - d[0], c[1] - d[1]), (c[0] + d[0], c[1] + d[1]), ELLIPSE_BGR, 1, cv2.LINE_AA, shift)
    return out, (
        f"{hull} hull ({len(m.rim_hull)} points, {m.hull_area_px:.0f} px²) and its PCA ellipse "
        f"({m.major_axis_length:.1f} x {m.minor_axis_length:.1f} px, E_CH {m.elongation:.2f}) drawn on the frame"
    )


def _step_figure(run: Path, rel: str | None, hull: str = "rim", shrink: int = 1) -> tuple[str, str, np.ndarray | None]:
    """``<img>`` HTML of a step image with ``hull`` drawn, its note and its class map; ``("", why, None)`` without.

    ``shrink`` > 1 embeds the image at 1/``shrink`` of its size, shown at its full size.
    """
    if not rel:
        return "", "no step image", None
    path = run / rel
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        return "", f"{rel}: missing or not an image", None
    labels_path = path.with_name(path.stem + "_labels.png")
    labels = cv2.imread(str(labels_path), cv2.IMREAD_UNCHANGED) if labels_path.is_file() else None
    if labels is not None and labels.ndim != 2:
        labels = None
    annotated, note = annotate_step(image, labels, hull)
    alt = html.escape(f"{rel}: frame with {hull} hull and PCA ellipse | segmentation overlay")
    h, w = annotated.shape[:2]
    if shrink > 1:
        annotated = cv2.resize(annotated, (max(1, w // shrink), max(1, h // shrink)), interpolation=cv2.INTER_AREA)
    size = f' width="{w}" height="{h}"'
    return f'<img class="step" src="{image_uri(annotated)}"{size} alt="{alt}" title="{html.escape(rel)}">', note, labels


# ----------------------------------------------------------------------------- the tree


_DOT_NODE = re.compile(r'^(?P<name>"(?:[^"\\]|\\.)*"|[A-Za-z_][\w]*) \[(?P<attrs>.*)\];$')
"""A node statement of the DOT that :func:`~autobag_bt.tree.display.dot_graph` writes, one a line."""


class TreeDrawer:
    """Draws the recorded ``tree.dot`` as SVG, coloured by one tick's node statuses.

    The DOT is not parsed: each node statement (one a line, as pydot writes them) gets
    the status attributes appended to its list, where Graphviz lets the last value of an
    attribute win. So the drawing is the recorded one, recoloured.

    Args:
        dot_text: The DOT the run wrote (``tree.dot``).

    Raises:
        ValueError: If the DOT holds no node.
    """

    def __init__(self, dot_text: str) -> None:
        self.lines = dot_text.splitlines()
        self.nodes: dict[int, str] = {}
        for i, line in enumerate(self.lines):
            m = _DOT_NODE.match(line.strip())
            if m and m["name"] not in ("node", "edge", "graph"):
                name = m["name"]
                self.nodes[i] = re.sub(r"\\(.)", r"\1", name[1:-1]) if name.startswith('"') else name
        if not self.nodes:
            raise ValueError("tree.dot holds no node statement")
        self.dot = shutil.which("dot")
        self._cache: dict[tuple[tuple[str, str], ...], str] = {}

    def svg(self, visited: Mapping[str, str], prefix: str) -> str:
        """Inline SVG of the tree, each node filled by its status in ``visited`` (name -> status).

        Each node's ``<g>`` gets the class ``status_<status>`` (``status_unvisited`` for a
        node the tick did not visit); element ids are prefixed with ``prefix``, so several
        drawings can share a page.

        Raises:
            RuntimeError: If Graphviz's ``dot`` is missing or fails.
        """
        key = tuple(sorted(visited.items()))
        if key not in self._cache:
            self._cache[key] = self._render(visited)
        return re.sub(r'\bid="', f'id="{prefix}', self._cache[key])

    def _render(self, visited: Mapping[str, str]) -> str:
        if self.dot is None:
            raise RuntimeError("Graphviz's 'dot' is not installed (apt-get install graphviz): the tree is not drawn")
        lines = list(self.lines)
        for i, name in self.nodes.items():
            status = visited.get(name, visited.get(name.rstrip("*")))
            if status is None:
                attrs = {**UNVISITED, "class": '"status_unvisited"', "tooltip": f'"{_dot_escape(name)}: not visited"'}
            else:
                attrs = {
                    "style": "filled",
                    "fillcolor": f'"{STATUS_COLOURS.get(status, "#ffffff")}"',
                    "class": f'"status_{status.lower()}"',
                    "tooltip": f'"{_dot_escape(name)}: {status}"',
                }
            line = lines[i].rstrip()
            lines[i] = line[: -len("];")] + "".join(f", {k}={v}" for k, v in attrs.items()) + "];"
        proc = subprocess.run(
            [self.dot, "-Tsvg"], input="\n".join(lines), capture_output=True, text=True, timeout=60, check=False
        )
        if proc.returncode != 0 or "<svg" not in proc.stdout:
            raise RuntimeError(f"Graphviz's 'dot -Tsvg' failed: {proc.stderr.strip()[:200]}")
        svg = proc.stdout[proc.stdout.index("<svg") :]
        return svg.replace("<svg ", '<svg class="tree" role="img" ', 1)


def _dot_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


# ----------------------------------------------------------------------------- video


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence the C-level stderr (FFmpeg's codec-tag notes) for a moment."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (captured): nothing to silence
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def transcode_webm(mp4: Path) -> bytes | None:
    """``mp4`` as WebM (VP8), which browsers play; ``None`` if it cannot be read or encoded."""
    cap = cv2.VideoCapture(str(mp4))
    try:
        if not cap.isOpened():
            return None
        fps = cap.get(cv2.CAP_PROP_FPS) or VIDEO_FPS
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "trial.webm"
            writer = None
            frames = 0
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                if writer is None:
                    h, w = frame.shape[:2]
                    with _quiet_stderr():
                        writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"VP80"), fps, (w, h))
                    if not writer.isOpened():
                        return None
                writer.write(frame)
                frames += 1
            if writer is None:
                return None
            writer.release()
            return out.read_bytes() if frames and out.is_file() and out.stat().st_size else None
    finally:
        cap.release()


def video_html(run: Path, page_dir: Path, limit: int, link: str | None = None) -> tuple[str, str]:
    """The trial video's HTML and how it was put in (``"embedded"``, ``"linked"`` or ``"none"``).

    ``link``: link the video whatever its size, for this reason.
    """
    mp4 = run / "trial.mp4"
    if not mp4.is_file():
        return '<p class="note">No video: the run wrote no trial.mp4.</p>', "none"
    size = mp4.stat().st_size
    webm = transcode_webm(mp4) if size <= 4 * limit and link is None else None
    if webm is not None and len(webm) <= limit:
        return (
            f'<video id="trial-video" controls muted preload="metadata" src="{_data_uri("video/webm", webm)}"></video>'
            f'<p class="note">trial.mp4 ({_mib(size)}), transcoded to WebM/VP8 ({_mib(len(webm))}) and embedded.</p>',
            "embedded",
        )
    if link is not None:
        why = link
    elif webm is None:
        why = "over 4x the embedding limit, not transcoded" if size > 4 * limit else "could not be transcoded to WebM"
    else:
        why = f"its WebM ({_mib(len(webm))}) is over the {_mib(limit)} embedding limit"
    rel = html.escape(Path(os.path.relpath(mp4, page_dir)).as_posix())
    return (
        f'<video id="trial-video" controls preload="none" src="{rel}"></video>'
        f'<p class="note">Linked, not embedded: <a href="{rel}">{rel}</a> ({_mib(size)}; {why}). It is MPEG-4 '
        "Part 2, which browsers may not play: open it in a video player. The link works while the page stays "
        "beside the run directory.</p>",
        "linked",
    )


def _mib(n: int) -> str:
    return f"{n / 1024 / 1024:.1f} MiB" if n >= 1024 * 1024 else f"{n / 1024:.0f} KiB"


# ----------------------------------------------------------------------------- HTML pieces

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:1.5em auto;max-width:1400px;
padding:0 1em;color:#222;background:#fafafa}
h1{font-size:1.5em;margin-bottom:.2em} h2{font-size:1.2em;margin:0 0 .4em} h3{font-size:1em;margin:.8em 0 .3em}
table{border-collapse:collapse;font-size:.9em;margin:.3em 0} td,th{border:1px solid #ccc;padding:2px 6px;
text-align:left;vertical-align:top} th{background:#eee}
section.step{background:#fff;border:1px solid #ddd;border-radius:6px;padding:1em;margin:1.2em 0}
.cols{display:flex;flex-wrap:wrap;gap:1.2em} .cols>div{flex:1 1 420px;min-width:0} .cols>div.treecol{flex:2 1 560px}
img.step{max-width:100%;height:auto;image-rendering:pixelated;border:1px solid #ccc}
svg.tree{max-width:100%;height:auto;background:#fff}
video{max-width:100%;border:1px solid #ccc}
.pass{color:#13751a;font-weight:bold;white-space:nowrap} .na{color:#888}
.fail{color:#b3261e;font-weight:bold;white-space:nowrap}
.note{color:#555;font-size:.85em} pre{background:#f3f3f3;padding:.5em;overflow:auto;font-size:.85em}
.badge{display:inline-block;padding:1px 8px;border-radius:9px;color:#fff;font-size:.85em}
.st-done,.st-success{background:#2e7d32} .st-failed,.st-failure,.st-error{background:#c62828}
.st-running,.st-none{background:#607d8b} .badge.other{background:#8d6e63}
.legend span{display:inline-block;padding:0 6px;margin-right:4px;border:1px solid #999}
nav a{margin-right:1em}
"""


def _esc(v: Any) -> str:
    return html.escape(str(v))


def _value(v: Any) -> str:
    """A JSON value as table-cell HTML (objects and lists as compact JSON)."""
    if isinstance(v, (dict, list)):
        return f"<code>{_esc(json.dumps(v, default=str))}</code>"
    if isinstance(v, float):
        return _esc(f"{v:.6g}")
    return _esc(v)


def _kv_table(data: Mapping[str, Any], cls: str = "") -> str:
    rows = "".join(f"<tr><th>{_esc(k)}</th><td>{_value(v)}</td></tr>" for k, v in data.items())
    return f'<table class="{cls}">{rows}</table>' if rows else '<p class="na">none</p>'


def _badge(status: Any) -> str:
    s = str(status)
    known = {"done", "success", "failed", "failure", "error", "running", "none"}
    return f'<span class="badge {"st-" + s if s in known else "other"}">{_esc(s)}</span>'


def _mark(ok: bool | None) -> str:
    if ok is None:
        return '<span class="na">n/a</span>'
    return '<span class="pass">✓ pass</span>' if ok else '<span class="fail">✗ fail</span>'


def _fmt(v: float | None) -> str:
    if v is None:
        return "n/a"
    return "∞" if math.isinf(v) else f"{v:.3f}"


def _bar(label: str, value: float | None, lo: float, hi: float, marks: list[tuple[str, float]]) -> str:
    """An inline-SVG bar of ``value`` on ``[lo, hi]``, with a tick at each threshold."""
    width, x0, x1 = 380, 72, 320

    def x(v: float) -> float:
        return x0 + (min(max(v, lo), hi) - lo) / (hi - lo) * (x1 - x0)

    marks = [
        (name, t) for name, t in marks if math.isfinite(t)
    ]  # an ablation's dropped threshold (.inf, 0) has no mark
    if not math.isfinite(hi):
        hi = max([lo + 1.0, *(t for _, t in marks), *([value] if value is not None and math.isfinite(value) else [])])
    parts = [
        f'<svg class="bar" width="{width}" height="34" viewBox="0 0 {width} 34" role="img" '
        f'aria-label="{_esc(label)} {_fmt(value)}">',
        f'<text x="0" y="20" font-size="12">{_esc(label)}</text>',
        f'<rect x="{x0}" y="10" width="{x1 - x0}" height="12" fill="#eee" stroke="#aaa"/>',
    ]
    if value is not None:
        parts.append(f'<rect x="{x0}" y="10" width="{x(value) - x0:.1f}" height="12" fill="#5c7cfa"/>')
    for name, t in marks:
        parts.append(f'<line x1="{x(t):.1f}" x2="{x(t):.1f}" y1="6" y2="26" stroke="#d32f2f" stroke-width="2"/>')
        parts.append(f'<text x="{x(t):.1f}" y="34" font-size="9" text-anchor="middle">{_esc(name)}</text>')
    over = " ▶" if value is not None and value > hi else ""
    parts.append(f'<text x="{x1 + 6}" y="20" font-size="12">{_fmt(value)}{over}</text></svg>')
    return "".join(parts)


HULL_WORDS = {"rim": "the rim's convex hull", "bag": "the whole bag's convex hull (source: bag)"}
"""How a page names the hull an opening check measures."""


def _hull_metrics(metrics: Mapping[str, Any], hull: str) -> tuple[float | None, float | None, Any, str] | None:
    """A_CH, E_CH, valid and reason of ``hull`` in a frame's logged metrics; None if the log has none of that hull."""
    m = metrics if hull == "rim" else metrics.get("bag_hull")
    if not isinstance(m, Mapping):
        return None
    return _number(m.get("A_CH")), _number(m.get("E_CH")), m.get("valid"), str(m.get("reason") or "")


def metrics_html(metrics: Mapping[str, Any] | None, th: Thresholds, bag_note: str = "") -> str:
    """S, A_CH and E_CH as bars with their thresholds, and the flowchart's tests on them with pass/fail marks.

    A_CH and E_CH are those of the hull the tree's opening checks measure
    (:attr:`Thresholds.hulls`): the rim's (``A_CH``, ``E_CH`` of the logged metrics) or
    the whole bag's (their ``bag_hull``), each bar and test naming its hull. A frame whose
    log holds no metrics of that hull gets its tests marked n/a, and says so.

    Args:
        metrics: The frame's logged metrics.
        th: The thresholds.
        bag_note: How the bag hull's metrics were had, where not logged (recomputed).
    """
    if not metrics:
        return '<p class="na">no metrics</p>'
    t = th.values
    s = _number(metrics.get("S"))
    stage = {1: th.hulls.get("A1", "rim"), 2: th.hulls.get("A2", "rim")}
    got = {h: _hull_metrics(metrics, h) for h in dict.fromkeys(stage.values())}
    bars = [_bar("S", s, 0.0, max(1.0, t["S1"] * 1.5), [("S1", t["S1"])])]
    for h, m in got.items():
        a, e = (m[0], m[1]) if m is not None else (None, None)
        n = [k for k, hh in stage.items() if hh == h]
        bars.append(_bar(f"A_CH {h}", a, 0.0, max(1.0, t["A2"] * 1.5), [(f"A{k}", t[f"A{k}"]) for k in n]))
        bars.append(_bar(f"E_CH {h}", e, 1.0, max(6.0, t["E1"] * 1.3), [(f"E{k}", t[f"E{k}"]) for k in reversed(n)]))

    def ge(v: float | None, k: str) -> bool | None:
        return None if v is None else v >= t[k]

    def le(v: float | None, k: str) -> bool | None:
        return None if v is None else v <= t[k]

    tests = [("S ≥ S1 (expanded: Stage 1 shakes while S < S1)", _fmt(s), t["S1"], ge(s, "S1"))]
    for k, what in ((1, "upward opening"), (2, "ready to insert")):
        h = stage[k]
        a, e, valid, _ = got[h] or (None, None, None, "")
        pa, pe = ge(a, f"A{k}"), le(e, f"E{k}")
        tests += [
            (f"A_CH ≥ A{k} ({h} hull)", _fmt(a), t[f"A{k}"], pa),
            (f"E_CH ≤ E{k} ({h} hull)", _fmt(e), t[f"E{k}"], pe),
            (
                f"{what}: valid, A_CH ≥ A{k} and E_CH ≤ E{k} ({h} hull)",
                "",
                None,
                None if pa is None or pe is None else bool(valid) and pa and pe,
            ),
        ]
    rows = "".join(
        f'<tr class="test"><td>{_esc(name)}</td><td>{_esc(v)}</td><td>{"" if lim is None else f"{lim:g}"}</td>'
        f"<td>{_mark(ok)}</td></tr>"
        for name, v, lim, ok in tests
    )
    notes = []
    for h, m in got.items():
        stages = " and ".join(f"Stage {k}'s" for k, hh in stage.items() if hh == h)
        said = f"A_CH and E_CH of {HULL_WORDS.get(h, h)}: what the tree's opening checks of {stages} test"
        if m is None:
            notes.append(f"{said}; this run log holds no {h} hull metrics (and no class map to recompute them from)")
            continue
        if h == "bag" and bag_note:
            said += f" ({bag_note})"
        if not m[2] and m[3]:
            said += f"; not valid: {m[3]}"
        notes.append(said)
    extra = {k: v for k, v in metrics.items() if k not in ("S", "A_CH", "E_CH")}
    return (
        '<div class="bars">' + "<br>".join(bars) + "</div>"
        f'<table class="tests"><tr><th>test</th><th>value</th><th>threshold</th><th>result</th></tr>{rows}</table>'
        + "".join(f'<p class="note">{_esc(n)}.</p>' for n in notes)
        + f"<details><summary>all metrics</summary>{_kv_table(extra)}</details>"
    )


def _tree_html(drawer: TreeDrawer | None, tick: dict[str, Any] | None, prefix: str, why: str) -> str:
    if tick is None:
        return '<p class="na">no tick was logged</p>'
    visited = tick.get("visited") or {}
    head = f'<p class="note">Tree at tick {_esc(tick.get("tick"))} ({why}); tip: {_esc(tick.get("tip"))}.</p>'
    try:
        if drawer is None:
            raise RuntimeError("no tree.dot in the run directory: the tree is not drawn")
        drawing = drawer.svg(visited, prefix)
    except RuntimeError as e:
        drawing = f'<p class="note">{_esc(e)}</p>'
    listing = "".join(f"<tr><td>{_esc(k)}</td><td>{_badge(v.lower())}</td></tr>" for k, v in visited.items())
    return (
        f'<div class="tree" data-tick="{_esc(tick.get("tick"))}">{head}{drawing}'
        f"<details><summary>visited nodes ({len(visited)})</summary><table>{listing}</table></details></div>"
    )


def legend(hull: str = "rim") -> str:
    """The page's key: the tree's colours, and what is drawn on each frame (``hull``'s convex hull)."""
    return (
        '<p class="legend">Tree: '
        + "".join(f'<span style="background:{c}">{s}</span>' for s, c in STATUS_COLOURS.items())
        + '<span style="background:#fff;border-style:dashed;color:#909090">not visited</span>'
        + f' Frame: <span style="color:#0aa;border-color:#0aa">{_esc(HULL_WORDS.get(hull, hull))}</span>'
        + '<span style="color:#c80;border-color:#c80">PCA ellipse and axes</span></p>'
    )


def _page(title: str, body: str) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_esc(title)}</title><style>{CSS}</style></head><body>{body}"
        f'<p class="note">Written by autobag-bt {_esc(__version__)} report.</p></body></html>\n'
    )


# ----------------------------------------------------------------------------- trial page


@dataclass
class Step:
    """One section of a trial page: the initial frame or an action, with the tick drawn beside it."""

    event: dict[str, Any]
    tick: dict[str, Any] | None
    tick_why: str


def steps_of(events: list[dict[str, Any]]) -> list[Step]:
    """The initial frame and each action of a run log, each with the tick to draw.

    An action is drawn with the first tick logged after its event (the tick that saw
    its outcome), else the last one before; the initial frame with the first tick.
    """
    ticks = [(i, e) for i, e in enumerate(events) if e.get("event") == "tick"]
    out = []
    for i, e in enumerate(events):
        kind = e.get("event")
        if kind not in ("initial", "action"):
            continue
        after = next((t for j, t in ticks if j > i), None)
        before = next((t for j, t in reversed(ticks) if j < i), None)
        if kind == "initial":
            out.append(Step(e, after, "the first tick, deciding on this frame"))
        elif after is not None:
            out.append(Step(e, after, "the first tick logged after this action ended"))
        else:
            out.append(Step(e, before, "the last tick logged before this action ended; none was logged after"))
    return out


def drawn_hull(th: Thresholds) -> str:
    """The hull drawn on a page's frames: the one Stage 2's readiness check (A2, E2) measures, before the insertion."""
    return th.hulls.get("A2", "rim")


def _step_section(run: Path, step: Step, n: int, th: Thresholds, drawer: TreeDrawer | None, shrink: int = 1) -> str:
    e = step.event
    if e.get("event") == "initial":
        sid, title = "initial", "Initial frame"
        metrics = e.get("metrics")
        image_rel = "steps/initial.png" if (run / "steps" / "initial.png").is_file() else None
        action = ""
    else:
        prim = e.get("primitive") or {}
        kind = prim.get("kind", "?")
        outcome = e.get("outcome") or {}
        sid = f"action-{e.get('index')}"
        title = f"#{e.get('index')} {kind} ({e.get('node')})"
        metrics = e.get("metrics_after")
        image_rel = e.get("image")
        errors = {k: e[k] for k in ("metrics_error", "image_error", "motion_error") if e.get(k)}
        info = {k: e[k] for k in ("node", "counted", "duration_s", "motion_frames") if k in e and e[k] is not None}
        action = (
            f"<h3>Action {_badge(outcome.get('status', 'none'))}</h3>"
            + _kv_table(info, "action")
            + "<h3>Parameters</h3>"
            + _kv_table(prim, "params")
            + "<h3>Outcome</h3>"
            + _kv_table(
                {
                    "status": outcome.get("status", "none (no outcome: still running?)"),
                    "message": outcome.get("message", ""),
                    "data": outcome.get("data", {}),
                    "holding": outcome.get("holding"),
                },
                "outcome",
            )
            + (f"<h3>Not written</h3>{_kv_table(errors)}" if errors else "")
        )
        title += f" — {outcome.get('status', 'no outcome')}"
    img, note, labels = _step_figure(run, image_rel, drawn_hull(th), shrink)
    if img and "bag" in th.hulls.values():
        note += "; the caption's A and E (written as the trial ran) are the rim hull's"
    bag_note = ""
    if metrics and "bag" in th.hulls.values() and not isinstance(metrics.get("bag_hull"), Mapping):
        bag = bag_hull_from_labels(metrics, labels)  # a run log written before the bag hull's metrics were logged
        if bag is not None:
            metrics, bag_note = {**metrics, "bag_hull": bag}, "recomputed from the class map and S: not logged"
    return (
        f'<section class="step" id="{_esc(sid)}" data-step="{n}"><h2>{_esc(title)}</h2><div class="cols">'
        f'<div>{img}<p class="note">{_esc(note)}</p><h3>Metrics after</h3>'
        f"{metrics_html(metrics, th, bag_note)}{action}</div>"
        '<div class="treecol">' + _tree_html(drawer, step.tick, f"s{n}_", step.tick_why) + "</div></div></section>"
    )


def _load_run(run: Path) -> dict[str, Any]:
    if not run.is_dir():
        raise ReportError(f"{run}: not a directory")
    if not is_run_dir(run):
        raise ReportError(f"{run}: not a run directory (no result.json) nor a sweep directory (no summary.json)")
    return _read_json_object(run / "result.json")


def trial_page(
    run: Path,
    page: Path,
    *,
    video_limit: int = VIDEO_LIMIT,
    overrides: Mapping[str, Any] | None = None,
    back: Path | None = None,
    max_page: int = MAX_PAGE,
) -> tuple[str, str, list[str]]:
    """The HTML of a run directory's page, how its video went in (:func:`video_html`), and what the size cap cut.

    A page over ``max_page`` bytes links its video instead of embedding it; one still
    over it embeds its step images at half their size (shown at full size). A page still
    over it is written as it is. The page says what was done, and so does the list
    returned (empty for a page within the cap as made).

    Args:
        run: The run directory.
        page: Where the page will be written (relative links start from its directory).
        video_limit: Largest WebM (bytes) embedded.
        overrides: Tree parameter overrides the trial ran with (a sweep's ``--set``).
        back: A sweep page to link back to.
        max_page: Largest page (bytes) made without linking the video or halving the frames.

    Raises:
        ReportError: If ``run`` is no run directory or its ``result.json`` is unreadable.
    """
    result = _load_run(run)
    events = read_events(run / "log.jsonl")
    th = tree_thresholds(result, overrides, run)
    drawer = None
    tree_note = ""
    if (run / "tree.dot").is_file():
        try:
            drawer = TreeDrawer((run / "tree.dot").read_text())
        except (OSError, UnicodeDecodeError, ValueError) as e:
            tree_note = f"tree.dot could not be read ({type(e).__name__}: {e}): the tree is not drawn"
    steps = steps_of(events)
    actions = [s.event for s in steps if s.event.get("event") == "action"]
    toc = " ".join(
        f'<a href="#action-{_esc(a.get("index"))}">#{_esc(a.get("index"))} '
        f"{_esc((a.get('primitive') or {}).get('kind', '?'))}</a>"
        for a in actions
    )
    scalars = {k: v for k, v in result.items() if not isinstance(v, (dict, list))}
    nested = {k: v for k, v in result.items() if isinstance(v, (dict, list))}
    th_rows = "".join(
        f"<tr><th>{k}</th><td>{v:g}</td><td>{_esc(th.hulls[k] + ' hull') if k in th.hulls else 'S: bag area'}</td></tr>"
        for k, v in th.values.items()
    )
    back_link = ""
    if back is not None:
        back_link = f'<nav><a href="{_esc(Path(os.path.relpath(back, page.parent)).as_posix())}">⟵ sweep</a></nav>'

    def build(video: str, sections: str, cut: list[str]) -> str:
        body = (
            f"{back_link}<h1>Trial {_esc(run.name)} {_badge(result.get('status', '?'))}</h1>"
            f"<p>{_esc(result.get('message', ''))}</p>"
            + "".join(f'<p class="note size-cap">{_esc(c)}</p>' for c in cut)
            + f'<div class="cols"><div><h3>Result</h3>{_kv_table(scalars)}'
            + "".join(f"<details><summary>{_esc(k)}</summary>{_value(v)}</details>" for k, v in nested.items())
            + f"</div><div><h3>Thresholds</h3><table>{th_rows}</table>"
            f'<p class="note">From {_esc(th.source)}.</p>'
            + "".join(f'<p class="note">{_esc(n)}</p>' for n in th.notes)
            + f"<h3>Video</h3>{video}</div></div>"
            f"<p>{len(actions)} action(s): {toc}</p>{legend(drawn_hull(th))}"
            + (f'<p class="note">{_esc(tree_note)}</p>' if tree_note else "")
            + (sections or '<p class="na">The run log holds no frame or action.</p>')
        )
        return _page(f"autobag-bt trial {run.name}", body)

    def sections_at(shrink: int) -> str:
        return "".join(_step_section(run, s, n, th, drawer, shrink) for n, s in enumerate(steps))

    cap = f"the {_mib(max_page)} page cap (--max-page-mib)"
    video, how = video_html(run, page.parent, video_limit)
    sections = sections_at(1)
    cut: list[str] = []
    text = build(video, sections, cut)
    if len(text.encode()) > max_page and how == "embedded":
        why = f"with it embedded the page was {_mib(len(text.encode()))}, over {cap}"
        video, how = video_html(run, page.parent, video_limit, link=why)
        cut.append(f"Page size: the video is linked, not embedded: {why}.")
        text = build(video, sections, cut)
    if len(text.encode()) > max_page and steps:
        size = len(text.encode())
        sections = sections_at(2)
        cut.append(
            f"Page size: the step images are embedded at half their size: at full size the page was "
            f"{_mib(size)}, over {cap}."
        )
        text = build(video, sections, cut)
    if len(text.encode()) > max_page:
        cut.append(f"Page size: {_mib(len(text.encode()))} even so, over {cap}; written as it is.")
        text = build(video, sections, cut)
    return text, how, cut


def write_trial_report(
    run: Path,
    out: Path | None = None,
    *,
    video_limit: int = VIDEO_LIMIT,
    overrides: Mapping[str, Any] | None = None,
    back: Path | None = None,
    max_page: int = MAX_PAGE,
) -> tuple[Path, str]:
    """Write a run directory's page (default ``RUN_DIR/report.html``); return it and how the video went in.

    What the page size cap (``max_page``, :func:`trial_page`) cut is said on the page and
    on stderr.

    Raises:
        ReportError: Bad input; nothing was written.
    """
    page = out if out is not None else run / REPORT_NAME
    _load_run(run)
    _check_out(page)
    text, how, cut = trial_page(run, page, video_limit=video_limit, overrides=overrides, back=back, max_page=max_page)
    write_atomic(page, text)
    for c in cut:
        print(f"autobag-bt report: {page}: {c}", file=sys.stderr)
    return page, how


def _check_out(page: Path) -> None:
    try:
        check_output_file(page, str(page))
    except OutputDirError as e:
        raise ReportError(str(e)) from e


# ----------------------------------------------------------------------------- sweep page


def sweep_trials(sweep: Path) -> list[Path]:
    """The run directories of a sweep (:func:`autobag_bt.trial.tables.trial_dirs`), by path in natural order.

    ``evaluate`` writes them as ``<method>/<bag>/tier<T>/seed<NNN>/`` or, before methods,
    ``tier<T>/seed<NNN>/``; both are found.
    """

    def key(p: Path) -> list[tuple[int, str]]:  # tier2 before tier10, seed009 before seed010
        return [(int(m[1]), "") if (m := re.match(r"^(?:tier|seed)(\d+)$", part)) else (-1, part) for part in p.parts]

    return sorted((path for *_, path in trial_dirs(sweep)), key=lambda p: key(p.relative_to(sweep)))


def _cell(v: Any) -> str:
    if isinstance(v, dict) and not any(isinstance(x, (dict, list)) for x in v.values()):
        return _esc("/".join(str(x) for x in v.values()))
    return _value(v)


def _dict_table(rows: list[dict[str, Any]]) -> str:
    """Rows of dicts as one table, columns in first-seen order; a dict cell as its values joined by ``/``."""
    if not rows:
        return '<p class="na">none</p>'
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]

    def th(c: str) -> str:
        sub = rows[0].get(c)
        return f"<th>{_esc(c)}{' (' + _esc('/'.join(map(str, sub))) + ')' if isinstance(sub, dict) else ''}</th>"

    head = "".join(th(c) for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_cell(r.get(c, ''))}</td>" for c in cols) + "</tr>" for r in rows)
    return f'<table class="summary"><tr>{head}</tr>{body}</table>'


TRIAL_COLUMNS = ("status", "actions", "open_bag", "placed", "contained", "success_n2", "failure_mode", "message")


def write_sweep_report(
    sweep: Path,
    out: Path | None = None,
    *,
    video_limit: int = VIDEO_LIMIT,
    progress: bool = True,
    max_page: int = MAX_PAGE,
) -> tuple[Path, dict[str, int]]:
    """Write a sweep's page (default ``SWEEP_DIR/report.html``) and every trial's page beside its run.

    Returns:
        The page, and how many trial videos went in each way (``embedded``, ``linked``,
        ``none``) with ``failed``: trial pages not written.

    Raises:
        ReportError: Bad input (no readable ``summary.json``, an output that cannot be
            written); nothing was written.
    """
    if not sweep.is_dir():
        raise ReportError(f"{sweep}: not a directory")
    summary = _read_json_object(sweep / "summary.json")
    page = out if out is not None else sweep / REPORT_NAME
    _check_out(page)
    setup = summary.get("setup") if isinstance(summary.get("setup"), dict) else {}
    overrides = setup.get("parameters") if isinstance(setup.get("parameters"), dict) else None
    runs = sweep_trials(sweep)
    counts = {"embedded": 0, "linked": 0, "none": 0, "failed": 0}
    rows = []
    bar = _progress(runs, progress)
    for run in bar:
        rel_run = run.relative_to(sweep).as_posix()
        try:
            trial, how = write_trial_report(
                run, video_limit=video_limit, overrides=overrides, back=page, max_page=max_page
            )
            counts[how] += 1
            result = _read_json_object(run / "result.json")
            link = f'<a href="{_esc(Path(os.path.relpath(trial, page.parent)).as_posix())}">{_esc(rel_run)}</a>'
        except Exception as e:  # one trial's bad file (or a hung dot) must not cost the other pages
            counts["failed"] += 1
            why = str(e) if isinstance(e, ReportError) else f"{rel_run}: {type(e).__name__}: {e}"
            result, link = {"status": "no page", "message": why}, _esc(rel_run)
            print(f"autobag-bt report: {why}", file=sys.stderr)
        cells = "".join(f"<td>{_value(result.get(c, ''))}</td>" for c in TRIAL_COLUMNS)
        rows.append(f"<tr><td>{link}</td>{cells}</tr>")
    head = "".join(f"<th>{c}</th>" for c in ("trial", *TRIAL_COLUMNS))
    md = (sweep / "summary.md").read_text(errors="replace") if (sweep / "summary.md").is_file() else ""
    done = len(summary.get("trials") or [])
    cut = ", interrupted" if summary.get("interrupted") else ""
    body = (
        f"<h1>Sweep {_esc(sweep.name)} ({done}/{_esc(summary.get('expected', '?'))} trials{cut})</h1>"
        f"<h3>Set-up</h3>{_kv_table(setup)}<h3>By tier</h3>{_dict_table(summary.get('rows') or [])}"
        f"<h3>How each primitive ended</h3>{_dict_table(summary.get('primitives') or [])}"
        + (f"<details><summary>summary.md</summary><pre>{_esc(md)}</pre></details>" if md else "")
        + f'<h3>Trials ({len(runs)})</h3><table class="trials"><tr>{head}</tr>{"".join(rows)}</table>'
    )
    write_atomic(page, _page(f"autobag-bt sweep {sweep.name}", body))
    return page, counts


def _progress(runs: list[Path], on: bool) -> Any:
    if not on:
        return runs
    from tqdm import tqdm

    return tqdm(runs, desc="trial pages", unit="trial", file=sys.stderr, leave=False)


def write_report(
    path: Path,
    out: Path | None = None,
    *,
    video_limit: int = VIDEO_LIMIT,
    progress: bool = True,
    max_page: int = MAX_PAGE,
) -> tuple[Path, str, dict[str, int]]:
    """Write the page of a run or a sweep directory, whichever ``path`` is.

    Returns:
        The page, ``"run"`` or ``"sweep"``, and how the videos went in (by way, see
        :func:`write_sweep_report`).

    Raises:
        ReportError: Bad input; nothing was written.
    """
    if path.is_dir() and not is_run_dir(path) and is_sweep_dir(path):
        page, counts = write_sweep_report(path, out, video_limit=video_limit, progress=progress, max_page=max_page)
        return page, "sweep", counts
    page, how = write_trial_report(path, out, video_limit=video_limit, max_page=max_page)
    return page, "run", {how: 1}
