"""Sensor noise: the state the controller measures, x_meas, from the true state x (4).

Not part of the paper (whose controller reads the exact state). Each body is
measured on its own, as a motion-capture system with an IMU does: the rod's
(p, r, v, omega) and the UAV's (P, R, V, Omega), with white noise of the
configured standard deviations, independent per axis and per body:

    p_meas = p + sigma_p n_p,          P_meas = P + sigma_p n_P,
    v_meas = v + sigma_v n_v,          V_meas = V + sigma_v n_V,
    r_meas = r exp(S(delta_r)),        R_meas = R exp(S(delta_R)),
    omega_meas = omega + sigma_w n_w,  Omega_meas = Omega + sigma_w n_W,

n ~ N(0, I_3), delta ~ N(0, sigma_att^2 I_3): a rotation by |delta| about the
uniformly random axis delta / |delta|, in the body frame (so the rod's axis r e3 is
rotated likewise and stays on S^2; the rms angle is sqrt(3) sigma_att). exp is the
exponential map (``scipy.spatial.transform.Rotation.from_rotvec``): R_meas is a
product of two rotations, orthonormal to rounding. The measured state is off the
joint constraint (3) by the noise, as a real measurement is.

Continuous-time white noise has no sample paths to integrate; here the noise is a
sequence of independent samples held over the sample period 1 / ``rate_hz``
(sample k on (k, k + 1] / rate_hz, the first on [0, 1 / rate_hz]). In the Diagram a
periodic discrete update takes the next sample, so the integrator stops at each
sample time and sees a smooth closed loop between them. The samples come from
numpy's ``Generator``, block b of ``BLOCK`` samples from the seed (seed, b): a seed
gives the same noise, bit for bit, whatever order the samples are asked for. Pure numpy and scipy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from rodlift_drake.model.sampling import held_sample_index

#: One sample's numbers: n_p, n_P, n_v, n_V, delta_r, delta_R, n_w, n_W (3 each).
SAMPLE_SIZE = 24
BLOCK = 4096
_CACHED_BLOCKS = 8


@dataclass(frozen=True)
class SensorNoise:
    """A scenario's sensors section: the seed, the standard deviations (m, m/s,
    rad, rad/s) and the sample rate (Hz)."""

    seed: int = 0
    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    body_rate_rad_s: float = 0.0
    rate_hz: float = 1000.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    def deviations(self) -> np.ndarray:
        """The 24 standard deviations of a sample, in ``SAMPLE_SIZE``'s order."""
        return np.repeat(
            [
                self.position_m,
                self.position_m,
                self.velocity_m_s,
                self.velocity_m_s,
                self.attitude_rad,
                self.attitude_rad,
                self.body_rate_rad_s,
                self.body_rate_rad_s,
            ],
            3,
        )

    def _block(self, b: int) -> np.ndarray:
        cache = self._cache
        if b not in cache:
            if len(cache) >= _CACHED_BLOCKS:
                cache.pop(next(iter(cache)))
            rng = np.random.default_rng([self.seed, b])
            cache[b] = rng.standard_normal((BLOCK, SAMPLE_SIZE)) * self.deviations()
        return cache[b]

    def samples(self, k: np.ndarray | int) -> np.ndarray:
        """The noise samples of the indices k, (len(k), 24) (or (24,) for one)."""
        scalar = np.ndim(k) == 0
        k = np.atleast_1d(np.asarray(k, dtype=np.int64))
        out = np.empty((len(k), SAMPLE_SIZE))
        blocks, rows = np.divmod(k, BLOCK)
        for b in np.unique(blocks):
            sel = blocks == b
            out[sel] = self._block(int(b))[rows[sel]]
        return out[0] if scalar else out

    def index(self, t: np.ndarray | float) -> np.ndarray:
        """The sample in force at the times t (``held_sample_index``)."""
        return held_sample_index(t, self.rate_hz)

    def measured(self, times: np.ndarray, x: np.ndarray) -> np.ndarray:
        """x_meas (36, N) at the times (N) of the true states x (36, N)."""
        return measure(x, self.samples(np.atleast_1d(self.index(times))).T)


def _rotate(flat: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Rows of row-major rotations (9, N) times exp(S(delta)) (delta (3, N))."""
    n = flat.shape[1]
    mats = flat.T.reshape(n, 3, 3) @ Rotation.from_rotvec(np.array(delta.T)).as_matrix()
    return mats.reshape(n, 9).T


def measure(x: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """x_meas of the states x (36, or (36, N)) with the noise samples (24, or
    (24, N)) (module doc)."""
    single = np.ndim(x) == 1
    x = np.asarray(x, dtype=float).reshape(36, -1)
    e = np.asarray(noise, dtype=float).reshape(SAMPLE_SIZE, -1)
    out = x.copy()
    out[0:3] += e[0:3]  # p
    out[12:15] += e[3:6]  # P
    out[24:27] += e[6:9]  # v
    out[30:33] += e[9:12]  # V
    out[3:12] = _rotate(x[3:12], e[12:15])  # r
    out[15:24] = _rotate(x[15:24], e[15:18])  # R
    out[27:30] += e[18:21]  # omega
    out[33:36] += e[21:24]  # Omega
    return out[:, 0] if single else out
