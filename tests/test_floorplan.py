import numpy as np
import pytest

from robot_ipp.errors import UserError
from robot_ipp.floorplan import FREE, HEAVY, LIGHT, FloorPlan, load_floorplan, save_floorplan, segments_hit_boxes
from tests.conftest import two_rooms_labels


def test_save_load_round_trip(tmp_path):
    lab = two_rooms_labels()
    save_floorplan(tmp_path / "p.png", lab)
    plan = load_floorplan(tmp_path / "p.png", 0.05, (1.0, -2.0))
    assert np.array_equal(plan.labels, lab)
    assert plan.extent == pytest.approx((1.0, 11.0, -2.0, 4.0))


def test_wall_boxes_cover_exactly_the_wall_pixels():
    lab = two_rooms_labels()
    plan = FloorPlan(lab, 0.05, (0.0, 0.0))
    boxes, mat = plan.wall_boxes()
    raster = np.full(lab.shape, FREE, dtype=np.uint8)
    h = lab.shape[0]
    for (x0, y0, x1, y1), m in zip(boxes, mat):
        c0, c1 = round(x0 / 0.05), round(x1 / 0.05)
        r0, r1 = h - round(y1 / 0.05), h - round(y0 / 0.05)
        assert np.all(raster[r0:r1, c0:c1] == FREE), "boxes overlap"
        raster[r0:r1, c0:c1] = m
    assert np.array_equal(raster, lab)
    # an axis-aligned plan decomposes into few boxes: 4 envelope pieces, 2 partition pieces
    assert len(boxes) <= 8


def _raster_crossings(plan, src, pt):
    """Independent oracle: count wall entries by dense sampling along the segment."""
    t = np.linspace(0, 1, 4000)[:, None]
    xy = src + t * (pt - src)
    row, col = plan.to_pixel(xy)
    lab = plan.labels[np.clip(row, 0, plan.shape[0] - 1), np.clip(col, 0, plan.shape[1] - 1)]
    out = []
    for m in (LIGHT, HEAVY):
        inside = lab == m
        out.append(int(np.sum(inside[1:] & ~inside[:-1]) + inside[0]))
    return out


def test_count_crossings_matches_dense_sampling():
    plan = FloorPlan(two_rooms_labels(), 0.05, (0.0, 0.0))
    rng = np.random.default_rng(0)
    src = np.array([2.0, 1.0])
    pts = rng.uniform([0.5, 0.5], [9.5, 5.5], (200, 2))
    got = plan.count_crossings(src, pts)
    for p, g in zip(pts, got):
        assert list(g) == _raster_crossings(plan, src, p)
    # a ray through the door crosses nothing, one below it crosses the partition
    assert plan.count_crossings(np.array([2.0, 3.0]), np.array([[8.0, 3.0]])).tolist() == [[0, 0]]
    assert plan.count_crossings(np.array([2.0, 1.0]), np.array([[8.0, 1.0]])).tolist() == [[1, 0]]
    # from outside the plan across it: both heavy side walls are counted, and the partition
    assert plan.count_crossings(np.array([-1.0, 1.0]), np.array([[11.0, 1.0]])).tolist() == [[1, 2]]
    assert _raster_crossings(plan, np.array([-1.0, 1.0]), np.array([11.0, 1.0])) == [1, 2]


def test_segments_hit_boxes_axis_parallel_cases():
    boxes = np.array([[1.0, 1.0, 2.0, 2.0]])
    src = np.array([0.0, 1.5])
    pts = np.array([[3.0, 1.5], [0.5, 1.5], [3.0, 2.5], [1.5, 0.0]])
    # through, stopping short, clipping a corner region, passing below
    assert segments_hit_boxes(src, pts, boxes)[:, 0].tolist() == [True, False, True, False]
    # vertical segments: direction parallel to the x slabs
    assert segments_hit_boxes(np.array([1.5, 0.0]), np.array([[1.5, 3.0], [1.5, 0.9]]), boxes)[:, 0].tolist() == [True, False]
    assert not segments_hit_boxes(np.array([2.5, 0.0]), np.array([[2.5, 3.0]]), boxes)[0, 0]


def test_clearance_and_segment_clear():
    plan = FloorPlan(two_rooms_labels(), 0.05, (0.0, 0.0))
    assert plan.clearance_at(np.array([[2.5, 3.0]]))[0] == pytest.approx(2.3, abs=0.06)
    assert plan.segment_clear([2.0, 3.0], [8.0, 3.0])  # through the door
    assert not plan.segment_clear([2.0, 1.0], [8.0, 1.0])  # through the partition
    assert not plan.segment_clear([2.0, 3.0], [8.0, 3.0], clearance=1.0)  # door is 1.5 m wide
    assert plan.clearance_at(np.array([[-5.0, 0.0]]))[0] == 0.0  # outside the image


@pytest.mark.parametrize("scale", [0.0, -0.1])
def test_bad_scale(tmp_path, scale):
    save_floorplan(tmp_path / "p.png", two_rooms_labels())
    with pytest.raises(UserError, match="scale must be > 0"):
        load_floorplan(tmp_path / "p.png", scale)


def test_missing_and_unreadable_plan(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        load_floorplan(tmp_path / "none.png", 0.05)
    (tmp_path / "bad.png").write_bytes(b"not an image")
    with pytest.raises(UserError, match="not a readable image"):
        load_floorplan(tmp_path / "bad.png", 0.05)


def test_an_image_opencv_cannot_read_is_one_line_with_no_opencv_warning(tmp_path, capfd):
    """A 32-bit float TIFF: OpenCV logs a warning of its own on stderr while failing; it is
    silenced, so the error is the one line."""
    import cv2

    f = tmp_path / "f.tiff"
    cv2.imwrite(str(f), np.random.default_rng(0).random((20, 20)).astype(np.float32))
    capfd.readouterr()
    with pytest.raises(UserError, match="is not a readable image"):
        load_floorplan(f, 0.05)
    assert capfd.readouterr().err == ""


def test_a_floor_plan_of_more_pixels_than_allowed_is_one_line(tmp_path, monkeypatch):
    """MAX_PIXELS lowered so that a small image is over it: one line naming its size."""
    from robot_ipp import floorplan

    f = tmp_path / "big.png"
    save_floorplan(f, two_rooms_labels())  # 200 x 120 pixels
    monkeypatch.setattr(floorplan, "MAX_PIXELS", 200 * 120 - 1)
    with pytest.raises(UserError, match="has 200 x 120 pixels, more than 2e\\+04; scale it down"):
        load_floorplan(f, 0.05)
    monkeypatch.setattr(floorplan, "MAX_PIXELS", 200 * 120)
    assert load_floorplan(f, 0.05).shape == (120, 200)


def test_clearance_is_the_euclidean_distance_to_the_nearest_wall_or_border_pixel():
    """Brute force: each pixel centre's distance to the nearest centre of a wall pixel (light or
    heavy) or of the ring of pixels just outside the image (the border counts as a wall)."""
    rng = np.random.default_rng(1)
    lab = np.full((15, 17), FREE, dtype=np.uint8)
    lab[rng.random(lab.shape) < 0.03] = LIGHT
    lab[4, 11] = HEAVY
    plan = FloorPlan(lab, 0.1, (2.0, 3.0))
    h, w = lab.shape
    walls = [(r, c) for r in range(-1, h + 1) for c in range(-1, w + 1)
             if not (0 <= r < h and 0 <= c < w) or lab[r, c] != FREE]
    wr, wc = np.array(walls).T
    rr, cc = np.mgrid[0:h, 0:w]
    want = np.sqrt((rr[..., None] - wr) ** 2 + (cc[..., None] - wc) ** 2).min(axis=-1) * 0.1
    got = plan.clearance()
    assert got.shape == (h, w) and np.count_nonzero(lab == LIGHT) > 3
    assert got == pytest.approx(want, abs=1e-5)
    assert np.any(np.abs(want / 0.1 - np.round(want / 0.1)) > 0.1)  # some nearest walls lie off the axes (L2, not L1)


def test_clearance_at_is_zero_just_outside_the_image_on_every_side():
    """A free 10 x 10 plan of 0.1 m pixels at origin (2, 3): a point a fraction of a pixel outside
    any side is outside (0), one inside the first or last row or column is 1 pixel from the border."""
    plan = FloorPlan(np.full((10, 10), FREE, dtype=np.uint8), 0.1, (2.0, 3.0))
    outside = [[1.95, 3.5], [3.05, 3.5], [2.5, 2.95], [2.5, 4.05], [-5.0, 0.0]]
    assert plan.clearance_at(np.array(outside)).tolist() == [0.0] * 5
    edge = [[2.05, 3.55], [2.95, 3.55], [2.55, 3.05], [2.55, 3.95]]
    assert plan.clearance_at(np.array(edge)) == pytest.approx([0.1] * 4)
    assert plan.clearance_at(np.array([[2.45, 3.45]]))[0] == pytest.approx(0.5)  # pixel (row 5, col 4): 5 from the ring below and left


def test_segment_clear_sees_a_wall_one_pixel_thick():
    """segment_clear samples every half pixel, so a 1-pixel wall across the segment is not skipped."""
    lab = np.full((100, 100), FREE, dtype=np.uint8)
    lab[:, 51] = LIGHT  # x in [2.55, 2.60)
    plan = FloorPlan(lab, 0.05, (0.0, 0.0))
    assert not plan.segment_clear([1.0, 2.5], [4.0, 2.5])
    assert plan.segment_clear([1.0, 2.5], [2.5, 2.5]) and plan.segment_clear([2.65, 2.5], [4.0, 2.5])


def test_wall_boxes_by_hand_at_an_origin_off_zero():
    """A 4 x 5 plan of 0.5 m pixels at origin (2, 3): a heavy pixel at row 1, column 2, and a light
    run at row 3 (the bottom row), columns 0-1; no walls at all gives no boxes and no crossings."""
    lab = np.full((4, 5), FREE, dtype=np.uint8)
    lab[1, 2] = HEAVY
    lab[3, 0:2] = LIGHT
    plan = FloorPlan(lab, 0.5, (2.0, 3.0))
    boxes, mat = plan.wall_boxes()
    got = sorted((tuple(b), int(m)) for b, m in zip(boxes, mat))
    assert got == [((2.0, 3.0, 3.0, 3.5), LIGHT), ((3.0, 4.0, 3.5, 4.5), HEAVY)]
    assert plan.count_crossings(np.array([2.1, 3.1]), np.zeros((0, 2))).shape == (0, 2)  # no points: no counts
    empty = FloorPlan(np.full((4, 5), FREE, dtype=np.uint8), 0.5, (2.0, 3.0))
    assert empty.wall_boxes()[0].shape == (0, 4)
    assert empty.count_crossings(np.array([2.1, 3.1]), np.array([[4.0, 4.5], [3.0, 3.0]])).tolist() == [[0, 0], [0, 0]]


def test_segments_touching_a_box_on_its_faces_hit_it_as_the_raster_counts_them():
    """The box is closed: a segment ending on its face, or running along its side, meets it, as the
    pixels do (a point on a wall pixel's lower-left edges lies in that pixel); a segment within a
    hair of vertical that crosses a face is not taken for one parallel to it."""
    plan = FloorPlan(np.pad(np.full((2, 2), HEAVY, dtype=np.uint8), 2), 0.5, (0.0, 0.0))  # wall: x, y in [1, 2]
    boxes = plan.wall_boxes()[0]
    assert boxes.tolist() == [[1.0, 1.0, 2.0, 2.0]]
    src = np.array([0.0, 1.5])
    assert segments_hit_boxes(src, np.array([[1.0, 1.5]]), boxes)[0, 0]  # ends on the left face
    assert plan.count_crossings(src, np.array([[1.0, 1.5]])).tolist() == [[0, 1]] == [_raster_crossings(plan, src, np.array([1.0, 1.5]))]
    along = np.array([1.0, 0.0]), np.array([1.0, 3.0])  # up the left face
    assert segments_hit_boxes(along[0], along[1][None], boxes)[0, 0] and _raster_crossings(plan, *along) == [0, 1]
    assert segments_hit_boxes(np.array([2.0001, 0.0]), np.array([[1.9999, 3.0]]), boxes)[0, 0]  # crosses x = 2 at y = 1.5


def test_grey_levels_at_the_thresholds(tmp_path):
    """grey < 64: heavy; grey < 192: light; else free, at the very levels."""
    import cv2

    grey = np.array([[0, 63, 64, 191, 192, 255]], dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    assert load_floorplan(tmp_path / "g.png", 0.1).labels.tolist() == [[HEAVY, HEAVY, LIGHT, LIGHT, FREE, FREE]]


def test_a_floor_plan_may_reach_but_not_pass_max_coord_m_on_any_side(tmp_path):
    from robot_ipp.floorplan import MAX_COORD_M

    save_floorplan(tmp_path / "p.png", np.full((100, 200), FREE, dtype=np.uint8))  # 200 x 100 m at 1 m/px
    assert load_floorplan(tmp_path / "p.png", 1.0, (MAX_COORD_M - 200, -MAX_COORD_M)).extent[1] == MAX_COORD_M
    for origin in ((MAX_COORD_M - 199, 0.0), (0.0, MAX_COORD_M - 99), (-MAX_COORD_M - 1, 0.0)):
        with pytest.raises(UserError, match="beyond"):
            load_floorplan(tmp_path / "p.png", 1.0, origin)


def test_cell_grid_by_hand():
    """A 2.5 m x 2 m plan at origin (2, 3) in 1 m cells: 3 columns (the last one past the edge) and
    2 rows, centres row-major from the lower-left corner."""
    plan = FloorPlan(np.full((4, 5), FREE, dtype=np.uint8), 0.5, (2.0, 3.0))
    pts, shape = plan.cell_grid(1.0)
    assert shape == (2, 3)
    assert pts.tolist() == [[2.5, 3.5], [3.5, 3.5], [4.5, 3.5], [2.5, 4.5], [3.5, 4.5], [4.5, 4.5]]
