"""Every verb, every output path: checked before the work, written all or none, one exit code
per meaning, and the small contracts of the command line (``--version``, ``--world``, messages)."""

import argparse
import importlib
import json
import os
import re
import stat

import pytest

from quadload_drake import cli
from quadload_drake.commands import demo
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.identification.logs import write_log
from quadload_drake.identification.synthetic import synthetic_log
from quadload_drake.planning.setpoints import read_setpoints

UNWRITABLE = "/proc/quadload-drake/out"  # no file can be made under /proc, not even by root


def one_line(capsys):
    err = capsys.readouterr().err
    return err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "--out", UNWRITABLE],
        ["idflight", "--csv", UNWRITABLE + ".csv"],
        ["idflight", "--csv", "{tmp}/id.csv", "--json", UNWRITABLE + ".json"],
        ["identify", "{log}", "--json", UNWRITABLE + ".json"],
        ["plan", "--csv", UNWRITABLE + ".csv"],
        ["plan", "--csv", "{tmp}/plan.csv", "--json", UNWRITABLE + ".json"],
        ["fly", "--loes", "-1,3.13,0.01", "--json", UNWRITABLE + ".json"],
        ["sweep", "--trials", "1", "--json", UNWRITABLE + ".json"],
        ["diagrams", "--out", UNWRITABLE],
        ["figures", "--fig7", "--out", UNWRITABLE],
    ],
)
def test_an_unwritable_output_is_bad_input_before_any_work_and_nothing_is_written(
    argv, tmp_path, capsys
):
    log = tmp_path / "log.csv"
    log.write_text("t,y_Q,z_Q,y_P,z_P\n")
    argv = [a.format(tmp=tmp_path, log=log) for a in argv]
    assert cli.main(argv) == 2
    assert one_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]  # the other output neither


@pytest.mark.parametrize(
    "argv",
    [
        ["identify", "{log}", "--json", "{log}"],
        ["identify", "{log}", "--json", "{tmp}/both.png", "--plot", "{tmp}/both.png"],
        ["identify", "{log}", "--json", "{tmp}/linked.csv"],
        ["plan", "--csv", "{tmp}/plan.out", "--json", "{tmp}/plan.out"],
        ["plan", "--spec", "{tmp}/spec.yaml", "--json", "{tmp}/spec.yaml"],
        ["fly", "--plan", "{plan}", "--json", "{plan}"],
        ["idflight", "--csv", "{tmp}/id.out", "--json", "{tmp}/id.out"],
        ["sweep", "--trials", "1", "--world", "{tmp}/world.yaml", "--json", "{tmp}/world.yaml"],
        ["sweep", "--trials", "1", "--out", "{tmp}/sweep", "--json", "{tmp}/sweep/summary.json"],
    ],
)
def test_an_output_that_is_an_input_or_another_output_is_bad_input(argv, tmp_path, capsys):
    """A run never writes over what it reads (also through a link) nor two results into one
    file: one line, exit 2, before any work, the inputs as they were (each would do: the log
    identifies, the plan flies, the spec plans, the world is the default)."""
    log = write_log(tmp_path / "log.csv", synthetic_log(PAPER_LOES, f_max=0.7))
    spec, world, plan = tmp_path / "spec.yaml", tmp_path / "world.yaml", tmp_path / "plan.csv"
    spec.write_text("swing: {tf_min: 5.0, tf_max: 5.0}\n")
    world.write_text("{}\n")
    assert cli.main(["plan", "--preset", "paper", "--csv", str(plan)]) == 0
    (tmp_path / "linked.csv").symlink_to(log)
    inputs = (log, spec, world, plan)
    before = {p.name: p.read_text() for p in inputs}
    capsys.readouterr()
    assert cli.main([a.format(tmp=tmp_path, log=log, plan=plan) for a in argv]) == 2
    assert one_line(capsys)
    assert {p.name: p.read_text() for p in inputs} == before
    assert not any(
        p.suffix in (".out", ".png", ".json") or p.name == "sweep" for p in tmp_path.iterdir()
    )


def test_an_output_through_a_link_writes_the_file_it_points_to(tmp_path):
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("old")
    link.symlink_to(target)
    assert cli.main(["plan", "--preset", "paper", "--csv", str(link)]) == 0
    assert link.is_symlink() and target.read_text().startswith("t,")


def test_an_output_that_is_a_pipe_or_a_device_is_bad_input(tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path in (fifo, "/dev/null"):
        assert cli.main(["plan", "--preset", "paper", "--csv", str(path)]) == 2
        assert one_line(capsys)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_demo_into_an_existing_file_is_bad_input(tmp_path, capsys):
    target = tmp_path / "report"
    target.write_text("mine")
    assert cli.main(["demo", "--out", str(target)]) == 2
    assert one_line(capsys) and target.read_text() == "mine"


def test_two_demos_started_in_the_same_second_get_two_folders(tmp_path, monkeypatch):
    """The default folder is out/<timestamp>, reserved at the start; the second is -2."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(demo.time, "strftime", lambda fmt: "20261215-120000")
    folders = []

    def fake_mission(scenario, **_):
        raise KeyboardInterrupt  # stop after the folder is chosen (and see that it is let go)

    monkeypatch.setattr(demo, "run_mission", fake_mission)
    assert cli.main(["demo"]) == 130
    assert not (tmp_path / "out" / "20261215-120000").exists()  # empty, so removed
    (tmp_path / "out" / "20261215-120000").mkdir(parents=True)  # a demo running there
    (tmp_path / "out" / "20261215-120000" / "report.json").write_text("{}")

    def fake_mission_2(scenario, **_):
        folders.extend(p.name for p in (tmp_path / "out").iterdir())
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "run_mission", fake_mission_2)
    assert cli.main(["demo"]) == 130
    assert sorted(folders) == ["20261215-120000", "20261215-120000-2"]


@pytest.mark.parametrize("solver", ["Clarabel", "OSQP", "clarabel"])
def test_solver_names_are_case_insensitive(solver, tmp_path):
    out = tmp_path / "plan.json"
    assert cli.main(["plan", "--solver", solver, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["solver"].lower() == solver.lower()


def test_a_convex_solver_named_for_the_pendulum_plans_it_by_convex_iterations(tmp_path):
    out = tmp_path / "plan.json"
    assert (
        cli.main(["plan", "--model", "pendulum", "--solver", "CLARABEL", "--json", str(out)]) == 0
    )
    summary = json.loads(out.read_text())
    assert (summary["solver"], summary["method"], summary["converged"]) == (
        "closed form",
        "SCP",
        True,
    )


@pytest.mark.parametrize("verb", [["plan"], ["identify", "{log}"]])
def test_a_figure_must_be_named_png(verb, tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text("t,y_Q,z_Q,y_P,z_P\n")
    argv = [a.format(log=log) for a in verb] + ["--plot", str(tmp_path / "fig.xyz")]
    assert cli.main(argv) == 2
    assert one_line(capsys) and not (tmp_path / "fig.xyz").exists()


@pytest.mark.parametrize(
    "argv",
    [["plan", "--loes", ""], ["plan", "--solver="], ["fly", "--loes", "", "--json", "x.json"]],
)
def test_an_option_given_an_empty_value_is_bad_input_not_its_default(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "empty value" in err


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("quadload-drake ")


@pytest.mark.parametrize(
    "verb", ["demo", "fly", "sweep", "idflight", "identify", "plan", "figures", "diagrams", "world"]
)
def test_every_verb_that_flies_plans_or_draws_takes_a_world_and_states_the_exit_codes(verb, capsys):
    with pytest.raises(SystemExit):
        cli.main([verb, "--help"])
    text = capsys.readouterr().out
    assert "--world" in text and "3 refused before take-off" in text


def test_diagrams_draw_the_given_world(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text("command_link: {delay_s: 0.0}\n")  # no link delay: no delay system
    assert cli.main(["diagrams", "--world", str(world), "--out", str(tmp_path / "d")]) == 0
    assert "command_link" not in (tmp_path / "d" / "window_flight.dot").read_text()


@pytest.mark.parametrize(
    "text, message",
    [
        ("cable: {length: [1.0, }\n", "line 1, column 23"),
        ("cable: {length: .inf}\n", "must be a finite positive number, got inf"),
    ],
)
def test_world_file_messages_name_the_place_and_the_problem(text, message, tmp_path, capsys):
    world = tmp_path / "w.yaml"
    world.write_text(text)
    assert cli.main(["world", "--world", str(world)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@pytest.mark.parametrize(
    "rows, message",
    [
        (["0,0,0,0,0", "0.02,0,0,0,nan"], "line 3, column 'y_e_pred': nan is not finite"),
        (["0,0,0,0,0", "0.02,0,x,0,0"], "line 3, column 'yd_r': 'x' is not a number"),
        (["0,0,0,0,0", "5,1,0,0,0"], "5 s apart"),
        (["0,0,0,0,0", "0.02,0,0,0,0"], "lasts 0.02 s"),
    ],
)
def test_a_plan_csv_message_names_the_line_and_the_problem(rows, message, tmp_path, capsys):
    plan = tmp_path / "plan.csv"
    plan.write_text("\n".join(["t,y_r,yd_r,ydd_r,y_e_pred"] + rows) + "\n")
    out = tmp_path / "fly.json"
    assert cli.main(["fly", "--plan", str(plan), "--loes", "-1,3.13,0.01", "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not out.exists()


def test_setpoints_written_every_tenth_of_a_second_are_read_despite_rounding(tmp_path):
    """0.1 s is the widest step a swing allows; decimal times 0.1 apart differ by 0.1 ± 1e-16."""
    plan = tmp_path / "plan.csv"
    plan.write_text(
        "t,y_r,yd_r,ydd_r,y_e_pred\n" + "".join(f"{k / 10:.1f},0,0,0,0\n" for k in range(51))
    )
    assert read_setpoints(plan).tf == 5.0


def test_an_internal_error_is_not_a_failed_flight(monkeypatch, capsys):
    """A bug gives its traceback and exit 70, never 1 (which means flown and failed)."""
    from quadload_drake.commands import world as world_verb

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(world_verb, "run", broken)
    assert cli.main(["world"]) == 70
    err = capsys.readouterr().err
    assert "ZeroDivisionError" in err and "internal error" in err


@pytest.mark.parametrize("loes", ["1,inf,0.1", "1,4,inf", "0,4,0.1", "nan,4,0.1"])
def test_a_loes_that_is_not_finite_or_has_no_gain_is_bad_input(loes, tmp_path, capsys):
    out = tmp_path / "fly.json"
    assert cli.main(["fly", "--loes", loes, "--json", str(out)]) == 2
    assert one_line(capsys) and not out.exists()


def test_the_swing_up_starts_on_a_command_tick(tmp_path, capsys):
    world = tmp_path / "w.yaml"
    world.write_text("mission: {start: 3.01}\n")
    assert cli.main(["world", "--world", str(world)]) == 2
    assert "whole number of command periods" in capsys.readouterr().err


def test_a_negative_number_list_after_an_option_is_its_value(capsys):
    """``--loes -1.35,4.1,0.06`` (a LOES with K < 0) plans as ``--loes=-1.35,4.1,0.06`` does;
    argparse alone would read the list as an unknown option."""
    plans = []
    for argv in (["--loes", "-1.35,4.1,0.06", "--y0", "-1"], ["--loes=-1.35,4.1,0.06", "--y0=-1"]):
        assert cli.main(["plan", *argv, "--json", "-"]) == 0
        plan = json.loads(capsys.readouterr().out)
        plans.append({k: v for k, v in plan.items() if not k.endswith("_time_s")})
    assert plans[0] == plans[1] and plans[0]["y0"] == -1.0


def test_a_word_after_an_option_that_is_not_a_negative_number_stays_a_word(capsys):
    """``--plot -x.png`` is not joined: argparse reads ``-x.png`` as an option, and says so."""
    argv = ["identify", "log.csv", "--columns", "t=time", "--plot", "-x.png"]
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    assert "argument --plot: expected one argument" in capsys.readouterr().err


def test_the_verbs_and_the_report_choose_no_matplotlib_backend():
    import subprocess
    import sys

    code = (
        "import sys, quadload_drake.report.mission_report, quadload_drake.commands.figures, "
        "quadload_drake.commands.identify, quadload_drake.commands.plan; "
        "assert 'matplotlib.pyplot' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _options(help_text):
    return set(re.findall(r"(?<![\w-])(--[a-z][\w-]*)", help_text)) - {"--help"}


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_verb_parses_the_options_of_its_own_module(verb, capsys):
    """The verb's help lists exactly the options its ``commands`` module declares."""
    own = argparse.ArgumentParser(prog=verb)
    importlib.import_module(f"quadload_drake.commands.{verb}").add_arguments(own)
    with pytest.raises(SystemExit) as exit_:
        cli.main([verb, "--help"])
    text = capsys.readouterr().out
    assert exit_.value.code == 0 and text.startswith(f"usage: quadload-drake {verb}")
    assert _options(text) == _options(own.format_help()) != set()
