"""The sampled-data controller's timing: a rate and a delay (a scenario's ``control``).

Not part of the paper, whose controller (20), (37), (66) acts in continuous time. A
flight computer computes the command at the sample times t_k = k h (h = 1 / rate_hz)
from the state measured at t_k, and the command reaches the actuators d = delay_s
later, held until the next one arrives (zero-order hold):

    u(t) = u_k    for t in [t_k + d, t_{k+1} + d),    u_k = the law at (x(t_k), t_k, xi_k).

The delay is d = n h + r with n = floor(d / h) whole periods and a remainder
0 <= r < h: the commands wait in a ring buffer of n + 1 samples, and the held output
switches at the times t_k + d, which are the sample times shifted by r (a delay that
is not a multiple of the period is honoured exactly, not rounded to one). Before
the first command arrives (t < d) the actuators hold u_0, the command at the initial
state, as if the computer had flown the vehicle there before t = 0.

The robust controller's state xi (integrals, estimates) is advanced from sample to
sample by one linearly implicit (Rosenbrock) Euler step of its own law
(``xi_update_function``):

    xi_{k+1} = xi_k + h (I - h J_k)^{-1} xi_dot(x(t_k), t_k, xi_k),
    J_k = d xi_dot / d xi at (x(t_k), t_k, xi_k),

the measured state held. It is backward Euler of the part of xi' that is linear in
xi and first-order accurate like forward Euler, but stable at any period for every
decaying mode of J: problem 2's offset estimate has d kappa'/d kappa = -gamma |Phi|^2,
for which forward Euler needs h gamma |Phi|^2 < 2 (the step's factor
1 / (1 + h gamma |Phi|^2) stays in (0, 1]); its filters (rate -lambda) and the cubic
leaks outside their bands likewise.

Also the timing the held noise and turbulence samples share (``held_sample_index``),
and the classical Runge-Kutta 4 step the sampled loops integrate with between their
events (``rk4_step``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import casadi as ca

    from rodlift_drake.model.robust import RobustSpec

#: Holds of the command between samples (``first``: the research option, see docs).
HOLDS = ("zero", "first")


@dataclass(frozen=True)
class SampledControl:
    """A scenario's control section: the rate (Hz, > 0) and the delay (s, >= 0);
    ``hold``: ``zero`` (the command held) or ``first`` (extrapolated from the last two
    commands, the first-order hold); ``predict``: the command computed at the state
    the controller's model predicts for the middle of the interval the command will
    be held over, t_k + d + h/2, from the commands already sent (docs: guides/conditions,
    "Sampled control")."""

    rate_hz: float
    delay_s: float = 0.0
    hold: str = "zero"
    predict: bool = False
    # for the studies of which part is sensitive (not scenario keys): the plant
    # input's components computed continuously (ideal vehicle only), and xi
    # integrated continuously on the measured state instead of by its discrete step,
    # or by forward Euler instead of the linearly implicit step
    continuous_inputs: tuple[int, ...] = ()
    continuous_xi: bool = False
    euler_xi: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ValueError(f"control.rate_hz must be a positive number, got {self.rate_hz}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise ValueError(f"control.delay_s must be at least 0, got {self.delay_s}")
        if self.hold not in HOLDS:
            raise ValueError(f"control.hold must be one of {list(HOLDS)}, got {self.hold!r}")

    @property
    def period(self) -> float:
        """h = 1 / rate_hz."""
        return 1.0 / self.rate_hz

    def split_delay(self) -> tuple[int, float]:
        """(n, r): d = n h + r, 0 <= r < h (a remainder within 1e-9 h of 0 or h
        counts as a whole period, so 2 ms at 500 Hz is one period, not 0.999...)."""
        h = self.period
        q = self.delay_s / h
        n = math.floor(q + 1e-9)
        r = self.delay_s - n * h
        if r < 1e-9 * h:
            r = 0.0
        return n, r


def held_sample_index(t: np.ndarray | float, rate_hz: float) -> np.ndarray:
    """The index of the sample in force at the times t, for samples held at rate_hz:
    sample k on (k, k + 1] / rate_hz and sample 0 on [0, 1 / rate_hz] (at a sample
    time, the one the step that ends there used, as the Diagram's loggers see it;
    1e-9 of a period absorbs the rounding of the times)."""
    k = np.ceil(np.asarray(t, dtype=float) * rate_hz - 1e-9).astype(np.int64) - 1
    return np.maximum(k, 0)


@functools.cache
def xi_update_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool,
    robust: RobustSpec,
) -> ca.Function:
    """The flight computer's update of the robust controller's state over one period,
    ``(x, jet, gains, params, xi, robust_gains, h) -> (xi_next, xi_rate, xi_dot)``:
    one linearly implicit Euler step of the controller's own law with the measured
    state and the reference of the sample held (module docstring),

        xi_next = xi + h (I - h J)^{-1} xi_dot,    J = d xi_dot / d xi,

    where xi_dot is ``feedback_function``'s (the continuous law's rate, at the same
    inputs) and J its exact Jacobian in xi at fixed x and jet. ``xi_rate`` =
    (xi_next - xi) / h, the rate to hold over the period (xi linear between the
    samples, xi_next at the next one); ``xi_dot`` the continuous law's rate itself.
    The same function for every engine's sampled loop. h -> 0 gives forward Euler."""
    import casadi as ca

    from rodlift_drake.model.functions import OPTIONS, feedback_function
    from rodlift_drake.model.robust import robust_tag

    if not robust.any:
        raise ValueError("xi_update_function: the controller has no state without robust parts")
    fb = feedback_function(problem, laws, cascade, True, robust)
    ins = [ca.SX.sym(fb.name_in(i), fb.sparsity_in(i)) for i in range(fb.n_in())]
    h = ca.SX.sym("h")
    xi = ins[4]
    xi_dot = fb(*ins)[fb.index_out("xi_dot")]
    J = ca.jacobian(xi_dot, xi)
    rate = ca.solve(ca.SX.eye(xi.numel()) - h * J, xi_dot)
    return ca.Function(
        f"xi_update_{problem}{robust_tag(robust)}",
        [*ins, h],
        [xi + h * rate, rate, xi_dot],
        [*(fb.name_in(i) for i in range(fb.n_in())), "h"],
        ["xi_next", "xi_rate", "xi_dot"],
        OPTIONS,
    )


__all__ = ["HOLDS", "SampledControl", "held_sample_index", "xi_update_function"]


def rk4_step(rate, y, t, h):
    """One classical Runge-Kutta 4 step of y' = rate(y, t) from t over h (numpy arrays or
    CasADi expressions alike)."""
    k1 = rate(y, t)
    k2 = rate(y + 0.5 * h * k1, t + 0.5 * h)
    k3 = rate(y + 0.5 * h * k2, t + 0.5 * h)
    k4 = rate(y + h * k3, t + h)
    return y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
