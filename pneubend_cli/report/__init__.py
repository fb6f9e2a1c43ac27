"""`report.html`: one self-contained page per result directory, rebuilt from its saved files alone.

How it is built, so that a new kind of directory is one small module:

- `page` holds the building blocks — `Table` (of `Cell`s: bold for the best, muted for
  another source's row), `Figure` (an inlined SVG from `svg_figure`), `Paragraph`,
  `Facts` (label: value pairs), `Preformatted`, `Collapsible` — grouped into `Section`s of
  a `Report`, and `render`, the only code that writes HTML (it escapes every text).
- `common` reads a directory's files with clear errors and builds what kinds share: the
  metric table beside the paper's published values (`metric_table`), the resolved
  config (`config_section`) and the provenance from the manifest (`provenance_section`).
- A kind is a function `<kind>_report(directory, manifest, drawn) -> Report` in its own module
  `report/<kind>.py` (`compare`, `sweep`, `tune`, `robust`, `imported`), named in `KINDS`
  after the manifest's `kind` and imported only when its page is built (a robust report's
  statistics load nothing for a compare's page). It reads its tables from
  the directory's CSV files and draws its figures with the project's plotting functions
  (`pneubend_cli.plots`), which build figures from saved data.

To add a kind (identify, say): write `report/<kind>.py` with its
`<kind>_report(directory, manifest, drawn)`, put `"kind": "<kind>"` in the directory's
manifest, add it to `KINDS`, and call `write_report(directory)` when the command's work
has completed.

A report is written only for a directory whose manifest says `"status": "completed"`;
a directory that did not complete has no summary to stand on, and a page of half its
runs would read as the whole result. `pneubend report` on one says so and exits 2.
"""

import importlib
from pathlib import Path

from pneubend_cli.core.errors import InputError, a_or_an
from pneubend_cli.core.output_dirs import replace_output
from pneubend_cli.core.rundir import read_manifest
from pneubend_cli.core.stop_signals import signals_held
from pneubend_cli.report.page import render

REPORT_NAME = "report.html"
KINDS = ("compare", "sweep", "tune", "robust", "imported")


def write_report(directory: Path, drawn: dict[str, str] | None = None) -> Path:
    """Build `directory/report.html` from the directory's saved files; returns its path.

    `drawn`: the figures the command just drew from the same data, as SVG by the file name it saved them under
    (`page.keep_figure`); the page draws the others itself, so no figure is drawn twice.
    """
    manifest = read_manifest(directory, "a compare, sweep, tune, robust or imported directory")
    kind = directory_kind(manifest)
    if kind not in KINDS:
        raise InputError(
            f"{directory}: no report for {a_or_an(kind)} directory; reports are made for {', '.join(KINDS)} directories"
        )
    status = manifest.get("status")
    if status != "completed":
        raise InputError(
            f"{directory}: status {status!r} in manifest.json; a report is made only once the work completed"
        )
    path = directory / REPORT_NAME
    with signals_held():  # a command's report follows its recorded ending: a stop signal waits for the page
        build = getattr(importlib.import_module(f"{__name__}.{kind}"), f"{kind}_report")
        page = render(build(directory, manifest, drawn or {}))
        replace_output(path, page.encode("utf-8"))  # a reader never sees half a page; never written through a link
    return path


def directory_kind(manifest: dict) -> str:
    """The manifest's `kind`; directories written before manifests named it are told apart by their keys."""
    if "kind" in manifest:
        return str(manifest["kind"])
    if "axes" in manifest:
        return "sweep"
    if "method" in manifest:
        return "run"
    if "methods" in manifest:
        return "compare"
    return "unknown"
