"""A method named twice (by -m and by a config path a --params file, --set, --fix or a sweep sets) is refused,
naming both, before anything is written: either would otherwise run silently in place of the other."""

import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app

SET_BESIDE_M = [
    ["run", "paper", "-m", "pid"],
    ["compare", "paper", "-m", "pid", "-m", "two_dof"],
    ["robust", "paper", "-n", "2", "-m", "pid"],
    ["tune", "paper", "-m", "pid", "--train", "short_30s", "--trials", "2"],
]


@pytest.mark.parametrize("command", SET_BESIDE_M, ids=lambda c: c[0])
@pytest.mark.parametrize(
    "setting", ["controller.method=ff_static", "controller={method: ff_static}", "controller.method=pid"]
)
def test_set_of_the_method_beside_m_is_refused_naming_both(tmp_path, command, setting):
    done = CliRunner().invoke(app, [*command, "--set", setting, "--out", str(tmp_path / "out")])
    assert done.exit_code == 2, done.output
    assert f"--set {setting}" in done.stderr and "--method pid" in done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", [c for c in SET_BESIDE_M if c[0] != "robust"], ids=lambda c: c[0])
@pytest.mark.parametrize("params", ["controller:\n  method: ff_static\n", "controller.method: two_dof\n"])
def test_a_params_file_naming_the_method_beside_m_is_refused_naming_both(tmp_path, command, params):
    params_file = tmp_path / "params.yaml"
    params_file.write_text(params)
    done = CliRunner().invoke(app, [*command, "--params", str(params_file), "--out", str(tmp_path / "out")])
    assert done.exit_code == 2, done.output
    assert str(params_file) in done.stderr and "--method pid" in done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("options", "flag"),
    [
        (["--set", "controller.method=pid,two_dof", "-m", "pid"], "--set controller.method"),
        (["--set", "controller.method=pid,two_dof"], "--set controller.method"),
        (["--set", "controller={method: pid},{method: ff_static}", "-m", "pid"], "--set controller"),
        (["--set", "seed=1,2", "--fix", "controller.method=pid", "-m", "pid"], "--fix controller.method=pid"),
    ],
)
def test_a_sweep_or_fix_of_the_method_is_refused_naming_it_and_m(tmp_path, options, flag):
    done = CliRunner().invoke(app, ["sweep", "paper", *options, "--out", str(tmp_path / "out")])
    assert done.exit_code == 2, done.output
    assert flag in done.stderr and "-m" in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_controller_sweep_without_the_method_and_a_set_of_other_fields_are_taken():
    from pneubend_cli.cli.app import load
    from pneubend_cli.config.controller import Method
    from pneubend_cli.config.shipped import config_file
    from pneubend_cli.experiment.sweep import check_method_not_set, parse_axis

    check_method_not_set([parse_axis("controller={dt_s: 0.002},{dt_s: 0.004}")], ["seed=3"], [Method.PID])
    loaded = load(config_file("paper"), ["seed=7"], methods=[Method.FF_STATIC, Method.PID])
    assert loaded.config.seed == 7
    assert loaded.config.controller.method is load(config_file("paper"), None).config.controller.method
