"""The matplotlib figures (tools/viz/plot.py, charts.py): the map's frame is matplotlib's own
transform, each colour lands where the world says, every figure is a PNG and a PDF, and
nothing that drives a robot imports matplotlib."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from vtpc.tools.viz import charts, plot
from vtpc.tools.viz.figure import figure
from vtpc.tools.viz.palette import BLACK, GREEN, ORANGE, RED, ROBOT_COLOURS
from vtpc.world.scenario import load


def _rgb(png: Path, at: tuple[float, float]) -> tuple[int, int, int]:
    with Image.open(png) as im:
        px = im.convert("RGB").getpixel((int(at[0]), int(at[1])))
    assert isinstance(px, tuple)
    return (int(px[0]), int(px[1]), int(px[2]))


def test_the_frame_is_the_axes_transform() -> None:
    sc = load("fig13_crossing")  # bounds 0 0 20 20 m
    frame = plot.MapFrame(sc.bounds)
    # 20 m at 40 px/m + two 50 px margins (+ the 150 px legend panel in width)
    assert frame.size == (800 + 100 + 150, 900)
    assert frame.pixel(10.0, 8.0) == (50 + 400, 900 - 50 - 320)
    with figure(*frame.size) as fig:
        ax = fig.add_axes(frame.axes_box())
        plot._map_axes(ax, sc, "")
        fig.canvas.draw()
        for x, y in ((0.0, 0.0), (10.0, 8.0), (20.0, 20.0), (3.3, 17.25)):
            col, up = ax.transData.transform((x, y))  # display: pixels from the bottom left
            want = frame.pixel(x, y)
            assert abs(col - want[0]) < 1e-9 and abs((900 - up) - want[1]) < 1e-9


def test_a_run_figure_puts_each_colour_where_the_world_says(tmp_path: Path) -> None:
    sc = load("fig12_dynamic3")  # one robot from (1, 1.5) to (10.5, 7.5); a rect at (8.5, 3)
    frame = plot.MapFrame(sc.bounds)
    path = np.array([[1.0, 1.5], [4.0, 1.5], [4.0, 4.0]])
    track = np.array([[6.0, 8.0], [6.0, 9.5]])
    png = plot.draw(sc, tmp_path / "paths.png", {0: path}, [track], collisions=[(4.0, 4.0)])
    assert png == tmp_path / "paths.png"
    assert (tmp_path / "paths.pdf").read_bytes()[:5] == b"%PDF-"
    with Image.open(png) as im:
        assert im.size == frame.size == (12 * 40 + 250, 10 * 40 + 100)
    start, goal = sc.robots[0].start, sc.robots[0].goal
    assert _rgb(png, frame.pixel(start[0], start[1])) == ORANGE
    assert _rgb(png, frame.pixel(*goal)) == GREEN
    assert _rgb(png, frame.pixel(3.0, 1.5)) == ROBOT_COLOURS[0]  # on the path, off the start
    assert _rgb(png, frame.pixel(6.0, 8.7)) == RED  # the mover's track
    assert _rgb(png, frame.pixel(4.0, 4.0)) == RED  # the collision's X hides the path's end
    assert _rgb(png, frame.pixel(8.5, 3.0)) == BLACK  # the rectangle's inside
    assert _rgb(png, frame.pixel(5.0, 0.5)) != BLACK  # open floor


def test_the_legend_names_every_mark_as_before() -> None:
    ids = list(range(10))
    labels = [t for _, t in plot.legend_entries(ids, ROBOT_COLOURS * 2)]
    assert labels == [
        "start",
        "goal",
        *(f"path of robot {k}" for k in range(8)),
        "... 2 more",
        "static obstacle",
        "mover (start, track)",
        "collision",
    ]


def test_overlay_draws_each_label_in_its_colour(tmp_path: Path) -> None:
    sc = load("fig12_dynamic3")
    frame = plot.MapFrame(sc.bounds, legend=False)
    runs = {
        "vtpc": {0: np.array([[1.0, 1.5], [6.0, 1.5]])},
        "dstar": {0: np.array([[2, 9], [6, 9]])},
    }
    png = plot.overlay(sc, runs, tmp_path / "o.png", "t", colours={"dstar": (30, 80, 230)})
    with Image.open(png) as im:
        assert im.size == frame.size == (12 * 40 + 100, 10 * 40 + 100)
    assert _rgb(png, frame.pixel(5.0, 1.5)) == (0, 150, 0)  # OVERLAY_COLOURS[0]
    assert _rgb(png, frame.pixel(4.0, 9.0)) == (30, 80, 230)  # the colour asked for
    assert (tmp_path / "o.pdf").exists()


def test_charts_write_png_and_pdf(tmp_path: Path) -> None:
    rows = [{"n": 2, "a": 1.0, "b": 2.0}, {"n": 8, "a": 3.0}]
    charts.chart(rows, [("p", [("a", "A"), ("b", "B")])], tmp_path / "c.png", "t")
    with Image.open(tmp_path / "c.png") as im:
        assert im.size == (460, 290)  # one panel, 460 x 260 px, + 30 px for the title
    charts.bars(["x", "y"], [("s", [0.5, 1.0])], tmp_path / "b.png", "t")
    with Image.open(tmp_path / "b.png") as im:
        assert im.size == (55 + 300 + 20, 360)  # the 300 px minimum plot width
    groups, planners = ["all"], ["vtpc", "dstar"]
    charts.sweep(
        groups,
        planners,
        {("all", "vtpc"): 1.0, ("all", "dstar"): 0.5},
        {("all", "vtpc"): [1.0, 1.2], ("all", "dstar"): []},
        tmp_path / "s.png",
        "t",
    )
    with Image.open(tmp_path / "s.png") as im:
        assert im.size == (2 * 260 + 150, 380)
    for stem in "cbs":
        assert (tmp_path / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    assert charts.nice(0.0) == 1.0 and charts.nice(3.2) == 5.0 and charts.nice(20.0) == 20.0


def test_what_drives_a_robot_never_imports_matplotlib() -> None:
    # the agent process, the world process and the in-process runner a sweep's workers use
    probe = (
        "import sys, vtpc.agents.node, vtpc.agents.cli, vtpc.world.cli, vtpc.tools.launch.inproc;"
        " print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # ... while the figure module does (else the probe above would hold vacuously)
    probe2 = "import sys, vtpc.tools.viz.plot; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe2], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
