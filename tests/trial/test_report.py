"""``autobag-bt report``: one self-contained page per trial, a sweep page linking them, checked in Chromium."""

from __future__ import annotations

import base64
import html
import json
import os
import re
import shutil
import subprocess
import time
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np
import pytest

from autobag_bt.cli import main
from autobag_bt.robot.backend import Outcome, OutcomeStatus
from autobag_bt.tree.loader import load_tree
from autobag_bt.trial import report, thresholds
from autobag_bt.trial.loop import TrialLoop
from autobag_bt.trial.report import REPORT_NAME, tree_thresholds, write_report
from autobag_bt.trial.runlog import RunLog
from tests.doubles import ScriptedBackend, bag_states, make_context

TREE = "trees/autobag.yaml"
MISSED = "left gripper closed on nothing"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real run directory (scripted backend, oracle perception): 8 actions, the first Dilate a missed grasp."""
    out = tmp_path_factory.mktemp("run")
    backend = ScriptedBackend(
        bag_states(),
        "upward",
        transitions={"Rotate": "upward", "Dilate": "ready"},
        outcomes={"Dilate": [Outcome(OutcomeStatus.MISSED_GRASP, MISSED)]},
    )
    ctx = make_context(backend, threaded=True)
    extra = {"tree": TREE, "backend": "scripted", "seed": 3, "tier": 1}
    TrialLoop(load_tree(TREE), ctx, log=RunLog(out), period=0.001, out=None).run(extra=extra)
    ctx.executor.close()
    return out


@pytest.fixture(scope="module")
def page(run_dir: Path) -> str:
    path, what, videos = write_report(run_dir, progress=False)
    assert (path, what, videos) == (run_dir / REPORT_NAME, "run", {"embedded": 1})
    return path.read_text()


def _events(run_dir: Path, kind: str) -> list[dict]:
    lines = [json.loads(x) for x in (run_dir / "log.jsonl").read_text().splitlines()]
    return [e for e in lines if e["event"] == kind]


class _Refs(HTMLParser):
    """Every tag's attributes, and the text of each ``<section>`` by its id."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))


def _tags(html: str) -> list[tuple[str, dict[str, str | None]]]:
    parser = _Refs()
    parser.feed(html)
    return parser.tags


def _sections(html: str) -> dict[str, str]:
    out = {}
    for chunk in html.split('<section class="step" id="')[1:]:
        sid, _, rest = chunk.partition('"')
        out[sid] = rest.split("</section>")[0]
    return out


def test_the_page_is_one_file_whose_images_are_decodable_data_uris(run_dir, page):
    tags = _tags(page)
    imgs = [a for t, a in tags if t == "img"]
    assert len(imgs) == 1 + len(_events(run_dir, "action"))  # the initial frame and one a step
    for a in imgs:
        src = a["src"] or ""
        assert src.startswith("data:image/png;base64,")
        image = cv2.imdecode(np.frombuffer(base64.b64decode(src.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape[0] > 0 and image.shape[1] > 0
    # Nothing outside the page is needed: no link, script, stylesheet or media file beside it.
    refs = [(t, k, v) for t, a in tags for k, v in a.items() if k in ("src", "href") and v]
    assert all(v.startswith(("data:", "#")) for _, _, v in refs), [r for r in refs if not r[2].startswith("data:")]
    assert not any(t in ("script", "link", "iframe") for t, _ in tags)
    (video,) = [a for t, a in tags if t == "video"]
    assert video["src"].startswith("data:video/webm;base64,")


def test_the_hull_and_ellipse_are_drawn_on_the_frame_half(run_dir, page):
    sections = _sections(page)
    (img,) = [a["src"] for t, a in _tags(sections["action-1"]) if t == "img"]
    drawn = cv2.imdecode(np.frombuffer(base64.b64decode(img.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    step = cv2.imread(str(run_dir / "steps" / "001_Dilate.png"), cv2.IMREAD_COLOR)
    changed = np.any(drawn != step, axis=2)
    half = step.shape[1] // 2
    assert changed[:, :half].sum() > 100 and not changed[:, half:].any()  # the overlay half is left as logged
    assert "rim hull" in sections["action-1"] and "PCA ellipse" in sections["action-1"]


def test_one_section_per_action_with_parameters_outcome_and_metrics(run_dir, page):
    actions = _events(run_dir, "action")
    sections = _sections(page)
    assert list(sections) == ["initial"] + [f"action-{a['index']}" for a in actions]
    for a in actions:
        text = sections[f"action-{a['index']}"]
        assert a["primitive"]["kind"] in text and a["node"] in text
        for key in a["primitive"]:
            assert f"<th>{key}</th>" in text
        assert f"<td>{a['outcome']['status']}</td>" in text
        m = a["metrics_after"]
        assert f"{m['S']:.3f}" in text and f"{m['A_CH']:.3f}" in text and f"{float(m['E_CH']):.3f}" in text
        assert text.count('class="test"') == 7  # the flowchart's tests, each marked
    (missed,) = [a for a in actions if a["outcome"]["status"] == "missed_grasp"]
    assert MISSED in sections[f"action-{missed['index']}"]
    assert "<td>0.55</td>" in sections["initial"] and "<td>2.88</td>" in sections["initial"]  # S1, E2


def _node_classes(svg: str) -> dict[str, str]:
    """Each drawn node's class (``status_<status>``) by its name."""
    found = re.findall(r'<g id="[^"]*" class="node ([^"]*)">\s*<title>(.*?)</title>', svg)
    return {html.unescape(name): html.unescape(cls) for cls, name in found}


def test_each_step_draws_the_tree_coloured_by_the_next_ticks_statuses(run_dir, page):
    ticks = {t["tick"]: t for t in _events(run_dir, "tick")}
    tree_nodes = None
    for sid, text in _sections(page).items():
        assert text.count('<svg class="tree"') == 1, sid
        tick = ticks[int(re.search(r'<div class="tree" data-tick="(\d+)">', text)[1])]
        classes = _node_classes(text)
        tree_nodes = tree_nodes or set(classes)
        assert set(classes) == tree_nodes  # the whole tree, every time
        status = {n: tick["visited"].get(n, "unvisited").lower() for n in classes}
        want = {n: f"status_{st}" for n, st in status.items()}
        assert classes == want, sid
    # The missed Dilate is drawn with the next tick, which saw the node fail.
    (missed,) = [a for a in _events(run_dir, "action") if a["outcome"]["status"] == "missed_grasp"]
    assert _node_classes(_sections(page)[f"action-{missed['index']}"])["Dilate"] == "status_failure"
    ids = [a["id"] for _, a in _tags(page) if a.get("id")]
    assert len(ids) == len(set(ids))  # several drawings, no id twice


def test_thresholds_follow_the_trees_parameters():
    th = tree_thresholds({"tree": TREE}, {"S1": 0.6})
    assert th.values["S1"] == 0.6 and th.values["A2"] == 0.45 and TREE in th.source and "S1=0.6" in th.source
    assert "PAPER" in tree_thresholds({"tree": "no/such/tree.yaml"}).source


def _th_rows(page: str) -> dict[str, str]:
    """The page's threshold table: value by name."""
    table = page.split("<h3>Thresholds</h3>")[1].split("</table>")[0]
    return dict(re.findall(r"<tr><th>(\w+)</th><td>([^<]*)</td>", table))


def test_a_trial_records_its_thresholds_and_its_page_needs_no_tree_file(tmp_path, monkeypatch):
    from autobag_bt.robot import registry as backend_registry
    from autobag_bt.trial.compose import TrialConfig, run_trial
    from tests.doubles import BackendEntryPoint, TruthBackend

    backend = TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"})
    entry = BackendEntryPoint(lambda **o: backend)
    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"scripted": entry})
    run = tmp_path / "run"
    cfg = TrialConfig(TREE, backend="scripted", perception="oracle", out=run, parameters={"S1": 0.6})
    run_trial(cfg, status=None)
    recorded = json.loads((run / "result.json").read_text())["thresholds"]
    assert recorded["values"] == {"S1": 0.6, "A1": 0.15, "E1": 4.5, "A2": 0.45, "E2": 2.88}
    elsewhere = tmp_path / "elsewhere"  # no trees/ here: the relative tree path names nothing
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    page = write_report(run, progress=False)[0].read_text()
    assert _th_rows(page)["S1"] == "0.6"
    assert "From result.json: the tree&#x27;s condition nodes as the trial ran (trees/autobag.yaml with S1=0.6)" in page


def test_an_older_result_finds_its_relative_tree_above_the_run_directory_not_in_the_cwd(run_dir, tmp_path, monkeypatch):
    # Before trials recorded their thresholds, result.json named the tree as given (relative to
    # where `run` ran): the report must find it from any directory.
    project = tmp_path / "project"
    (project / "trees").mkdir(parents=True)
    (project / "trees" / "small.yaml").write_text(
        "version: 1\ntree: {type: BagAreaBelow, name: Small?, threshold: 0.42}\n"
    )
    run = project / "runs" / "r1"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns(REPORT_NAME))
    result = json.loads((run / "result.json").read_text())
    assert "thresholds" not in result  # as an older run wrote it
    (run / "result.json").write_text(json.dumps({**result, "tree": "trees/small.yaml"}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    page = write_report(run, progress=False)[0].read_text()
    assert _th_rows(page)["S1"] == "0.42" and _th_rows(page)["A2"] == "0.45"  # A2: no node, the paper's
    assert f"found under {project}, above the run directory" in page and "as it is now" in page
    # Not above the run directory nor here: this checkout's own trees/ (the run named one of them).
    th = tree_thresholds({"tree": TREE}, run=tmp_path / "nowhere")
    assert "found in the checkout" in th.source and "PAPER" not in th.source


AB_P = "trees/ablations/ab_p.yaml"


@pytest.fixture(scope="module")
def ab_p_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of AB-P, whose opening checks measure the whole bag's hull (``source: bag``), as run_trial records it."""
    out = tmp_path_factory.mktemp("ab_p")
    backend = ScriptedBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"})
    ctx = make_context(backend, threaded=True)
    root = load_tree(AB_P)
    extra = {"tree": AB_P, "thresholds": thresholds.run_record(root)}
    TrialLoop(root, ctx, log=RunLog(out), period=0.001, out=None).run(extra=extra)
    ctx.executor.close()
    return out


def _test_row(section: str, name: str) -> str:
    """The value cell of one flowchart test of a section."""
    return re.search(rf"<td>{re.escape(name)}</td><td>([^<]*)</td>", section)[1]


def test_an_ab_p_page_shows_the_bag_hull_metrics_its_tree_decided_on(ab_p_run, page, tmp_path):
    initial = _events(ab_p_run, "initial")[0]["metrics"]
    rim, bag = initial, initial["bag_hull"]  # the run log has both hulls' A_CH and E_CH
    assert all("bag_hull" in a["metrics_after"] for a in _events(ab_p_run, "action"))
    assert abs(rim["A_CH"] - bag["A_CH"]) > 0.05  # this frame's two hulls differ: the page must show the bag's
    ab_p_page = write_report(ab_p_run, tmp_path / "ab_p.html", progress=False)[0].read_text()
    assert json.loads((ab_p_run / "result.json").read_text())["thresholds"]["hulls"]["A2"] == "bag"
    assert re.search(r"<tr><th>A2</th><td>0.45</td><td>bag hull</td></tr>", ab_p_page)
    text = _sections(ab_p_page)["initial"]
    assert _test_row(text, "A_CH ≥ A2 (bag hull)") == f"{bag['A_CH']:.3f}"
    assert _test_row(text, "E_CH ≤ E1 (bag hull)") == f"{bag['E_CH']:.3f}"
    assert "(rim hull)" not in text and "A_CH and E_CH of the whole bag&#x27;s convex hull (source: bag)" in text
    assert "bag hull (" in text  # the bag's hull is drawn on the frame, not the rim's
    # AutoBag's page tests the rim's hull, and says so.
    assert "A_CH ≥ A2 (rim hull)" in page and "(bag hull)" not in page

    # A run logged before the bag hull's metrics were, and whose result.json records no thresholds:
    # the tree file says which hull, and the class map and S give the bag hull's metrics again.
    old = tmp_path / "old"
    shutil.copytree(ab_p_run, old, ignore=shutil.ignore_patterns(REPORT_NAME))
    lines = []
    for line in (old / "log.jsonl").read_text().splitlines():
        e = json.loads(line)
        for key in ("metrics", "metrics_after"):
            if isinstance(e.get(key), dict):
                e[key].pop("bag_hull", None)
        lines.append(json.dumps(e))
    (old / "log.jsonl").write_text("\n".join(lines) + "\n")
    result = json.loads((old / "result.json").read_text())
    del result["thresholds"]
    (old / "result.json").write_text(json.dumps(result))
    old_text = _sections(write_report(old, progress=False)[0].read_text())["initial"]
    assert _test_row(old_text, "A_CH ≥ A2 (bag hull)") == f"{bag['A_CH']:.3f}"
    assert _test_row(old_text, "E_CH ≤ E2 (bag hull)") == f"{bag['E_CH']:.3f}"
    assert "recomputed from the class map and S" in old_text


def _photo_like(run_dir: Path, root: Path) -> Path:
    """A copy of the run with its step images made photo-like (shaded and grainy, as a render or a camera's)."""
    run = root / "photo"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns(REPORT_NAME))
    rng = np.random.default_rng(0)
    for path in (run / "steps").glob("*.png"):
        if path.stem.endswith("_labels"):
            continue
        image = cv2.imread(str(path), cv2.IMREAD_COLOR).astype(np.float32)
        h, w = image.shape[:2]
        shade = np.linspace(-25, 25, w, dtype=np.float32)[None, :, None] + rng.normal(0, 6, (h, w, 1))
        cv2.imwrite(str(path), np.clip(image + shade, 0, 255).astype(np.uint8))
    return run


def _images(page: str) -> list[tuple[str, np.ndarray, dict]]:
    """Each ``<img>``'s MIME type, decoded image and attributes."""
    out = []
    for tag, a in _tags(page):
        if tag == "img":
            head, data = (a["src"] or "").split(",", 1)
            image = cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR)
            out.append((head.removeprefix("data:").removesuffix(";base64"), image, a))
    return out


def test_rendered_frames_are_embedded_as_jpeg_and_flat_ones_stay_png(run_dir, page, tmp_path, monkeypatch):
    assert {mime for mime, _, _ in _images(page)} == {"image/png"}  # flat synthetic frames: PNG is smaller, lossless
    run = _photo_like(run_dir, tmp_path)
    jpeg = write_report(run, tmp_path / "jpeg.html", progress=False)[0]
    shown = _images(jpeg.read_text())
    assert shown and {mime for mime, _, _ in shown} == {"image/jpeg"}
    for _, image, a in shown:  # full size, and close to the step image
        step = cv2.imread(str(run / a["title"]), cv2.IMREAD_COLOR)
        assert image.shape == step.shape and (int(a["width"]), int(a["height"])) == (step.shape[1], step.shape[0])
        assert np.abs(image.astype(int) - step).mean() < 4
    monkeypatch.setattr(report, "JPEG_SHARE", 0.0)  # every frame as PNG, as before
    png = write_report(run, tmp_path / "png.html", progress=False)[0]
    assert jpeg.stat().st_size < 0.75 * png.stat().st_size


def test_a_page_over_the_size_cap_links_its_video_then_halves_its_frames_and_says_so(run_dir, tmp_path, capsys):
    full = write_report(run_dir, tmp_path / "full.html", progress=False)[0].stat().st_size
    linked = write_report(run_dir, tmp_path / "linked.html", video_limit=0, progress=False)[0].stat().st_size
    assert linked < full
    # Between the two: the video is linked, and the frames stay as they were.
    cap = (linked + full) // 2
    path, _, videos = write_report(run_dir, tmp_path / "capped.html", progress=False, max_page=cap)
    text = path.read_text()
    assert videos == {"linked": 1} and len(text.encode()) <= cap
    assert "Page size: the video is linked, not embedded: with it embedded the page was" in text
    assert "--max-page-mib" in text and "half their size" not in text
    assert all(image.shape[1] == int(a["width"]) for _, image, a in _images(text))
    assert f"{path}: Page size: the video is linked" in capsys.readouterr().err
    # Far too small: the frames are embedded at half size too (shown at full size), and the page says it is over.
    text = write_report(run_dir, tmp_path / "tiny.html", progress=False, max_page=1024)[0].read_text()
    assert "the step images are embedded at half their size" in text and "even so, over the 1 KiB page cap" in text
    for _, image, a in _images(text):
        assert image.shape[1] == int(a["width"]) // 2 and image.shape[0] == int(a["height"]) // 2


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "big"])
def test_a_bad_page_cap_is_refused_naming_the_option_and_its_range(run_dir, capsys, value):
    with pytest.raises(SystemExit) as exit_:
        main(["report", str(run_dir), "--max-page-mib", value])
    assert exit_.value.code == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if "error:" in x]
    assert "argument --max-page-mib:" in line and "MiB > 0" in line


def test_the_page_cap_option_reaches_the_page(run_dir, tmp_path, capsys):
    out = tmp_path / "p.html"
    assert main(["report", str(run_dir), "--out", str(out), "--max-page-mib", "0.01"]) == 0
    assert "over the 10 KiB page cap (--max-page-mib)" in out.read_text()


def test_out_elsewhere_with_no_embedding_links_the_video_relative(run_dir, tmp_path, capsys):
    out = tmp_path / "pages" / "trial.html"
    out.parent.mkdir()
    assert main(["report", str(run_dir), "--out", str(out), "--video-limit", "0"]) == 0
    assert "run report" in capsys.readouterr().out
    (video,) = [a for t, a in _tags(out.read_text()) if t == "video"]
    assert (out.parent / video["src"]).resolve() == (run_dir / "trial.mp4").resolve()


@pytest.mark.parametrize("case", ["missing", "not_a_run", "bad_json", "json_list", "file"])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    path = tmp_path / "d"
    if case != "missing":
        path.mkdir()
    if case == "bad_json":
        (path / "result.json").write_text("{not json")
    if case == "json_list":
        (path / "result.json").write_text("[1, 2]")
    if case == "file":
        path.rmdir()
        path.write_text("x")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(["report", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("autobag-bt report: ") and str(path) in err[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def _sweep(run_dir: Path, root: Path) -> Path:
    """A sweep directory as ``evaluate`` writes it: two trials, and one whose result.json is cut short."""
    sweep = root / "sweep"
    for rel in ("tier1/seed000", "autobag/train1/tier2/seed001"):  # either layout of evaluate's
        shutil.copytree(run_dir, sweep / rel, ignore=shutil.ignore_patterns(REPORT_NAME))
    (sweep / "tier2" / "seed002").mkdir(parents=True)
    (sweep / "tier2" / "seed002" / "result.json").write_text('{"status": "succ')
    rows = [
        {"tier": t, "trials": 1, "open_bag": 1, "placed": "2.0 +- 0.0", "failure_modes": dict.fromkeys("ABCDE", 0)}
        for t in (1, 2)
    ]
    summary = {
        "expected": 3,
        "interrupted": False,
        "setup": {"tree": TREE, "backend": "scripted", "parameters": {"S1": 0.5}},
        "rows": rows,
        "primitives": [{"primitive": "Dilate", "sent": 4, "done": 2, "missed_grasp": 2}],
        "trials": [json.loads((run_dir / "result.json").read_text())] * 2,
    }
    (sweep / "summary.json").write_text(json.dumps(summary))
    (sweep / "summary.md").write_text("# Evaluation (2/3 trials)\n\n| tier | trials |\n")
    return sweep


def test_a_sweep_page_has_its_tables_and_links_every_trials_page(run_dir, tmp_path, capsys):
    sweep = _sweep(run_dir, tmp_path)
    assert main(["report", str(sweep)]) == 0
    out, err = capsys.readouterr()
    assert "sweep report" in out and "trial pages" in err  # tqdm's progress
    assert "seed002" in err  # the trial without a page, said so
    page = (sweep / REPORT_NAME).read_text()
    links = [a["href"] for t, a in _tags(page) if t == "a" and a.get("href")]
    assert links == ["autobag/train1/tier2/seed001/report.html", "tier1/seed000/report.html"]
    for link in links:
        trial = (sweep / link).read_text()
        assert f'<a href="{"../" * link.count("/")}report.html">' in trial  # back to the sweep
        assert "S1=0.5" in trial  # the sweep's --set, in the thresholds
    assert "missed_grasp" in page and "Evaluation (2/3 trials)" in page and "no page" in page


# ----------------------------------------------------------------------------- Chromium

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _chromium() -> str | None:
    if os.environ.get("CHROMIUM"):
        return os.environ["CHROMIUM"]
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


ROOT = os.geteuid() == 0


class DevTools:
    """A headless Chromium driven over the Chrome DevTools protocol (one page, its console collected)."""

    def __init__(self, exe: str, profile: Path) -> None:
        import websocket  # websocket-client, a dependency of abb-robot-client

        args = [exe, "--headless", "--disable-gpu", "--no-first-run", "--no-default-browser-check"]
        args += ["--remote-debugging-port=0", f"--user-data-dir={profile}"]
        if ROOT:
            args.append("--no-sandbox")  # Chromium refuses to run as root with its sandbox
        self.log = open(profile.parent / "chromium.log", "w")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen([*args, "about:blank"], stdout=self.log, stderr=subprocess.STDOUT)
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 20
        while not (port_file.is_file() and len(port_file.read_text().split()) == 2):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.close()
                raise RuntimeError(f"Chromium did not start: {(profile.parent / 'chromium.log').read_text()[-2000:]}")
            time.sleep(0.05)
        port, path = port_file.read_text().split()
        self.ws = websocket.create_connection(f"ws://127.0.0.1:{port}{path}", timeout=30, suppress_origin=True)
        self.n = 0
        self.events: list[dict] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable", session=self.session)

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self.n += 1
        msg = {"id": self.n, "method": method, "params": params, **({"sessionId": session} if session else {})}
        self.ws.send(json.dumps(msg))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.n:
                assert "error" not in reply, reply
                return reply["result"]
            self.events.append(reply)

    def wait_for(self, method: str) -> None:
        while not any(e.get("method") == method for e in self.events):
            self.events.append(json.loads(self.ws.recv()))

    def open(self, url: str) -> None:
        self.events.clear()
        self.call("Page.navigate", session=self.session, url=url)
        self.wait_for("Page.loadEventFired")

    def evaluate(self, script: str):
        result = self.call("Runtime.evaluate", session=self.session, expression=script, awaitPromise=True)
        return json.loads(result["result"]["value"])

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries (a resource that failed to load)."""
        out = []
        for e in self.events:
            p = e.get("params", {})
            if e.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(json.dumps(p.get("args")))
            elif e.get("method") == "Runtime.exceptionThrown":
                out.append(json.dumps(p.get("exceptionDetails")))
            elif e.get("method") == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def close(self) -> None:
        if getattr(self, "ws", None) is not None:
            self.ws.close()
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()


PAGE_CHECK = """new Promise(done => {
  const v = document.querySelector('video');
  const report = () => done(JSON.stringify({
    images: [...document.images].map(i => [i.complete, i.naturalWidth, i.naturalHeight]),
    svgs: document.querySelectorAll('svg.tree').length,
    video: v && {readyState: v.readyState, error: v.error && v.error.code, duration: v.duration,
                 width: v.videoWidth, src: v.currentSrc.slice(0, 22)},
  }));
  if (!v || v.readyState >= 1 || v.error) return report();
  v.addEventListener('loadedmetadata', report); v.addEventListener('error', report);
  v.load(); setTimeout(report, 10000);
})"""


@pytest.mark.skipif(
    _chromium() is None and not ROOT,
    reason="no Chromium binary (CHROMIUM=..., or apt-get install chromium; `make deps` does it as root)",
)
def test_chromium_shows_every_image_and_plays_the_video_without_a_console_error(run_dir, page, tmp_path):
    exe = _chromium()
    assert exe is not None, "Chromium is needed as root: `make deps` (apt-get install chromium) installs it"
    copied = tmp_path / "copied"
    copied.mkdir()
    shutil.copy(run_dir / REPORT_NAME, copied / REPORT_NAME)  # the page alone, away from its run directory
    sweep = _sweep(run_dir, tmp_path)
    assert main(["report", str(sweep)]) == 0
    profile = tmp_path / "profile"
    profile.mkdir()
    bad = tmp_path / "bad.html"  # the check itself must see a broken image and a console error
    bad.write_text('<img src="data:image/png;base64,AAAA"><img src="gone.png"><script>console.error("x")</script>')
    chrome = DevTools(exe, profile)
    try:
        chrome.open(bad.as_uri())
        assert [w for _, w, _ in chrome.evaluate(PAGE_CHECK)["images"]] == [0, 0]
        assert len(chrome.errors()) >= 2  # console.error and the missing file
        chrome.open((copied / REPORT_NAME).as_uri())
        seen = chrome.evaluate(PAGE_CHECK)
        assert chrome.errors() == []
        assert len(seen["images"]) == page.count("<img ") and seen["images"]
        assert all(complete and w > 0 and h > 0 for complete, w, h in seen["images"]), seen["images"]
        assert seen["svgs"] == len(seen["images"])
        video = seen["video"]
        assert video["error"] is None and video["readyState"] >= 1 and video["duration"] > 0 and video["width"] > 0
        assert video["src"].startswith("data:video/webm")
        chrome.open((sweep / REPORT_NAME).as_uri())
        links = chrome.evaluate("JSON.stringify([...document.links].map(a => a.href))")
        assert chrome.errors() == [] and len(links) == 2
        chrome.open(links[1])  # a trial page, reached from the sweep's
        seen = chrome.evaluate(PAGE_CHECK)
        assert chrome.errors() == []
        assert seen["images"] and all(w > 0 for _, w, _ in seen["images"])
    finally:
        chrome.close()
