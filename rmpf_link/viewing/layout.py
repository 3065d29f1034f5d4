"""The Foxglove layout of docs/foxglove-layout.json, built with ``foxglove-sdk``'s ``foxglove.layouts``.

A map with the three fixes (following the vehicle), the 3D panel with ``/scene`` in the ``map``
frame (following the vehicle), plots of ‖e_v‖ (``/mpf.e_norm_m``) and of the commands (v_f and
ω before saturation and as sent, ``/mpf.u_raw[0]`` ...), and the state log (``/state``).
``python -m rmpf_link.viewing.layout > docs/foxglove-layout.json`` regenerates the file; a test
keeps the two equal.
"""

from __future__ import annotations

import json

from rmpf_link.viewing import messages as vm
from rmpf_link.viewing.frames import FRAME_MAP, FRAME_VEHICLE


def layout_json() -> str:
    """The layout as indented JSON (what Foxglove's "Import layout" takes)."""
    import foxglove.layouts as fl

    def series(path: str, label: str) -> fl.PlotSeries:
        return fl.PlotSeries(value=path, label=label, timestamp_method="receiveTime")

    fix_topics = (vm.TOPIC_VEHICLE_FIX, vm.TOPIC_TARGET_FIX, vm.TOPIC_DESIRED_FIX)
    colors = dict(zip(fix_topics, ("#1f77b4", "#d62728", "#2ca02c")))
    map_panel = fl.MapPanel(
        title="vehicle, target, p_d",
        config=fl.MapConfig(follow_topic=vm.TOPIC_VEHICLE_FIX, layer="map", zoom_level=18, topic_colors=colors,
                            topic_config={t: fl.MapTopicSettings(history_mode="all") for t in fix_topics}),
    )  # fmt: skip
    three_d = fl.ThreeDeePanel(
        title="scene (map: ENU root)",
        config=fl.ThreeDeeConfig(
            fixed_frame=FRAME_MAP, follow_tf=FRAME_VEHICLE, follow_mode="follow-position",
            topics={vm.TOPIC_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        ),
    )
    error = fl.PlotPanel(title="||e_v|| (m)", config=fl.PlotConfig(paths=[series(f"{vm.TOPIC_MPF}.e_norm_m", "||e_v||")]))
    commands = fl.PlotPanel(
        title="commands: v_f (m/s), w (rad/s)",
        config=fl.PlotConfig(paths=[
            series(f"{vm.TOPIC_MPF}.u_raw[0]", "v_f raw"), series(f"{vm.TOPIC_MPF}.u_sent[0]", "v_f sent"),
            series(f"{vm.TOPIC_MPF}.u_raw[1]", "w raw"), series(f"{vm.TOPIC_MPF}.u_sent[1]", "w sent"),
        ]),
    )  # fmt: skip
    log = fl.LogPanel(title="state", config=fl.LogConfig(topic_to_render=vm.TOPIC_STATE))
    layout = fl.Layout(
        content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
                fl.SplitItem(content=map_panel), fl.SplitItem(content=three_d),
            ])),
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
                fl.SplitItem(content=error), fl.SplitItem(content=commands), fl.SplitItem(proportion=0.7, content=log),
            ])),
        ])  # fmt: skip
    )
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
