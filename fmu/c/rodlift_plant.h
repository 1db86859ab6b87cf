/* rodlift plant FMU: the UAV + rod on a ball joint, paper (9b)-(11), (6a), on the
 * internal 20-state z = (p, q_r, q_R, v, omega, Omega) (unit quaternions
 * (w, x, y, z) of the rod and the UAV), by three CasADi-generated functions of
 * rodlift_drake.model.functions.plant_functions:
 *   RL_FN_ZDOT(z, u, params) -> z'           (the ME derivatives)
 *   RL_FN_XOFZ(z, params) -> x[36]           (the outputs; normalises the quaternions)
 *   RL_FN_TENSION(x, u, params) -> T[3]      (the internal force of (6a))
 * and the generated forward and reverse products of all three, composed:
 *   RL_FN_FWD(z, u, params, dz, du, d params) -> (dx, dT, d z')
 *   RL_FN_ADJ(z, u, params, x adjoint, T adjoint, z' adjoint) -> adjoints of z, u, params
 *
 * Co-Simulation integrator: classical fixed-step Runge-Kutta 4 with the input
 * held constant over the communication step (zero-order hold), in
 * n = max(1, ceil(h / max_step - 1e-6)) equal substeps of h/n (the 1e-6
 * tolerates masters whose step arrives with round-off, e.g. libcosim's
 * 0.0009999999999999985 for 1 ms), max_step the parameter integrator.max_step;
 * both quaternions are renormalised after every substep (the exact flow keeps
 * them unit; the outputs do not depend on their norm).
 *
 * With the vehicle (RL_VEHICLE, rodlift_fmu.vehicle) the same functions are those of
 * the plant behind the rotors: the state is s = (z, the motors' thrusts) (the motors
 * only with a lag), the input the rotor commands (and problem 1 the joint torque),
 * params the constants followed by the vehicle's parameters (one run), and
 *   RL_FN_TENSION(s, command, params) -> (T[3], rotor_thrust[4])
 * (consecutive outputs), since T needs the rotors' actual thrusts.
 *
 * Included by rodlift_core.h (one translation unit); everything is static.
 */


static int rl_model_setup(RLInstance *c) {
    RLWork need = {6, 3, 0, 0};
    casadi_int a = 0, r = 0, iw = 0, w = 0;
    RL_FN_ZDOT_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_XOFZ_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_TENSION_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_FWD_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_ADJ_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    /* z, zt, k1..k4 */
    return rl_work_alloc(c, &need, 6 * RL_N_STATES);
}

static int rl_plant_zdot(RLInstance *c, const double *z, double *zdot) {
    c->arg[0] = z;
    c->arg[1] = c->d.r + RL_VR_U;
    c->arg[2] = c->d.r + RL_VR_PARAMS;
    c->res[0] = zdot;
    return RL_FN_ZDOT((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0);
}

static double rl_quat_norm(const double *q) {
    return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
}

static int rl_plant_quaternions_ok(RLInstance *c, const double *z) {
    double nr = rl_quat_norm(z + RL_Z_QR), nR = rl_quat_norm(z + RL_Z_QUAV);
    if (nr > 1e-9 && nR > 1e-9 && rl_finite(nr) && rl_finite(nR)) return 1;
    rl_error(c, "the state's quaternions must be non-zero: |q_r| = %g, |q_R| = %g", nr, nR);
    return 0;
}

static int rl_model_compute(RLInstance *c) {
    double *r = c->d.r;
    const double *z = r + RL_VR_STATES;
    int i;
    if (!rl_plant_quaternions_ok(c, z)) return 1;
    c->arg[0] = z;
    c->arg[1] = r + RL_VR_PARAMS;
    c->res[0] = r + RL_VR_XOUT;
    if (RL_FN_XOFZ((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "the state x could not be evaluated");
        return 1;
    }
#if RL_VEHICLE
    c->arg[0] = z; /* T of the rotors' thrusts: from the motor states */
#else
    c->arg[0] = r + RL_VR_XOUT;
#endif
    c->arg[1] = r + RL_VR_U;
    c->arg[2] = r + RL_VR_PARAMS;
    c->res[0] = r + RL_VR_TENSION;
    if (RL_FN_TENSION((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "the internal force T could not be evaluated");
        return 1;
    }
    if (rl_plant_zdot(c, z, r + RL_VR_DERIVATIVES) != 0) {
        rl_error(c, "the derivatives could not be evaluated");
        return 1;
    }
    for (i = 0; i < RL_N_OUTPUTS; ++i) {
        if (!rl_finite(r[RL_VR_OUTPUTS + i])) {
            rl_error(c, "the output %s is not finite (%g) at t = %g", RL_REALS[RL_VR_OUTPUTS + i].name,
                     r[RL_VR_OUTPUTS + i], c->d.time);
            return 1;
        }
    }
    for (i = 0; i < RL_N_STATES; ++i) {
        if (!rl_finite(r[RL_VR_DERIVATIVES + i])) {
            rl_error(c, "the derivative %s is not finite (%g) at t = %g",
                     RL_REALS[RL_VR_DERIVATIVES + i].name, r[RL_VR_DERIVATIVES + i], c->d.time);
            return 1;
        }
    }
    return 0;
}

static int rl_model_check(RLInstance *c) {
    return rl_plant_quaternions_ok(c, c->d.r + RL_VR_STATES) ? 0 : 1;
}

static void rl_plant_normalise(double *q) {
    double n = rl_quat_norm(q);
    int k;
    for (k = 0; k < 4; ++k) q[k] /= n;
}

/* z' with u held over the step (the rate of rl_rk4_substep) */
static int rl_plant_rate(RLInstance *c, double t, const double *z, double *zdot) {
    (void)t;
    return rl_plant_zdot(c, z, zdot);
}

static int rl_model_step(RLInstance *c, double t, double h) {
    double *z = c->scratch, *work = z + RL_N_STATES, dt;
    long n = rl_substeps(c, h, c->d.r[RL_VR_MAX_STEP]), s;
    int i;
    if (n == 0) return 1;
    dt = h / (double)n;
    memcpy(z, c->d.r + RL_VR_STATES, RL_N_STATES * sizeof(double));
    if (!rl_plant_quaternions_ok(c, z)) return 1;
    for (s = 0; s < n; ++s) {
        if (rl_rk4_substep(c, rl_plant_rate, t + (double)s * dt, dt, z, RL_N_STATES, work) != 0)
            goto fail;
        for (i = 0; i < RL_N_STATES; ++i) {
            if (!rl_finite(z[i])) {
                rl_error(c, "doStep: the state %s became non-finite in the step from t = %g "
                            "(substep %ld of %ld); the input u is probably too large",
                         RL_REALS[RL_VR_STATES + i].name, t, s + 1, n);
                return 1;
            }
        }
        if (!rl_plant_quaternions_ok(c, z)) return 1;
        rl_plant_normalise(z + RL_Z_QR);
        rl_plant_normalise(z + RL_Z_QUAV);
    }
    memcpy(c->d.r + RL_VR_STATES, z, RL_N_STATES * sizeof(double));
    return 0;
fail:
    rl_error(c, "doStep: the derivatives could not be evaluated in the step from t = %g", t);
    return 1;
}

/* sens[x, T, z'] = d (x, T, z') / d (z, u, params) . seed; 0 on success */
static int rl_model_forward(RLInstance *c, const double *seed, double *sens) {
    double *r = c->d.r;
    c->arg[0] = r + RL_VR_STATES;
    c->arg[1] = r + RL_VR_U;
    c->arg[2] = r + RL_VR_PARAMS;
    c->arg[3] = seed + RL_VR_STATES;
    c->arg[4] = seed + RL_VR_U;
    c->arg[5] = seed + RL_VR_PARAMS;
    c->res[0] = sens + RL_VR_XOUT;
    c->res[1] = sens + RL_VR_TENSION;
    c->res[2] = sens + RL_VR_DERIVATIVES;
    return RL_FN_FWD((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0;
}

/* sens[z, u, params] = (d (x, T, z') / d (z, u, params))^T . adj; 0 on success */
static int rl_model_reverse(RLInstance *c, const double *adj, double *sens) {
    double *r = c->d.r;
    c->arg[0] = r + RL_VR_STATES;
    c->arg[1] = r + RL_VR_U;
    c->arg[2] = r + RL_VR_PARAMS;
    c->arg[3] = adj + RL_VR_XOUT;
    c->arg[4] = adj + RL_VR_TENSION;
    c->arg[5] = adj + RL_VR_DERIVATIVES;
    c->res[0] = sens + RL_VR_STATES;
    c->res[1] = sens + RL_VR_U;
    c->res[2] = sens + RL_VR_PARAMS;
    return RL_FN_ADJ((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0;
}
