"""report.html of compare and sweep directories: its content against the saved files, its rebuilding from them
alone, its refusals, and how it renders in a real browser (Chromium, headless)."""

import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.config.controller import Method
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import write_json
from pneubend_cli.plots.style import save_figure
from pneubend_cli.plots.sweep import sweep_figure
from pneubend_cli.report import write_report

from browser import Chromium, chromium_or_skip
from conftest import PAPER_CONFIG, only_dir, pneubend

# Reference names from a config are plain, but files can be edited: a name that would break a page that did
# not escape it is written into the saved files of a finished comparison and sweep.
ODD_NAME = 'odd<b>&"name"'
METRICS = ["e_max_deg", "e_min_deg", "e_abs_ave_pct", "rmse_deg", "var_deg2"]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, short_reference) -> Path:
    out = tmp_path_factory.mktemp("sweep")
    done = pneubend(
        "sweep", PAPER_CONFIG, "--set", "plant.mechanics.damping_ratio=0.6,0.9", "--set",
        "controller.outer.kp_kpa_per_deg=0.1,0.2", "-m", "pid", "-m", "ff_static", "-t", short_reference,
        "--jobs", "1", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return only_dir(out)


@pytest.fixture(scope="module")
def odd_dirs(tmp_path_factory, compare_dir, sweep_dir) -> dict[str, Path]:
    """Copies of both directories whose reference odd_name is renamed ODD_NAME in every file, reports rebuilt."""
    parent = tmp_path_factory.mktemp("odd")
    copies = {}
    for kind, directory in (("compare", compare_dir), ("sweep", sweep_dir)):
        copy = shutil.copytree(directory, parent / directory.name)
        summary = pd.read_csv(copy / "summary.csv")
        summary["reference"] = summary["reference"].replace("odd_name", ODD_NAME)
        summary.to_csv(copy / "summary.csv", index=False)
        for manifest_path in copy.glob("odd_name_*/manifest.json"):
            manifest = json.loads(manifest_path.read_text())
            manifest_path.write_text(json.dumps({**manifest, "reference": ODD_NAME}))
        write_report(copy)
        copies[kind] = copy
    return copies


def test_compare_report_tables_are_the_summary_beside_the_paper(odd_dirs):
    directory = odd_dirs["compare"]
    summary = pd.read_csv(directory / "summary.csv", dtype={"reference": str})
    tables = parse_tables((directory / "report.html").read_text())
    assert [t.caption for t in tables] == ["Reference short_30s", f"Reference {ODD_NAME}"]
    for table in tables:
        reference = table.caption.removeprefix("Reference ")
        assert table.header == ["Method", "source", "e_max [deg]", "e_min [deg]", "|e|_ave [%]", "RMSE [deg]",
                                "Var [deg^2]"]  # fmt: skip
        twin = [row for row in table.rows if row[1][0] == "twin (sim)"]
        paper = [row for row in table.rows if row[1][0] == PAPER_LABEL]
        expected = summary[summary["reference"] == reference]
        assert [row[0][0] for row in twin] == [Method(m).label for m in expected["method"]]
        for row, values in zip(twin, expected[METRICS].itertuples(index=False)):
            assert [text for text, _ in row[2:]] == [format_value(v) for v in values]
        # Bold marks the best of each column: smallest RMSE, e_min closest to 0.
        rmse = expected["rmse_deg"].to_numpy()
        assert [bold for (_, bold) in (row[5] for row in twin)] == list(rmse == rmse.min())
        e_min = expected["e_min_deg"].abs().to_numpy()
        assert [row[3][1] for row in twin] == list(e_min == e_min.min())
        if reference == "short_30s":
            published = PAPER_TABLES["short_30s"]
            assert [[text for text, _ in row[2:]] for row in paper] == [
                [format_value(v) for v in published[Method(m)]] for m in expected["method"]
            ]
        else:
            assert paper == []  # the paper published nothing for this reference


def test_report_states_the_metric_definition_config_and_provenance(compare_dir):
    page = (compare_dir / "report.html").read_text()
    manifest = json.loads((compare_dir / "manifest.json").read_text())
    assert "|e|_ave = mean(|e|) / mean(|theta_d|) * 100 %" in page
    assert "controller:" in page and "kp_kpa_per_deg: 0.1" in page  # the resolved config
    for value in (manifest["version"], manifest["platform"], manifest["python"], f"{manifest['wall_time_s']:.1f} s"):
        assert value in page
    assert manifest["git_revision"] is None or manifest["git_revision"] in page


def test_report_is_self_contained_and_escapes_what_files_say(odd_dirs):
    page = (odd_dirs["compare"] / "report.html").read_text()
    links = re.findall(r'\b(?:href|src)="([^"]*)"', page)
    assert links and all(link.startswith("#") for link in links)  # inside the page only
    assert not re.search(r"<link|<img|@import|url\((?!#)", page)
    assert "odd&lt;b&gt;&amp;&quot;name&quot;" in page and "odd<b>" not in page


def test_report_is_rebuilt_from_the_saved_files_alone(compare_dir, sweep_dir, tmp_path):
    moved = [shutil.copytree(d, tmp_path / d.name) for d in (compare_dir, sweep_dir)]  # away from where they ran
    for directory in moved:
        (directory / "report.html").unlink()
    done = pneubend("report", *moved, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for original, directory in zip((compare_dir, sweep_dir), moved):
        assert (directory / "report.html").read_bytes() == (original / "report.html").read_bytes()


def test_sweep_report_has_each_methods_lowest_rmse_and_every_run(odd_dirs):
    summary = pd.read_csv(odd_dirs["sweep"] / "summary.csv")
    best_table, every_run = parse_tables((odd_dirs["sweep"] / "report.html").read_text())
    assert best_table.caption == f"Reference {ODD_NAME}: each method at its lowest RMSE"
    assert best_table.header[2:4] == ["plant.mechanics.damping_ratio", "controller.outer.kp_kpa_per_deg"]
    for method, row in zip(["pid", "ff_static"], best_table.rows):
        runs = summary[summary["method"] == method]
        best = runs.loc[runs["rmse_deg"].idxmin()]
        assert row[0][0] == Method(method).label
        assert [t for t, _ in row[2:4]] == [str(best["plant.mechanics.damping_ratio"]),
                                           str(best["controller.outer.kp_kpa_per_deg"])]  # fmt: skip
        assert row[7][0] == format_value(best["rmse_deg"])
    assert len(every_run.rows) == len(summary) == 2 * 2 * 2


def test_no_report_for_a_directory_that_did_not_complete(compare_dir, tmp_path):
    moved = shutil.copytree(compare_dir, tmp_path / "c")
    (moved / "report.html").unlink()
    manifest = json.loads((moved / "manifest.json").read_text())
    (moved / "manifest.json").write_text(json.dumps({**manifest, "status": "interrupted"}))
    done = pneubend("report", moved)
    assert done.returncode == 2
    assert "status 'interrupted' in manifest.json" in done.stderr  # what refused it, and where
    assert not (moved / "report.html").exists()


def test_a_missing_or_broken_file_is_named(compare_dir, tmp_path):
    moved = shutil.copytree(compare_dir, tmp_path / "c")
    (moved / "report.html").unlink()
    manifest = json.loads((moved / "manifest.json").read_text())
    (moved / "manifest.json").write_text(json.dumps({**manifest, "kind": "identify"}))
    with pytest.raises(InputError, match="identify directory"):
        write_report(moved)
    (moved / "manifest.json").write_text(json.dumps(manifest))
    (moved / "summary.csv").unlink()
    with pytest.raises(InputError, match=re.escape(f"{moved / 'summary.csv'}: not found")):
        write_report(moved)
    (moved / "summary.csv").write_text("reference,method,rmse_deg\nshort_30s,pid,1.0\n")
    with pytest.raises(InputError, match=r"missing column\(s\) e_max_deg, e_min_deg, e_abs_ave_pct, var_deg2"):
        write_report(moved)
    shutil.copy(compare_dir / "summary.csv", moved / "summary.csv")
    (moved / "config.yaml").unlink()
    with pytest.raises(InputError, match=re.escape(f"{moved / 'config.yaml'}: not found")):
        write_report(moved)
    with pytest.raises(InputError, match="no such directory"):
        write_report(tmp_path / "nowhere")
    assert not (moved / "report.html").exists()


# --- in a real browser ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def chromium(tmp_path_factory) -> Chromium:
    return Chromium(chromium_or_skip(), tmp_path_factory.mktemp("chromium"))


@pytest.mark.parametrize("kind, figures", [("compare", 6), ("sweep", 2)])
def test_report_renders_with_every_table_and_figure_visible(chromium, odd_dirs, kind, figures):
    directory = odd_dirs[kind]
    width_px = 1366
    page = chromium.measure(directory / "report.html", width_px)
    assert page["scrollWidth"] <= width_px  # nothing wider than a laptop's screen
    tables = [t for t in page["tables"] if t["visible"]]
    assert len(tables) == (2 if kind == "compare" else 1)
    assert len(page["tables"]) - len(tables) == (0 if kind == "compare" else 1)  # the sweep's every run, folded
    for table in tables:
        assert table["w"] > 400 and table["h"] > 100 and table["rows"] >= 2 and table["bold"] >= 5
    assert len(page["figures"]) == figures
    for figure in page["figures"]:
        assert figure["w"] > 300 and figure["h"] > 150 and figure["x"] + figure["w"] <= width_px
        assert figure["lines"] >= 3  # axes, grid and data drawn, not an empty frame
    # The odd reference's name is text on the page, shown as written, and made no element.
    assert any(caption.startswith(f"Reference {ODD_NAME}") for caption in page["captions"])
    assert page["elementsInCaptions"] == 0 and page["boldTags"] == 0

    pixels = chromium.screenshot(directory / "report.html", width_px, page["scrollHeight"])
    assert pixels.std() > 20  # not a blank page
    for figure in page["figures"]:
        x, y, w, h = (int(round(figure[k])) for k in ("x", "y", "w", "h"))
        region = pixels[y : y + h, x : x + w]
        dark = (region.mean(axis=2) < 160).mean()
        assert region.std() > 20 and 0.01 < dark < 0.6, f"figure at {x},{y} looks blank ({dark:.3f} dark)"


class _Tables(HTMLParser):
    """Every table of a page: caption, header, rows of (text, bold) cells."""

    def __init__(self):
        super().__init__()
        self.tables, self._cell, self._bold, self._caption = [], None, False, None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append(ParsedTable("", [], []))
        elif tag == "caption":
            self._caption = ""
        elif tag == "tr" and self.tables:
            self._row = []
        elif tag in ("td", "th"):
            self._cell, self._bold = "", False
        elif tag == "strong":
            self._bold = True

    def handle_endtag(self, tag):
        if tag == "caption":
            self.tables[-1].caption, self._caption = self._caption, None
        elif tag in ("td", "th"):
            self._row.append((self._cell, self._bold) if tag == "td" else self._cell)
            self._cell = None
        elif tag == "tr":
            target = self.tables[-1]
            if self._row and isinstance(self._row[0], str):
                target.header.extend(self._row)
            else:
                target.rows.append(self._row)

    def handle_data(self, data):
        if self._caption is not None:
            self._caption += data
        elif self._cell is not None:
            self._cell += data


class ParsedTable:
    def __init__(self, caption, header, rows):
        self.caption, self.header, self.rows = caption, header, rows


def parse_tables(page: str) -> list[ParsedTable]:
    parser = _Tables()
    parser.feed(page)
    return parser.tables


# --- tune and robust directories ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tune_dir(tmp_path_factory, short_reference) -> Path:
    out = tmp_path_factory.mktemp("tune")
    done = pneubend(
        "tune", PAPER_CONFIG, "-m", "pid", "-m", "ff_static", "--trials", "12", "--train", short_reference,
        "--test", "short_30s", "--study", "report", "--jobs", "1", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return out / "tune_report"


@pytest.fixture(scope="module")
def robust_dir(tmp_path_factory, short_reference) -> Path:
    out = tmp_path_factory.mktemp("robust")
    done = pneubend("robust", PAPER_CONFIG, "--samples", "6", "-m", "pid", "-m", "two_dof", "-t", short_reference,
                    "--jobs", "1", "--out", out)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return only_dir(out)


def test_tune_report_sets_paper_and_tuned_gains_beside_the_paper(tune_dir):
    comparison = pd.read_csv(tune_dir / "comparison.csv")
    tables = parse_tables((tune_dir / "report.html").read_text())
    means = next(t for t in tables if t.caption.startswith("Paper gains against tuned gains"))
    assert means.header[:2] == ["set", "Method"] and "RMSE tuned" in means.header
    column = means.header.index("RMSE tuned")
    for row in means.rows:
        split, label = row[0][0], row[1][0]
        method = next(m for m in Method if m.label == label)
        runs = comparison[(comparison["set"] == split) & (comparison["method"] == method.value)]
        assert row[column][0] == format_value(runs[runs["gains"] == "tuned"]["rmse_deg"].mean())
    # The held-out shipped reference: the twin with paper and tuned gains, then the paper's hardware row.
    held_out = next(t for t in tables if t.caption == "Reference short_30s")
    assert [row[1][0] for row in held_out.rows[:3]] == ["twin, paper gains", "twin, tuned gains", PAPER_LABEL]
    assert held_out.rows[2][2][0] == format_value(PAPER_TABLES["short_30s"][Method.PID].rmse_deg)


def test_robust_report_shows_the_medians_with_their_intervals(robust_dir):
    summary = pd.read_csv(robust_dir / "summary.csv", dtype={"reference": str})
    tables = parse_tables((robust_dir / "report.html").read_text())
    per_method = next(t for t in tables if t.caption == "Reference odd_name")
    assert [row[0][0] for row in per_method.rows] == ["PID", "2DoF"]
    for row, expected in zip(per_method.rows, summary.to_dict("records")):
        median, low, high = (format_value(expected[f"rmse_deg_{k}"]) for k in ("median", "ci_low", "ci_high"))
        assert row[2][0] == f"{median} [{low}, {high}]"
        assert row[1][0] == f"{expected['failed']}/{expected['samples']}"
    bold = [row[2][1] for row in per_method.rows]
    assert bold == [v == summary["rmse_deg_median"].min() for v in summary["rmse_deg_median"]]


# The tune fixture's few trials draw no importance figure (it needs 50 completed trials): the comparison and each
# method's trial history.
@pytest.mark.parametrize("kind, tables, figures", [("tune", 2, 3), ("robust", 1, 2)])
def test_tune_and_robust_reports_render_every_table_and_figure(chromium, tune_dir, robust_dir, kind, tables, figures):
    directory = tune_dir if kind == "tune" else robust_dir
    page = chromium.measure(directory / "report.html", 1366)
    visible = [t for t in page["tables"] if t["visible"]]
    assert len(visible) >= tables and all(t["w"] > 300 and t["rows"] >= 2 for t in visible)
    assert len(page["figures"]) == figures
    pixels = chromium.screenshot(directory / "report.html", 1366, page["scrollHeight"])
    for figure in page["figures"]:
        assert figure["w"] > 300 and figure["h"] > 150 and figure["lines"] >= 3
        x, y, w, h = (int(round(figure[k])) for k in ("x", "y", "w", "h"))
        region = pixels[y : y + h, x : x + w]
        assert region.std() > 20, f"figure at {x},{y} looks blank"


def _corrupt(directory: Path, tmp_path: Path, name: str, column: str, value: str) -> Path:
    """A copy of `directory` whose table `name` has `value` in `column` of its first row."""
    moved = shutil.copytree(directory, tmp_path / "copy")
    (moved / "report.html").unlink(missing_ok=True)
    table = pd.read_csv(moved / name, dtype=str, keep_default_na=False)
    table.loc[0, column] = value
    table.to_csv(moved / name, index=False)
    return moved


@pytest.mark.parametrize(
    "kind, name, column, value, message",
    [("compare", "summary.csv", "rmse_deg", "abc", "summary.csv:2: rmse_deg='abc' is not a number"),
     ("compare", "summary.csv", "reference", "", "summary.csv:2: no reference (an empty cell)"),
     ("compare", "summary.csv", "method", "bogus", "summary.csv:2: method='bogus'; expected one of pid"),
     ("sweep", "summary.csv", "var_deg2", "nanx", "summary.csv:2: var_deg2='nanx' is not a number"),
     ("robust", "summary.csv", "rmse_deg_median", "1.2.3", "summary.csv:2: rmse_deg_median='1.2.3' is not a number"),
     ("robust", "samples.csv", "rmse_deg", "x", "samples.csv:2: rmse_deg='x' is not a number"),
     ("robust", "samples.csv", "status", "bogus", "samples.csv:2: status='bogus'; expected one of completed"),
     ("robust", "samples.csv", "method", "bogus", "samples.csv:2: method='bogus'; expected one of pid"),
     ("tune", "comparison.csv", "set", "bogus", "comparison.csv:2: set='bogus'; expected one of train, test"),
     ("tune", "comparison.csv", "gains", "mine", "comparison.csv:2: gains='mine'; expected one of paper, tuned"),
     ("tune", "trials_pid.csv", "state", "DONE", "trials_pid.csv:2: state='DONE'; expected one of COMPLETE"),
     ("tune", "trials_pid.csv", "value", "low", "trials_pid.csv:2: value='low' is not a number")],
)  # fmt: skip
def test_a_table_cell_a_report_cannot_use_is_named_at_its_line(request, tmp_path, kind, name, column, value, message):
    """Every column a report reads is checked to be what it reads it as: numbers, non-empty text, a known value."""
    directory = request.getfixturevalue({"compare": "compare_dir", "sweep": "sweep_dir"}.get(kind, f"{kind}_dir"))
    moved = _corrupt(directory, tmp_path, name, column, value)
    with pytest.raises(InputError, match=re.escape(message)):
        write_report(moved)
    assert not (moved / "report.html").exists()


def test_a_column_of_true_and_false_is_not_a_number_column(tmp_path):
    """pandas reads such a column as booleans; the first cell is named, as for any other non-number."""
    from pneubend_cli.core.csv_columns import read_table

    path = tmp_path / "t.csv"
    path.write_text("method,rmse_deg\npid,True\nff_static,False\n")
    with pytest.raises(InputError, match=r"t.csv:2: rmse_deg=.*True.* is not a number"):
        read_table(path, numbers=["rmse_deg"], texts=["method"])


# --- a result directory is input too ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["report.html", "report.html.tmp"])
def test_the_report_is_never_written_through_a_link(compare_dir, tmp_path, name):
    moved = shutil.copytree(compare_dir, tmp_path / "c")
    outside = tmp_path / "outside.txt"
    outside.write_text("keep me\n")
    (moved / name).unlink(missing_ok=True)
    (moved / name).symlink_to(outside)
    done = pneubend("report", moved)
    assert done.returncode == 0, done.stderr
    assert outside.read_text() == "keep me\n"
    page = moved / "report.html"
    assert not page.is_symlink() and "<html" in page.read_text() and not (moved / "report.html.tmp").exists()


@pytest.mark.parametrize("name", ["config.yaml", "summary.csv"])
def test_a_file_linked_from_outside_is_never_read_into_the_page(compare_dir, tmp_path, name):
    moved = shutil.copytree(compare_dir, tmp_path / "c")
    (moved / "report.html").unlink()
    secret = tmp_path / "secret"
    shutil.copy(moved / name, secret)  # valid content: only where it lives is wrong
    (moved / name).unlink()
    (moved / name).symlink_to(secret)
    done = pneubend("report", moved)
    assert done.returncode == 2 and str(moved / name) in done.stderr
    assert not (moved / "report.html").exists()


def test_a_figure_is_never_written_through_a_link(compare_dir, tmp_path):
    moved = shutil.copytree(compare_dir, tmp_path / "c")
    run = next(p for p in moved.iterdir() if p.is_dir())
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"keep me")
    (run / "tracking.png").unlink(missing_ok=True)
    (run / "tracking.png").symlink_to(outside)
    done = pneubend("plot", run, "-k", "tracking")
    assert done.returncode == 2 and str(run / "tracking.png") in done.stderr
    assert outside.read_bytes() == b"keep me"


def test_a_manifest_rewritten_over_a_link_replaces_the_link(tmp_path):
    outside = tmp_path / "outside.json"
    outside.write_text("{}\n")
    (tmp_path / "d").mkdir()
    manifest = tmp_path / "d" / "manifest.json"
    manifest.symlink_to(outside)
    (tmp_path / "d" / "manifest.json.tmp").symlink_to(outside)
    write_json(manifest, {"status": "completed"})
    assert outside.read_text() == "{}\n" and not manifest.is_symlink()
    assert json.loads(manifest.read_text()) == {"status": "completed"}


def test_a_sweep_in_which_every_run_diverges_completes_and_its_page_lists_them(tmp_path, short_reference):
    # Past some 800 Hz the twin's mechanics integrate unstably: every point diverges, whatever the method.
    done = pneubend(
        "sweep", PAPER_CONFIG, "--set", "plant.mechanics.natural_frequency_hz=1400,1500", "--set",
        "plant.mechanics.damping_ratio=0.7", "-m", "pid", "-t", short_reference, "--jobs", "1", "--out", tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    directory = only_dir(tmp_path)
    assert json.loads((directory / "manifest.json").read_text())["status"] == "completed"
    failed = pd.read_csv(directory / "failed.csv")
    assert len(failed) == 2 and (failed["status"] == "diverged").all()
    page = (directory / "report.html").read_text()
    assert "Diverged runs" in page and "failed.csv (2 rows)" in page


@pytest.mark.parametrize("text", ["r$^$", "q$\\frac$", "$", "a$$b", "$x_{$"])
def test_user_text_reaches_a_figure_as_text_never_as_mathtext(tmp_path, text):
    """A swept text value and a reference's name with `$` (matplotlib's mathtext) draw as written."""
    summary = pd.DataFrame(
        {"setting": [text, "plain"], "reference": [text, text], "method": ["pid", "pid"], "rmse_deg": [1.0, 2.0]}
    )
    save_figure(sweep_figure(summary, "setting"), tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").stat().st_size > 0
