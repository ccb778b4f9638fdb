import json
import subprocess
import sys

import numpy as np
import pytest

from robot_ipp.errors import UserError
from robot_ipp.floorplan import FREE, HEAVY, LIGHT, load_floorplan
from robot_ipp.world import BuildParams, build_world, list_worlds, load_world
from tests.conftest import REPO, small_spec, write_world


def test_shipped_worlds_listed():
    assert {"area_one", "area_two"} <= set(list_worlds())


def test_area_one_contract(area_one):
    w = area_one
    rows = [(0.0, [2, 4.5]), (2.5, [2, 4.5, 7])] + [(y, [2, 4.5, 7, 9.5, 12, 14.5]) for y in (5.0, 7.5, 10.0)]
    rows.append((12.5, [2, 4.5, 7, 9.5]))
    expect = [[x, y] for y, xs in rows for x in xs]
    assert w.vertices.tolist() == expect
    assert len(w.edges) == 42
    assert np.allclose(w.lengths, 2.5)
    # edges are exactly the 4-neighbour pairs 2.5 m apart
    d = np.linalg.norm(w.vertices[:, None] - w.vertices[None], axis=2)
    pairs = {(int(a), int(b)) for a, b in zip(*np.nonzero(np.isclose(d, 2.5))) if a < b}
    assert {tuple(e) for e in w.edges.tolist()} == pairs
    assert w.sample_interval == 0.5
    assert len(w.pilot) == 20 and len(w.access_points) == 10
    assert w.kernel["paper"] == {"name": "exponential", "variance": 168.40, "lengthscale": 23.86, "noise_variance": 1.08}


def test_area_two_contract(area_two):
    w = area_two
    assert w.n_vertices == 61 and len(w.edges) == 97
    stem = [[x, y] for y in (2, 6, 10, 14, 18) for x in (18, 20)]
    assert w.vertices[:10].tolist() == stem
    cols = [0, 4, 8, 12, 18, 20] + list(range(24, 65, 4))
    for r, y in enumerate((22.5, 24.0, 25.5)):
        assert w.vertices[10 + 17 * r : 27 + 17 * r].tolist() == [[x, y] for x in cols]
    edges = {tuple(e) for e in w.edges.tolist()}
    assert (8, 14) in edges and (9, 15) in edges  # the stem's top joins the bar's first row
    assert (12, 13) in edges and (13, 14) in edges  # 12 -> 18 m along the bar
    assert w.sample_interval == 1.0
    assert len(w.pilot) == 30 and len(w.access_points) == 15
    assert w.kernel["paper"] == {"name": "exponential", "variance": 103.22, "lengthscale": 32.17, "noise_variance": 3.3}
    span = w.vertices.max(axis=0) - w.vertices.min(axis=0)
    assert span.tolist() == [64.0, 23.5]


@pytest.mark.parametrize("name", ["area_one", "area_two"])
def test_vertices_free_and_edges_cross_no_wall(name):
    """Checked on the image itself, pixel by pixel (not through the World's own validation)."""
    w = load_world(name)
    fp = json.loads((w.root / "world.json").read_text())["floorplan"]
    plan = load_floorplan(w.root / fp["image"], fp["resolution"], fp["origin"])
    for x in np.concatenate([w.vertices, w.pilot]):
        r, c = plan.to_pixel(x[None])
        assert plan.labels[r[0], c[0]] == FREE
    for u, v in w.edges:
        t = np.linspace(0, 1, 2000)[:, None]
        r, c = plan.to_pixel(w.vertices[u] + t * (w.vertices[v] - w.vertices[u]))
        assert np.all(plan.labels[r, c] == FREE), f"edge {u}-{v} crosses a wall"
    # vertices keep room for the robot (~0.4 x 0.3 m)
    assert plan.clearance_at(w.vertices).min() > 0.5
    # the floor plan has walls of both materials
    assert (plan.labels == LIGHT).any() and (plan.labels == HEAVY).any()


def test_generator_reproduces_shipped_worlds(tmp_path):
    """The committed worlds are exactly what worlds/make_paper_worlds.py writes."""
    code = ("import sys, numpy as np; sys.path.insert(0, 'worlds'); import make_paper_worlds as m; from pathlib import Path; "
            f"m.area_one(Path({str(tmp_path / 'a1')!r}), np.random.default_rng(1)); "
            f"m.area_two(Path({str(tmp_path / 'a2')!r}), np.random.default_rng(2))")
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)
    for new, old in (("a1", "area_one"), ("a2", "area_two")):
        assert json.loads((tmp_path / new / "world.json").read_text()) == json.loads((REPO / "worlds" / old / "world.json").read_text())
        a = load_floorplan(tmp_path / new / "floorplan.png", 0.05).labels
        b = load_floorplan(REPO / "worlds" / old / "floorplan.png", 0.05).labels
        assert np.array_equal(a, b)


def test_shortest_paths_and_check_path(area_one):
    assert area_one.shortest[0, 26] == pytest.approx(2.5 * (3 + 5))  # (2,0) -> (9.5,12.5): Manhattan on the grid
    assert area_one.check_path([0, 1, 3, 1, 0]) == pytest.approx(10.0)
    with pytest.raises(UserError, match="not an edge"):
        area_one.check_path([0, 5])
    with pytest.raises(UserError, match="not in world"):
        area_one.check_path([0, 27])
    with pytest.raises(UserError, match="empty"):
        area_one.check_path([])


def test_load_by_path(tmp_path):
    folder = write_world(tmp_path / "w", small_spec())
    w = load_world(folder)
    assert w.n_vertices == 4 and w.lengths.tolist() == [2.0] * 4
    assert load_world(folder / "world.json").name == "small"


@pytest.mark.parametrize(
    "over, message",
    [
        ({"vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [5.0, 1.0]]}, "not in free space"),
        ({"vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [7.0, 1.0]], "edges": [[0, 1], [0, 2], [1, 3]]}, "crosses a wall"),
        ({"edges": [[0, 1], [2, 3]]}, "disconnected"),
        ({"edges": [[0, 1], [0, 9]]}, "outside 0-3"),
        ({"edges": [[0, 1], [1, 1]]}, "to itself"),
        ({"edges": [[0, 1], [1, 0], [0, 2], [2, 3]]}, "listed twice"),
        ({"sample_interval": 0}, "sample_interval"),
        ({"vertices": "many"}, "'vertices' must be"),
        ({"access_points": []}, "no access points"),
        ({"floorplan": {"image": "floorplan.png", "resolution": -1}}, "resolution must be a finite number > 0"),
        ({"floorplan": {"image": "floorplan.png", "resolution": float("inf")}}, "resolution must be a finite number > 0"),
        ({"floorplan": {"image": "floorplan.png", "resolution": "0.05"}}, "resolution must be a finite number > 0 of metres per pixel, got '0.05'"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 10**400}}, "resolution must be a finite number > 0"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": [10**400, 0]}}, "two finite numbers"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": 0}}, "two finite numbers"),
        ({"sample_interval": 10**400}, "'sample_interval' must be a positive distance"),
        ({"vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [10**400, 3.0]]}, "'vertices' must be a list of 2-number lists"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 1e306},
          "vertices": [[1e306, 1e306], [1.7e308, 1e306], [1e306, 1.1e308], [1.7e308, 1.1e308]]},
         r"beyond \+-1e\+07 m of \(0, 0\), farther than projected coordinates on Earth reach; check that the origin is "
         "in metres and the scale in metres per pixel"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": [1e15, 1e15]}},
         r"its origin \[1e\+15, 1e\+15\] m and scale 0.05 m/px put it beyond \+-1e\+07 m"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": [9999995.0, 0.0]}}, "beyond \\+-1e\\+07 m"),
        ({"floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": [float("inf"), 0]}}, "two finite numbers"),
        ({"floorplan": {"image": 5, "resolution": 0.05}}, "floorplan image must be the file name"),
        ({"name": ["a"]}, "'name' must be a string"),
        ({"description": 7}, "'description' must be a string"),
        ({"sample_interval": float("inf")}, "'sample_interval' must be a positive distance"),
        ({"sample_interval": "0.5"}, "'sample_interval' must be a positive distance"),
        ({"sample_interval": 1e-6}, r"'sample_interval' 1e-06 m is 2e\+06 samples along its longest edge \(2 m\); the most is 1000, "
                                    "so it must be at least 0.002 m"),
        ({"sample_interval": 12.0}, r"'sample_interval' 12 m is longer than the floor plan's diagonal \(11.7 m\): a walk "
                                    "would be sampled at its start and hardly anywhere else; give at most 11.7 m"),
        ({"sample_interval": 1e300}, "longer than the floor plan's diagonal"),
        ({"vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [1e308, 3.0]]}, r"vertex 3 at \[1e\+308, 3.0\] lies off the floor plan"),
        ({"access_points": [[-1e308, 3.0]]}, "access point 0 at .* lies more than 1000 m off the floor plan"),
        ({"access_points": [[8.0, 3.0]] * 257}, "has 257 access points; the most is 256"),
        ({"pilot": [[2.0, 2.0]] * 2001}, "has 2001 pilot locations; the most is 2000"),
        ({"pilot": [[2.0, 2.0], [2.0, -1001.0], [4.0, 4.5]]}, r"pilot location 1 at \[2.0, -1001.0\] lies more than 1000 m off "
                                                          r"the floor plan \(x 0 to 10 m, y 0 to 6 m\)"),
        ({"floorplan": {"image": "nothere.png", "resolution": 0.05}}, "does not exist"),
        ({"floorplan": "plan.png"}, "needs \"floorplan\""),
    ],
)
def test_malformed_worlds(tmp_path, over, message):
    folder = write_world(tmp_path / "w", small_spec(**over))
    with pytest.raises(UserError, match=message):
        load_world(folder)


def test_the_least_sample_interval_loads(tmp_path):
    """MAX_EDGE_SAMPLES samples on the longest edge (2 m here) is allowed; the bound is not off by one."""
    from robot_ipp.world import MAX_EDGE_SAMPLES

    w = load_world(write_world(tmp_path / "w", small_spec(sample_interval=2.0 / MAX_EDGE_SAMPLES)))
    assert w.sample_interval == 2.0 / MAX_EDGE_SAMPLES


def test_the_largest_sample_interval_loads(tmp_path):
    """A sample interval as long as the floor plan's diagonal (10 m x 6 m here) is allowed."""
    d = float(np.hypot(10.0, 6.0))
    assert load_world(write_world(tmp_path / "w", small_spec(sample_interval=d))).sample_interval == d


def test_access_points_and_pilots_may_lie_near_the_floor_plan(tmp_path):
    """An AP next door (up to MAX_OFF_PLAN_M beyond the image) and a pilot just outside it load;
    the field is still finite there."""
    from robot_ipp.field import RSSField

    w = load_world(write_world(tmp_path / "w", small_spec(access_points=[[8.0, 3.0], [1010.0, 3.0]],
                                                          pilot=[[2.0, 2.0], [1.5, 4.0], [-3.0, 4.5]])))
    assert np.isfinite(RSSField(w).value(np.vstack([w.vertices, w.pilot]))).all()


def test_invalid_json_and_unknown_world(tmp_path):
    folder = write_world(tmp_path / "w", small_spec())
    (folder / "world.json").write_text("{ not json")
    with pytest.raises(UserError, match="not valid JSON"):
        load_world(folder)
    (folder / "world.json").write_text('{"sample_interval": 1' + "0" * 5000 + "}")  # more digits than Python reads
    with pytest.raises(UserError, match="not valid JSON .*Exceeds the limit"):
        load_world(folder)
    with pytest.raises(UserError, match="unknown world 'atlantis'"):
        load_world("atlantis")


def test_world_build_on_two_rooms(two_rooms_png, tmp_path):
    rng = np.random.default_rng(0)
    w = build_world(two_rooms_png, 0.05, tmp_path / "built", BuildParams(spacing=1.0, clearance=0.3), rng)
    # both rooms are reached through the door, all edges have line of sight with clearance
    assert (w.vertices[:, 0] < 5).any() and (w.vertices[:, 0] > 5).any()
    for u, v in w.edges:
        assert w.floorplan.segment_clear(w.vertices[u], w.vertices[v], 0.3)
    assert np.all(np.isin(w.lengths, [1.0]))
    assert len(w.access_points) == 6 and len(w.pilot) == 20
    assert w.kernel == {"default": "fitted"}
    # deterministic for a seed
    w2 = build_world(two_rooms_png, 0.05, tmp_path / "again", BuildParams(spacing=1.0, clearance=0.3), np.random.default_rng(0))
    assert np.array_equal(w.vertices, w2.vertices) and np.array_equal(w.access_points, w2.access_points)


def test_world_build_given_points_and_bad_input(two_rooms_png, tmp_path):
    aps = np.array([[1.0, 1.0], [9.0, 5.0]])
    w = build_world(two_rooms_png, 0.05, tmp_path / "b", BuildParams(spacing=1.0), np.random.default_rng(0), access_points=aps)
    assert w.access_points.tolist() == aps.tolist()
    with pytest.raises(UserError, match="scale must be > 0"):
        build_world(two_rooms_png, 0.0, tmp_path / "c", BuildParams(), np.random.default_rng(0))
    with pytest.raises(UserError, match="--spacing must be a finite number > 0 m, got 0"):
        build_world(two_rooms_png, 0.05, tmp_path / "c", BuildParams(spacing=0), np.random.default_rng(0))
    with pytest.raises(UserError, match="fewer than 2 grid points"):
        build_world(two_rooms_png, 0.05, tmp_path / "c", BuildParams(spacing=1.0, clearance=5.0), np.random.default_rng(0))
