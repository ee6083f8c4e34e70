"""The ``plan`` and ``figures`` verbs: outputs after success only, one-line errors, exit 2."""

import json

import pytest

from quadload_drake.cli import main


def spec_file(tmp_path, swing):
    path = tmp_path / "spec.yaml"
    path.write_text("swing:\n" + "".join(f"  {k}: {v}\n" for k, v in swing.items()))
    return str(path)


INFEASIBLE = {
    "tF=0.8s": lambda tmp: ["--tf", "0.8"],
    "x_F outside bounds": lambda tmp: ["--spec", spec_file(tmp, {"xf": "[1.2, 2.0, 0.8, 0.0]"})],
    "|u|<=0.5": lambda tmp: ["--spec", spec_file(tmp, {"u_min": -0.5, "u_max": 0.5})],
    "Eq 7 on a 0.72 m cable, |u|<=1.8": lambda tmp: [
        "--model",
        "pendulum",
        "--spec",
        spec_file(tmp, {"cable_length": 0.72, "u_min": -1.8, "u_max": 1.8}),
    ],
}


@pytest.mark.parametrize("name", list(INFEASIBLE))
def test_infeasible_spec_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, name):
    out = tmp_path / "out"
    out.mkdir()
    args = INFEASIBLE[name](tmp_path)
    code = main(
        [
            "plan",
            *args,
            "--json",
            str(out / "p.json"),
            "--csv",
            str(out / "p.csv"),
            "--plot",
            str(out / "p.png"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "infeasible" in err and "reports" in err
    assert list(out.iterdir()) == []


def test_unknown_solver_lists_the_available_ones(capsys):
    assert main(["plan", "--solver", "gurobi"]) == 2
    err = capsys.readouterr().err
    assert "gurobi" in err and "clarabel" in err and "snopt" in err


def test_unknown_spec_key_is_named(tmp_path, capsys):
    assert main(["plan", "--spec", spec_file(tmp_path, {"x_final": "[0, 0, 0, 0]"})]) == 2
    assert "swing.x_final" in capsys.readouterr().err


def test_an_infinite_cable_is_bad_input_not_a_plan_of_nan(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    assert (
        main(
            [
                "plan",
                "--model",
                "pendulum",
                "--spec",
                spec_file(tmp_path, {"cable_length": ".inf"}),
                "--csv",
                str(csv),
            ]
        )
        == 2
    )
    assert "cable_length" in capsys.readouterr().err and not csv.exists()


def test_plan_writes_json_csv_and_plot(tmp_path):
    paths = [tmp_path / n for n in ("p.json", "p.csv", "p.png")]
    assert (
        main(
            [
                "plan",
                "--preset",
                "paper",
                "--y0",
                "-1",
                "--tf",
                "3",
                "--json",
                str(paths[0]),
                "--csv",
                str(paths[1]),
                "--plot",
                str(paths[2]),
            ]
        )
        == 0
    )
    summary = json.loads(paths[0].read_text())
    for key in (
        "success",
        "cost",
        "tf",
        "solver",
        "solve_time_s",
        "terminal_error",
        "max_bound_violation",
    ):
        assert key in summary
    assert summary["success"] and summary["tf"] == 3.0 and summary["solver"] == "closed form"
    assert paths[1].read_text().startswith("t,y_r,yd_r,ydd_r,y_e_pred\n")
    assert paths[2].read_bytes()[:4] == b"\x89PNG"


def test_free_tf_range_from_the_cli(capsys):
    assert main(["plan", "--loes=-1.3477,4.1268,0.0634", "--tf-range", "4,6", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["tf"] == pytest.approx(6.0, abs=0.01)


def test_figures_fig7_writes_one_png(tmp_path):
    assert main(["figures", "--fig7", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fig7.png").read_bytes()[:4] == b"\x89PNG"


def test_negative_gain_needs_no_equals_sign(capsys):
    """`--loes -1.35,4.13,0.06` reads as a value (K < 0 is the usual sign)."""
    assert main(["plan", "--loes", "-1.3477,4.1268,0.0634", "--json", "-"]) == 0
    assert '"success": true' in capsys.readouterr().out


@pytest.mark.parametrize("tf", ["31", "1e6"])
def test_a_swing_up_beyond_the_stated_longest_is_bad_input_at_once(tf, capsys):
    """t_F is bounded (30 s): a huge one is one line and exit 2, not all the memory."""
    assert main(["plan", "--tf", tf]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "longest swing-up planned, 30 s" in err


def test_the_pendulum_plan_reports_its_convex_solver(capsys):
    assert main(["plan", "--model", "pendulum", "--json", "-"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["solver"], summary["method"], summary["converged"]) == (
        "closed form",
        "SCP",
        True,
    )
