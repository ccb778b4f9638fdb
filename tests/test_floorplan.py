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
