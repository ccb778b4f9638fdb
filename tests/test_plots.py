"""The figures (robot_ipp.plots) as a reader sees them: what each one draws, where, and with which
labels. Each figure is taken as the plot function hands it to ``_save`` (kept open, not written),
then read through matplotlib's own artists or as rendered pixels at known world positions."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

import robot_ipp.plots as plots
from robot_ipp.errors import UserError
from robot_ipp.floorplan import FREE, HEAVY, LIGHT
from robot_ipp.world import load_world
from tests.conftest import small_spec, two_rooms_labels, write_world

RES = 0.05


def lopsided_labels() -> np.ndarray:
    """The two-rooms plan (10 m x 6 m) with its partition's door moved up to y = 4 .. 5.5 m and a
    heavy block at x = 7 .. 9 m, y = 0.2 .. 1.2 m: a flip in x or in y changes the picture."""
    lab = two_rooms_labels(RES)
    c = int(5 / RES)
    lab[:, c - 2 : c + 2] = LIGHT
    lab[int(0.5 / RES) : int(2 / RES), c - 2 : c + 2] = FREE  # rows from the top: y = 5.5 .. 4 m
    lab[int(4.8 / RES) : int(5.8 / RES), int(7 / RES) : int(9 / RES)] = HEAVY  # y = 1.2 .. 0.2 m
    return lab


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The small world on the lopsided plan, its way-points moved off the diagonal (x, y) -> (y, x)."""
    spec = small_spec(vertices=[[1.0, 1.0], [3.5, 1.0], [1.0, 3.0], [3.5, 3.0]])
    return load_world(write_world(tmp_path_factory.mktemp("plots") / "w", spec, lopsided_labels()))


@pytest.fixture
def figures(monkeypatch):
    """The (figure, path) of each figure a plot function saves, kept open instead of written."""
    kept: list = []

    def keep(fig, out):
        kept.append((fig, out))
        return out

    monkeypatch.setattr(plots, "_save", keep)
    yield kept
    for fig, _ in kept:
        plt.close(fig)


def snapshot(fig) -> np.ndarray:
    """The figure as drawn: (rows, cols, RGB in 0..1), row 0 at the top."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0


def rgb_at(pixels: np.ndarray, ax, x: float, y: float) -> np.ndarray:
    """The colour in ``snapshot`` ``pixels`` at world point (x, y) of ``ax``."""
    px, py = ax.transData.transform((x, y))
    return pixels[int(pixels.shape[0] - py), int(px)]


def cmap_fraction(rgb: np.ndarray, cmap: str) -> float:
    """Where on the colour map (0 .. 1) a rendered colour lies."""
    lut = plt.get_cmap(cmap)(np.linspace(0, 1, 256))[:, :3]
    return float(np.argmin(np.sum((lut - rgb) ** 2, axis=1)) / 255)


def by_label(ax) -> dict:
    """The axes' lines and collections by their label."""
    return {a.get_label(): a for a in [*ax.get_lines(), *ax.collections]}


def same(a, b) -> bool:
    """Equal shapes, equal values (to float precision)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b))


def xy(line) -> np.ndarray:
    return np.column_stack([line.get_xdata(), line.get_ydata()])


# --------------------------------------------------------------------------- map renders


def test_map_grid_is_cell_centres_rows_along_y(world):
    pts, (rows, cols), ext = plots.map_grid(world, 600)
    assert ext == world.floorplan.extent == (0.0, 10.0, 0.0, 6.0)
    grid = pts.reshape(rows, cols, 2)
    assert np.all(np.diff(grid[..., 0], axis=1) > 0) and np.ptp(grid[..., 0], axis=0).max() == 0  # x along a row
    assert np.all(np.diff(grid[..., 1], axis=0) > 0) and np.ptp(grid[..., 1], axis=1).max() == 0  # y up the rows
    step = grid[0, 1, 0] - grid[0, 0, 0]
    assert grid[0, 0] == pytest.approx([step / 2, step / 2])  # the first cell's centre, not its corner
    assert 10.0 - step < grid[0, -1, 0] < 10.0 and 6.0 - step < grid[-1, 0, 1] < 6.0


def test_walls_are_drawn_by_class_where_they_are(world, figures):
    """Heavy walls near black, light walls grey, free space left clear, the right way up."""
    plots.render_map(world, "m.png", ids=False)
    fig, _ = figures[0]
    ax = fig.axes[0]
    pixels = snapshot(fig)
    assert rgb_at(pixels, ax, 8.0, 0.7) == pytest.approx([0.05] * 3, abs=0.02)  # the heavy block (lower right)
    assert rgb_at(pixels, ax, 8.0, 5.3) == pytest.approx([1.0] * 3, abs=0.02)  # where a y flip would put it
    assert rgb_at(pixels, ax, 5.0, 1.0) == pytest.approx([0.45] * 3, abs=0.02)  # the light partition
    assert rgb_at(pixels, ax, 5.0, 4.75) == pytest.approx([1.0] * 3, abs=0.02)  # its door (upper half)
    assert rgb_at(pixels, ax, 5.0, 1.8) == pytest.approx([0.45] * 3, abs=0.02)  # where a y flip would put the door


def test_a_layer_is_drawn_where_its_points_are(world, figures):
    """A layer of each grid point's y: the colour at (x, y) is the colour of y, walls still on top."""
    pts, _, _ = plots.map_grid(world)
    plots.render_map(world, "m.png", layer=pts[:, 1], layer_label="height [m]", ids=False)
    fig, _ = figures[0]
    ax = fig.axes[0]
    pixels = snapshot(fig)
    lo, hi = pts[:, 1].min(), pts[:, 1].max()
    for x, y in [(2.0, 1.6), (2.0, 5.2), (6.5, 1.8), (6.5, 4.5), (9.3, 3.0)]:
        assert cmap_fraction(rgb_at(pixels, ax, x, y), "viridis") == pytest.approx((y - lo) / (hi - lo), abs=0.03), (x, y)
    assert rgb_at(pixels, ax, 8.0, 0.7) == pytest.approx([0.05] * 3, abs=0.02)
    assert fig.axes[1].get_ylabel() == "height [m]"  # the colour bar


def test_render_map_draws_the_graph_pilot_aps_path_trajectory_and_samples(world, figures):
    traj = np.array([[1.0, 1.2], [2.0, 1.1], [3.1, 1.0], [3.0, 2.5]])
    samples = np.array([[1.5, 1.0], [2.5, 1.0], [3.0, 1.5]])
    out = Path("some") / "where.png"
    assert plots.render_map(world, out, path=[0, 1, 3, 2], trajectory=traj, points=samples, title="a run") == out
    fig, saved = figures[0]
    assert saved == out
    ax = fig.axes[0]
    v = world.vertices
    green = [xy(ln) for ln in ax.get_lines() if ln.get_color() == "tab:green"]
    assert sorted(map(str, green)) == sorted(str(v[[a, b]]) for a, b in world.edges)
    art = by_label(ax)
    assert same(art["way-points"].get_offsets(), v)
    assert same(art["pilot"].get_offsets(), world.pilot)
    assert same(art["access points"].get_offsets(), world.access_points)
    assert same(xy(art["path"]), v[[0, 1, 3, 2]])
    assert same(xy(art["driven"]), traj)
    assert same(art["samples"].get_offsets(), samples)
    assert [(t.get_text(), t.xy) for t in ax.texts] == [(str(i), tuple(p)) for i, p in enumerate(v)]
    assert ax.get_xlim() == (0.0, 10.0) and ax.get_ylim() == (0.0, 6.0)
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) == ("x [m]", "y [m]", "a run")
    (legend,) = fig.legends
    assert sorted(t.get_text() for t in legend.get_texts()) == sorted(
        ["way-points", "pilot", "access points", "path", "driven", "samples"])


def test_render_map_a_one_step_path_and_the_defaults(world, figures):
    plots.render_map(world, "m.png", path=[0, 1], ids=False)
    ax = figures[0][0].axes[0]
    assert same(xy(by_label(ax)["path"]), world.vertices[[0, 1]])
    assert not ax.texts and ax.get_title() == "small"
    assert not {"driven", "samples"} & set(by_label(ax))


# --------------------------------------------------------------------------- learning curves


def curve(epochs, reward, best):
    return [{"epoch": e, "episodes": 50 * e, "avg_reward": r, "best_mi": b} for e, r, b in zip(epochs, reward, best)]


def test_learning_curves_one_line_per_run_on_each_panel(figures):
    runs = [("first", curve([1, 2, 3], [1.0, 2.0, 2.5], [3.0, 4.0, 4.0])),
            ("second", curve([1, 2], [-1.0, 0.5], [2.0, 2.2]))]
    plots.plot_curves(runs, "c.png")
    ax1, ax2 = figures[0][0].axes
    for ax, key in ((ax1, "avg_reward"), (ax2, "best_mi")):
        lines = ax.get_lines()
        assert [ln.get_label() for ln in lines] == ["first", "second"]
        for ln, (_, rows) in zip(lines, runs):
            assert list(ln.get_xdata()) == [r["epoch"] for r in rows] and list(ln.get_ydata()) == [r[key] for r in rows]
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["first", "second"]
        assert ax.get_xlabel() == "epoch (50 episodes)"
    assert ax1.get_ylabel() == "average episode reward f_D([v_s]) + sum r [nats]"
    assert ax2.get_ylabel() == "best MI so far [nats]"


def test_policy_evaluations_mi_against_episodes(figures):
    evals = [{"episodes": 100, "mean_mi": 3.0}, {"episodes": 200, "mean_mi": 3.5}, {"episodes": 300, "mean_mi": 3.4}]
    plots.plot_policy_evals(evals, "e.png")
    ax = figures[0][0].axes[0]
    (line,) = ax.get_lines()
    assert same(xy(line), [[100, 3.0], [200, 3.5], [300, 3.4]])
    assert ax.get_xlabel().startswith("training episodes") and ax.get_ylabel().startswith("zero-shot mean MI")


# --------------------------------------------------------------------------- transfer and policy figures


def transfer_row(s, t, b, init, k):
    return {"start": s, "end": t, "budget": b, "init": init,
            "curve": [{"epoch": e, "episodes": 20 * e, "avg_reward": k + e, "best_mi": 10 * k + e} for e in (1, 2, 3)]}


def test_transfer_one_panel_per_target_random_blue_fine_tune_orange(figures):
    rows = [transfer_row(0, 26, 35.0, "fine-tune", 4), transfer_row(0, 0, 32.0, "random", 1),
            transfer_row(0, 26, 35.0, "random", 3), transfer_row(0, 0, 32.0, "fine-tune", 2)]
    plots.plot_transfer(rows, "area_one: tour", "t.png")
    fig = figures[0][0]
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["<0, 0, 32 m>", "<0, 26, 35 m>"]
    assert fig.get_suptitle() == "area_one: tour"
    for ax, ks in zip(axes, ({"random": 1, "fine-tune": 2}, {"random": 3, "fine-tune": 4})):
        lines = ax.get_lines()
        assert len(lines) == 4
        for init, colour in (("random", "tab:blue"), ("fine-tune", "tab:orange")):
            solid = [ln for ln in lines if ln.get_color() == colour and ln.get_linestyle() == "-"]
            dotted = [ln for ln in lines if ln.get_color() == colour and ln.get_linestyle() == ":"]
            assert len(solid) == len(dotted) == 1 and solid[0].get_label() == init
            k = ks[init]
            assert same(xy(solid[0]), [[20, k + 1], [40, k + 2], [60, k + 3]])
            assert same(xy(dotted[0]), [[20, 10 * k + 1], [40, 10 * k + 2], [60, 10 * k + 3]])
        assert ax.get_xlabel() == "episodes"
    assert sorted(t.get_text() for t in axes[0].get_legend().get_texts()) == ["fine-tune", "random"]
    assert axes[1].get_legend() is None and axes[0].get_ylabel().startswith("average reward per epoch")


def test_zero_shot_bars_side_by_side_tours_first(figures):
    rows = [{"world": "area_one", "start": 0, "end": 26, "budget": 30.0, "zero_shot_mi": 5.0, "target": 6.0},
            {"world": "area_one", "start": 0, "end": 0, "budget": 35.0, "zero_shot_mi": 4.0, "target": None},
            {"world": "area_one", "start": 0, "end": 0, "budget": 30.0, "zero_shot_mi": 3.0, "target": 3.5}]
    plots.plot_zero_shot(rows, "z.png")
    ax = figures[0][0].axes[0]
    zero, target = ax.containers
    assert zero.get_label() == "zero-shot (one policy)" and target.get_label() == "RL trained per configuration"
    assert [p.get_x() + p.get_width() / 2 for p in zero] == pytest.approx([-0.2, 0.8, 1.8])
    assert [p.get_x() + p.get_width() / 2 for p in target] == pytest.approx([0.2, 1.2, 2.2])
    assert [p.get_height() for p in zero] == [3.0, 4.0, 5.0]
    heights = [p.get_height() for p in target]
    assert heights[0] == 3.5 and np.isnan(heights[1]) and heights[2] == 6.0
    assert [t.get_text() for t in ax.get_xticklabels()] == ["tour\n30 m", "tour\n35 m", "to 26\n30 m"]
    assert ax.get_title() == "area_one" and ax.get_ylabel() == "MI [nats]"


def test_policy_climb_percent_against_trials_tours_solid(figures):
    curves = {"area_one": {"tour 30 m": ([0, 10, 20], [80.0, 90.0, 99.0]), "to 26 30 m": ([0, 10], [70.0, 101.0])}}
    plots.plot_policy_climb(curves, "p.png")
    ax = figures[0][0].axes[0]
    art = by_label(ax)
    assert same(xy(art["tour 30 m"]), [[0, 80.0], [10, 90.0], [20, 99.0]])
    assert same(xy(art["to 26 30 m"]), [[0, 70.0], [10, 101.0]])
    assert art["tour 30 m"].get_linestyle() == "-" and art["to 26 30 m"].get_linestyle() == "--"
    assert [list(ln.get_ydata()) for ln in ax.get_lines() if ln.get_color() == "k"] == [[100.0, 100.0]]
    assert ax.get_title() == "area_one"


# --------------------------------------------------------------------------- validation figure


class _Field:
    """Two APs: the strongest reads y [dBm] (the other 100 dB below)."""

    def value(self, pts):
        return np.column_stack([pts[:, 1], pts[:, 1] - 100.0])


class _Posterior:
    """Posterior mean x [dBm] for the strongest AP; std x + 1 [dB]."""

    def predict(self, pts, full_cov=True):
        return np.column_stack([pts[:, 0] - 100.0, pts[:, 0]]), (pts[:, 0] + 1.0) ** 2


def test_validation_four_panels_truth_samples_mean_std(world, figures):
    xs = np.array([[1.0, 1.0], [2.0, 1.0], [3.0, 2.0]])
    ys = np.array([[-60.0, -40.0], [-50.0, -70.0], [-45.0, -44.0]])
    traj = np.array([[1.0, 1.0], [2.0, 1.0], [3.0, 2.0], [3.0, 3.0]])
    plots.plot_validation(world, _Posterior(), _Field(), xs, ys, traj, "v.png")
    fig = figures[0][0]
    truth, samples, mean, std = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in (truth, samples, mean, std)] == [
        "ground truth: strongest AP [dBm]", "samples on the driven trajectory [dBm]",
        "posterior mean, pilot + samples [dBm]", "posterior std [dB]"]
    (lo, hi) = truth.get_images()[0].get_clim()
    pixels = snapshot(fig)
    for x, y in [(2.0, 1.6), (2.0, 5.2), (6.5, 4.5)]:
        assert lo + cmap_fraction(rgb_at(pixels, truth, x, y), "viridis") * (hi - lo) == pytest.approx(y, abs=0.2), (x, y)
        assert lo + cmap_fraction(rgb_at(pixels, mean, x, y), "viridis") * (hi - lo) == pytest.approx(min(max(x, lo), hi), abs=0.2)
    img = std.get_images()[0]
    slo, shi = img.get_clim()
    assert (slo, shi) == (img.get_array().min(), img.get_array().max())  # the std's own range, not the dBm one
    for x, y in [(2.0, 1.6), (6.5, 4.5), (9.3, 3.0)]:
        assert slo + cmap_fraction(rgb_at(pixels, std, x, y), "magma") * (shi - slo) == pytest.approx(x + 1, abs=0.2), (x, y)
    for ax in (truth, samples, mean, std):
        assert rgb_at(pixels, ax, 8.0, 0.7) == pytest.approx([0.05] * 3, abs=0.02)  # the heavy block, lower right
        assert ax.get_xlim() == (0.0, 10.0) and ax.get_ylim() == (0.0, 6.0)
    # a grid cell inside a wall carries no value (the layers cover free space only)
    pts, _, _ = plots.map_grid(world, 12000)
    inside = int(np.argmin(np.hypot(pts[:, 0] - 8.0, pts[:, 1] - 0.7)))
    assert np.ma.masked_invalid(truth.get_images()[0].get_array()).ravel()[inside] is np.ma.masked
    assert samples.get_images()[0].get_array().shape[:2] == world.floorplan.labels.shape  # walls only, no layer
    art = by_label(samples)
    assert same(xy(art["trajectory"]), traj)
    assert same(art["samples"].get_offsets(), xs)
    assert same(art["samples"].get_array(), [-40.0, -50.0, -44.0])  # the strongest AP of each
    assert same(art["pilot"].get_offsets(), world.pilot)


# --------------------------------------------------------------------------- bench figures


def entry(mean, std=0.0, complete=True, wall_s=1.0):
    return {"mean": mean, "std": std, "complete": complete, "wall_s": wall_s, "n": 1}


BENCH = {
    ("area_one", 0, 0, 30.0): {"rl": entry(5.0, 0.5, wall_s=10.0), "greedy": entry(4.0, wall_s=0.1)},
    ("area_one", 0, 0, 35.0): {"rl": entry(6.0, 0.25, complete=False, wall_s=20.0), "greedy": entry(4.5, wall_s=0.3)},
    ("area_one", 0, 26, 30.0): {"rl": entry(3.0, wall_s=30.0), "greedy": entry(2.0, wall_s=0.2)},
    ("area_two", 0, 0, 100.0): {"rl": entry(9.0, 1.0, wall_s=100.0), "greedy": entry(8.0, wall_s=1.0)},
    ("area_two", 0, 60, 100.0): {"rl": entry(7.0, wall_s=200.0), "greedy": entry(6.0, wall_s=2.0)},
}


def test_bench_mi_a_column_per_world_a_row_per_configuration(figures):
    plots.plot_bench_mi(BENCH, "mi.png")
    fig = figures[0][0]
    axes = np.array(fig.axes).reshape(2, 2)  # subplots are made row by row
    assert [[ax.get_title() for ax in row] for row in axes] == [
        ["area_one: tour 0 -> 0", "area_two: tour 0 -> 0"], ["area_one: non-tour 0 -> 26", "area_two: non-tour 0 -> 60"]]
    assert all(ax.get_visible() for ax in fig.axes)
    ax = axes[0, 0]
    bars = {c.get_label(): c for c in ax.containers}
    assert set(bars) == {"rl", "greedy"}
    for planner, colour in (("rl", "tab:red"), ("greedy", "tab:green")):
        data, _, (yerr,) = bars[planner].lines
        assert same(xy(data), [[30.0, BENCH["area_one", 0, 0, 30.0][planner]["mean"]],
                                          [35.0, BENCH["area_one", 0, 0, 35.0][planner]["mean"]]])
        assert data.get_color() == colour
    segs = bars["rl"].lines[2][0].get_segments()
    assert [s.tolist() for s in segs] == [[[30.0, 4.5], [30.0, 5.5]], [[35.0, 5.75], [35.0, 6.25]]]
    hollow = by_label(ax)
    assert same(hollow["rl: stopped at cap"].get_offsets(), [[35.0, 6.0]])
    assert "greedy: stopped at cap" not in hollow
    assert sorted(t.get_text() for t in ax.get_legend().get_texts()) == ["greedy", "rl", "rl: stopped at cap"]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("budget B [m]", "best path MI [nats]")


def test_bench_mi_unused_panels_are_hidden(figures):
    summary = {k: v for k, v in BENCH.items() if k[:3] != ("area_two", 0, 60)}
    plots.plot_bench_mi(summary, "mi.png")
    axes = figures[0][0].axes
    assert [ax.get_visible() for ax in axes] == [True, True, True, False]
    assert axes[3].get_title() == ""


def test_bench_mi_hides_the_panel_a_world_lacks_not_another_worlds(figures):
    """A folder with area_one's tours only and both of area_two's configurations (a sweep stopped
    early, then `--worlds area_two`): the blank panel is area_one's second, and area_two's
    non-tour panel is shown with its data. Three configurations of one world get three rows."""
    summary = {k: v for k, v in BENCH.items() if k[:3] != ("area_one", 0, 26)}
    plots.plot_bench_mi(summary, "mi.png")
    axes = np.array(figures[0][0].axes).reshape(2, 2)
    assert [[ax.get_visible() for ax in row] for row in axes] == [[True, True], [False, True]]
    assert axes[1, 1].get_title() == "area_two: non-tour 0 -> 60" and axes[1, 1].containers
    three = {**BENCH, ("area_one", 0, 5, 30.0): {"rl": entry(1.0)}}
    plots.plot_bench_mi(three, "mi.png")
    axes = np.array(figures[1][0].axes).reshape(3, 2)
    assert [ax.get_title() for ax in axes[:, 0]] == ["area_one: tour 0 -> 0", "area_one: non-tour 0 -> 5",
                                                     "area_one: non-tour 0 -> 26"]
    assert [ax.get_visible() for ax in axes[:, 1]] == [True, True, False]


def test_bench_runtime_bars_per_world_around_its_tick(figures):
    plots.plot_bench_runtime(BENCH, "rt.png")
    ax = figures[0][0].axes[0]
    bars = {c.get_label(): c for c in ax.containers}
    assert list(bars) == ["rl", "greedy"]
    for planner, offset, colour in (("rl", -0.2, "tab:red"), ("greedy", 0.2, "tab:green")):
        patches = list(bars[planner])
        assert [p.get_x() + p.get_width() / 2 for p in patches] == pytest.approx([offset, 1 + offset])
        walls = [[c[planner]["wall_s"] for k, c in BENCH.items() if k[0] == w] for w in ("area_one", "area_two")]
        assert [p.get_height() for p in patches] == pytest.approx([np.mean(w) for w in walls])
        assert all(p.get_facecolor() == to_rgba(colour) for p in patches)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["area_one", "area_two"]
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "mean wall time per run [s]"


# --------------------------------------------------------------------------- the writer


def test_a_figure_is_written_as_a_png_and_closed(world, tmp_path):
    before = plt.get_fignums()
    out = plots.render_map(world, tmp_path / "sub" / "m.png", ids=False)
    assert out == tmp_path / "sub" / "m.png" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plt.get_fignums() == before
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.ndim == 3 and img.shape[0] > 300


def test_a_figure_that_cannot_be_written_is_one_user_error(world, tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    before = plt.get_fignums()
    with pytest.raises(UserError, match="cannot write .*a_file/m.png"):
        plots.render_map(world, tmp_path / "a_file" / "m.png", ids=False)
    assert plt.get_fignums() == before
