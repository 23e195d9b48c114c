"""The Foxglove layout for retrace's channels (built with the SDK's layout types).

3D (world frame, following the robot): the route with thumbnails, robot, reference, belief and
true pose with their trails; the camera and the keyframe it matched; plots of commands per
controller and of corrections; planner state and active controller over time; the Log panel.
``examples/foxglove-layout.json`` is this layout written out (`retrace view --write-layout`).
"""

from __future__ import annotations

from pathlib import Path

import foxglove.layouts as fl

from retrace.bus import keys
from retrace.foxglove import topics

#: Controllers whose commands the layout plots (the demo's and sim.toml's).
CONTROLLERS = ("smc", "baseline")


def _plot(title: str, series: list[tuple[str, str]], y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=value, label=label, timestamp_method="receiveTime") for value, label in series],
        y_axis_label=y_label, show_legend=True, x_axis_display_method="relative"))


def build_layout() -> fl.Layout:
    """The layout; its topics are the bridge's (``retrace.foxglove.topics``)."""
    t = topics
    poses = {
        t.pose_topic(keys.ODOM): fl.BaseRendererPoseTopicSettings(visible=True, type="arrow", color="#2a7fff"),
        t.pose_topic(keys.SIM_GROUND_TRUTH): fl.BaseRendererPoseTopicSettings(visible=True, type="arrow",
                                                                              color="#20c040"),
        t.pose_topic(keys.PLANNER_REFERENCE): fl.BaseRendererPoseTopicSettings(visible=True, type="arrow",
                                                                               color="#ff9020"),
        t.BELIEF_POSE: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow", color="#e040e0"),
    }
    trails = {
        t.path_topic(keys.ODOM): fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.03),
        t.path_topic(keys.SIM_GROUND_TRUTH): fl.BaseRendererPosesTopicSettings(visible=True, type="line",
                                                                               line_width=0.03),
        t.path_topic(keys.PLANNER_REFERENCE): fl.BaseRendererPosesTopicSettings(visible=False, type="line"),
        t.ROUTE_KEYFRAMES: fl.BaseRendererPosesTopicSettings(visible=True, type="arrow",
                                                             arrow_scale=(0.15, 0.02, 0.02)),
    }
    scene = {t.ROUTE_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)}
    three_d = fl.ThreeDeePanel(title="route and robot (world frame)", config=fl.ThreeDeeConfig(
        fixed_frame=t.WORLD, follow_tf=t.BASE_LINK, follow_mode="follow-position",
        topics={**poses, **trails, **scene}))
    camera = fl.ImagePanel(title="camera", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=t.topic(keys.CAMERA_IMAGE))))
    matched = fl.ImagePanel(title="matched keyframe", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=t.MATCHED_KEYFRAME_IMAGE)))
    commands = _plot("commands: vx per controller and selected",
                     [(f"{t.topic(keys.CMD_VEL)}.vx_mps", "selected")]
                     + [(f"{t.topic(keys.controller_cmd_vel(c))}.vx_mps", c) for c in CONTROLLERS], "m/s")
    turns = _plot("commands: ω per controller and selected",
                  [(f"{t.topic(keys.CMD_VEL)}.omega_radps", "selected")]
                  + [(f"{t.topic(keys.controller_cmd_vel(c))}.omega_radps", c) for c in CONTROLLERS], "rad/s")
    correction = t.topic(keys.PLANNER_CORRECTION)
    corrections_m = _plot("corrections per frame (m)", [(f"{correction}.along_path_correction_m", "along path"),
                                                         (f"{correction}.lateral_correction_m", "sideways")], "m")
    corrections_rad = _plot("heading correction per frame", [(f"{correction}.heading_correction_rad", "heading")],
                            "rad")
    states = fl.StateTransitionsPanel(title="planner state and active controller", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=f"{t.topic(keys.PLANNER_STATE)}.state", label="planner"),
               fl.StateTransitionsSeries(value=f"{t.topic(keys.CONTROL_ACTIVE)}.name", label="controller")]))
    log = fl.LogPanel(title="process logs", config=fl.LogConfig(topic_to_render=t.LOG))
    state = fl.RawMessagesPanel(title="planner state", config=fl.RawMessagesConfig(
        topic_path=t.topic(keys.PLANNER_STATE)))
    images = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=camera), fl.SplitItem(content=matched),
                                                          fl.SplitItem(content=state)])
    top = fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=2, content=three_d),
                                                    fl.SplitItem(proportion=1, content=images)])
    bottom = fl.TabContainer(tabs=[
        fl.TabItem(title="log", content=log),
        fl.TabItem(title="commands", content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(content=commands), fl.SplitItem(content=turns)])),
        fl.TabItem(title="corrections", content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(content=corrections_m), fl.SplitItem(content=corrections_rad)])),
        fl.TabItem(title="states", content=states),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=top), fl.SplitItem(proportion=1, content=bottom)]))


def layout_json() -> str:
    """The layout as the JSON Foxglove imports (indented, one trailing newline)."""
    import json

    return json.dumps(json.loads(build_layout().to_json()), indent=2) + "\n"


def write_layout(path: Path) -> Path:
    """Write the layout to ``path``."""
    path.write_text(layout_json())
    return path
