"""Occupancy maps as worlds: ROS map_server maps the test writes, IR-sim's cave.png.

Expected values come from map_server's documented formula worked by hand, from shapely
distances to the exact pixel squares, and from a breadth-first search written here.
"""

import importlib.metadata
import json
import math
import os
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import shapely

from apf_robot.cli import main
from apf_robot.errors import MapError, WorldError
from apf_robot.maze.inflate import inflate
from apf_robot.maze.map_read import map_settings, read_image, read_yaml
from apf_robot.maze.model import ACTIONS, maze_model
from apf_robot.maze.world import load_world

pytest.importorskip("PIL")
pytest.importorskip("yaml")


def write_pgm(path: Path, pixels: np.ndarray) -> Path:
    """A binary PGM (P5), written byte by byte as map_saver writes it."""
    h, w = pixels.shape
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes())
    return path


def write_ros_map(folder: Path, pixels, name="office", **yaml_keys) -> Path:
    write_pgm(folder / f"{name}.pgm", pixels)
    keys = {
        "image": f"{name}.pgm",
        "resolution": 0.05,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    keys.update(yaml_keys)
    text = "".join(f"{k}: {v}\n" for k, v in keys.items())
    (folder / f"{name}.yaml").write_text(text)
    return folder / f"{name}.yaml"


def write_world(folder: Path, table: str, name="w") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\n[occupancy]\n{table}\n')
    return path


def room(h=40, w=60) -> np.ndarray:
    """A free room (254) with a wall (0) round it, in map_saver's values."""
    a = np.full((h, w), 254, np.uint8)
    a[[0, -1], :] = 0
    a[:, [0, -1]] = 0
    return a


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------ reading as map_server


def test_map_saver_values_read_as_map_server_reads_them(tmp_path):
    # map_saver writes 254 free, 0 occupied, 205 unknown. occ = (255 - p) / 255:
    # 206 -> 0.1922 < 0.196 free; 205 -> 0.19608 > 0.196 not free (unknown); 89 -> 0.651
    # > 0.65 occupied; 90 -> 0.647: neither (unknown in trinary, a cost in scale)
    a = room()
    a[10, 10:16] = [254, 206, 205, 0, 89, 90]
    yaml_path = write_ros_map(tmp_path, a)
    world = write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]')
    occ = load_world(world).occupancy
    assert occ.obstacle[10, 10:16].tolist() == [False, False, True, True, True, True]
    assert occ.obstacle.sum() == 4 + 2 * 40 + 2 * 60 - 4
    # negate: 255 - p, so 254 (occ 0.996) is occupied and 0 (occ 0) free
    write_ros_map(tmp_path, a, negate=1)
    _, obstacle = read_map(yaml_path)
    assert obstacle[10, 10] and not obstacle[0, 0] and obstacle[10, 11]
    # raw: the value itself; only 0 is free
    write_ros_map(tmp_path, a, mode="raw")
    _, obstacle = read_map(yaml_path)
    assert obstacle[10, 10] and not obstacle[0, 0] and not obstacle[10, 13]


def test_the_free_threshold_is_strict(tmp_path):
    # p = 204: occ = 51 / 255 = 0.2 exactly; map_server's test is occ < free_thresh
    a = room()
    a[5, 5] = 204
    yaml_path = write_ros_map(tmp_path, a, free_thresh=0.2)
    assert read_map(yaml_path)[1][5, 5]
    write_ros_map(tmp_path, a, free_thresh=0.2001)
    assert not read_map(yaml_path)[1][5, 5]


def read_map(yaml_path):
    settings = map_settings("t", read_yaml(yaml_path, "t"), False)
    return read_image(yaml_path.parent / settings["image"], "t", settings)


def test_trinary_averages_alpha_in_and_scale_leaves_it_out(tmp_path):
    from PIL import Image

    rgba = np.zeros((12, 12, 4), np.uint8)
    rgba[...] = (254, 254, 254, 255)
    rgba[5, 5] = (254, 254, 254, 0)  # transparent white
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    table = {"image": "a.png", "resolution": 0.05, "origin": [0, 0, 0], "mode": "trinary"}
    # trinary: mean of 4 channels = (3 * 254 + 0) / 4 = 190.5, occ = 0.2529 > 0.196: not free
    _, obstacle = read_image(tmp_path / "a.png", "t", map_settings("t", table, True))
    assert obstacle[5, 5] and not obstacle[4, 4]
    # scale: mean of the 3 colour channels = 254, occ 0.0039: free
    table["mode"] = "scale"
    _, obstacle = read_image(tmp_path / "a.png", "t", map_settings("t", table, True))
    assert not obstacle[5, 5]


def test_map_frame_to_lattice_by_hand(tmp_path):
    a = room(40, 60)  # 3.0 m x 2.0 m at 0.05 m
    write_ros_map(tmp_path, a, origin="[-1.0, -0.5, 0.0]")
    # cell 0.2 m (4 pixels). start (-0.55, 1.05): internal x = 0.45, y = 2.0 - 1.55 = 0.45 ->
    # cell (2, 2); goal (1.55, -0.15): x = 2.55, y = 2.0 - 0.35 = 1.65 -> cell (8, 12)
    w = write_world(
        tmp_path, 'yaml = "office.yaml"\nstart = [-0.55, 1.05]\ngoal = [1.55, -0.15]\ncell = 0.2'
    )
    w.write_text(w.read_text().replace("[occupancy]", "[robot]\nradius = 0.05\n[occupancy]"))
    world = load_world(w)
    assert world.start == (2, 2) and world.goal == (8, 12)
    assert world.shape == (10, 15)
    occ = world.occupancy
    for p in [(-0.55, 1.05), (1.55, -0.15), (0.0, 0.0)]:
        assert np.allclose(occ.to_map(*occ.to_internal(*p)), p)


def test_a_rotated_origin_turns_the_map_frame(tmp_path):
    a = room(40, 40)
    write_ros_map(tmp_path, a, origin=f"[1.0, 2.0, {math.pi / 2}]")
    w = write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.5, 2.5]\ngoal = [-0.5, 3.5]')
    occ = load_world(w).occupancy
    # yaw 90 degrees: the image's +u (columns) is the map's +y, its +v (up) the map's -x.
    # map (0.5, 2.5) is u = 0.5, v = 0.5: internal (0.5, 2.0 - 0.5)
    assert np.allclose(occ.to_internal(0.5, 2.5), (0.5, 1.5))


# --------------------------------------------------------------------------- inflation


def pixel_union(obstacle: np.ndarray, res: float):
    r, c = np.nonzero(obstacle)
    boxes = shapely.box(c * res, r * res, (c + 1) * res, (r + 1) * res)
    h, w = obstacle.shape
    outside = shapely.box(-1, -1, w * res + 1, h * res + 1).difference(
        shapely.box(0, 0, w * res, h * res)
    )
    return shapely.union_all([*boxes, outside])


@pytest.mark.parametrize("k, clearance_px", [(4, 3.1), (5, 2.2), (3, 1.45)])
def test_inflation_matches_shapely_distances_to_the_pixel_squares(k, clearance_px):
    rng = np.random.default_rng(k)
    obstacle = rng.random((37, 41)) < 0.03
    blocked, right, down = inflate(obstacle, k, clearance_px)
    union = pixel_union(obstacle, 1.0)
    rows, cols = blocked.shape
    assert (rows, cols) == (-(-37 // k), -(-41 // k))
    centre = [shapely.Point((c + 0.5) * k, (r + 0.5) * k) for r in range(rows) for c in range(cols)]
    want = shapely.distance(centre, union).reshape(rows, cols) <= clearance_px
    assert np.array_equal(blocked, want)
    seg = [
        shapely.LineString([((c + 0.5) * k, (r + 0.5) * k), ((c + 1.5) * k, (r + 0.5) * k)])
        for r in range(rows)
        for c in range(cols - 1)
    ]
    want = shapely.distance(seg, union).reshape(rows, cols - 1) <= clearance_px
    assert np.array_equal(right, want)
    seg = [
        shapely.LineString([((c + 0.5) * k, (r + 0.5) * k), ((c + 0.5) * k, (r + 1.5) * k)])
        for r in range(rows - 1)
        for c in range(cols)
    ]
    want = shapely.distance(seg, union).reshape(rows - 1, cols) <= clearance_px
    assert np.array_equal(down, want)


def test_a_move_that_loses_the_clearance_is_blocked_in_the_model(tmp_path):
    # cells of 8 pixels (0.4 m); clearance 0.155 m = 3.1 px. One obstacle pixel between the
    # centres of cells (1, 1) and (1, 2), 2 px above their joining line: both centres are
    # sqrt(4^2 + 2^2) > 3.1 px from it (pixel square at x 15..16, y 9..10 vs centres (12, 12),
    # (20, 12)), but the segment passes 2 px from it
    a = np.full((24, 32), 254, np.uint8)
    a[9, 15] = 0
    write_pgm(tmp_path / "m.pgm", a)
    w = write_world(
        tmp_path,
        'image = "m.pgm"\nresolution = 0.05\norigin = [0.0, 0.0, 0.0]\n'
        "start = [0.6, 0.6]\ngoal = [1.0, 0.6]\ncell = 0.4",
    )
    world = load_world(w)
    assert world.start == (1, 1) and world.goal == (1, 2)
    assert world.cells[1, 1] == "S" and world.cells[1, 2] == "G"  # both free
    model = maze_model(world)
    right = ACTIONS.index("right")
    assert model.blocked[model.start, right]
    assert model.optimal_steps == bfs(world)
    assert model.optimal_steps > 1


def test_a_goal_reachable_only_across_a_cut_move_is_refused(tmp_path):
    # a wall of obstacle pixels splits the map but for a gap of 4 pixels (0.2 m), narrower
    # than the inflated robot (2 * 0.155 m): no open move crosses it
    a = np.full((24, 48), 254, np.uint8)
    a[:, 24] = 0
    a[10:14, 24] = 254
    write_pgm(tmp_path / "m.pgm", a)
    table = 'image = "m.pgm"\nresolution = 0.05\norigin = [0.0, 0.0, 0.0]\ncell = 0.4\n'
    w = write_world(tmp_path, table + "start = [0.2, 0.6]\ngoal = [2.2, 0.6]")
    with pytest.raises(WorldError, match="cannot be reached from the start"):
        load_world(w)
    a[6:18, 24] = 254  # a gap of 0.6 m: open
    write_pgm(tmp_path / "m.pgm", a)
    assert load_world(w).goal == (1, 5)


@pytest.mark.parametrize("seed", range(6))
def test_connected_components_with_cuts_match_a_breadth_first_search(seed):
    from apf_robot.maze.components import connected_components

    rng = np.random.default_rng(seed)
    rows, cols = 9, 11
    passable = rng.random((rows, cols)) < 0.8
    right = rng.random((rows, cols - 1)) < 0.3
    down = rng.random((rows - 1, cols)) < 0.3
    labels = connected_components(passable, (right, down))
    for start in zip(*np.nonzero(passable), strict=True):
        seen = {start}
        todo = deque([start])
        while todo:
            r, c = todo.popleft()
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                nr, nc = r + dr, c + dc
                if not (0 <= nr < rows and 0 <= nc < cols) or not passable[nr, nc]:
                    continue
                if dc and right[r, min(c, nc)] or dr and down[min(r, nr), c]:
                    continue
                if (nr, nc) not in seen:
                    seen.add((nr, nc))
                    todo.append((nr, nc))
        same = {tuple(x) for x in np.argwhere(labels == labels[start])}
        assert same == seen


def bfs(world, start=None, goal=None, door_open=False) -> int | None:
    """Shortest path on the lattice, by moves that are not cut; door cells closed unless
    ``door_open``."""
    occ = world.occupancy
    right, down = occ.cuts_open if door_open else occ.cuts_closed
    free = (world.cells != "#") & (door_open | ~world.door_mask)
    rows, cols = world.shape
    start, goal = start or world.start, goal or world.goal
    seen = {start: 0}
    todo = deque([start])
    while todo:
        r, c = todo.popleft()
        if (r, c) == goal:
            return seen[(r, c)]
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if not (0 <= nr < rows and 0 <= nc < cols) or not free[nr, nc]:
                continue
            if dc and right[r, min(c, nc)] or dr and down[min(r, nr), c]:
                continue
            if (nr, nc) not in seen:
                seen[(nr, nc)] = seen[(r, c)] + 1
                todo.append((nr, nc))
    return None


def test_a_door_rectangle_shuts_until_the_key_is_held(tmp_path):
    # a room 3 m x 2 m split by a wall at x = 1.5 m with a 0.6 m gap at y 0.7..1.3 m; the
    # door rectangle fills the gap; the key is in the west half
    a = room(40, 60)
    a[1:-1, 30:32] = 0
    a[14:26, 30:32] = 254
    write_ros_map(tmp_path, a)
    table = 'yaml = "office.yaml"\nstart = [0.4, 1.6]\ngoal = [2.6, 1.6]\n'
    w = write_world(tmp_path, table + "key = [0.4, 0.3]\ndoor = [1.45, 0.6, 1.65, 1.4]")
    world = load_world(w)
    assert world.doors and all(world.cells[d] == "D" for d in world.doors)
    assert bfs(world) is None  # shut: no way from the start to the goal
    legs = bfs(world, goal=world.key), bfs(world, start=world.key, door_open=True)
    assert maze_model(world).optimal_steps == legs[0] + legs[1]
    # the model blocks exactly the cut moves: shut on the keyless plane, open with the key
    model = maze_model(world)
    space, right = model.space, ACTIONS.index("right")
    for plane, (cut, _) in enumerate((world.occupancy.cuts_closed, world.occupancy.cuts_open)):
        for r, c in zip(
            *np.nonzero(~model.obstacle.reshape(space.shape)[plane, :, :-1]), strict=True
        ):
            s0, s1 = space.index(r, c, plane), space.index(r, c + 1, plane)
            if not model.obstacle[s1]:
                assert model.blocked[s0, right] == cut[r, c]
    assert (world.occupancy.cuts_closed[0] != world.occupancy.cuts_open[0]).any()
    # without the door the goal is nearer than by way of the key
    plain = load_world(write_world(tmp_path, table, "plain"))
    assert maze_model(plain).optimal_steps < legs[0] + legs[1]


def test_a_door_that_shuts_nothing_is_refused(tmp_path):
    """A door off the map (or inside a wall) would make the key open nothing, silently."""
    a = room(40, 60)
    a[1:-1, 30:32] = 0
    a[14:26, 30:32] = 254
    write_ros_map(tmp_path, a)
    table = 'yaml = "office.yaml"\nstart = [0.4, 1.6]\ngoal = [0.4, 1.0]\nkey = [0.4, 0.3]\n'
    with pytest.raises(MapError, match="shuts no free cell and cuts no move"):
        load_world(write_world(tmp_path, table + "door = [50, 50, 51, 51]", "off"))
    with pytest.raises(MapError, match="shuts no free cell"):  # inside the dividing wall
        load_world(write_world(tmp_path, table + "door = [1.5, 0.1, 1.55, 0.5]", "wall"))


def test_a_door_that_only_cuts_a_move_cuts_it_until_the_key_is_held(tmp_path):
    # cells of 7 pixels; clearance 3.1 px. A one-pixel door (x 13..14, y 7..8 px from the top)
    # is 3.54 px from the centres of cells (1, 1) and (1, 2), (10.5, 10.5) and (17.5, 10.5),
    # and 2.5 px from the segment between them
    a = room(40, 60)
    write_ros_map(tmp_path, a)
    w = write_world(
        tmp_path,
        'yaml = "office.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]\nkey = [2.5, 0.3]\n'
        "door = [0.655, 1.605, 0.695, 1.645]",
    )
    world = load_world(w)
    assert world.doors == () and world.cells[1, 1] == "." and world.cells[1, 2] == "."
    model = maze_model(world)
    space, right = model.space, ACTIONS.index("right")
    assert model.blocked[space.index(1, 1, 0), right]
    assert not model.blocked[space.index(1, 1, 1), right]


def test_a_start_that_is_not_free_names_the_nearest_free_point(tmp_path):
    a = room(40, 60)
    write_ros_map(tmp_path, a)
    w = write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.02, 1.0]\ngoal = [2.5, 1.5]')
    with pytest.raises(MapError) as err:
        load_world(w)
    msg = str(err.value)
    assert "start [0.02, 1]" in msg and "not free after inflation" in msg
    world = load_world(
        write_world(tmp_path, 'yaml = "office.yaml"\nstart = [1, 1]\ngoal = [2.5, 1.5]', "ok")
    )
    # independently: free cells' centres in the map frame, the one nearest (0.02, 1.0)
    s = world.occupancy.cell
    fr, fc = np.nonzero(world.cells != "#")
    xs, ys = (fc + 0.5) * s, 2.0 - (fr + 0.5) * s
    i = np.argmin((xs - 0.02) ** 2 + (ys - 1.0) ** 2)
    assert f"[{xs[i]:.3f}, {ys[i]:.3f}]" in msg


# ----------------------------------------------------------------------------- bad input


BAD = [
    # (files to write: name -> bytes or None for a folder, [occupancy] table, words)
    ({}, 'yaml = "none.yaml"\nstart = [1, 1]\ngoal = [2, 1]', ["none.yaml", "cannot read"]),
    (
        {"m.yaml": b"image: m.pgm\nresolution: [0.05\n"},
        'yaml = "m.yaml"\nstart = [1, 1]\ngoal = [2, 1]',
        ["m.yaml", "not valid YAML at line"],
    ),
    (
        {
            "m.yaml": b"image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
            b"occupied_thresh: 0.2\nfree_thresh: 0.5\n"
        },
        'yaml = "m.yaml"\nstart = [1, 1]\ngoal = [2, 1]',
        ["m.yaml", "free_thresh (0.5) must be below occupied_thresh (0.2)"],
    ),
    (
        {"m.yaml": b"image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"},
        'yaml = "m.yaml"\nstart = [1, 1]\ngoal = [2, 1]',
        ["m.yaml", "missing the required key 'negate'"],
    ),
    (
        {
            "m.yaml": b"image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
            b"occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        },
        'yaml = "m.yaml"\nstart = [1, 1]\ngoal = [2, 1]',
        ["gone.pgm", "m.yaml 'image'", "cannot read the map image"],
    ),
    (
        {"m.png": b"not a picture at all"},
        'image = "m.png"\nresolution = 0.05\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
        ["m.png", "cannot read the map image"],
    ),
    (
        {"m.png": None},
        'image = "m.png"\nresolution = 0.05\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
        ["m.png", "is a folder"],
    ),
    (
        {},
        'image = "m.png"\nresolution = -1\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
        ["[occupancy]", "'resolution' must be in [1e-06, 100]"],
    ),
    (
        {},
        'image = "m.png"\nresolution = 0.05\norigin = [0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
        ["'origin' must be [x, y, yaw], finite"],
    ),
    (
        {},
        'image = "m.png"\nresolution = 0.05\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]'
        "\ncell = 0.33",
        ["'cell' (0.33 m) must be a whole number of pixels", "use 0.3 or 0.35"],
    ),
    ({}, 'imag = "m.png"', ["unknown key 'imag'", "did you mean 'image'?"]),
    ({}, 'image = "m.png"\nyaml = "m.yaml"', ["exactly one of 'yaml'"]),
]


@pytest.mark.parametrize("files, table, words", BAD)
def test_bad_map_input_exits_2_with_one_line(tmp_path, capsys, files, table, words):
    for name, data in files.items():
        if data is None:
            (tmp_path / name).mkdir()
        else:
            (tmp_path / name).write_bytes(data)
    world = write_world(tmp_path, table)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run_cli(capsys, "info", world)
    assert code == 2 and out == ""
    line = err.strip()
    assert "\n" not in line and "Traceback" not in line
    for word in words:
        assert word in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_a_fifo_as_the_map_image_is_refused_before_it_is_opened(tmp_path, capsys):
    os.mkfifo(tmp_path / "m.pgm")
    world = write_world(
        tmp_path,
        'image = "m.pgm"\nresolution = 0.05\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
    )
    code, _, err = run_cli(capsys, "info", world)
    assert code == 2 and "m.pgm" in err and "not a regular file" in err


def test_a_4000_pixel_map_over_the_budget_is_refused_with_the_figure(tmp_path, capsys, monkeypatch):
    from PIL import Image

    Image.fromarray(np.full((4000, 4000), 254, np.uint8)).save(tmp_path / "big.png")
    world = write_world(
        tmp_path,
        'image = "big.png"\nresolution = 0.05\norigin = [0, 0, 0]\nstart = [1, 1]\ngoal = [2, 1]',
    )
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.5")
    code, _, err = run_cli(capsys, "info", world)
    assert code == 2
    assert "a 4000x4000 map needs about 768 MB" in err and "500 MB" in err


# ------------------------------------------------------------------ IR-sim's cave.png


def cave_png() -> Path:
    """IR-sim's cave.png, found through the installed distribution (irsim not imported)."""
    try:
        dist = importlib.metadata.distribution("ir-sim")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("ir-sim is not installed (it is in the test extra)")
    path = Path(dist.locate_file("irsim/world/map/cave.png"))
    assert path.is_file()
    return path


def cave_world(tmp_path: Path, start="[5.0, 8.0]", goal="[10.0, 24.0]") -> Path:
    path = tmp_path / "cave.toml"
    path.write_text(
        'name = "cave"\n[occupancy]\n'
        f'image = "{cave_png()}"\nresolution = 0.1\norigin = [0.0, 0.0, 0.0]\n'
        f"start = {start}\ngoal = {goal}\n"
    )
    return path


def test_cave_walls_are_the_pixels_within_the_stated_tolerance(tmp_path):
    world = load_world(cave_world(tmp_path))
    occ = world.occupancy
    assert occ.obstacle.shape == (500, 500) and occ.resolution == 0.1
    exact = pixel_union(occ.obstacle, 0.1).difference(
        shapely.box(-1, -1, 51, 51).difference(shapely.box(0, 0, 50, 50))
    )
    assert shapely.hausdorff_distance(exact, occ.walls) <= 0.5 * 0.1 + 1e-9
    assert abs(occ.walls.area - exact.area) < 0.02 * exact.area
    # default cell from the robot: 2 * (0.105 + 0.05) = 0.31 m, rounded up to whole pixels
    assert occ.cell == pytest.approx(0.4)
    # and the robot's physics gets these walls, not the lattice's cells
    from apf_robot.robot.geometry import build

    walls = build(world, occ.cell).walls
    assert walls.area == pytest.approx(occ.obstacle.sum() * 0.1 * 0.1, rel=0.02)


def test_a_robot_driving_a_learned_field_on_the_cave_never_touches_a_wall(tmp_path):
    from apf_robot import run_grid, run_robot

    world = load_world(cave_world(tmp_path))
    grid = run_grid(world, trials=10, seed=0)
    robot = run_robot(world, trials=1, seed=0, field=grid.fields[0], record_poses=True)
    trial = robot.trials[0]
    assert trial.outcome == "reached"
    assert trial.collisions == 0
    # independently: every recorded pose keeps the robot's disc off the obstacle pixels
    occ = world.occupancy
    exact = pixel_union(occ.obstacle, occ.resolution)
    xy = trial.poses[:, 1:3]
    d = shapely.distance(shapely.points(xy), exact)
    assert d.min() > world.param("robot", "radius")
    # and it went where it was sent: the last pose is in the goal cell, in map metres
    gx, gy = occ.to_map(*xy[-1])
    assert math.hypot(gx - 10.0, gy - 24.0) < occ.cell


def test_every_command_takes_an_occupancy_world(tmp_path, capsys):
    world = cave_world(tmp_path)
    code, out, _ = run_cli(capsys, "info", world)
    assert code == 0 and "125 rows x 125 columns" in out
    code, out, _ = run_cli(
        capsys, "run", world, "--trials", "3", "--quiet", "--out", tmp_path / "g.json"
    )
    assert code == 0
    doc = json.loads((tmp_path / "g.json").read_text())
    assert doc["optimal_steps"] == bfs(load_world(world))
    code, _, _ = run_cli(
        capsys,
        "run",
        world,
        "--mode",
        "continuous",
        "--trials",
        "1",
        "--quiet",
        "--out",
        tmp_path / "c.json",
    )
    assert code == 0
    assert json.loads((tmp_path / "c.json").read_text())["trials"][0]["outcome"] == "reached"
    code, out, _ = run_cli(capsys, "compare", world, "--trials", "1")
    assert code == 0 and "same planner decisions" in out
    code, out, _ = run_cli(capsys, "table1", world, "--simulations", "2", "--trials", "3")
    assert code == 0
    code, out, _ = run_cli(
        capsys,
        "baselines",
        world,
        "--simulations",
        "1",
        "--trials",
        "2",
        "--quiet",
        "--out",
        tmp_path / "b.json",
    )
    assert code == 0 and (tmp_path / "b.json").is_file()


def test_info_json_and_study_take_an_occupancy_world(tmp_path, capsys):
    world = cave_world(tmp_path)
    code, out, _ = run_cli(capsys, "info", world, "--json")
    assert code == 0
    occ = json.loads(out)["occupancy"]
    assert occ["pixels"] == [500, 500] and occ["cell_m"] == 0.4
    assert occ["obstacle_pixels"] == int((load_world(world).occupancy.obstacle).sum())
    code, _, _ = run_cli(
        capsys,
        "study",
        world,
        "--levels",
        "none",
        "--trials",
        "2",
        "--simulations",
        "1",
        "--transfer-trials",
        "1",
        "--out-dir",
        tmp_path / "st",
        "--quiet",
    )
    assert code == 0 and (tmp_path / "st" / "study.json").is_file()


def test_a_world_parsed_from_text_resolves_paths_against_its_source_file(tmp_path, monkeypatch):
    # a sweep's workers parse the world's text with source = its path: the image must still
    # be found next to the world file, whatever the worker's current folder
    from apf_robot.maze.world import parse_world

    a = room()
    write_ros_map(tmp_path, a)
    w = write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    world = parse_world(w.read_text(), source=str(w))
    assert world.occupancy.image == str(tmp_path / "office.pgm")


def test_a_recording_shows_the_map_image_in_metres(tmp_path, capsys):
    rr = pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    world = cave_world(tmp_path)
    rrd = tmp_path / "c.rrd"
    code, _, _ = run_cli(
        capsys,
        "run",
        world,
        "--mode",
        "continuous",
        "--trials",
        "1",
        "--quiet",
        "--record",
        rrd,
    )
    assert code == 0
    found = {}
    for chunk in RrdReader(str(rrd)).stream():
        if str(chunk.entity_path) not in ("/world/map", "/world/walls"):
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:  # component columns, not the time columns
                found.setdefault(str(chunk.entity_path), {})[name] = batch.column(name).to_pylist()
    image = found["/world/map"]
    assert image["Transform3D:scale"][0][0] == pytest.approx([0.1, 0.1, 1.0])
    fmt = image["Image:format"][0][0]
    assert (fmt["width"], fmt["height"]) == (500, 500)
    assert "LineStrips2D:strips" in found["/world/walls"]
    assert rr is not None


def test_a_lattice_too_large_is_refused_from_the_header(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.full((5000, 5000), 254, np.uint8)).save(tmp_path / "big.png")
    world = tmp_path / "w.toml"
    world.write_text(
        "[robot]\nradius = 0.01\n[continuous]\nhysteresis = 0.005\n"
        "[controller]\ntolerance = 0.005\n[occupancy]\n"
        'image = "big.png"\nresolution = 0.05\norigin = [0, 0, 0]\n'
        "start = [1, 1]\ngoal = [2, 1]\ncell = 0.05\n"
    )
    code, _, err = run_cli(capsys, "info", world)
    assert code == 2
    assert "a 5000x5000 map in cells of 0.05 m is 25000000 planning cells" in err
    assert "raise 'cell'" in err


def test_a_sweep_takes_an_occupancy_world(tmp_path, capsys):
    pytest.importorskip("dask")
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    cave_world(tmp_path)
    spec = tmp_path / "s.toml"
    spec.write_text(
        'worlds = ["cave.toml"]\nmodes = ["grid"]\nseeds = [0]\nsimulations = 1\ntrials = 3\n'
        '[parameters]\n"planner.fill_speed" = [2.0, 3.0]\n'
    )
    out = tmp_path / "s.parquet"
    code, _, err = run_cli(capsys, "sweep", spec, "--out", out, "--workers", "1", "--quiet")
    assert code == 0, err
    table = pq.read_table(out).to_pylist()
    assert len(table) == 6 and {r["world"] for r in table} == {"cave"}


def test_no_output_may_overwrite_the_map_it_was_read_from(tmp_path, capsys):
    write_ros_map(tmp_path, room())
    w = write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]')
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for argv in (
        ("run", w, "--trials", "1", "--quiet", "--out", tmp_path / "office.pgm"),
        ("run", w, "--trials", "1", "--quiet", "--save-field", tmp_path / "office.yaml"),
        ("baselines", w, "--simulations", "1", "--trials", "1", "--out", tmp_path / "office.yaml"),
        ("table1", w, "--simulations", "1", "--trials", "1", "--out", tmp_path / "office.pgm"),
    ):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2 and "an output must never be an input" in err, argv
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_an_edited_map_is_a_new_sweep_task(tmp_path):
    from apf_robot.sweep import load_spec

    write_ros_map(tmp_path, room())
    write_world(tmp_path, 'yaml = "office.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]')
    spec = tmp_path / "s.toml"
    spec.write_text('worlds = ["w.toml"]\nseeds = [0]\ntrials = 1\n')
    first = load_spec(spec).tasks[0]
    assert first.world.map_files and first.world.map_digest
    write_pgm(tmp_path / "office.pgm", room(40, 62))  # same YAML, another image
    assert load_spec(spec).tasks[0].id != first.id


def test_equal_thresholds_are_refused(tmp_path):
    # map_server's bands: free below free_thresh, occupied above occupied_thresh; equal ones
    # leave no unknown band between, and the check is free_thresh >= occupied_thresh
    yaml_path = write_ros_map(tmp_path, room(), free_thresh=0.5, occupied_thresh=0.5)
    with pytest.raises(MapError, match=r"free_thresh \(0.5\) must be below occupied_thresh"):
        map_settings("t", read_yaml(yaml_path, "t"), False)


def test_the_inflation_disc_holds_pixels_at_exactly_the_clearance():
    # every pixel square whose distance to the segment is at most rp, by shapely: with rp a
    # whole number, squares at exactly rp (the disc's edge) exist and must be in
    from apf_robot.maze.inflate import _offsets

    for k, span, rp in ((0, (0.0, 3.0), 2.0), (1, (0.0, 2.0), 3.0), (2, (1.0, 1.0), 1.0)):
        di, dj = _offsets(k, rp, span)
        got = set(zip(di.tolist(), dj.tolist(), strict=True))
        a, b = (span[0], k / 2), (span[1], k / 2)
        seg = shapely.LineString([a, b]) if a != b else shapely.Point(a)
        want = set()
        edge = 0
        for i in range(-20, 21):
            for j in range(-20, 21):
                d = shapely.box(j, i, j + 1, i + 1).distance(seg)
                if d <= rp:
                    want.add((i, j))
                    edge += d == rp
        assert edge > 0  # the case exists
        assert got == want, (k, span, rp)
