"""Synthetic WiFi RSS field: multi-wall path loss + spatially correlated shadowing + noise.

For access point j at a_j and a point x, with r = max(|x - a_j|, d0) [m]:

    RSS_j(x) = P_tx - PL(d0) - 10 n log10(r / d0) - L_light k_light - L_heavy k_heavy + S_j(x)   [dBm]
    reading  = RSS_j(x) + e,  e ~ N(0, sigma_meas^2)

- Distance exponent n = 3.0: ITU-R P.1238 (indoor, office, 2.4 GHz: distance power loss
  coefficient N = 30, i.e. 10 n = 30).
- PL(d0) = 40.05 dB at d0 = 1 m: free-space loss at 2.4 GHz (Friis).
- Multi-wall term: k_light / k_heavy walls crossed by the AP -> x segment on the floor plan,
  L_light = 3.4 dB, L_heavy = 6.9 dB (COST 231 multi-wall model, Final Report ch. 4.7).
- Shadowing S_j: a zero-mean Gaussian random field with exponential (Gudmundson) correlation;
  3GPP TR 38.901 Table 7.5-6 / 7.6.3.1-2, indoor office: sigma = 3 dB and correlation distance
  10 m in line of sight, sigma = 8 dB and 6 m out of it. A point uses the LOS field when no wall
  lies between it and the AP, else the NLOS field (two independent fields per AP).
- P_tx = 10 dBm EIRP, a common per-AP setting in dense enterprise deployments (below the 20 dBm
  regulatory cap); with the shipped worlds' geometry most
  values fall between about -60 and -95 dBm, the range real pilot surveys show.

The random fields are random Fourier features (Rahimi & Recht 2007): the exponential kernel's
spectral density in 2-D is a bivariate Student-t with one degree of freedom, so frequencies are
omega = z / (l |g|), z ~ N(0, I_2), g ~ N(0, 1). Any point can be evaluated exactly and the field
is fixed by its seed: ``value(xy)`` is the ground truth, ``measure(xy, rng)`` a noisy reading.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from robot_ipp.errors import UserError, is_int, is_number, shown
from robot_ipp.world import World


@dataclass(frozen=True)
class FieldParams:
    """Synthetic RSS model settings (defaults from the literature cited in the module docstring)."""

    tx_power_dbm: float = 10.0
    """AP transmit power, EIRP [dBm]."""
    pl_d0_db: float = 40.05
    """path loss at the reference distance d0 [dB] (free space, 2.4 GHz, 1 m)."""
    d0_m: float = 1.0
    """reference distance [m]; closer points are treated as at d0."""
    exponent: float = 3.0
    """distance power-loss exponent n (ITU-R P.1238 office)."""
    light_wall_db: float = 3.4
    """loss per light wall crossed [dB] (COST 231 multi-wall)."""
    heavy_wall_db: float = 6.9
    """loss per heavy wall crossed [dB] (COST 231 multi-wall)."""
    shadow_los_db: float = 3.0
    """shadowing std in line of sight [dB] (3GPP TR 38.901 InH)."""
    shadow_nlos_db: float = 8.0
    """shadowing std out of line of sight [dB] (3GPP TR 38.901 InH)."""
    corr_los_m: float = 10.0
    """shadowing correlation distance in line of sight [m]."""
    corr_nlos_m: float = 6.0
    """shadowing correlation distance out of line of sight [m]."""
    noise_db: float = 1.0
    """per-reading noise std [dB] (fast fading left after averaging a scan)."""
    n_features: int = 256
    """random Fourier features per shadowing field."""


#: settings that must be > 0 (the rest: >= 0, or any finite number where a sign has a meaning)
_POSITIVE = frozenset({"d0_m", "corr_los_m", "corr_nlos_m"})
_NON_NEGATIVE = frozenset({"shadow_los_db", "shadow_nlos_db", "noise_db", "exponent", "light_wall_db", "heavy_wall_db"})
MAX_FEATURES = 4096
"""the most random Fourier features per shadowing field"""
MAX_ABS_DB = 1e4
"""the largest |RSS| [dBm] a field may give (real ones lie within about +-150): beyond it the
settings are absurd and the GP's fit would overflow"""


def field_settings(world: World) -> tuple[int, dict]:
    """The world file's ``field``: its seed and its overrides of FieldParams, each checked (a
    one-line UserError for an unknown name, a value of the wrong type or out of range)."""
    spec = dict(world.field)
    where = f"world {world.name}: field setting"
    seed = spec.pop("seed", 0)
    if not (is_int(seed) and seed >= 0):
        raise UserError(f"{where} 'seed' must be an integer >= 0, got {shown(seed)}")
    known = {f.name for f in fields(FieldParams)}
    unknown = set(spec) - known
    if unknown:
        raise UserError(f"world {world.name}: unknown field setting(s) {sorted(unknown)}; known: {sorted(known)}")
    for name, v in spec.items():
        if name == "n_features":
            if not (is_int(v) and 1 <= v <= MAX_FEATURES):
                raise UserError(f"{where} 'n_features' must be an integer from 1 to {MAX_FEATURES}, got {shown(v)}")
            continue
        if not is_number(v):
            raise UserError(f"{where} '{name}' must be a finite number, got {shown(v)}")
        if (name in _POSITIVE and not v > 0) or (name in _NON_NEGATIVE and not v >= 0):
            raise UserError(f"{where} '{name}' must be {'> 0' if name in _POSITIVE else '>= 0'}, got {shown(v)}")
        spec[name] = float(v)
    return seed, spec


class RSSField:
    """The ground-truth RSS field of a world's access points, fixed by a seed."""

    def __init__(self, world: World, params: FieldParams | None = None, seed: int | None = None):
        file_seed, overrides = field_settings(world)
        self.seed = int(file_seed if seed is None else seed)
        self.params = replace(params or FieldParams(), **overrides)
        self.world = world
        self.aps = world.access_points
        rng = np.random.default_rng(self.seed)
        k, d = len(self.aps), self.params.n_features
        # per AP, per LOS/NLOS: frequencies (k, 2, d, 2) and phases (k, 2, d)
        z = rng.standard_normal((k, 2, d, 2))
        g = np.abs(rng.standard_normal((k, 2, d, 1)))
        ell = np.array([self.params.corr_los_m, self.params.corr_nlos_m])[None, :, None, None]
        with np.errstate(over="ignore"):  # an extreme corr_*_m: the values' own check says so in one line
            self._omega = z / (ell * np.maximum(g, 1e-12))
        self._phase = rng.uniform(0.0, 2 * np.pi, (k, 2, d))
        self._sigma = np.array([self.params.shadow_los_db, self.params.shadow_nlos_db])

    @property
    def n_aps(self) -> int:
        return len(self.aps)

    def walls(self, xy: np.ndarray) -> np.ndarray:
        """(N, k, 2) light / heavy walls between each point and each AP."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        return np.stack([self.world.floorplan.count_crossings(ap, xy) for ap in self.aps], axis=1)

    def path_loss(self, xy: np.ndarray, walls: np.ndarray | None = None) -> np.ndarray:
        """(N, k) deterministic part of the RSS [dBm]: distance + wall losses, no shadowing."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        walls = self.walls(xy) if walls is None else walls
        p = self.params
        r = np.maximum(np.linalg.norm(xy[:, None, :] - self.aps[None], axis=2), p.d0_m)
        return (p.tx_power_dbm - p.pl_d0_db - 10 * p.exponent * np.log10(r / p.d0_m)
                - p.light_wall_db * walls[..., 0] - p.heavy_wall_db * walls[..., 1])

    def shadowing(self, xy: np.ndarray, nlos: np.ndarray) -> np.ndarray:
        """(N, k) shadowing [dB]; nlos: (N, k) bool picks the NLOS field per point and AP."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        scale = np.sqrt(2.0 / self.params.n_features)
        out = np.empty((len(xy), self.n_aps))
        for j in range(self.n_aps):
            for f in (0, 1):  # evaluate each point only in the field it uses
                rows = np.flatnonzero(nlos[:, j] == bool(f))
                if len(rows):
                    arg = xy[rows] @ self._omega[j, f].T + self._phase[j, f]
                    out[rows, j] = scale * self._sigma[f] * np.cos(arg).sum(axis=1)
        return out

    def value(self, xy: np.ndarray) -> np.ndarray:
        """Ground-truth RSS (N, k) [dBm] at points xy (N, 2) [m]."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        walls = self.walls(xy)
        with np.errstate(all="ignore"):  # settings in range can still be extreme (1e300 dB): one line below
            return self._finite(self.path_loss(xy, walls) + self.shadowing(xy, walls.sum(axis=2) > 0))

    def _finite(self, v: np.ndarray) -> np.ndarray:
        """``v``, or one line where extreme field settings made it overflow."""
        if not np.all(np.isfinite(v)) or np.abs(v).max(initial=0.0) > MAX_ABS_DB:
            raise UserError(f"world {self.world.name}: its field settings {self.world.field} give RSS values beyond "
                            f"+-{MAX_ABS_DB:g} dB; use settings of the size of the FieldParams defaults")
        return v

    def measure(self, xy: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy readings (N, k) [dBm] at xy: ground truth plus N(0, noise_db^2) per reading."""
        v = self.value(xy)
        with np.errstate(all="ignore"):
            return self._finite(v + rng.normal(0.0, self.params.noise_db, v.shape))


def pilot_data(world: World, field: RSSField | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The world's pilot survey: locations (p, 2) [m] and noisy readings (p, k) [dBm].

    The readings are fixed by the world's field seed, so every command sees the same pilot data.
    """
    field = field or RSSField(world)
    rng = np.random.default_rng([field.seed, 1])
    return world.pilot, field.measure(world.pilot, rng)
