"""The recovery law (``laws: {recovery: true}``): the paper's laws of Assumptions 12
and 20 with two changes that act only far from the reference, for a larger region of
attraction (docs: theory/recovery).

- Wider saturations of the position loop (both problems): the bounded double
  integrator's levels s_p, s_v become ``POSITION_SATURATION`` s_p and
  ``VELOCITY_SATURATION`` s_v. sigma(x; s) = s x / sqrt(s^2 + x^2) has slope 1 at 0
  for every s, so the loop's linearization at the reference is the paper's; what
  changes is the speed at which a body far from its reference comes back (the
  saturated loop's terminal speed solves kv sigma(v; s_v) = kp s_p) and, in problem 2,
  how fast the UAV's goal n_d moves at a swinging start: its rate carries the third
  derivative of the position loop's law, and sigma'''(0; s_v) = -3/s_v^2.
- A gain schedule of problem 2's UAV attitude loop (PD on S^2, the last stage of the
  cascade, whose gains nothing differentiates): kp -> kp (1 + (``KP_RATIO`` - 1) phi),
  kd -> kd (1 + (``KD_RATIO`` - 1) phi), phi = eps / (eps + ``ENERGY_SCALE``), with
  eps = (1 - n^T n_d) + |Pi(n)(w - w_d)|^2 / (2 kp) the PD loop's normalised error
  energy. eps vanishes to second order at n = n_d, w = w_d, so at the reference the
  law and its linearization are the paper's. Far from it the UAV loop becomes fast
  enough to follow n_d = U_3d^cl / |U_3d^cl| (53): in problem 2 the exact rate of n_d
  contains the rod's angular acceleration w' = (...) S(r) n of (60), which depends on
  the UAV's own axis, so a UAV that lags n_d makes n_d run away from it.

The schedule is applied to the sphere law's own torque (``scheduled_sphere_law``): the
law is built once with placeholder gains (it is affine in kp and kd, which appear in
its last step only), its error terms are read from the torque's partial derivatives
in the gains, and the scheduled gains are substituted. The law's V keeps the
configured gains (the paper's function, a diagnostic; no certificate is stated).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import casadi as ca

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.calculus import Flow
from rodlift_drake.model.laws import DoubleIntegratorGains, LawOutput, SphereGains, sphere_law

#: The key of ``laws`` that selects this law, and its value in the hashable law
#: choice of ``functions.check_laws`` (absent when off: the paper's law unchanged).
KEY = "recovery"
ON = "on"
#: Factors on the position loop's saturation levels s_p and s_v.
POSITION_SATURATION = 2.5
VELOCITY_SATURATION = 3.75
#: The UAV attitude gains far from n_d, as ratios to the configured ones, and the
#: error energy at which the schedule is half way.
KP_RATIO = 25.0
KD_RATIO = 10.0
ENERGY_SCALE = 0.05


def choice(value: object) -> bool:
    """The ``laws.recovery`` value as a bool (true/false, or the stored "on"/"off")."""
    if isinstance(value, bool):
        return value
    if value in (ON, "off"):
        return value == ON
    raise InvalidInput(f"laws.{KEY} must be true or false, got {value!r}")


def enabled(laws: Mapping[str, str]) -> bool:
    """Whether the law choice ``laws`` (a ``check_laws`` mapping) asks for recovery."""
    return choice(laws.get(KEY, False))


def position_gains(k: DoubleIntegratorGains) -> DoubleIntegratorGains:
    """The position loop's gains with the recovery law's wider saturation levels."""
    return dataclasses.replace(k, sp=POSITION_SATURATION * k.sp, sv=VELOCITY_SATURATION * k.sv)


def schedule(eps: ca.SX) -> ca.SX:
    """phi(eps) = eps / (eps + ENERGY_SCALE): 0 at eps = 0 (slope 1/ENERGY_SCALE), -> 1."""
    return eps / (eps + ENERGY_SCALE)


def scheduled_sphere_law(
    law: str, loop: str, flow: Flow, n: ca.SX, w: ca.SX, u: ca.SX, k: SphereGains
) -> LawOutput:
    """``sphere_law`` (PD only) with the gain schedule of this module's docstring."""
    if law != "pd":
        raise InvalidInput(
            f"laws.{KEY}: the schedule of the {loop} loop acts on the PD law's gains "
            f"(laws.{loop}: pd), got laws.{loop}: {law!r}"
        )
    kp, kd = ca.SX.sym("kp_scheduled"), ca.SX.sym("kd_scheduled")
    out = sphere_law(law, loop, flow, n, w, u, dataclasses.replace(k, kp=kp, kd=kd))
    # the PD torque is affine in kp and kd: -kp S(n_d) n - kd Pi(n)(w - w_d) + rest
    rate_error = -ca.jacobian(out.torque, kd)
    eps = (1 - n.T @ out.goal) + ca.sumsqr(rate_error) / (2 * k.kp)
    phi = schedule(eps)
    gains = ca.vertcat(k.kp * (1 + (KP_RATIO - 1) * phi), k.kd * (1 + (KD_RATIO - 1) * phi))
    torque = ca.substitute(out.torque, ca.vertcat(kp, kd), gains)
    V = ca.substitute(out.V, ca.vertcat(kp, kd), ca.vertcat(k.kp, k.kd))
    return dataclasses.replace(out, torque=torque, V=V, W=None)
