"""Write config/foxglove_layout.json: the Foxglove layout for a jump, built with foxglove.layouts.

    .venv/bin/python tools/foxglove_layout.py [--check]

Left: the 3D view (the robot from /robot_description, TF, the plan's markers, /odom), following
base_link in the odom frame. Right: the CoM height planned (/sim/reference, the plan at the
simulator's clock) against achieved (/odom), the measured and planned normal forces, and the
simulator's mode and last result. All plots use header stamps, which are simulated time while
the simulator runs. `--check` exits 1 when the file differs from what this script writes
(test/test_foxglove.py runs it).
"""

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

PATH = Path(__file__).resolve().parents[1] / "config" / "foxglove_layout.json"


def stamped(value, label):
    """A time series of `value`, ordered by its message's header stamp."""
    return fl.PlotSeries(value=value, label=label, timestamp_method="headerStamp")


def layout():
    """The layout (foxglove.layouts.Layout)."""
    scene = fl.ThreeDeePanel(title="Jump", config=fl.ThreeDeeConfig(
        follow_tf="base_link", fixed_frame="odom", follow_mode="follow-position",
        layers={"grid": fl.BaseRendererGridLayerSettings(frame_id="odom", size=4, divisions=40)},
        topics={
            "/robot_description": fl.BaseRendererUrdfTopicSettings(visible=True),
            "/jump_markers": fl.BaseRendererRosMarkerTopicSettings(visible=True),
            "/odom": fl.BaseRendererPoseTopicSettings(visible=True),
        }))
    height = fl.PlotPanel(title="CoM height [m]: planned and achieved", config=fl.PlotConfig(
        paths=[stamped("/sim/reference.pose.pose.position.z", "planned"),
               stamped("/odom.pose.pose.position.z", "achieved")]))
    forces = fl.PlotPanel(title="Normal forces [N]", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value="/sim/contact_forces.forces[:].z", label="measured",
                             timestamp_method="headerStamp", array_expansion="byIndex"),
               fl.PlotSeries(value="/sim/planned_forces.forces[:].z", label="planned",
                             timestamp_method="headerStamp", array_expansion="byIndex")]))
    mode = fl.IndicatorPanel(title="Mode", config=fl.IndicatorConfig(
        path="/sim/status.mode", style="background", fallback_label="?", rules=[
            fl.IndicatorRule(raw_value="FALLEN", operator="=", color="#c0392b", label="FALLEN"),
            fl.IndicatorRule(raw_value="STANDING", operator="=", color="#27ae60",
                             label="STANDING")]))
    result = fl.RawMessagesPanel(title="Last jump", config=fl.RawMessagesConfig(
        topic_path="/jump_result"))
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=height),
        fl.SplitItem(proportion=3, content=forces),
        fl.SplitItem(proportion=1, content=mode),
        fl.SplitItem(proportion=2, content=result)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=side)]))


def text():
    """The file's text: the layout's JSON, indented."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


def main(argv=None):
    """Write the file, or with --check compare it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    args = parser.parse_args(argv)
    if args.check:
        current = PATH.read_text() if PATH.exists() else ""
        if current != text():
            print(f"{PATH} is stale: run tools/foxglove_layout.py", file=sys.stderr)
            return 1
        return 0
    PATH.write_text(text())
    print(f"wrote {PATH}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
