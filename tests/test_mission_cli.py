"""demo and fly: bad input is one line, exit status 2, nothing written."""

import json

import pytest

from quadload_drake.cli import main


def one_line_error(capsys):
    err = capsys.readouterr().err
    return err.count("\n") == 1 and "Traceback" not in err


def test_demo_never_overwrites_an_earlier_run(tmp_path, capsys):
    (tmp_path / "report.json").write_text("{}")
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert one_line_error(capsys)
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_demo_rejects_a_bad_world(tmp_path, capsys):
    world = tmp_path / "w.yaml"
    world.write_text("mission: {tracker: pid}\n")
    out = tmp_path / "out"
    assert main(["demo", "--world", str(world), "--out", str(out)]) == 2
    assert one_line_error(capsys) and not out.exists()


@pytest.mark.parametrize(
    "text",
    [
        "",
        "t,y_r\n0,0\n",
        "t,y_r,yd_r,ydd_r,y_e_pred\n0,0,0,0,x\n",
        "t,y_r,yd_r,ydd_r,y_e_pred\n0,0,0,0,0\n0,0,0,0,0\n",
    ],
)
def test_fly_rejects_a_bad_plan(text, tmp_path, capsys):
    plan = tmp_path / "plan.csv"
    plan.write_text(text)
    out = tmp_path / "fly.json"
    assert main(["fly", "--plan", str(plan), "--loes", "-1,3.1,0.01", "--json", str(out)]) == 2
    assert one_line_error(capsys) and not out.exists()


@pytest.mark.slow
def test_the_readmes_setpoint_file_is_judged_with_tvlqr_where_the_world_flies_replan(
    tmp_path, capsys
):
    """Quick start steps 3 and 4: the world's tracker, replan, re-solves on its own plan's spec,
    which a setpoint file does not carry, so the file is judged (and refused: the paper's x_F
    leaves too little clearance here) with tvlqr; replan asked for by name is bad input."""
    plan, loes = tmp_path / "plan.csv", "-0.976,3.11,0.0056"
    assert main(["plan", "--loes", loes, "--csv", str(plan)]) == 0
    out = tmp_path / "outcome.json"
    assert main(["fly", "--plan", str(plan), "--loes", loes, "--json", str(out)]) == 3
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and outcome["tracker"] == "tvlqr"
    capsys.readouterr()
    named = tmp_path / "named.json"
    assert (
        main(
            [
                "fly",
                "--plan",
                str(plan),
                "--loes",
                loes,
                "--tracker",
                "replan",
                "--json",
                str(named),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "setpoint file" in err and not named.exists()


def test_fly_rejects_a_bad_loes(tmp_path, capsys):
    out = tmp_path / "fly.json"
    assert main(["fly", "--loes", "-1,0,0.01", "--json", str(out)]) == 2
    assert one_line_error(capsys) and not out.exists()


def test_a_gap_the_vehicle_cannot_fit_is_refused_before_take_off(tmp_path, capsys):
    """A 0.1 m gap: exit 3, the outcome says refused with the binding check and no clearance,
    and nothing was flown (so nothing touched the wall)."""
    import json

    world = tmp_path / "w.yaml"
    world.write_text("window: {gap_bottom: 1.4, gap_height: 0.1}\n")
    out = tmp_path / "fly.json"
    assert main(["fly", "--world", str(world), "--loes", "-1,3.13,0.01", "--json", str(out)]) == 3
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and not outcome["passed"] and outcome["min_clearance_m"] is None
    assert "clearance" in outcome["reason"] and outcome["contacts"] == []
    assert "REFUSED" in capsys.readouterr().out


@pytest.mark.parametrize(
    "z, why", [("2.5", "outside the gap"), ("0.5", "outside the gap"), ("-1", "outside the gap")]
)
def test_fly_rejects_an_altitude_outside_the_gap(z, why, tmp_path, capsys):
    out = tmp_path / "fly.json"
    assert main(["fly", "--loes", "-1,3.13,0.01", "--z", z, "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and why in err and not out.exists()


def test_fly_rejects_an_altitude_that_puts_the_load_below_the_ground(tmp_path, capsys):
    world = tmp_path / "w.yaml"
    world.write_text("window: {gap_bottom: 0.2, gap_height: 1.0}\nhover: {z: 1.5}\n")
    out = tmp_path / "fly.json"
    assert (
        main(
            [
                "fly",
                "--world",
                str(world),
                "--loes",
                "-1,3.13,0.01",
                "--z",
                "0.9",
                "--json",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "below the ground" in err and not out.exists()


@pytest.mark.slow
def test_a_demo_that_is_refused_exits_3_and_reports_why(tmp_path):
    """The 0.1 m gap: the demo identifies and plans, refuses before stage II, flies nothing (no
    Fig 8, no replay), and its report says refused with the reason and no clearance."""
    import json

    world = tmp_path / "w.yaml"
    world.write_text("window: {gap_bottom: 1.4, gap_height: 0.1}\n")
    out = tmp_path / "demo"
    assert main(["demo", "--world", str(world), "--out", str(out)]) == 3
    report = json.loads((out / "report.json").read_text())
    assert report["refused"] and not report["passed"] and report["min_clearance_m"] is None
    assert "clearance" in report["reason"]
    assert not (out / "fig8.png").exists() and not (out / "replay.html").exists()
    assert "REFUSED" in (out / "report.md").read_text()


def test_fly_plan_flies_the_setpoint_files_constant_z_r(tmp_path, capsys):
    """plan --mission's setpoints.csv carries z_r, the cruise altitude: fly --plan takes it as
    its altitude (an explicit --z wins); a z_r that varies is bad input, nothing written."""
    plan, loes = tmp_path / "plan.csv", "-0.976,3.11,0.0056"
    assert main(["plan", "--loes", loes, "--csv", str(plan)]) == 0
    header, *rows = plan.read_text().splitlines()
    with_z = tmp_path / "with_z.csv"
    with_z.write_text("\n".join([header + ",z_r"] + [r + ",1.6" for r in rows]) + "\n")
    for extra, z in (([], 1.6), (["--z", "1.55"], 1.55)):
        out = tmp_path / f"o{z}.json"
        main(
            [
                "fly",
                "--plan",
                str(with_z),
                "--loes",
                loes,
                "--tracker",
                "tvlqr",
                *extra,
                "--json",
                str(out),
                "--quiet",
            ]
        )
        assert json.loads(out.read_text())["z_cruise"] == z
    varying = tmp_path / "varying.csv"
    varying.write_text(
        "\n".join([header + ",z_r"] + [f"{r},{1.5 + 1e-3 * (k % 2)}" for k, r in enumerate(rows)])
        + "\n"
    )
    out = tmp_path / "varying.json"
    capsys.readouterr()
    assert main(["fly", "--plan", str(varying), "--loes", loes, "--json", str(out)]) == 2
    assert one_line_error(capsys) and not out.exists()
