"""ROS map_server loader: PGM/YAML parsing, cleaning, vectorising and room segmentation.

Besides Willow, the loader is run on a synthetic building drawn here (criterion 5: a map the
code has never seen), with known rooms, doors, a pillar, laser spikes and clutter.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from lpopt.errors import InputError
from lpopt.geometry import (
    load_ros_map,
    read_pgm,
    read_ros_map,
    room_trajectories,
    write_pgm,
    write_ros_map,
)

RES = 0.1
FREE, OCC, UNKNOWN = 254, 0, 205
# the synthetic building [m]: three rooms below/above a corridor, 0.9 m doors
ROOMS = {"A": (1.0, 1.0, 11.0, 7.0), "B": (11.2, 1.0, 23.0, 7.0), "corridor": (1.0, 7.2, 23.0, 9.2),
         "C": (1.0, 9.4, 23.0, 15.0)}
DOORS = [(5.0, 7.0, 5.9, 7.2), (17.0, 7.0, 17.9, 7.2), (11.0, 9.2, 11.9, 9.4)]
PILLAR = (15.0, 11.5, 16.0, 12.5)
SPIKE_X = [3.0, 4.0, 5.0, 6.0, 8.0]  # 1-px rays from room A down through the wall, 1.5 m long


def synthetic_building(width_m=24.0, height_m=16.0, rooms=ROOMS, doors=DOORS, seed=0):
    """A map_server image (row 0 at the top) of a small building with real-map defects."""
    h, w = int(round(height_m / RES)), int(round(width_m / RES))
    img = np.full((h, w), UNKNOWN, dtype=np.uint8)

    def carve(x0, y0, x1, y1, value):
        c0, c1 = int(round(x0 / RES)), int(round(x1 / RES))
        r0, r1 = h - int(round(y1 / RES)), h - int(round(y0 / RES))
        img[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = value

    carve(0.8, 0.8, 23.2, 15.2, OCC)
    for box_ in list(rooms.values()) + list(doors):
        carve(*box_, FREE)
    carve(*PILLAR, OCC)
    for x in SPIKE_X:  # laser rays leaking through the wall into unknown space
        carve(x, 0.0, x + RES, 1.0, FREE)
    rng = np.random.default_rng(seed)
    r = rng.integers(h - int(6.5 / RES), h - int(1.5 / RES), size=15)
    c = rng.integers(int(12 / RES), int(22 / RES), size=15)
    img[r, c] = OCC  # single-pixel clutter in room B
    return img


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    d = tmp_path_factory.mktemp("synthetic_map")
    write_ros_map(d / "building.yaml", synthetic_building(), resolution_m=RES)
    return load_ros_map(d / "building.yaml")


def _centre(b):
    return ((b[0] + b[2]) / 2, (b[1] + b[3]) / 2)


def test_pgm_roundtrip_and_ascii(tmp_path):
    img = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
    write_pgm(tmp_path / "a.pgm", img)
    assert np.array_equal(read_pgm(tmp_path / "a.pgm"), img)
    (tmp_path / "b.pgm").write_text("P2\n# comment\n4 3\n255\n" + " ".join(map(str, img.ravel())))
    assert np.array_equal(read_pgm(tmp_path / "b.pgm"), img)
    raw = np.array([[0, 65535]], dtype=">u2")
    (tmp_path / "c.pgm").write_bytes(b"P5\n2 1\n65535\n" + raw.tobytes())
    assert read_pgm(tmp_path / "c.pgm").tolist() == [[0, 255]]


@pytest.mark.parametrize("content,match", [
    (b"P7\n2 2\n255\n" + bytes(12), "starting with P1-P6"),
    (b"P6\n2 2\n255\n" + bytes(11), "truncated"),
    (b"P5\n4 4\n255\n" + bytes(5), "truncated"),
    (b"P5\nfour 4\n255\n" + bytes(16), "malformed PGM header"),
    (b"P5\n0 4\n255\n", "malformed PGM header"),
    (b"", "starting with P1-P6"),
])
def test_corrupt_pgm(tmp_path, content, match):
    (tmp_path / "m.pgm").write_bytes(content)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(InputError, match=match):
        read_ros_map(tmp_path / "m.yaml")


@pytest.mark.parametrize("yaml_text,match", [
    ("image: missing.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "missing.pgm.*does not exist"),
    ("resolution: 0.1\norigin: [0, 0, 0]\n", "missing the required key 'image'"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", "origin must be"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 2\n", "free_thresh"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 3\n", "negate"),
    ("[unclosed\n", "cannot be parsed"),
    ("- a\n- b\n", "must be a mapping"),
])
def test_bad_yaml(tmp_path, yaml_text, match):
    write_pgm(tmp_path / "m.pgm", np.full((4, 4), FREE, dtype=np.uint8))
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(InputError, match=match):
        read_ros_map(tmp_path / "m.yaml")
    with pytest.raises(InputError, match="does not exist"):
        read_ros_map(tmp_path / "nope.yaml")


def test_thresholds_negate_and_origin(tmp_path):
    img = np.array([[254, 205, 0], [230, 100, 180]], dtype=np.uint8)
    write_pgm(tmp_path / "m.pgm", img)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.5\norigin: [-5, 2, 0]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    g = read_ros_map(tmp_path / "m.yaml")
    # p = (255 - v) / 255: free below 0.196 (v >= 206), occupied above 0.65 (v <= 89)
    assert g.free.tolist() == [[True, False, False], [True, False, False]]
    assert g.occupied.tolist() == [[False, False, True], [False, False, False]]
    # row 0 is the top: pixel (0, 0) centre at x = -5 + 0.25, y = 2 + 1.0 - 0.25
    assert np.allclose(g.pixel_to_world(np.array([[0, 0], [1, 2]])), [[-4.75, 2.75], [-3.75, 2.25]])
    (tmp_path / "n.yaml").write_text("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: 1\n")
    # negate: p = v / 255, so only v < 50 is free
    assert read_ros_map(tmp_path / "n.yaml").free.tolist() == [[False, False, True],
                                                             [False, False, False]]


def test_synthetic_building_cleaning(synthetic):
    plan = synthetic
    true_free = shapely.union_all([shapely.box(*b) for b in list(ROOMS.values()) + DOORS]) \
        .difference(shapely.box(*PILLAR))
    # spikes gone, clutter filled, pillar kept: the cleaned area is the drawn area (opening
    # only rounds the door corners; contour tracing shifts boundaries by < 1 px)
    assert plan.free_area_m2 == pytest.approx(true_free.area, rel=0.03)
    assert plan.free.symmetric_difference(true_free).area < 0.05 * true_free.area
    spikes = np.array([[x + RES / 2, y] for x in SPIKE_X for y in (0.2, 0.5, 0.8)])
    assert not plan.contains(spikes).any()
    assert not plan.contains(np.array([_centre(PILLAR)])).any()
    assert len(plan.free.interiors) == 1  # only the pillar, the 15 clutter specks are filled
    lengths = np.linalg.norm(plan.walls[:, 1] - plan.walls[:, 0], axis=1)
    assert lengths.max() > 0.9 * 22.0  # the long corridor/room walls come out as single segments
    assert lengths.min() >= 0.3 - 1e-9


def test_synthetic_building_rooms(synthetic):
    plan = synthetic
    assert plan.n_rooms == 4
    labels = plan.room_of(np.array([_centre(b) for b in ROOMS.values()]))
    assert sorted(labels.tolist()) == [0, 1, 2, 3]
    # each room polygon is essentially the drawn room
    for name, b in ROOMS.items():
        room = plan.rooms[int(plan.room_of(np.array([_centre(b)]))[0])]
        drawn = shapely.box(*b)
        assert room.polygon.intersection(drawn).area > 0.9 * drawn.difference(
            shapely.box(*PILLAR)).area, name


def test_synthetic_building_yields_trajectories(synthetic):
    trajs = room_trajectories(synthetic, count=40, seed=1)
    assert len(trajs) == 40
    boundary = synthetic.free.boundary
    for t in trajs:
        assert t.start_room != t.end_room
        assert shapely.distance(shapely.points(t.xy), boundary).min() >= 0.3 - 1e-9


def test_one_room_map_is_an_error_for_room_trajectories(tmp_path):
    img = synthetic_building(rooms={"hall": (1.0, 1.0, 23.0, 15.0)}, doors=[])
    write_ros_map(tmp_path / "hall.yaml", img, resolution_m=RES)
    plan = load_ros_map(tmp_path / "hall.yaml")
    assert plan.n_rooms == 1
    with pytest.raises(InputError, match="at least two rooms"):
        room_trajectories(plan, count=3)


def test_no_free_space_is_an_error(tmp_path):
    img = np.full((50, 50), UNKNOWN, dtype=np.uint8)
    img[10:12, 10:40] = FREE  # a 0.2 m sliver: narrower than the walker
    write_ros_map(tmp_path / "thin.yaml", img, resolution_m=RES)
    with pytest.raises(InputError, match="no free region wider than the walker"):
        load_ros_map(tmp_path / "thin.yaml")
    with pytest.raises(InputError, match="door_width_m"):
        load_ros_map(tmp_path / "thin.yaml", door_width_m=0.0)


def test_willow_statistics(willow_env):
    env = willow_env
    plan = env.plan
    assert 850 < plan.free_area_m2 < 1000  # raw free pixels: 1092 m^2 incl. laser spikes
    assert plan.meta["clean_free_area_m2"] < plan.meta["raw_free_area_m2"]
    assert plan.n_rooms >= 20
    assert len(plan.walls) > 300
    assert 1000 < len(env.candidates) < 1300
    # origin [0, 0, 0], 566 x 608 px at 0.1 m
    x0, y0, x1, y1 = plan.bounds
    assert x0 >= 0 and y0 >= 0 and x1 <= 56.6 and y1 <= 60.8


# -- issue 9 item 7: every image map_server reads, and narrow doors --------------------------

def _write_yaml(path, image_name, extra=""):
    path.write_text(f"image: {image_name}\nresolution: {RES}\norigin: [0, 0, 0]\nnegate: 0\n"
                    f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")
    return path


def test_p6_16bit_and_png_maps_load_to_the_same_free_space(tmp_path):
    from skimage import io

    img = synthetic_building()
    write_ros_map(tmp_path / "p5.yaml", img, resolution_m=RES)
    ref_grid = read_ros_map(tmp_path / "p5.yaml")
    ref_plan = load_ros_map(tmp_path / "p5.yaml")
    h, w = img.shape
    # colour: channels differ, their mean (r + g + b) / 3 is the grey value, as map_server reads
    rgb = np.stack([img, img, img], axis=2).astype(np.int16)
    d = np.where(np.arange(w)[None, :] % 3 == 0, 1, 0) * np.minimum(img, 255 - img).clip(0, 30)
    rgb[..., 0] += d
    rgb[..., 1] -= d
    rgb = rgb.astype(np.uint8)
    (tmp_path / "p6.ppm").write_bytes(f"P6\n# colour\n{w} {h}\n255\n".encode() + rgb.tobytes())
    (tmp_path / "p6.pgm").write_bytes((tmp_path / "p6.ppm").read_bytes())  # P6 named .pgm
    wide = (img.astype(">u2") * 257)
    (tmp_path / "p16.pgm").write_bytes(f"P5\n{w} {h}\n65535\n".encode() + wide.tobytes())
    io.imsave(tmp_path / "grey.png", img, check_contrast=False)
    io.imsave(tmp_path / "rgb.png", rgb, check_contrast=False)
    for name in ("p6.ppm", "p6.pgm", "p16.pgm", "grey.png", "rgb.png"):
        y = _write_yaml(tmp_path / f"{name}.yaml", name)
        grid = read_ros_map(y)
        assert np.array_equal(grid.free, ref_grid.free), name
        assert np.array_equal(grid.occupied, ref_grid.occupied), name
        plan = load_ros_map(y)
        assert plan.free.symmetric_difference(ref_plan.free).area < 1e-9, name
        assert plan.n_rooms == ref_plan.n_rooms, name


def test_16bit_pgm_thresholds_use_full_precision(tmp_path):
    # maxval 1000: 803 -> occ 0.197 is not free, 805 -> 0.195 is (both round to 205 of 255)
    (tmp_path / "m.pgm").write_bytes(b"P2\n3 1\n1000\n803 805 1000\n")
    g = read_ros_map(_write_yaml(tmp_path / "m.yaml", "m.pgm"))
    assert g.free.tolist() == [[False, True, True]]


def test_raw_and_scale_modes(tmp_path):
    write_pgm(tmp_path / "m.pgm", np.array([[0, 10, 50, 100, 255]], dtype=np.uint8))
    raw = read_ros_map(_write_yaml(tmp_path / "raw.yaml", "m.pgm", "mode: raw\n"))
    # raw: the pixel value is the occupancy in percent, above 100 unknown
    assert raw.free.tolist() == [[True, True, False, False, False]]
    assert raw.occupied.tolist() == [[False, False, False, True, False]]
    scale = read_ros_map(_write_yaml(tmp_path / "scale.yaml", "m.pgm", "mode: scale\n"))
    trinary = read_ros_map(_write_yaml(tmp_path / "t.yaml", "m.pgm"))
    assert np.array_equal(scale.free, trinary.free)
    assert scale.free.tolist() == [[False] * 4 + [True]]
    with pytest.raises(InputError, match="mode must be one of"):
        read_ros_map(_write_yaml(tmp_path / "bad.yaml", "m.pgm", "mode: fancy\n"))


HRES = 0.05  # a Gazebo-style hospital map: 0.05 m/px, 0.70 m doors in 0.15 m walls


def hospital_map(n_per_side=8, door_m=0.70, wall_m=0.15):
    """Rooms on both sides of a 2.4 m corridor, each behind a 0.70 m door.

    The doors sit at every 0.05 m offset relative to a 0.2 m planning grid.
    """
    room_w, room_h, corr_h = 3.5, 4.0, 2.4
    width = 2.0 + n_per_side * (room_w + wall_m)
    height = 2.0 + 2 * room_h + 2 * wall_m + corr_h
    h, w = int(round(height / HRES)), int(round(width / HRES))
    img = np.full((h, w), UNKNOWN, dtype=np.uint8)

    def carve(x0, y0, x1, y1, value):
        c0, c1 = int(round(x0 / HRES)), int(round(x1 / HRES))
        r0, r1 = h - int(round(y1 / HRES)), h - int(round(y0 / HRES))
        img[r0:r1, c0:c1] = value

    carve(1.0 - wall_m, 1.0 - wall_m, width - 1.0 + wall_m, height - 1.0 + wall_m, OCC)
    y_corr = 1.0 + room_h + wall_m
    carve(1.0, y_corr, width - 1.0, y_corr + corr_h, FREE)
    rooms = []
    for side in (0, 1):
        y0 = 1.0 if side == 0 else y_corr + corr_h + wall_m
        for i in range(n_per_side):
            x0 = 1.0 + i * (room_w + wall_m)
            carve(x0, y0, x0 + room_w, y0 + room_h, FREE)
            rooms.append((x0, y0, x0 + room_w, y0 + room_h))
            dx = x0 + 0.6 + 0.05 * ((3 * i + side) % 5)
            dy0, dy1 = (y0 + room_h, y_corr) if side == 0 else (y_corr + corr_h, y0)
            carve(dx, dy0, dx + door_m, dy1, FREE)
    return img, rooms


def test_rooms_behind_narrow_doors_all_get_trajectories(tmp_path):
    img, rooms = hospital_map()
    write_ros_map(tmp_path / "hospital.yaml", img, resolution_m=HRES)
    plan = load_ros_map(tmp_path / "hospital.yaml")
    assert plan.n_rooms == len(rooms) + 1  # the rooms and the corridor
    trajs = room_trajectories(plan, count=120, seed=3, clearance_m=0.25, grid_resolution_m=0.2,
                              max_turn_rate_radps=np.radians(60.0))
    reached = {r for t in trajs for r in (t.start_room, t.end_room)}
    assert reached == set(range(plan.n_rooms))
    boundary = plan.free.boundary
    for t in trajs:  # exact shapely clearance of every sample
        assert shapely.distance(shapely.points(t.xy), boundary).min() >= 0.25 - 1e-9, t.name
        assert plan.contains(t.xy).all(), t.name
