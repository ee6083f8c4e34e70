"""The mission folder that ``plan --mission DIR`` writes: the mission file (``mission.json``,
:mod:`quadload_drake.mission.mission_file`), the plan's 50 Hz setpoints and its figure."""

from pathlib import Path

from quadload_drake.common.outputs import json_text, write_all
from quadload_drake.mission.mission_file import MISSION_NAME, mission_data
from quadload_drake.report.figures import figure_png, swing_figure

__all__ = ["mission_files", "write_mission"]

SETPOINTS_NAME = "setpoints.csv"
PLOT_NAME = "plan.png"


def mission_files(
    folder, lab, loes, mission_plan, *, tracker=None, evidence=None, source=None
) -> dict:
    """``{path: content}`` of a mission folder: ``mission.json``, and unless refused the plan's
    50 Hz ``setpoints.csv`` (``plan --csv``'s columns and ``z_r``, the cruise altitude) and its
    figure ``plan.png``."""
    folder = Path(folder)
    files = {
        folder / MISSION_NAME: json_text(
            mission_data(lab, loes, mission_plan, tracker=tracker, evidence=evidence, source=source)
        )
    }
    if not mission_plan.refused:
        plan = mission_plan.plan
        files[folder / SETPOINTS_NAME] = plan.setpoints_csv(z_r=mission_plan.z_cruise)
        files[folder / PLOT_NAME] = figure_png(swing_figure([(plan, {"color": "tab:green"})]))
    return files


def write_mission(
    dir_or_path, lab, loes, mission_plan, *, tracker=None, evidence=None, source=None
):
    """Write the mission: into the folder ``dir_or_path`` (``mission_files``), or only its
    mission file when ``dir_or_path`` names a ``.json`` file. All or nothing; the paths."""
    target = Path(dir_or_path)
    if target.suffix == ".json":
        return write_all(
            {
                target: json_text(
                    mission_data(
                        lab, loes, mission_plan, tracker=tracker, evidence=evidence, source=source
                    )
                )
            }
        )
    return write_all(
        mission_files(
            target, lab, loes, mission_plan, tracker=tracker, evidence=evidence, source=source
        )
    )
