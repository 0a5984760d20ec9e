"""The Foxglove layout shipped in ``docs/foxglove/layout.json``: the 3D scene beside the tracking plots.

Built with foxglove-sdk's layout types, so it stays in step with the topics :mod:`quadteam.view.scene`
publishes. ``python -m quadteam.view.layout > docs/foxglove/layout.json`` writes it again (a test checks
the shipped file is what this module writes). In Foxglove: Layouts, Import from file.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from quadteam.view.scene import OBJECT_FRAME, WORLD_FRAME

ROBOT_IDS = ("r1", "r2", "r3", "r4")
"""the force plot's series: the ids the built-in and random scenarios use"""


def _plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(paths=[fl.PlotSeries(value=value, label=label) for value, label in series]),
    )


def layout() -> fl.Layout:
    """A row: the 3D panel (following the object, in the world frame) and a column of three plots."""
    scene = fl.ThreeDeePanel(
        title="team",
        config=fl.ThreeDeeConfig(
            follow_tf=OBJECT_FRAME, fixed_frame=WORLD_FRAME, follow_mode="follow-position"
        ),
    )
    tracking = _plot(
        "tracking error",
        [("/plots/tracking.position_error_m", "position error (m)"),
         ("/plots/tracking.yaw_error_rad", "yaw error (rad)")],
    )  # fmt: skip
    estimates = _plot(
        "estimates",
        [("/plots/estimates.mass_kg", "m_hat (kg)"),
         ("/plots/estimates.sliding_force_n", "mu m g estimate (N)")],
    )  # fmt: skip
    forces = _plot(
        "allocated push forces",
        [(f"/plots/forces.robots.{robot}.allocated_n", f"{robot} (N)") for robot in ROBOT_IDS],
    )
    plots = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(content=panel) for panel in (tracking, estimates, forces)],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(proportion=2, content=scene), fl.SplitItem(content=plots)]
        )
    )


def layout_json() -> str:
    """The layout as the shipped file holds it: indented JSON and a final newline."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
