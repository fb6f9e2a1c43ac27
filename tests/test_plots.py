"""Figures checked through their matplotlib objects: lines, labels with units, legends, series, size."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from pneubend_cli.plots.hysteresis import deadzones_figure, fit_figure, hysteresis_figure, loop_figure
from pneubend_cli.plots.style import COLUMN_WIDTH_IN, METHOD_COLORS, STYLE, Trace, save_figure
from pneubend_cli.plots.tracking import error_figure, gains_figure, pressure_figure, tracking_figure

T = np.arange(0.0, 10.0, 0.002)


def tracking_log(offset=0.0, adapt_kp=False, adapt_kff=False):
    reference = 30 + 20 * np.sin(0.5 * T)
    angle = reference - 1.0 - offset
    return pd.DataFrame(
        {
            "t_s": T,
            "ref_deg": reference,
            "angle_deg": angle,
            "err_deg": reference - angle,
            "pressure_kpa": 2.5 * angle,
            "pressure_ref_kpa": 2.5 * reference,
            "kp_fb": 0.1 * (1 + (np.abs(np.sin(0.5 * T)) if adapt_kp else 0)),
            "kff": 0.005 * (1 + (np.abs(np.sin(0.5 * T)) if adapt_kff else 0)),
        }
    )


def legend_texts(fig: Figure) -> list[str]:
    (legend,) = fig.legends
    return [text.get_text() for text in legend.get_texts()]


def data_lines(ax):
    """Lines that draw data: not legend proxies (empty) nor zero lines (axhline, two points)."""
    return [line for line in ax.get_lines() if len(line.get_xdata()) > 2]


def test_tracking_overlays_runs_one_colour_per_method_with_the_error_below():
    traces = [Trace("PID", "PID", tracking_log()), Trace("2DoF", "2DoF", tracking_log(0.5))]
    fig = tracking_figure(traces, "short_30s")
    top, bottom = fig.axes
    assert len(data_lines(top)) == 3 and len(data_lines(bottom)) == 2  # reference + two runs; two errors
    assert [line.get_color() for line in data_lines(bottom)] == [METHOD_COLORS["PID"], METHOD_COLORS["2DoF"]]
    assert np.allclose(data_lines(bottom)[1].get_ydata(), 1.5)
    assert top.get_ylabel() == "bending angle [deg]" and bottom.get_xlabel() == "time [s]"
    assert bottom.get_ylabel() == "error [deg]"
    assert legend_texts(fig) == ["reference", "PID", "2DoF"]
    assert fig.legends[0].get_title().get_text() == "short_30s"
    assert fig.get_size_inches()[0] == pytest.approx(COLUMN_WIDTH_IN)


def test_legend_sits_above_the_axes_not_over_the_data():
    fig = tracking_figure([Trace("PID", "PID", tracking_log())])
    fig.canvas.draw()
    legend_box = fig.legends[0].get_window_extent()
    for ax in fig.axes:
        assert legend_box.y0 >= ax.get_window_extent().y1 - 1


def test_a_repeated_method_keeps_its_colour_and_changes_its_line():
    traces = [Trace("PID (a)", "PID", tracking_log()), Trace("PID (b)", "PID", tracking_log(1.0))]
    lines = data_lines(error_figure(traces).axes[0])
    assert [line.get_color() for line in lines] == [METHOD_COLORS["PID"]] * 2
    assert lines[0].get_linestyle() != lines[1].get_linestyle()


def test_pressure_figure_draws_each_run_in_its_own_panel_on_shared_axes():
    """Five methods' P and P_d overlaid would hide one another: each run gets a panel, in its colour, with
    P solid and P_d dotted, and the key names the two line styles once."""
    labels = ["PID", "FF-static", "FF-adaptive", "FB-adaptive", "2DoF"]
    traces = [Trace(label, label, tracking_log(0.2 * k)) for k, label in enumerate(labels)]
    fig = pressure_figure(traces)
    assert len(fig.axes) == 5
    for ax, trace in zip(fig.axes, traces):
        lines = data_lines(ax)
        assert [line.get_linestyle() for line in lines] == [":", "-"]
        assert {line.get_color() for line in lines} == {METHOD_COLORS[trace.method]}
        assert np.allclose(lines[0].get_ydata(), trace.log["pressure_ref_kpa"])
        assert np.allclose(lines[1].get_ydata(), trace.log["pressure_kpa"])
        assert ax.get_ylabel() == f"{trace.label}\n[kPa]"
        assert ax.get_shared_y_axes().joined(ax, fig.axes[0]) and ax.get_shared_x_axes().joined(ax, fig.axes[0])
    assert legend_texts(fig) == ["$P$ (measured)", "$P_d$ (reference)"]
    single = pressure_figure([Trace("PID", "PID", tracking_log())])
    assert len(single.axes) == 1 and single.axes[0].get_ylabel() == "pressure [kPa]"
    assert legend_texts(single) == ["$P$ (measured)", "$P_d$ (reference)"]


def test_gains_figure_draws_the_ratios_that_adapt_and_the_reference_on_a_second_axis():
    pid = Trace("PID", "PID", tracking_log())
    fb = Trace("FB-adaptive", "FB-adaptive", tracking_log(adapt_kp=True))
    ff = Trace("FF-adaptive", "FF-adaptive", tracking_log(adapt_kff=True))
    two_dof = Trace("2DoF", "2DoF", tracking_log(adapt_kp=True, adapt_kff=True))
    fig = gains_figure([pid, fb, ff])
    ratios, reference = fig.axes
    lines = data_lines(ratios)
    assert len(lines) == 2  # FB of FB-adaptive, FF of FF-adaptive; PID adapts nothing
    assert [line.get_linestyle() for line in lines] == ["-", "--"]
    assert lines[0].get_ydata()[0] == pytest.approx(1.0) and max(lines[1].get_ydata()) == pytest.approx(2.0, rel=1e-3)
    assert len(data_lines(reference)) == 1 and reference.get_ylabel() == "reference angle [deg]"
    assert legend_texts(fig) == ["FB-adaptive FB $K_P/K_P(0)$", "FF-adaptive FF $K_{ff}/K_{ff}(0)$", "reference"]
    # With 2DoF in the group it is drawn alone (paper Fig. 8); a run without adaptation shows its flat ratios.
    assert legend_texts(gains_figure([pid, fb, two_dof])) == ["FB $K_P/K_P(0)$", "FF $K_{ff}/K_{ff}(0)$", "reference"]
    # PID has no feedforward: its K_ff is never drawn, only its (flat) K_P.
    alone = gains_figure([pid])
    assert len(data_lines(alone.axes[0])) == 1
    assert legend_texts(alone) == ["FB $K_P/K_P(0)$", "reference"]
    inverse = Trace("Inverse-FF", "Inverse-FF", tracking_log(adapt_kff=True))
    assert legend_texts(gains_figure([inverse])) == ["FB $K_P/K_P(0)$", "reference"]


def test_a_run_and_a_comparison_are_titled_the_same_by_run_compare_plot_and_the_api():
    """One method's figures carry its label and the reference; several methods share the reference alone."""
    from pneubend_cli.plots.tracking import figure_title

    one = [Trace("2DoF", "2DoF", tracking_log())]
    assert figure_title("short_30s", one) == "2DoF, short_30s"
    assert figure_title("short_30s", [*one, Trace("PID", "PID", tracking_log())]) == "short_30s"


def loop_log():
    pressure = np.concatenate([np.linspace(0, 100, 500), np.linspace(100, 0, 500)[1:]])
    angle = np.concatenate([0.3 * pressure[:500], 0.3 * pressure[500:] + 5 * np.sin(np.linspace(0, np.pi, 499))])
    return pd.DataFrame({"t_s": np.arange(pressure.size) * 0.1, "pressure_kpa": pressure, "angle_deg": angle})


def test_loop_marks_the_loading_and_unloading_branches():
    fig = loop_figure([Trace("identification", None, loop_log())])
    loading, unloading = data_lines(fig.axes[0])
    assert np.count_nonzero(~np.isnan(loading.get_ydata())) == 500
    assert np.count_nonzero(~np.isnan(unloading.get_ydata())) == 499
    assert legend_texts(fig) == ["loading", "unloading"]
    assert (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()) == ("pressure [kPa]", "bending angle [deg]")


def test_loop_of_tracking_runs_keeps_method_colours_and_marks_branches_by_line():
    fig = loop_figure([Trace("PID", "PID", loop_log()), Trace("2DoF", "2DoF", loop_log())])
    lines = data_lines(fig.axes[0])
    assert len(lines) == 4 and {line.get_color() for line in lines} == {METHOD_COLORS["PID"], METHOD_COLORS["2DoF"]}
    assert legend_texts(fig) == ["PID", "2DoF", "loading", "unloading"]


def test_hysteresis_figure_is_the_papers_fig_3():
    log = loop_log().assign(pressure_ref_kpa=lambda f: f["pressure_kpa"])
    fig = hysteresis_figure(Trace("identification", None, log))
    time_axis, loop_axis, angle_axis = fig.axes
    assert time_axis.get_title(loc="left") == "(a)" and loop_axis.get_title(loc="left") == "(b)"
    assert len(data_lines(time_axis)) == 2 and len(data_lines(angle_axis)) == 1 and len(data_lines(loop_axis)) == 2
    assert angle_axis.get_ylabel() == "bending angle [deg]" and time_axis.get_xlabel() == "time [s]"
    assert legend_texts(fig) == ["pressure reference", "pressure", "angle", "loading", "unloading"]


def test_deadzones_figure_has_a_marker_per_measured_reversal():
    table = pd.DataFrame(
        {
            "direction": ["up_to_down", "down_to_up", "up_to_down", "down_to_up"],
            "angle_deg": [60.0, 3.0, 30.0, 31.0],
            "pressure_kpa": [200.0, 5.0, 100.0, 50.0],
            "width_kpa": [33.0, 6.0, 24.0, np.nan],
            "rate_kpa_s": [10.0, 10.0, 20.0, 20.0],
        }
    )
    ax = deadzones_figure(table).axes[0]
    up, down = ax.get_lines()
    assert list(up.get_xdata()) == [60.0, 30.0] and list(up.get_ydata()) == [33.0, 24.0]
    assert list(down.get_xdata()) == [3.0]  # the reversal that never moved back is left out
    assert ax.get_xlabel() == "angle at the reversal [deg]" and ax.get_ylabel() == "dead-zone width [kPa]"


def test_fit_figure_shows_model_and_residual_with_their_rmse():
    log = loop_log()
    table = log.assign(model_deg=log["angle_deg"] + np.where(log.index < 600, 0.1, -0.2))
    table["segment"] = (table.index >= 600).astype(int)
    fig = fit_figure(table)
    loops, residual = fig.axes
    assert len(data_lines(loops)) == 3 and len(data_lines(residual)) == 2
    assert legend_texts(fig) == ["measured", "model, fitted (RMSE 0.1 deg)", "model, held out (RMSE 0.2 deg)"]
    assert residual.get_ylabel() == "model - measured [deg]"


def test_csv_units_label_the_axes_with_the_column_names():
    from pneubend_cli.plots.style import AxisLabels

    labels = AxisLabels(pressure="p [bar]", angle="tip [mm]", time="sample [s]", input_name="p", output_name="tip")
    ax = deadzones_figure(pd.DataFrame(columns=["direction", "angle_deg", "pressure_kpa", "width_kpa"]), None, labels)
    assert ax.axes[0].get_xlabel() == "tip at the reversal [mm]"
    assert ax.axes[0].get_ylabel() == "dead-zone width [bar]"


def test_a_thinned_logs_line_is_drawn_without_gaps(tmp_path):
    """Every pixel column the error line spans holds some of its ink. Agg's path chunking (the
    `agg.path.chunksize` setting) drops the two segments around each chunk's end, which showed as gaps in
    figures of envelopes and thinned logs (a few hundred points a line) and not in those of full logs."""
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    t_s = np.arange(0.0, 30.0, 0.1)  # 30 s kept every 50th tick
    fig = error_figure([Trace("2DoF", "2DoF", pd.DataFrame({"t_s": t_s, "err_deg": t_s - 15.0}))])
    ax = fig.axes[0]
    (line,) = data_lines(ax)
    colour, scale = np.array(to_rgb(line.get_color())), STYLE["savefig.dpi"] / fig.dpi
    fig.canvas.draw()
    box = ax.get_window_extent()
    pixels = imread(save_figure(fig, tmp_path / "error.png"))[:, :, :3]
    top, bottom = pixels.shape[0] - int(box.y1 * scale), pixels.shape[0] - int(box.y0 * scale)
    ink = np.linalg.norm(pixels[top:bottom] - colour, axis=2) < 0.25  # the line, not the legend above the axes
    columns = np.flatnonzero(ink.any(axis=0))
    assert columns.size > 300
    assert np.setdiff1d(np.arange(columns[0], columns[-1]), columns).size == 0


SHORT_SINE = "references=[{kind: sine, name: s2, duration_s: 2}]"


def _pixels(path):
    import matplotlib.image

    return matplotlib.image.imread(path)


def test_plot_of_a_run_redraws_its_own_figures_identically_and_says_it_replaced_them(tmp_path):
    """`plot` of a run's log draws the figures `run` wrote, pixel for pixel (the same title, "2DoF, s2");
    drawn into the run directory itself it names every figure it replaced; into --out it replaces none."""
    from conftest import PAPER_CONFIG, only_dir, pneubend

    done = pneubend("run", PAPER_CONFIG, "-m", "two_dof", "--set", SHORT_SINE, "--out", tmp_path / "runs")
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path / "runs")
    written = {name: _pixels(run_dir / name) for name in ("tracking.png", "pressure.png", "gains.png")}
    redrawn = pneubend("plot", run_dir, "--out", tmp_path / "elsewhere")
    assert redrawn.returncode == 0 and "replaced" not in redrawn.stderr, redrawn.stderr
    for name, pixels in written.items():
        assert np.array_equal(_pixels(tmp_path / "elsewhere" / name), pixels), name
    in_place = pneubend("plot", run_dir)
    assert in_place.returncode == 0, in_place.stderr
    (notice,) = [line for line in in_place.stderr.splitlines() if "replaced" in line]
    assert str(run_dir) in notice and all(name in notice for name in written)
