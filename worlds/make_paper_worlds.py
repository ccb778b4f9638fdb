"""Rebuild the paper's two areas (Wei & Zheng, Figs. 4 and 5) as floor plans + world files.

Run from the repository root: ``python worlds/make_paper_worlds.py``. The output is committed;
this script documents how it was made and regenerates it byte for byte.

The vertex layouts and GP presets are the paper's. The paper gives no floor plans, so the walls
are a plausible reconstruction: the open area / corridor walled off by light partitions from
offices around it, inside a heavy (concrete) building envelope, a few heavy pillars or cores.
Access points sit in the offices and the open space, as a building's APs would.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_ipp.floorplan import FREE, HEAVY, LIGHT, save_floorplan
from robot_ipp.world import write_world_file

RES = 0.05  # [m/px]
LIGHT_T = 0.15  # partition thickness [m]
HEAVY_T = 0.30  # concrete wall thickness [m]


class Canvas:
    """A label map covering [x0, x1] x [y0, y1] metres."""

    def __init__(self, x0, y0, x1, y1):
        self.x0, self.y0 = x0, y0
        self.w = int(round((x1 - x0) / RES))
        self.h = int(round((y1 - y0) / RES))
        self.labels = np.full((self.h, self.w), FREE, dtype=np.uint8)

    def rect(self, xa, ya, xb, yb, mat):
        """Fill the box [xa, xb] x [ya, yb] metres."""
        c0 = int(round((min(xa, xb) - self.x0) / RES))
        c1 = int(round((max(xa, xb) - self.x0) / RES))
        r0 = self.h - int(round((max(ya, yb) - self.y0) / RES))
        r1 = self.h - int(round((min(ya, yb) - self.y0) / RES))
        self.labels[max(r0, 0) : max(r1, r0 + 1), max(c0, 0) : max(c1, c0 + 1)] = mat

    def wall(self, xa, ya, xb, yb, mat=LIGHT):
        """An axis-aligned wall along the segment (xa, ya)-(xb, yb)."""
        t = (LIGHT_T if mat == LIGHT else HEAVY_T) / 2
        self.rect(min(xa, xb) - t, min(ya, yb) - t, max(xa, xb) + t, max(ya, yb) + t, mat)

    def outline(self, pts, mat=LIGHT):
        for a, b in zip(pts, pts[1:] + pts[:1]):
            self.wall(a[0], a[1], b[0], b[1], mat)

    def clear(self, xa, ya, xb, yb):
        self.rect(xa, ya, xb, yb, FREE)


def pilot_points(rng, boxes, n):
    """n pilot locations spread over the free boxes [(xa, ya, xb, yb)], area-weighted, 2 cm grid."""
    areas = np.array([(b[2] - b[0]) * (b[3] - b[1]) for b in boxes])
    pick = rng.choice(len(boxes), size=n, p=areas / areas.sum())
    pts = [[rng.uniform(boxes[i][0], boxes[i][2]), rng.uniform(boxes[i][1], boxes[i][3])] for i in pick]
    return np.round(np.array(pts), 2).tolist()


def area_one(out: Path, rng):
    xs_rows = [(0.0, [2, 4.5]), (2.5, [2, 4.5, 7])] + [(y, [2, 4.5, 7, 9.5, 12, 14.5]) for y in (5.0, 7.5, 10.0)]
    xs_rows.append((12.5, [2, 4.5, 7, 9.5]))
    verts = [[float(x), float(y)] for y, xs in xs_rows for x in xs]
    index = {tuple(v): i for i, v in enumerate(verts)}
    edges = []
    for i, (x, y) in enumerate(verts):
        for dx, dy in ((2.5, 0.0), (0.0, 2.5)):
            j = index.get((x + dx, y + dy))
            if j is not None:
                edges.append([i, j])
    assert len(verts) == 27 and len(edges) == 42

    c = Canvas(-10.0, -10.0, 26.0, 24.0)
    # the open area: a stepped outline 1.25 m outside the vertex rows
    open_area = [(0.75, -1.25), (5.75, -1.25), (5.75, 1.25), (8.25, 1.25), (8.25, 3.75), (15.75, 3.75),
                 (15.75, 11.25), (10.75, 11.25), (10.75, 13.75), (0.75, 13.75)]
    c.outline(open_area, LIGHT)
    # offices around it: below, right, above, left
    c.wall(-9.5, -5.0, 25.5, -5.0)
    for x in (-3.0, 5.75, 11.0, 18.0):
        c.wall(x, -9.5, x, -1.25)
    c.wall(11.0, -1.25, 11.0, 3.75)
    c.wall(-4.5, -1.25, 25.5, -1.25)
    c.wall(20.5, -1.25, 20.5, 23.5)
    for y in (0.5, 7.5, 13.75, 18.5):
        c.wall(15.75 if y < 13 else -9.5, y, 25.5, y)
    c.wall(15.75, 11.25, 15.75, 13.75)
    for x in (5.5, 12.0):
        c.wall(x, 13.75, x, 23.5)
    c.wall(-4.5, -9.5, -4.5, 23.5)
    c.wall(-4.5, 6.0, 0.75, 6.0)
    c.wall(-9.5, 12.0, -4.5, 12.0)
    c.rect(-8.5, 14.5, -5.5, 17.5, HEAVY)  # stair core
    # pillars at grid-cell centres, clear of every edge
    for px, py in ((8.25, 6.25), (13.25, 8.75), (3.25, 8.75)):
        c.rect(px - 0.2, py - 0.2, px + 0.2, py + 0.2, HEAVY)
    c.outline([(-9.5, -9.5), (25.5, -9.5), (25.5, 23.5), (-9.5, 23.5)], HEAVY)
    aps = [[8.0, -3.5], [-2.0, -7.0], [14.0, -7.0], [23.0, 4.0], [18.0, 10.0], [23.0, 16.0],
           [9.0, 16.5], [0.0, 21.0], [-2.0, 9.0], [-7.0, 2.0]]
    free_boxes = [(1.0, -1.0, 5.5, 1.25), (1.0, 1.25, 8.0, 3.75), (1.0, 3.75, 15.5, 11.25), (1.0, 11.25, 10.5, 13.5)]
    spec = {
        "name": "area_one",
        "description": "Area One of Wei & Zheng: an open area of about 12 m x 13 m, 27 way-points on a 2.5 m grid",
        "floorplan": {"image": "floorplan.png", "resolution": RES, "origin": [c.x0, c.y0]},
        "vertices": verts,
        "edges": edges,
        "sample_interval": 0.5,
        "access_points": aps,
        "pilot": pilot_points(rng, free_boxes, 20),
        "kernel": {"default": "paper",
                   "paper": {"name": "exponential", "variance": 168.40, "lengthscale": 23.86, "noise_variance": 1.08}},
        "field": {"seed": 101},
    }
    out.mkdir(parents=True, exist_ok=True)
    save_floorplan(out / "floorplan.png", c.labels)
    write_world_file(out, spec)


def area_two(out: Path, rng):
    verts = [[float(x), float(y)] for y in (2, 6, 10, 14, 18) for x in (18, 20)]
    bar_x = [0, 4, 8, 12, 18, 20] + list(range(24, 65, 4))
    assert len(bar_x) == 17
    for y in (22.5, 24.0, 25.5):
        verts += [[float(x), y] for x in bar_x]
    assert len(verts) == 61
    edges = []
    for r in range(5):  # stem rows and columns
        edges.append([2 * r, 2 * r + 1])
        if r < 4:
            edges += [[2 * r, 2 * r + 2], [2 * r + 1, 2 * r + 3]]
    edges += [[8, 10 + bar_x.index(18)], [9, 10 + bar_x.index(20)]]  # stem top -> bar's first row
    for row in range(3):
        base = 10 + 17 * row
        edges += [[base + k, base + k + 1] for k in range(16)]
        if row < 2:
            edges += [[base + k, base + 17 + k] for k in range(17)]
    assert len(edges) == 97

    c = Canvas(-4.0, -2.0, 68.0, 31.0)
    corridor = [(16.5, 0.5), (21.5, 0.5), (21.5, 21.25), (65.5, 21.25), (65.5, 27.0), (-1.5, 27.0),
                (-1.5, 21.25), (16.5, 21.25)]
    c.outline(corridor, LIGHT)
    # offices left of the stem, right of the stem, and along the top of the bar
    for y in (7.0, 14.0):
        c.wall(-3.0, y, 16.5, y)
    c.wall(8.0, -1.5, 8.0, 21.25)
    for x in (29.0, 37.0, 45.0, 53.0, 61.0):
        c.wall(x, 10.0, x, 21.25)
    c.wall(21.5, 10.0, 67.0, 10.0)
    for x in (33.0, 45.0, 57.0):
        c.wall(x, -1.5, x, 10.0)
    for x in (8.0, 18.0, 28.0, 38.0, 48.0, 58.0):
        c.wall(x, 27.0, x, 30.5)
    # concrete cores: stairs and lifts
    c.rect(23.5, 3.0, 28.5, 8.0, HEAVY)
    c.rect(10.0, 15.5, 14.5, 19.5, HEAVY)
    c.outline([(-3.0, -1.5), (67.0, -1.5), (67.0, 30.5), (-3.0, 30.5)], HEAVY)
    aps = [[4.0, 17.5], [12.0, 3.5], [3.0, 10.5], [19.0, 12.0], [25.0, 15.5], [33.0, 14.0],
           [49.0, 15.5], [41.0, 5.0], [62.0, 4.0], [2.0, 28.7], [23.0, 28.7], [43.0, 28.7],
           [63.0, 28.7], [40.0, 24.0], [60.0, 17.0]]
    free_boxes = [(17.0, 1.0, 21.0, 21.0), (-1.0, 21.5, 65.0, 26.5)]
    spec = {
        "name": "area_two",
        "description": "Area Two of Wei & Zheng: a T-shaped corridor, 64 m long and 25 m high, 61 way-points",
        "floorplan": {"image": "floorplan.png", "resolution": RES, "origin": [c.x0, c.y0]},
        "vertices": verts,
        "edges": edges,
        "sample_interval": 1.0,
        "access_points": aps,
        "pilot": pilot_points(rng, free_boxes, 30),
        "kernel": {"default": "paper",
                   "paper": {"name": "exponential", "variance": 103.22, "lengthscale": 32.17, "noise_variance": 3.3}},
        "field": {"seed": 202},
    }
    out.mkdir(parents=True, exist_ok=True)
    save_floorplan(out / "floorplan.png", c.labels)
    write_world_file(out, spec)


if __name__ == "__main__":
    here = Path(__file__).resolve().parent
    area_one(here / "area_one", np.random.default_rng(1))
    area_two(here / "area_two", np.random.default_rng(2))
    print("wrote", here / "area_one", here / "area_two")
