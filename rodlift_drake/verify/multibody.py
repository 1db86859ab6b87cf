"""Independent multibody oracle of the UAV + rod plant (paper (1)-(11), (6a)).

How it is built: a continuous-time Drake ``MultibodyPlant`` assembled in code
(no URDF/SDFormat file) from first principles, with no code shared with
``rodlift_drake.model`` (it reads only the constants of
``rodlift_drake.params.Params``; no CasADi expression, no formula of the paper):

* body ``rod``: mass m, rotational inertia diag(jxy, jxy, jzz) about its centre
  of mass; body frame origin at the centre of mass, axes = the rod frame r;
* body ``uav``: mass M, rotational inertia diag(J) about its centre of mass;
  body frame origin at the centre of mass, axes = the UAV frame R;
* world -> rod: a ``QuaternionFloatingJoint`` (6 dof, no singularity);
* rod -> uav: an ideal ball joint (``BallRpyJoint``, the only 3-dof rotational
  joint pydrake 1.51 offers) between a frame F on the rod at +l e3 (the UAV's
  centre of mass) and the UAV's body frame M; gravity (0, 0, -g);
* inputs as ``ExternallyAppliedSpatialForce`` on the plant's
  ``applied_spatial_force`` input port: thrust U R e3 at the UAV's centre of
  mass, UAV torque R tau (tau in the UAV body frame), and the joint torque pair
  +r tau_m on the rod and -r tau_m on the UAV (tau_m in the rod body frame);
  optional external forces (F_u, F_r) (inertial frame, wind drag) as forces at
  the UAV's and at the rod's centre of mass (the bodies' frame origins).

Inertia. The paper's J = diag(0.01, 0.01, 0.2) violates the triangle
inequality Jzz <= Jxx + Jyy, so ``SpatialInertia.MakeFromCentralInertia``
refuses it. Drake's documented opt-out is used: ``SpatialInertia(mass,
p_BoBcm, UnitInertia(J / mass), skip_validity_check=True)`` (``UnitInertia``'s
own check only runs in Debug builds of Drake). Finalize and the dynamics
computations accept it: the equations of motion only need a positive definite
inertia, which diag(J) is. ``skip_validity_check`` is only set when the
inertia actually fails ``CouldBePhysicallyValid()``.

Gimbal lock. ``BallRpyJoint`` parameterises R_FM by roll-pitch-yaw, singular
at pitch = +-pi/2. The pose of F in the rod, X_rod_F, is a *parameter* of the
plant's context (``FixedOffsetFrame.SetPoseInParentFrame``), so every call of
``set_state`` re-bases the joint: it sets X_rod_F = (r^T R, l e3), which makes
the joint's actual relative rotation R_FM = I (rpy = 0), as far from the
singularity as possible. The physics does not depend on F's orientation.
(The joint's generalized velocities are w_FM_F, so accelerations and reaction
forces are finite even at the singularity; what fails there is q' = N(q) v:
``MapVelocityToQDot`` and ``EvalTimeDerivatives`` raise "reached a
singularity". pydrake 1.51 has no quaternion ball joint, drake issue #12404.)

Outputs, in the layout convention of x = (p, r, P, R, v, omega, V, Omega):
``accelerations`` -> (v', omega', V', Omega') (12; v', V' inertial, omega',
Omega' the derivatives of the body-frame angular velocities, r^T alpha_W and
R^T Alpha_W), from the plant's body spatial accelerations; ``joint_reaction``
-> the force T the UAV exerts on the rod at the ball joint (inertial frame),
so that the rod's net force is T - m g e3 as in (8a), and the joint's reaction
torque (zero for an ideal ball joint), from ``get_reaction_forces_output_port``
(which gives F_CJc_Jc, the force on the child body uav at Jc = M, expressed in
M: T = -R_WM f).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import (
    BallRpyJoint,
    FixedOffsetFrame,
    QuaternionFloatingJoint,
    RotationalInertia,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import Context

from rodlift_drake.errors import InvalidInput
from rodlift_drake.params import Params

#: Tolerance (relative to max(1, |.|)) on the joint constraint P = p + l r e3 and
#: its rate in a state given to ``set_state``.
CONSTRAINT_TOLERANCE = 1e-8
ORTHONORMALITY_TOLERANCE = 1e-8


def _spatial_inertia(mass: float, moments: tuple[float, float, float]) -> SpatialInertia:
    """Spatial inertia about the centre of mass, skipping Drake's validity check
    only when the (diagonal) inertia violates the triangle inequality."""
    valid = RotationalInertia(*moments).CouldBePhysicallyValid()
    unit = UnitInertia(*(mi / mass for mi in moments))
    return SpatialInertia(mass, np.zeros(3), unit, skip_validity_check=not valid)


@dataclass
class MultibodyOracle:
    """The finalised plant, a context, and its parts."""

    params: Params
    plant: MultibodyPlant
    context: Context
    rod: object
    uav: object
    free_joint: QuaternionFloatingJoint
    ball_joint: BallRpyJoint
    joint_frame: FixedOffsetFrame
    inertia_check_skipped: bool

    def set_state(self, x: np.ndarray) -> None:
        """See ``set_state``."""
        set_state(self, x)

    def set_input(self, u: np.ndarray, force: np.ndarray | None = None) -> None:
        """See ``set_input``."""
        set_input(self, u, force)

    def accelerations(
        self, x: np.ndarray, u: np.ndarray, force: np.ndarray | None = None
    ) -> np.ndarray:
        """See ``accelerations``."""
        return accelerations(self, x, u, force)

    def joint_reaction(
        self, x: np.ndarray, u: np.ndarray, force: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """See ``joint_reaction``."""
        return joint_reaction(self, x, u, force)


def build_oracle(params: Params) -> MultibodyOracle:
    """The finalised MultibodyPlant of rod + UAV + ball joint for ``params``."""
    if not isinstance(params, Params):
        raise InvalidInput(f"params must be a rodlift_drake.params.Params, got {type(params)}")
    plant = MultibodyPlant(time_step=0.0)
    rod_inertia = (params.jxy, params.jxy, params.jzz)
    uav_valid = RotationalInertia(*params.J).CouldBePhysicallyValid()
    rod = plant.AddRigidBody("rod", _spatial_inertia(params.m, rod_inertia))
    uav = plant.AddRigidBody("uav", _spatial_inertia(params.M, params.J))
    free_joint = plant.AddJoint(
        QuaternionFloatingJoint("rod_free", plant.world_frame(), rod.body_frame())
    )
    joint_frame = plant.AddFrame(
        FixedOffsetFrame(
            "rod_ball_F", rod.body_frame(), RigidTransform(np.array([0.0, 0.0, params.l]))
        )
    )
    ball_joint = plant.AddJoint(BallRpyJoint("ball", joint_frame, uav.body_frame()))
    plant.mutable_gravity_field().set_gravity_vector(np.array([0.0, 0.0, -params.g]))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    oracle = MultibodyOracle(
        params=params,
        plant=plant,
        context=context,
        rod=rod,
        uav=uav,
        free_joint=free_joint,
        ball_joint=ball_joint,
        joint_frame=joint_frame,
        inertia_check_skipped=not (
            uav_valid and RotationalInertia(*rod_inertia).CouldBePhysicallyValid()
        ),
    )
    set_input(oracle, np.zeros(7))
    return oracle


def _vector(value: object, name: str, sizes: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size not in sizes or not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{name} must be {sizes} finite numbers, got {arr.size} entries")
    return arr


def _rotation(flat: np.ndarray, name: str) -> np.ndarray:
    mat = flat.reshape(3, 3)
    dev = np.max(np.abs(mat.T @ mat - np.eye(3)))
    if dev > ORTHONORMALITY_TOLERANCE or np.linalg.det(mat) <= 0:
        raise InvalidInput(
            f"oracle: {name} is not a rotation (max|{name}^T {name} - I| = {dev:.3g})"
        )
    u_, _, vt = np.linalg.svd(mat)
    return u_ @ vt


def set_state(oracle: MultibodyOracle, x: np.ndarray) -> None:
    """Set the plant context from a 36-number x (the public layout (4)).

    The rod's pose and velocity come from (p, r, v, omega), the joint's from
    (R, Omega); the joint frame F is re-based so that R_FM = I. The UAV's P, V
    as the multibody plant computes them must match x's (joint constraint
    (3), (7)), else ``ValueError``."""
    x = _vector(x, "x", (36,))
    plant, ctx, l = oracle.plant, oracle.context, oracle.params.l
    p, v, omega = x[0:3], x[24:27], x[27:30]
    r, R = _rotation(x[3:12], "r"), _rotation(x[15:24], "R")
    P, V, Omega = x[12:15], x[30:33], x[33:36]
    # Re-base the ball joint: F's orientation in the rod = r^T R, so R_FM = I.
    oracle.joint_frame.SetPoseInParentFrame(
        ctx, RigidTransform(RotationMatrix(r.T @ R), np.array([0.0, 0.0, l]))
    )
    plant.SetFreeBodyPose(ctx, oracle.rod, RigidTransform(RotationMatrix(r), p))
    plant.SetFreeBodySpatialVelocity(ctx, oracle.rod, SpatialVelocity(r @ omega, v))
    oracle.ball_joint.set_angles(ctx, np.zeros(3))
    # Angular velocity of M (uav) in F (on the rod), expressed in F; R_WF = R here.
    w_FM_F = R.T @ (R @ Omega - r @ omega)
    oracle.ball_joint.set_angular_velocity(ctx, w_FM_F)
    # The UAV's pose and velocity as the multibody kinematics computes them.
    X_WU = plant.EvalBodyPoseInWorld(ctx, oracle.uav)
    V_WU = plant.EvalBodySpatialVelocityInWorld(ctx, oracle.uav)
    checks = {
        "R": (X_WU.rotation().matrix(), R),
        "P = p + l r e3": (X_WU.translation(), P),
        "Omega": (X_WU.rotation().matrix().T @ V_WU.rotational(), Omega),
        "V = v + l r S(omega) e3": (V_WU.translational(), V),
    }
    for name, (mbp, given) in checks.items():
        err = np.max(np.abs(mbp - given))
        if err > CONSTRAINT_TOLERANCE * max(1.0, np.max(np.abs(given))):
            raise InvalidInput(f"oracle: state violates {name} (error {err:.3g})")


def set_input(oracle: MultibodyOracle, u: np.ndarray, force: np.ndarray | None = None) -> None:
    """Apply u = (U, tau, tau_m) (7) or (U, tau) (4, tau_m = 0) as external
    spatial forces, using the rotations currently in the context; with ``force``
    = (F_u, F_r) (6, inertial) also F_u at the UAV's and F_r at the rod's centre
    of mass."""
    u = _vector(u, "u", (7, 4))
    f = np.zeros(6) if force is None else _vector(force, "force", (6,))
    U, tau = u[0], u[1:4]
    tau_m = u[4:7] if u.size == 7 else np.zeros(3)
    plant, ctx = oracle.plant, oracle.context
    r = plant.EvalBodyPoseInWorld(ctx, oracle.rod).rotation().matrix()
    R = plant.EvalBodyPoseInWorld(ctx, oracle.uav).rotation().matrix()
    on_uav = ExternallyAppliedSpatialForce()
    on_uav.body_index = oracle.uav.index()
    on_uav.p_BoBq_B = np.zeros(3)
    on_uav.F_Bq_W = SpatialForce(R @ tau - r @ tau_m, U * R[:, 2] + f[0:3])
    on_rod = ExternallyAppliedSpatialForce()
    on_rod.body_index = oracle.rod.index()
    on_rod.p_BoBq_B = np.zeros(3)
    on_rod.F_Bq_W = SpatialForce(r @ tau_m, f[3:6])
    plant.get_applied_spatial_force_input_port().FixValue(ctx, [on_uav, on_rod])


def accelerations(
    oracle: MultibodyOracle, x: np.ndarray, u: np.ndarray, force: np.ndarray | None = None
) -> np.ndarray:
    """(v', omega', V', Omega') at (x, u) (and the external forces ``force``), in
    the convention of x."""
    set_state(oracle, x)
    set_input(oracle, u, force)
    plant, ctx = oracle.plant, oracle.context
    acc = plant.get_body_spatial_accelerations_output_port().Eval(ctx)
    r = plant.EvalBodyPoseInWorld(ctx, oracle.rod).rotation().matrix()
    R = plant.EvalBodyPoseInWorld(ctx, oracle.uav).rotation().matrix()
    a_rod, a_uav = acc[int(oracle.rod.index())], acc[int(oracle.uav.index())]
    # d/dt (r^T w) = r^T w' - S(omega) r^T w = r^T w' (omega x omega = 0).
    return np.concatenate(
        [
            a_rod.translational(),
            r.T @ a_rod.rotational(),
            a_uav.translational(),
            R.T @ a_uav.rotational(),
        ]
    )


def joint_reaction(
    oracle: MultibodyOracle, x: np.ndarray, u: np.ndarray, force: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(T, torque): the force the UAV exerts on the rod at the ball joint, and
    the joint's reaction torque on the rod, both inertial frame (with the external
    forces ``force`` if given)."""
    set_state(oracle, x)
    set_input(oracle, u, force)
    plant, ctx = oracle.plant, oracle.context
    forces = plant.get_reaction_forces_output_port().Eval(ctx)
    F_CJc_Jc = forces[int(oracle.ball_joint.index())]
    R_W_Jc = plant.EvalBodyPoseInWorld(ctx, oracle.uav).rotation().matrix()
    # Newton's third law: the force on the rod is minus the force on the child (uav).
    return -R_W_Jc @ F_CJc_Jc.translational(), -R_W_Jc @ F_CJc_Jc.rotational()


__all__ = [
    "MultibodyOracle",
    "accelerations",
    "build_oracle",
    "joint_reaction",
    "set_input",
    "set_state",
]
