import numpy as np
import pytest

from robot_ipp.errors import UserError
from robot_ipp.field import FieldParams, RSSField, pilot_data
from robot_ipp.world import load_world
from tests.conftest import small_spec, write_world


def test_deterministic_for_a_seed(area_one):
    pts = area_one.vertices
    a, b = RSSField(area_one).value(pts), RSSField(area_one).value(pts)
    assert np.array_equal(a, b)
    assert not np.allclose(a, RSSField(area_one, seed=999).value(pts))
    x1, y1 = pilot_data(area_one)
    x2, y2 = pilot_data(area_one)
    assert np.array_equal(y1, y2) and y1.shape == (20, 10)


@pytest.mark.parametrize("name", ["area_one", "area_two"])
def test_values_in_the_range_of_real_surveys(name):
    w = load_world(name)
    v = RSSField(w).value(w.vertices)
    assert -90 <= np.median(v) <= -60
    assert np.percentile(v, 5) > -115 and np.percentile(v, 95) < -35


def test_measure_adds_the_stated_noise(area_one):
    f = RSSField(area_one)
    pts = np.repeat(area_one.vertices[:1], 20000, axis=0)
    r = f.measure(pts, np.random.default_rng(0)) - f.value(pts[:1])
    assert abs(r.mean()) < 0.01
    assert r.std() == pytest.approx(f.params.noise_db, rel=0.02)


def test_path_loss_closed_form_and_wall_terms(tmp_path):
    """Two rooms: a point behind the light partition loses exactly 3.4 dB more than one at the
    same distance in line of sight; distance loss follows 10 n log10(r)."""
    w = load_world(write_world(tmp_path / "w", small_spec(access_points=[[3.0, 3.0]])))
    f = RSSField(w)
    p = f.params
    los = np.array([[3.0, 0.9]])  # 2.1 m below the AP, same room
    behind = np.array([[5.1, 1.5]])  # through the partition, below the door
    r_behind = np.linalg.norm(behind - w.access_points[0])
    same_dist = w.access_points[0] + np.array([[0.0, -r_behind]])
    pl = f.path_loss(np.concatenate([los, behind, same_dist]))[:, 0]
    expect_los = p.tx_power_dbm - p.pl_d0_db - 10 * p.exponent * np.log10(2.1)
    assert pl[0] == pytest.approx(expect_los, abs=1e-9)
    assert f.walls(behind)[0, 0].tolist() == [1, 0]
    assert pl[2] - pl[1] == pytest.approx(p.light_wall_db, abs=1e-9)
    # inside d0 the loss saturates at PL(d0)
    assert f.path_loss(w.access_points + 0.1)[0, 0] == pytest.approx(p.tx_power_dbm - p.pl_d0_db)
    # through the heavy envelope (below the plan's bottom wall): 6.9 dB, the heavy wall's
    outside = np.array([[3.0, -1.0]])
    assert f.walls(outside)[0, 0].tolist() == [0, 1]
    assert f.path_loss(outside)[0, 0] == pytest.approx(
        p.tx_power_dbm - p.pl_d0_db - 10 * p.exponent * np.log10(4.0) - p.heavy_wall_db, abs=1e-9)


def test_a_point_behind_a_wall_takes_the_nlos_shadowing(tmp_path):
    """The shadowing of a point is the LOS field's when no wall lies between it and the AP, the
    NLOS field's when one wall or more does (3GPP's split): the true value minus the path loss."""
    w = load_world(write_world(tmp_path / "w", small_spec(access_points=[[3.0, 3.0]])))
    f = RSSField(w)
    x = np.array([[3.0, 0.9], [5.1, 1.5], [3.0, -1.0]])  # line of sight; the light partition; the heavy wall
    assert f.walls(x)[:, 0].sum(axis=1).tolist() == [0, 1, 1]
    shadow = f.value(x)[:, 0] - f.path_loss(x)[:, 0]
    los, nlos = f.shadowing(x, np.zeros((3, 1), bool))[:, 0], f.shadowing(x, np.ones((3, 1), bool))[:, 0]
    assert np.allclose(shadow, [los[0], nlos[1], nlos[2]], atol=1e-12)
    assert np.all(np.abs(los - nlos) > 1e-6)  # the two fields do differ at each point


def test_the_pilot_survey_is_fixed_by_the_field_seed(area_one):
    """Golden values: area_one's first pilot readings, drawn from the field's own stream
    ([seed, 1]); every kernel fit, validation and the README's realised MI rest on them."""
    x, y = pilot_data(area_one)
    assert y.shape == (20, 10) and x[:2].tolist() == [[11.88, 5.85], [5.61, 13.46]]
    assert y[:2, :3] == pytest.approx(np.array([[-75.5981269793421, -79.7591020127063, -53.63175851650201],
                                                 [-68.05029478118266, -87.5306107468858, -74.93881419591123]]),
                                       abs=1e-9)


def test_shadowing_is_an_exponentially_correlated_gaussian_field(area_one):
    """Across many seeds, the shadowing at two points a distance r apart has variance sigma^2
    and correlation exp(-r / l) (the Gudmundson model the random features sample)."""
    x = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 8.0]])
    los = np.zeros((3, len(area_one.access_points)), dtype=bool)
    s = np.concatenate([RSSField(area_one, seed=k).shadowing(x, los) for k in range(300)], axis=0)
    s = s.reshape(300, 3, -1).transpose(0, 2, 1).reshape(-1, 3)  # samples x points
    p = FieldParams()
    c = np.cov(s.T)
    assert np.sqrt(np.diag(c)) == pytest.approx([p.shadow_los_db] * 3, rel=0.06)
    assert c[0, 1] / np.sqrt(c[0, 0] * c[1, 1]) == pytest.approx(np.exp(-3 / p.corr_los_m), abs=0.05)
    assert c[0, 2] / np.sqrt(c[0, 0] * c[2, 2]) == pytest.approx(np.exp(-8 / p.corr_los_m), abs=0.05)
    assert abs(s.mean()) < 0.15


def test_field_overrides_and_unknown_keys(tmp_path):
    w = load_world(write_world(tmp_path / "w", small_spec(field={"seed": 3, "tx_power_dbm": 20.0})))
    assert RSSField(w).params.tx_power_dbm == 20.0
    w = load_world(write_world(tmp_path / "x", small_spec(field={"seed": 3, "power": 20.0})))
    with pytest.raises(UserError, match="unknown field setting"):
        RSSField(w)


@pytest.mark.parametrize("setting, message", [
    ({"seed": "abc"}, "'seed' must be an integer >= 0, got 'abc'"),
    ({"seed": -1}, "'seed' must be an integer >= 0"),
    ({"seed": 1.5}, "'seed' must be an integer >= 0"),
    ({"seed": True}, "'seed' must be an integer >= 0"),
    ({"n_features": 0}, "'n_features' must be an integer from 1 to 4096, got 0"),
    ({"n_features": 8.0}, "'n_features' must be an integer"),
    ({"n_features": 5000}, "'n_features' must be an integer from 1 to 4096"),
    ({"noise_db": -1}, "'noise_db' must be >= 0, got -1"),
    ({"noise_db": float("nan")}, "'noise_db' must be a finite number"),
    ({"tx_power_dbm": "hi"}, "'tx_power_dbm' must be a finite number, got 'hi'"),
    ({"tx_power_dbm": float("inf")}, "'tx_power_dbm' must be a finite number"),
    ({"corr_los_m": 0}, "'corr_los_m' must be > 0, got 0"),
    ({"d0_m": -1.0}, "'d0_m' must be > 0"),
    ({"heavy_wall_db": False}, "'heavy_wall_db' must be a finite number"),
])
def test_bad_field_settings_are_one_line(tmp_path, setting, message):
    w = load_world(write_world(tmp_path / "w", small_spec(field={"seed": 3, **setting})))
    with pytest.raises(UserError, match=message):
        RSSField(w)


def test_field_settings_at_their_bounds_are_kept(tmp_path):
    """The least values allowed give a field; whole numbers of dB are kept as floats."""
    w = load_world(write_world(tmp_path / "w", small_spec(field={"seed": 0, "n_features": 1, "noise_db": 0,
                                                                 "shadow_los_db": 0, "tx_power_dbm": -20})))
    f = RSSField(w)
    assert f.seed == 0 and f.params.n_features == 1 and f.params.noise_db == 0.0
    assert isinstance(f.params.tx_power_dbm, float) and f.params.tx_power_dbm == -20.0
    xy = w.vertices
    assert np.array_equal(f.measure(xy, np.random.default_rng(1)), f.value(xy))  # no noise at noise_db 0
