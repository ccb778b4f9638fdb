import json
import subprocess
import sys

import networkx as nx
import numpy as np
import pytest

from robot_ipp.errors import UserError
from robot_ipp.floorplan import FREE, HEAVY, LIGHT, load_floorplan, save_floorplan
from robot_ipp.world import BuildParams, build_world, list_worlds, load_world
from tests.conftest import REPO, small_spec, two_rooms_labels, write_world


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


def test_check_path_checks_every_vertex_the_first_too(area_one):
    """A walk whose first (or only) vertex is no vertex of the world is refused, not costed 0."""
    for path in ([27], [-1], [27, 26], [-1, 0]):
        with pytest.raises(UserError, match="not in world"):
            area_one.check_path(path)
    assert area_one.check_path([26]) == 0.0


def _oracle_graph(world_dir) -> nx.Graph:
    """The world file's graph built independently of World: Euclidean edge lengths."""
    spec = json.loads((world_dir / "world.json").read_text())
    xy = np.array(spec["vertices"], dtype=float)
    g = nx.Graph()
    for u, v in spec["edges"]:
        g.add_edge(int(u), int(v), weight=float(np.hypot(*(xy[u] - xy[v]))))
    return g


def test_shortest_paths_are_the_weighted_ones(area_two, tmp_path):
    """World.shortest and shortest_path agree with networkx's Dijkstra on the graph rebuilt from the
    world file (Euclidean lengths), on area_two (edges 1.5 m to 6 m) and on a small world whose
    shortest walk 0 -> 3 takes three short edges where two long ones would do in fewer steps."""
    kite = write_world(tmp_path / "kite", small_spec(
        vertices=[[1.0, 1.0], [4.0, 3.0], [1.3, 1.3], [1.0, 2.0], [1.3, 1.7]],
        edges=[[0, 1], [1, 3], [0, 2], [2, 4], [3, 4]]))
    for world in (area_two, load_world(kite)):
        g = _oracle_graph(world.root)
        oracle = dict(nx.all_pairs_dijkstra_path_length(g))
        n = world.n_vertices
        assert np.allclose(world.shortest, [[oracle[a][b] for b in range(n)] for a in range(n)], rtol=0, atol=1e-9)
        for a in range(0, n, 3):
            for b in range(n):
                path = world.shortest_path(a, b)
                assert path[0] == a and path[-1] == b
                assert world.check_path(path) == pytest.approx(oracle[a][b], abs=1e-9)
    assert load_world(kite).shortest_path(0, 3) == [0, 2, 4, 3]


@pytest.mark.parametrize("over, message", [
    ({"edges": [[0, 1], [0, 2], [1, 3], [2, 4]]}, "outside 0-3"),  # n itself is no vertex id
    ({"vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [1.0, 3.0]]}, "two vertices of an edge share a position"),
    ({"pilot": [[2.0, 2.0], [2.0, 1007.5]]}, r"pilot location 1 at \[2.0, 1007.5\] lies more than 1000 m off"),
    ({"access_points": [[8.0, 3.0], [1011.0, 3.0]]}, "access point 1 at .* lies more than 1000 m off"),
])
def test_malformed_worlds_at_the_edges_of_each_check(tmp_path, over, message):
    """Each check's boundary on the far side: the vertex id n, a zero-length edge, a pilot beyond
    the top of the plan (y > ymax + 1000 m) and an AP just beyond the right."""
    folder = write_world(tmp_path / "w", small_spec(**over))
    with pytest.raises(UserError, match=message):
        load_world(folder)


def test_the_most_access_points_and_pilots_load(tmp_path):
    """MAX_ACCESS_POINTS access points and MAX_PILOT pilot locations are allowed (one more is not:
    test_malformed_worlds); the bounds are not off by one."""
    from robot_ipp.world import MAX_ACCESS_POINTS, MAX_PILOT

    w = load_world(write_world(tmp_path / "w", small_spec(access_points=[[8.0, 3.0]] * MAX_ACCESS_POINTS,
                                                          pilot=[[2.0, 2.0]] * MAX_PILOT)))
    assert len(w.access_points) == MAX_ACCESS_POINTS and len(w.pilot) == MAX_PILOT


def _lopsided_labels(res: float = 0.05) -> np.ndarray:
    """The two rooms with the lower half of the left room walled up (no mirror symmetry in y) and
    a sealed pocket in the right room's lower corner (x > 7.5 m, y < 2.2 m: free, but closed)."""
    lab = two_rooms_labels(res)
    h = lab.shape[0]

    def rows(y0, y1):  # image rows of y0..y1 [m] (row 0 is the top)
        return slice(h - int(round(y1 / res)), h - int(round(y0 / res)))

    lab[rows(0.0, 2.5), : int(5 / res)] = HEAVY
    lab[rows(2.0, 2.2), int(7.5 / res):] = HEAVY
    lab[rows(0.0, 2.2), int(7.5 / res): int(7.7 / res)] = HEAVY
    return lab


@pytest.mark.parametrize("diagonal", [False, True])
def test_world_build_is_the_largest_part_of_the_clear_grid(tmp_path, diagonal):
    """build_world against a brute force on a lopsided plan off the origin: the vertices are the
    cell centres of the spacing grid (origin + s/2 + k s) with more than the clearance, the edges
    every pair s apart (s sqrt 2 too with --diagonal) with a clear line of sight, and only the
    largest connected part is kept (the sealed pocket's grid points are not), ids in row-major
    order (y, then x, ascending)."""
    res, origin, s, c = 0.05, (2.0, -1.0), 1.0, 0.25
    png = tmp_path / "lopsided.png"
    save_floorplan(png, _lopsided_labels(res))
    plan = load_floorplan(png, res, origin)
    w = build_world(png, res, tmp_path / "built", BuildParams(spacing=s, clearance=c, diagonal=diagonal),
                    np.random.default_rng(0), origin=origin)

    xmin, xmax, ymin, ymax = plan.extent
    pts = [(xmin + s / 2 + i * s, ymin + s / 2 + j * s) for j in range(int((ymax - ymin) / s)) for i in range(int((xmax - xmin) / s))]
    pts = [p for p in pts if plan.clearance_at(np.array([p]))[0] > c]
    reach = [s, s * np.sqrt(2)] if diagonal else [s]
    g = nx.Graph()
    g.add_nodes_from(range(len(pts)))
    for a in range(len(pts)):
        for b in range(a + 1, len(pts)):
            d = np.hypot(pts[a][0] - pts[b][0], pts[a][1] - pts[b][1])
            if np.isclose(d, reach).any() and plan.segment_clear(pts[a], pts[b], c):
                g.add_edge(a, b)
    parts = sorted(nx.connected_components(g), key=len)
    assert len(parts) >= 2 and len(parts[-1]) > len(parts[-2])  # the pocket is a part of its own
    keep = sorted(parts[-1], key=lambda k: (pts[k][1], pts[k][0]))
    assert w.vertices.tolist() == np.round([pts[k] for k in keep], 4).tolist()
    at = {k: i for i, k in enumerate(keep)}
    assert {tuple(e) for e in w.edges.tolist()} == {tuple(sorted((at[a], at[b]))) for a, b in g.subgraph(keep).edges}
    assert not ((w.vertices[:, 0] > 7.5 + origin[0]) & (w.vertices[:, 1] < 2.2 + origin[1])).any()  # not the pocket


def test_world_build_places_pilots_and_aps_on_free_pixel_centres_with_clearance(tmp_path):
    """Pilot locations and access points (none given) are centres of FREE pixels with more than the
    clearance, on a plan with no mirror symmetry and off the origin (a point placed by a flipped
    row, or off the pixel centre, or without the clearance, would be found)."""
    res, origin, c = 0.05, (2.0, -1.0), 0.4
    png = tmp_path / "lopsided.png"
    save_floorplan(png, _lopsided_labels(res))
    plan = load_floorplan(png, res, origin)
    w = build_world(png, res, tmp_path / "built", BuildParams(spacing=1.0, clearance=c, n_aps=30, n_pilot=300),
                    np.random.default_rng(4), origin=origin)
    pts = np.vstack([w.pilot, w.access_points])
    px = (pts - np.array(origin)) / res - 0.5
    assert np.allclose(px, np.round(px), atol=1e-3)  # pixel centres
    r, col = plan.to_pixel(pts)
    assert np.all(plan.labels[r, col] == FREE) and np.all(plan.clearance()[r, col] > c)
    assert len({tuple(p) for p in w.pilot.tolist()}) == 300  # drawn without replacement


def test_farthest_points_is_greedy_farthest_point_sampling():
    """Each point after the (random) first is the one farthest from all chosen so far, written out
    by brute force over a small random set."""
    from robot_ipp.world import _farthest_points

    pts = np.random.default_rng(7).uniform(0, 10, size=(60, 2))
    for seed in range(3):
        got = _farthest_points(pts, 8, np.random.default_rng(seed))
        chosen = [int(np.random.default_rng(seed).integers(len(pts)))]
        while len(chosen) < 8:
            gap = [min(np.hypot(*(pts[i] - pts[j])) for j in chosen) for i in range(len(pts))]
            chosen.append(int(np.argmax(gap)))
        assert got.tolist() == pts[chosen].tolist()
    assert len(_farthest_points(pts[:3], 8, np.random.default_rng(0))) == 3  # at most all of them


def test_a_world_of_one_vertex_loads_with_its_graph(tmp_path):
    """A world of one vertex and no edge is connected: its graph holds the vertex, the walk [0]
    costs 0 and the shortest walk 0 -> 0 is [0]."""
    w = load_world(write_world(tmp_path / "w", small_spec(vertices=[[1.0, 1.0]], edges=[])))
    assert list(w.graph.nodes) == [0] and w.neighbours == [[]]
    assert w.shortest.tolist() == [[0.0]] and w.shortest_path(0, 0) == [0] and w.check_path([0]) == 0.0


def test_neighbours_sorted_edges_both_ways_and_ends_ordered(tmp_path):
    """Edges listed in any order and either direction: World.edges has u < v (sorted per row, in
    the file's order), neighbours are sorted ids and edge_length holds both directions, against
    networkx on the graph rebuilt from the file."""
    spec = small_spec(vertices=[[1.0, 1.0], [4.0, 3.0], [1.3, 1.3], [1.0, 2.0], [1.3, 1.7]],
                      edges=[[4, 3], [3, 1], [4, 2], [1, 0], [2, 0], [3, 0]])
    folder = write_world(tmp_path / "w", spec)
    w = load_world(folder)
    assert w.edges.tolist() == [[3, 4], [1, 3], [2, 4], [0, 1], [0, 2], [0, 3]]
    g = _oracle_graph(folder)
    assert w.neighbours == [sorted(g.neighbors(v)) for v in range(5)] == [[1, 2, 3], [0, 3], [0, 4], [0, 1, 4], [2, 3]]
    for u, v, data in g.edges(data=True):
        assert w.edge_length[(u, v)] == w.edge_length[(v, u)] == pytest.approx(data["weight"], abs=1e-12)
    assert w.check_path([4, 3, 1, 0, 2, 4]) == pytest.approx(sum(g[a][b]["weight"] for a, b in
                                                                 [(4, 3), (3, 1), (1, 0), (0, 2), (2, 4)]))


def test_a_world_files_defaults_and_description(tmp_path):
    """Without "name", a world is named after its folder; without "kernel", its kernel is the fit
    to its pilot data; a description is kept as written."""
    spec = small_spec(description="two rooms, the left one")
    for key in ("name", "kernel"):
        del spec[key]
    w = load_world(write_world(tmp_path / "my_folder", spec))
    assert (w.name, w.kernel, w.description) == ("my_folder", {"default": "fitted"}, "two rooms, the left one")


def test_a_path_is_never_read_as_a_shipped_worlds_name(tmp_path, monkeypatch):
    """"./area_one" is a path: where the current folder has no area_one it is an unknown world,
    not the shipped one of that name."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError, match=r"unknown world '\./area_one'"):
        load_world("./area_one")
    assert load_world("area_one").name == "area_one"


def test_world_build_writes_what_it_was_given(two_rooms_png, tmp_path):
    """world.json of a build: the --name, the sample interval, the origin, the given access points
    to 4 decimals, vertices at the grid's cell centres to 4 decimals (a 0.75 m grid: x.375), and a
    field seed drawn from the build's generator (another seed: another field); the file ends in a
    newline."""
    aps = np.array([[1.23456, 2.5], [8.75, 3.125]])
    params = BuildParams(spacing=0.75, clearance=0.3, sample_interval=0.25, n_pilot=5)
    w = build_world(two_rooms_png, 0.05, tmp_path / "b", params, np.random.default_rng(0), origin=(0.0, 0.0),
                    access_points=aps, name="mine")
    text = (tmp_path / "b" / "world.json").read_text()
    spec = json.loads(text)
    assert text.endswith("}\n") and spec["name"] == w.name == "mine"
    assert spec["sample_interval"] == w.sample_interval == 0.25
    assert spec["access_points"] == [[1.2346, 2.5], [8.75, 3.125]]
    k = (np.array(spec["vertices"]) - 0.375) / 0.75
    assert np.abs(k - np.round(k)).max() < 1e-9 and (np.array(spec["vertices"]) % 1 == 0.375).any()
    seeds = {json.loads((build_world(two_rooms_png, 0.05, tmp_path / f"s{s}", params, np.random.default_rng(s))
                         .root / "world.json").read_text())["field"]["seed"] for s in (1, 2, 3)}
    assert len(seeds) == 3


def test_a_world_of_one_edge_has_its_sample_interval_checked(tmp_path):
    """The samples-per-edge bound holds for a world of a single edge too: a 2 m edge at d = 1 mm
    is 2000 samples (the most is 1000)."""
    spec = small_spec(vertices=[[1.0, 1.0], [3.0, 1.0]], edges=[[0, 1]])
    assert load_world(write_world(tmp_path / "ok", spec)).n_vertices == 2
    with pytest.raises(UserError, match="'sample_interval' 0.001 m is 2e\\+03 samples along its longest edge"):
        load_world(write_world(tmp_path / "w", {**spec, "sample_interval": 0.001}))


def test_a_rebuilt_world_keeps_its_files_modes(two_rooms_png, tmp_path):
    """A world built again into its folder (--force) keeps the modes its two files had."""
    import os
    import stat

    out = tmp_path / "w"
    build_world(two_rooms_png, 0.05, out, BuildParams(spacing=1.0), np.random.default_rng(0))
    os.chmod(out / "world.json", 0o600)
    os.chmod(out / "floorplan.png", 0o640)
    build_world(two_rooms_png, 0.05, out, BuildParams(spacing=1.5), np.random.default_rng(0))
    assert [stat.S_IMODE(os.stat(out / f).st_mode) for f in ("world.json", "floorplan.png")] == [0o600, 0o640]
    assert json.loads((out / "world.json").read_text())["vertices"][0] == [0.75, 0.75]


def test_world_build_may_place_a_pilot_on_every_free_pixel(tmp_path):
    """On a plan of few free pixels with the clearance, as many pilot locations as there are such
    pixels are placed, one on each (one more is refused)."""
    lab = np.full((30, 50), HEAVY, dtype=np.uint8)
    lab[4:-4, 4:-4] = FREE  # 1.5 x 2.5 m, walls 0.2 m thick
    png = tmp_path / "small.png"
    save_floorplan(png, lab)
    plan = load_floorplan(png, 0.05)
    n = int(((plan.clearance() > 0.3) & (plan.labels == FREE)).sum())
    assert 10 < n < 2000
    w = build_world(png, 0.05, tmp_path / "w", BuildParams(spacing=0.5, clearance=0.3, n_aps=1, n_pilot=n),
                    np.random.default_rng(0))
    assert len({tuple(p) for p in w.pilot.tolist()}) == n
    with pytest.raises(UserError, match=f"--n-pilot {n + 1}: the floor plan has only {n} free pixels"):
        build_world(png, 0.05, tmp_path / "w2", BuildParams(spacing=0.5, clearance=0.3, n_aps=1, n_pilot=n + 1),
                    np.random.default_rng(0))
