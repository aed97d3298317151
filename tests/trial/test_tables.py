"""The paper's Tables I and II as transcribed, and the sweep's tables in their format."""

import csv
import io
import re
from pathlib import Path

import cv2
import pytest

from autobag_bt.trial import paper_tables as paper
from autobag_bt.trial.tables import cells, csv_text, figure, load_records, markdown, write_tables

TEX = Path("/work/shared/paper/autobag.tex")
_TEX_METHODS = {
    r"AB-P": paper.AB_P,
    r"AB-$A_{CH}$": paper.AB_A_CH,
    r"AB-$E_{CH}$": paper.AB_E_CH,
    r"\bagging": paper.AUTOBAG,
    r"Side Ins.": paper.SIDE_INS,
    r"Handles": paper.HANDLES,
}


def _tex_rows(table: str) -> list[paper.PaperRow]:
    """The rows of a LaTeX table of the paper (label tab:tab1 or tab:tab2), parsed."""
    tex = TEX.read_text()
    label = {"I": "tab:tab1", "II": "tab:tab2"}[table]
    start = tex.rindex(r"\begin{tabular}", 0, tex.index(label))
    lines = tex[start : tex.index(r"\end{tabular}", start)].split(r"\\")
    rows, tier = [], None
    for line in lines:
        text = re.sub(r"\\textbf\{([^}]*)\}", r"\1", line.replace(r"\midrule", "").replace(r"\bottomrule", ""))
        cols = [c.strip() for c in text.split("&")]
        if len(cols) < 6 or "$\\pm$" not in text:
            continue
        if table == "II":  # Tier | Open | Placed | Contained | n1 | n2; AutoBag only
            cols = [cols[0], r"\bagging", *cols[1:]]
        m = re.search(r"Tier (\d)", cols[0])
        tier = int(m[1]) if m else tier
        method = _TEX_METHODS[cols[1]]

        def frac(s):
            n, d = s.split("/")
            return int(n), int(d)

        def pm(s):
            mean, std = s.split("$\\pm$")
            return float(mean), float(std)

        (open_bag, trials), (n1, _), (n2, _) = frac(cols[2]), frac(cols[5]), frac(cols[6])
        rows.append(paper.PaperRow(table, tier, method, open_bag, pm(cols[3]), pm(cols[4]), n1, n2, trials))
    return rows


@pytest.mark.skipif(not TEX.is_file(), reason="the paper's LaTeX source is not in this checkout")
@pytest.mark.parametrize("table", ["I", "II"])
def test_the_transcribed_tables_match_the_papers_latex(table):
    assert _tex_rows(table) == list(paper.TABLE_I if table == "I" else paper.TABLE_II)


def test_method_names_map_to_the_papers():
    assert paper.paper_method("autobag") == paper.AUTOBAG and paper.paper_method("AB-P") == paper.AB_P
    assert paper.paper_method("ab_a_ch") == paper.AB_A_CH and paper.paper_method("AB-E_CH") == paper.AB_E_CH
    assert paper.paper_method("side_ins") == paper.SIDE_INS and paper.paper_method("variant") is None
    assert paper.table_of_bag("train1") == "I" and paper.table_of_bag("test") == "II"
    assert paper.table_of_bag("odd") is None
    assert paper.paper_row("I", 2, paper.HANDLES).success_n1 == 1 and paper.paper_row("II", 3, paper.AUTOBAG) is None


def _trial(method, bag, tier, seed, placed, contained, mode=None, status="failure"):
    return {
        "method": method,
        "bag": bag,
        "tier": tier,
        "seed": seed,
        "status": status,
        "open_bag": placed > 0,
        "placed": placed,
        "contained": contained,
        "success_n1": contained >= 1,
        "success_n2": contained == 2,
        "failure_mode": mode,
    }


RECORDS = [
    _trial("autobag", "train1", 1, 0, 2, 2, status="success"),
    _trial("autobag", "train1", 1, 1, 2, 1, "D"),
    _trial("autobag", "train1", 1, 2, 0, 0, "A"),
    {"method": "autobag", "bag": "train1", "tier": 1, "seed": 3, "status": "error", "message": "no tier-1 state"},
    _trial("AB-P", "train1", 1, 0, 0, 0, "B"),
    _trial("autobag", "test", 2, 0, 1, 1, "C"),
]


def test_cells_count_as_the_summary_does_with_the_papers_sample_std():
    auto = next(c for c in cells(RECORDS) if c.method == "autobag" and c.bag == "train1")
    assert (auto.trials, auto.judged, auto.errors, auto.open_bag) == (4, 3, 1, 2)
    assert (auto.success_n1, auto.success_n2, auto.modes["A"], auto.modes["D"]) == (2, 1, 1, 1)
    md = markdown(RECORDS, ["autobag", "AB-P"])
    # placed 2, 2, 0: mean 1.3, sample std 1.2 (the population's would be 0.9)
    assert "| 1 | autobag | sim | 2/4 | 1.3 ± 1.2 | 1.0 ± 1.0 | 2/4 | 1/4 | 1/0/0/1/0 | 1 |" in md
    assert "| | AutoBag | paper | 5/6 | 1.6 ± 0.7 | 1.1 ± 0.8 | 4/6 | 3/6 | | |" in md
    assert "| | AB-P | paper | 2/6 | 0.7 ± 1.0 | 0.7 ± 1.0 | 2/6 | 2/6 | | |" in md
    assert md.index("Table I: training bag `train1`") < md.index("Table II: test bag `test`")
    assert md.index("| 1 | autobag | sim") < md.index("| 1 | AB-P | sim")  # the sweep's method order
    assert "| 2 | autobag | sim | 1/1 | 1.0 | 1.0 | 1/1 | 0/1 | 0/0/1/0/0 | 0 |" in md  # one trial: no std
    assert "| | AutoBag | paper | 4/6 | 1.3 ± 1.0 |" not in md.split("Table II")[1]  # Table II's, not Table I's
    assert "| | AutoBag | paper | 3/6 | 0.9 ± 1.0 | 0.7 ± 0.8 | 3/6 | 1/6 | | |" in md
    rows = list(csv.DictReader(io.StringIO(csv_text(RECORDS, ["autobag", "AB-P"]))))
    row = rows[0]
    assert (row["table"], row["method"], row["trials"], row["placed_mean"], row["placed_std"]) == (
        "I",
        "autobag",
        "4",
        "1.333",
        "1.155",
    )
    assert row["rate_n1"] == "0.5" and row["mode_D"] == "1" and row["paper_success_n2"] == "3"
    assert rows[2]["table"] == "II" and rows[2]["placed_std"] == ""


def test_write_tables_and_read_either_layout_back(tmp_path):
    write_tables(tmp_path, RECORDS, ["autobag", "AB-P"])
    img = cv2.imread(str(tmp_path / "results.png"))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 200
    assert figure([]).shape[2] == 3
    assert (tmp_path / "results.csv").read_text().startswith("table,bag,tier,method,")
    # The earlier layout: tier<T>/seed<NNN>/result.json, no summary.
    old = tmp_path / "old"
    (old / "tier1" / "seed004").mkdir(parents=True)
    (old / "tier1" / "seed004" / "result.json").write_text('{"status": "success", "open_bag": true}')
    records, order = load_records(old)
    assert order == ["autobag"] and records[0]["method"] == "autobag" and records[0]["bag"] == "default"
    assert (records[0]["tier"], records[0]["seed"]) == (1, 4)


def _no_state(method, bag, tier, seed):
    """A trial whose reset found no state of its tier, as run_trial records it (no trial ran, measures null)."""
    return {
        "method": method,
        "bag": bag,
        "tier": tier,
        "seed": seed,
        "status": "error",
        "message": "reset failed: TierMismatchError: no tier-3 state for seed 4 in 8 attempts",
        **dict.fromkeys(("open_bag", "placed", "contained", "success_n1", "success_n2", "failure_mode")),
    }


def test_trials_without_a_state_are_in_no_denominator_and_every_count_says_so():
    records = [
        _trial("autobag", "train1", 3, 0, 2, 2, status="success"),
        _trial("autobag", "train1", 3, 1, 2, 1, "D"),
        _trial("autobag", "train1", 3, 2, 0, 0, "A"),
        {"method": "autobag", "bag": "train1", "tier": 3, "seed": 3, "status": "timeout", "message": "wall-time"},
        _no_state("autobag", "train1", 3, 4),
        _no_state("autobag", "train1", 3, 6),
        _no_state("AB-P", "train1", 3, 4),
    ]
    auto, abp = cells(records, ["autobag", "AB-P"])
    assert (auto.trials, auto.no_state, auto.started, auto.judged, auto.errors) == (6, 2, 4, 3, 3)
    assert (abp.trials, abp.no_state, abp.started, abp.judged) == (1, 1, 0, 0)
    md = markdown(records, ["autobag", "AB-P"])
    # 4 trials started (the timeout counts as no success), 2 more had no state: said in every count
    assert (
        "| 3 | autobag | sim | 2/4 (+2 no state) | 1.3 ± 1.2 | 1.0 ± 1.0 | 2/4 (+2 no state) | 1/4 (+2 no state) | "
        "1/0/0/1/0 | 3 (2 no state) |"
    ) in md
    assert "| 3 | AB-P | sim | 0/0 (+1 no state) | - | - | 0/0 (+1 no state) | 0/0 (+1 no state) |" in md
    assert "`(+k no state)`" in md  # the header says what it means
    rows = {r["method"]: r for r in csv.DictReader(io.StringIO(csv_text(records, ["autobag", "AB-P"])))}
    assert (rows["autobag"]["trials"], rows["autobag"]["started"], rows["autobag"]["no_state"]) == ("6", "4", "2")
    assert rows["autobag"]["rate_n1"] == "0.5" and rows["autobag"]["errors"] == "3"  # 2 of the 4 started
    assert rows["AB-P"]["rate_n1"] == "" and rows["AB-P"]["started"] == "0"  # no trial started: no rate
    assert figure(records, ["autobag", "AB-P"]).shape[2] == 3


def test_the_baseline_trees_stems_bring_the_papers_side_ins_and_handles_rows():
    # trees/baselines/side_ins.yaml and handles.yaml: a sweep names a method by its tree's stem.
    records = [_trial("side_ins", "train1", 2, 0, 0, 0, "C"), _trial("handles", "train1", 2, 0, 1, 0, "D")]
    md = markdown(records, ["side_ins", "handles"])
    assert "| | Side Ins. | paper | 1/6 | 0.3 ± 0.8 | 0.3 ± 0.8 | 1/6 | 1/6 | | |" in md
    assert "| | Handles | paper | 2/6 | 0.2 ± 0.4 | 0.2 ± 0.4 | 1/6 | 0/6 | | |" in md
    assert md.index("| 2 | side_ins | sim") < md.index("| | Side Ins. | paper") < md.index("| 2 | handles | sim")
