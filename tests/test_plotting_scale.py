"""Room labels and candidate markers scale with the plan (issue 15, item 1)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from shapely.geometry import box

from lpopt.geometry import FloorPlan
from lpopt.geometry.floorplan import Room
from lpopt.plotting import _short_names, candidate_marker_size, draw_plan, label_rooms


def _grid_plan(n: int, size_m: float, name: str) -> FloorPlan:
    rooms = [Room(name.format(i=i * n + j), box(i * size_m, j * size_m, (i + 1) * size_m,
                                                 (j + 1) * size_m))
             for i in range(n) for j in range(n)]
    free = box(0, 0, n * size_m, n * size_m)
    x = n * size_m
    walls = np.array([[[0, 0], [x, 0]], [[x, 0], [x, x]], [[x, x], [0, x]], [[0, x], [0, 0]]])
    return FloorPlan(free, walls, rooms=tuple(rooms), name="grid")


def _texts(fig, ax):
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    return [(t.get_text(), t.get_fontsize(), t.get_window_extent(r)) for t in ax.texts]


def test_labels_fit_and_never_overlap_on_a_crowded_plan():
    plan = _grid_plan(20, 3.0, "conference-room-{i}")  # 400 rooms with long names
    fig = Figure(figsize=(8, 8))
    ax = fig.subplots()
    draw_plan(ax, plan, rooms=True, room_labels=False)
    stats = label_rooms(ax, plan)
    texts = _texts(fig, ax)
    assert stats["n_labelled"] == len(texts) > 0
    assert stats["n_labelled"] + stats["n_skipped"] == 400
    assert stats["n_abbreviated"] > 0  # the full names do not fit 3 m rooms at this size
    assert all(size >= 3.5 for _, size, _ in texts)
    boxes = [b for *_, b in texts]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (texts[i][0], texts[j][0])
    # the abbreviations keep the room number, which tells the rooms apart
    numbers = [t.lstrip("c") for t, _, _ in texts]
    assert len(set(numbers)) == len(numbers)


def test_labels_grow_with_the_rooms():
    sizes = []
    for room_m in (3.0, 12.0):
        plan = _grid_plan(4, room_m, "lab {i}")
        fig = Figure(figsize=(8, 8))
        ax = fig.subplots()
        draw_plan(ax, plan)  # rooms and labels
        texts = _texts(fig, ax)
        assert len(texts) == 16 and {t for t, _, _ in texts} == {f"lab {i}" for i in range(16)}
        sizes.append(max(s for _, s, _ in texts))
    assert sizes[0] <= sizes[1] <= 9.0


def test_short_names():
    assert _short_names("office-123") == ["office-123", "o123", "123"]
    assert _short_names("west")[0] == "west"
    assert all(len(a) > len(b) for a, b in zip(_short_names("Conference room"),
                                                 _short_names("Conference room")[1:]))


def test_candidate_markers_shrink_with_their_number():
    fig = Figure(figsize=(12, 10))
    ax = fig.subplots()
    ax.set_xlim(0, 140)
    ax.set_ylim(0, 140)
    ax.set_aspect("equal")
    g = np.linspace(0, 140, 20)
    few = np.array(np.meshgrid(g, g)).reshape(2, -1).T  # 400 candidates
    g = np.linspace(0, 140, 142)
    many = np.array(np.meshgrid(g, g)).reshape(2, -1).T  # 20,164 candidates, ~1 m apart
    s_few, s_many = candidate_marker_size(ax, few), candidate_marker_size(ax, many)
    assert s_many < s_few
    # a dot covers at most a third of the spacing: the plan stays visible between them
    ppm = (ax.get_position().width * 12 * 72) / 140
    assert s_many <= 0.36 * (140 / 141) * ppm
