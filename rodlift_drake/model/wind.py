"""Wind: a mean velocity plus Dryden turbulence, and the quadratic drag it makes.

Not part of the paper (whose vehicle flies in still air); the plant takes the drag
as the external forces (F_u, F_r) of ``rodlift_drake.model.plant``. Pure numpy and
scipy.

Turbulence (MIL-F-8785C, the low-altitude model, h < 1000 ft). With the flight
altitude h in feet and the wind W20 at 20 ft of the level (light 15 kt, moderate
30 kt, severe 45 kt):

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2          (ft),

and the one-sided power spectral densities over the angular frequency omega
(rad/s) of the components along the mean wind (u), across it (v, horizontal)
and vertical (w), for a body moving through the frozen field at the speed V:

    Phi_u(omega) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2),
    Phi_i(omega) = sigma_i^2 (L_i / (pi V)) (1 + 3 (L_i omega / V)^2)
                   / (1 + (L_i omega / V)^2)^2                     (i = v, w),

each integrating to sigma^2 over [0, inf). (MIL-HDBK-1797 writes the same spectra
with L_v, L_w half as long: L_w = h / 2, 2 L_v = L_u.) The shaping filters
H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s) and
H_i(s) = sigma_i sqrt(L_i / (pi V)) (1 + sqrt(3) (L_i / V) s) / (1 + (L_i / V) s)^2
give Phi = |H|^2 from white noise of unit one-sided spectral density, i.e. of
intensity pi (E n(t) n(s) = pi delta(t - s)).

Choices made here: the altitude is the UAV's initial height, at least 10 ft (the
low-altitude forms lose meaning on the ground: L_w = h -> 0); V is the mean wind's
speed, at least ``MIN_ADVECTION_M_S`` (a vehicle holding station sees the field
carried past it by the mean wind; with no mean wind the filters would have no
bandwidth). The u axis is the mean wind's horizontal direction (x when it has
none), w vertical.

Realisation: the filters are sampled exactly at ``rate_hz`` (state-space form by
``scipy.signal``, A_d = exp(A dt) by ``scipy.signal.cont2discrete``, the noise's
covariance Q_d = int_0^dt exp(A s) B pi B^T exp(A^T s) ds by Van Loan's matrix
exponential), so the samples have exactly the continuous process's covariances at
the sample times; the first state is drawn from the stationary covariance
(``scipy.linalg.solve_discrete_lyapunov``), so the wind is stationary from t = 0.
Between samples the wind is held (what the plant sees). The seeded normal draws
come from numpy's ``Generator`` in blocks of ``BLOCK`` samples, block b from the
seed (seed, 0, b), the initial state from (seed, 1): a seed gives the same wind,
bit for bit, whatever order the samples are asked for.

Drag on each body: F = -1/2 rho C_d A |v_rel| v_rel at its centre of mass, with
v_rel = (the body's velocity) - (the wind), V for the UAV and v for the rod.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from rodlift_drake.model.sampling import held_sample_index

if TYPE_CHECKING:  # scipy.signal takes ~0.8 s to import: only when a filter is built
    import scipy.signal

FT = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
#: The wind at 20 ft of each turbulence level (MIL-F-8785C, low altitude).
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
LEVELS = ("none", *W20_KNOTS)
MIN_ALTITUDE_M = 10.0 * FT
MIN_ADVECTION_M_S = 1.0
AIR_DENSITY_KG_M3 = 1.225  # ISA sea level
BLOCK = 4096


def intensities_and_scales(level: str, altitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_u, sigma_v, sigma_w) in m/s and (L_u, L_v, L_w) in m of the Dryden
    low-altitude model at ``altitude_m`` (at least 10 ft) for a level of
    ``W20_KNOTS``."""
    h = max(altitude_m, MIN_ALTITUDE_M) / FT
    sigma_w = 0.1 * W20_KNOTS[level] * KNOT
    base = 0.177 + 0.000823 * h
    sigma_u = sigma_w / base**0.4
    length_u = h / base**1.2 * FT
    return np.array([sigma_u, sigma_u, sigma_w]), np.array([length_u, length_u, h * FT])


def dryden_psd(
    omega: np.ndarray, sigma: float, length: float, speed: float, axis: int
) -> np.ndarray:
    """One-sided PSD (m^2/s^2 per rad/s) of Dryden component ``axis`` (0 = u,
    1 = v, 2 = w) at angular frequencies ``omega`` (module doc)."""
    a = (length * np.asarray(omega, dtype=float) / speed) ** 2
    if axis == 0:
        return sigma**2 * 2 * length / (math.pi * speed) / (1 + a)
    return sigma**2 * length / (math.pi * speed) * (1 + 3 * a) / (1 + a) ** 2


def shaping_filter(sigma: float, length: float, speed: float, axis: int) -> scipy.signal.lti:
    """The Dryden shaping filter H of component ``axis`` (module doc), as a transfer
    function: |H(i omega)|^2 = Phi(omega)."""
    import scipy.signal

    tau = length / speed
    if axis == 0:
        return scipy.signal.TransferFunction(
            [sigma * math.sqrt(2 * length / (math.pi * speed))], [tau, 1.0]
        )
    gain = sigma * math.sqrt(length / (math.pi * speed))
    return scipy.signal.TransferFunction(
        [gain * math.sqrt(3.0) * tau, gain], [tau**2, 2 * tau, 1.0]
    )


@dataclass(frozen=True)
class SampledFilter:
    """x_{k+1} = A_d x_k + chol(Q_d) n_k, y_k = C x_k: a shaping filter driven by
    white noise of intensity pi, sampled exactly at the period ``dt``."""

    Ad: np.ndarray
    Ld: np.ndarray  # chol(Q_d), lower
    C: np.ndarray
    L0: np.ndarray  # chol of the stationary covariance

    @classmethod
    def of(cls, tf: scipy.signal.TransferFunction, dt: float) -> SampledFilter:
        import scipy.linalg
        import scipy.signal

        A, B, C, D = scipy.signal.tf2ss(tf.num, tf.den)
        if np.any(D != 0):
            raise ValueError("the shaping filter must be strictly proper")
        Ad = scipy.signal.cont2discrete((A, B, C, D), dt, method="zoh")[0]
        n = A.shape[0]
        # Van Loan: expm([[-A, G], [0, A^T]] dt) = [[., Ad^-1 Qd], [0, Ad^T]], G = B pi B^T
        van_loan = np.block([[-A, math.pi * B @ B.T], [np.zeros((n, n)), A.T]]) * dt
        block = scipy.linalg.expm(van_loan)
        Qd = block[n:, n:].T @ block[:n, n:]
        Qd = 0.5 * (Qd + Qd.T)
        P = scipy.linalg.solve_discrete_lyapunov(Ad, Qd)
        return cls(Ad, _chol(Qd), np.asarray(C), _chol(0.5 * (P + P.T)))


def _chol(m: np.ndarray) -> np.ndarray:
    """A lower factor L with L L^T = m, for m symmetric positive semidefinite."""
    w, v = np.linalg.eigh(m)
    return v * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True)
class Wind:
    """A scenario's wind section, realised: mean (3, m/s), turbulence level, seed,
    drag areas C_d A (UAV, rod, m^2), air density, sample rate, and the altitude
    and advection speed the turbulence is computed at."""

    mean: tuple[float, float, float]
    turbulence: str = "none"
    seed: int = 0
    drag_uav_m2: float = 0.0
    drag_rod_m2: float = 0.0
    air_density: float = AIR_DENSITY_KG_M3
    rate_hz: float = 100.0
    altitude_m: float = MIN_ALTITUDE_M
    _cache: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    @property
    def turbulent(self) -> bool:
        return self.turbulence != "none"

    @property
    def speed(self) -> float:
        """The advection speed V of the frozen field (module doc)."""
        return max(float(np.linalg.norm(self.mean)), MIN_ADVECTION_M_S)

    @property
    def axes(self) -> np.ndarray:
        """Columns: the u, v, w directions in the inertial frame."""
        horizontal = np.array([self.mean[0], self.mean[1], 0.0])
        norm = np.linalg.norm(horizontal)
        u = horizontal / norm if norm > 0 else np.array([1.0, 0.0, 0.0])
        w = np.array([0.0, 0.0, 1.0])
        return np.column_stack([u, np.cross(w, u), w])

    def intensities_and_scales(self) -> tuple[np.ndarray, np.ndarray]:
        return intensities_and_scales(self.turbulence, self.altitude_m)

    def filters(self) -> list[SampledFilter]:
        """The sampled shaping filters of u, v, w."""
        if "filters" not in self._cache:
            sigma, length = self.intensities_and_scales()
            dt = 1 / self.rate_hz
            self._cache["filters"] = [
                SampledFilter.of(shaping_filter(sigma[i], length[i], self.speed, i), dt)
                for i in range(3)
            ]
        return self._cache["filters"]

    def _stacked(self) -> tuple[np.ndarray, ...]:
        """The three sampled filters as one block-diagonal system (A_d, chol Q_d,
        C (3 rows), chol of the stationary covariance)."""
        import scipy.linalg

        fs = self.filters()
        diag = scipy.linalg.block_diag
        return (
            diag(*(f.Ad for f in fs)),
            diag(*(f.Ld for f in fs)),
            diag(*(f.C for f in fs)),
            diag(*(f.L0 for f in fs)),
        )

    def turbulence_samples(self, count: int) -> np.ndarray:
        """The first ``count`` turbulence samples (count, 3) in the (u, v, w) axes."""
        if not self.turbulent:
            return np.zeros((count, 3))
        done = self._cache.get("samples", np.empty((0, 3)))
        if count <= len(done):
            return done[:count]
        Ad, Ld, C, L0 = self._stacked()
        x = self._cache.get("state")
        if x is None:  # stationary start
            x = L0 @ np.random.default_rng([self.seed, 1]).standard_normal(len(L0))
        blocks = [done]
        have = len(done)
        while have < count:
            noise = (
                np.random.default_rng([self.seed, 0, have // BLOCK]).standard_normal(
                    (BLOCK, len(L0))
                )
                @ Ld.T
            )
            states = np.empty((BLOCK, len(L0)))
            for k in range(BLOCK):
                states[k] = x
                x = Ad @ x + noise[k]
            blocks.append(states @ C.T)
            have += BLOCK
        self._cache["state"] = x
        samples = np.vstack(blocks)
        self._cache["samples"] = samples
        return samples[:count]

    def index(self, t: np.ndarray | float) -> np.ndarray:
        """The sample in force at the times t (``held_sample_index``)."""
        return held_sample_index(t, self.rate_hz)

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """The wind velocity (3, len(t)) (or (3,) at a single time), held between
        samples."""
        return self.sample(self.index(t))

    def sample(self, k: np.ndarray | int) -> np.ndarray:
        """The wind velocity of the samples k, (3, len(k)) (or (3,) for one)."""
        scalar = np.ndim(k) == 0
        k = np.atleast_1d(np.asarray(k, dtype=np.int64))
        if self.turbulent:
            turb = self.turbulence_samples(int(k.max()) + 1)[k] @ self.axes.T
        else:
            turb = np.zeros((len(k), 3))
        w = (np.asarray(self.mean, dtype=float) + turb).T
        return w[:, 0] if scalar else w


def drag_forces(
    x: np.ndarray, wind: np.ndarray, rho: float, cda_uav: float, cda_rod: float
) -> np.ndarray:
    """(F_u, F_r) (6, or (6, N) for columns of states x and winds): the quadratic
    drag -1/2 rho C_d A |v_rel| v_rel on the UAV (v_rel = V - wind) and on the rod
    (v_rel = v - wind), at their centres of mass, inertial frame: the model's one
    formula, ``rodlift_drake.model.forced.drag_function``, evaluated per column."""
    from rodlift_drake.model.forced import drag_function  # CasADi only when drag is on

    x = np.asarray(x, dtype=float)
    single = x.ndim == 1
    xs = x.reshape(36, -1)
    n = xs.shape[1]
    winds = np.broadcast_to(np.asarray(wind, dtype=float).reshape(3, -1), (3, n))
    fn = drag_function()
    out = np.array((fn.map(n) if n > 1 else fn)(xs, winds, rho, cda_uav, cda_rod))
    return out[:, 0] if single else out
