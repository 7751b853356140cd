"""The Foxglove layout of docs/foxglove-layout.json, built with foxglove-sdk's layout types
so that it names the viewer's topics (dias.view.draw) as they are.

    python -m dias.view.layout > docs/foxglove-layout.json

A 3D panel looking down on the map (scene, poses, the estimate grid; the true field is
there, hidden), a plot of the WRMSE and the sources found against time, and the log.
"""

from __future__ import annotations

from foxglove import layouts as fl

from dias.view.draw import ESTIMATE, FRAME_ID, LOG, METRICS, POSES, SCENE, TRUTH


def layout() -> str:
    """The layout as Foxglove's JSON (a layout file to import)."""
    three_d = fl.ThreeDeePanel(
        title="swarm",
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME_ID,
            camera_state=fl.ThreeDeeCameraState(
                distance=16.0, perspective=False, phi=0.0, target=(5.0, 5.0, 0.0)
            ),
            topics={
                SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                POSES: fl.BaseRendererPosesTopicSettings(visible=True, type="arrow"),
                ESTIMATE: fl.BaseRendererGridTopicSettings(
                    visible=True, color_mode="colormap", color_map="turbo", color_field="value"
                ),
                TRUTH: fl.BaseRendererGridTopicSettings(
                    visible=False, color_mode="colormap", color_map="turbo", color_field="value"
                ),
            },
        ),
    )
    plot = fl.PlotPanel(
        title="WRMSE and sources found",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"{METRICS}.wrmse", label="WRMSE", enabled=True),
                fl.PlotSeries(
                    value=f"{METRICS}.found",
                    label="sources found",
                    enabled=True,
                    use_right_y_axis=True,
                ),
            ],
            show_legend=True,
        ),
    )
    log = fl.LogPanel(title="run events", config=fl.LogConfig(topic_to_render=LOG))
    side = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(content=plot), fl.SplitItem(content=log)],
    )
    content = fl.SplitContainer(
        direction="row",
        items=[fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(content=side)],
    )
    return fl.Layout(content=content).to_json()


if __name__ == "__main__":
    print(layout())
