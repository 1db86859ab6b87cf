/* rodlift controller FMU: the whole controller, measured state in, plant input out,
 *   u = ubar_x(v_cl(t, f([x]))), paper (20), (37), (66),
 * evaluated by two CasADi-generated functions of rodlift_drake.model.functions:
 *   RL_FN_REF(t, reference) -> jet           (the paper's family, or a curve's pieces)
 *   RL_FN_FB(x[36], jet, gains[17], params[9]) -> (u, V, W, position_error[3], rTn)
 *                                            (feedback_function with jet_input=True)
 * and their generated forward (Jacobian-vector) and reverse (transposed) products
 *   RL_FN_REF_FWD(t, reference, d reference) -> d jet
 *   RL_FN_REF_ADJ(t, reference, jet adjoint) -> reference adjoint
 *   RL_FN_FB_FWD(x, jet, gains, params, dx, d jet, d gains, d params) -> d outputs
 *   RL_FN_FB_ADJ(x, jet, gains, params, output adjoints) -> adjoints of x, jet, gains, params
 * With use_external_reference = true the jet comes from the jet.* inputs instead.
 * Without the robust controller it is stateless: doStep only advances time; outputs
 * are recomputed when an input, a parameter or the time changed (direct feedthrough).
 *
 * With the robust controller (RL_N_STATES > 0) the feedback is
 * robust_feedback_function with the state xi and the robust gains as two more
 * inputs and xi' (and, with the estimate, estimated_m and in problem 2 estimated_k,
 * consecutive value references) as more outputs:
 *   RL_FN_FB(x, jet, gains, params, xi, robust_gains) -> (u, V, W, position_error, rTn,
 *                                                       xi'[, estimated_m[, estimated_k]])
 * Model Exchange: xi are continuous states, xi' their derivatives. Co-Simulation:
 * doStep integrates xi by classical Runge-Kutta 4 with x held over the step and the
 * reference at each stage's time, in n = max(1, ceil(h / max_step - 1e-6)) substeps.
 * A sampled controller (RL_SAMPLED, a scenario's control section) is the flight
 * computer instead: doStep from t over h takes one step of the generated
 *   RL_FN_XI(x, jet, gains, params, xi, robust_gains, h) -> xi_next
 * (rodlift_drake.model.sampling.xi_update_function, linearly implicit Euler) with the
 * x given at t and the reference at t; Model Exchange stays the continuous controller.
 *
 * With the vehicle (RL_VEHICLE, rodlift_fmu.vehicle) the feedback ends in the
 * allocation: its inputs gain the vehicle's parameters and, with the lag
 * compensation (RL_VR_ROTOR_THRUST >= 0), the rotors' measured thrusts (and the jet is
 * one order higher), its outputs one more block at RL_VR_ROTOR_COMMAND:
 * rotor_command (4), joint_torque (3, problem 1), rotor_saturated.
 *
 * Included by rodlift_core.h (one translation unit); everything is static.
 */

#if RL_VEHICLE
#define RL_N_VEH RL_N_VEHICLE_OUT
#else
#define RL_N_VEH 0
#endif
#if RL_N_STATES > 0
#define RL_ROBUST 1
/* u, V, W, position_error, rTn, estimates (2), the vehicle's outputs */
#define RL_N_FB_OUT (RL_N_U + 8 + RL_N_VEH)
#else
#define RL_ROBUST 0
#define RL_N_FB_OUT 0
#endif

/* The feedback's inputs from v (the values, or the seeds of a forward product) into
 * arg: x, jet, gains, params[, xi, robust_gains][, vehicle[, rotor_thrust]]; returns
 * their number. */
static int rl_fb_inputs(const double **arg, const double *v, const double *jet,
                        const double *xi) {
    int n = 0;
    arg[n++] = v + RL_VR_X;
    arg[n++] = jet;
    arg[n++] = v + RL_VR_GAINS;
    arg[n++] = v + RL_VR_PARAMS;
#if RL_ROBUST
    arg[n++] = xi;
    arg[n++] = v + RL_VR_ROBUST_GAINS;
#else
    (void)xi;
#endif
#if RL_VEHICLE
    arg[n++] = v + RL_VR_VEHICLE;
#if RL_VR_ROTOR_THRUST >= 0
    arg[n++] = v + RL_VR_ROTOR_THRUST;
#endif
#endif
    return n;
}

static int rl_model_setup(RLInstance *c) {
    RLWork need = {14, 8, 0, 0};
    casadi_int a = 0, r = 0, iw = 0, w = 0;
    RL_FN_REF_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_FB_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_REF_FWD_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_REF_ADJ_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_FB_FWD_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
    RL_FN_FB_ADJ_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
#if RL_SAMPLED
    RL_FN_XI_WORK(&a, &r, &iw, &w);
    rl_work_need(&need, a, r, iw, w);
#endif
    /* the jet, a jet derivative/adjoint; robust: the outputs of a substep, xi, xt, k1..k4 */
    return rl_work_alloc(c, &need, 2 * RL_N_JET + RL_N_FB_OUT + 6 * RL_N_STATES);
}

static void rl_controller_fail_outputs(RLInstance *c) {
    int i;
    for (i = RL_VR_OUTPUTS; i < RL_VR_OUTPUTS + RL_N_OUTPUTS; ++i) c->d.r[i] = NAN;
}

/* The built-in reference's jet at t into buf, or the jet.* inputs; NULL (logged) if
 * the reference cannot be evaluated. */
static const double *rl_controller_jet_at(RLInstance *c, double t, double *buf) {
    if (c->d.b[RL_VB_USE_EXTERNAL_REFERENCE]) return c->d.r + RL_VR_JET;
    c->arg[0] = &t;
    c->arg[1] = c->d.r + RL_VR_REFERENCE;
    c->res[0] = buf;
    if (RL_FN_REF((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "the reference jet could not be evaluated at t = %g", t);
        return NULL;
    }
    return buf;
}

/* The feedback at time t with controller state xi (robust; ignored otherwise):
 * out = (u, V, W, position_error, rTn, the estimates) at the offsets of the variable
 * table when out is the value array, xidot the state's rate; 0 on success. */
static int rl_controller_call(RLInstance *c, double t, const double *xi, double *u, double *V,
                              double *W, double *pe, double *rtn, double *xidot, double *m_hat,
                              double *veh) {
    double *r = c->d.r;
    const double *jet = rl_controller_jet_at(c, t, c->scratch);
    if (jet == NULL) return 1;
    rl_fb_inputs(c->arg, r, jet, xi);
    c->res[0] = u;
    c->res[1] = V;
    c->res[2] = W;
    c->res[3] = pe;
    c->res[4] = rtn;
#if RL_ROBUST
    c->res[5] = xidot;
    c->res[6] = m_hat;
#else
    (void)xidot;
    (void)m_hat;
#endif
#if RL_VEHICLE
    c->res[RL_FB_VEHICLE_OUT] = veh;
#else
    (void)veh;
#endif
    if (RL_FN_FB((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "the controller could not be evaluated at t = %g", t);
        return 1;
    }
    return 0;
}

/* 0 on success; logs and returns 1 on failure */
static int rl_model_compute(RLInstance *c) {
    double *r = c->d.r;
    double rtn_local = 0.0, m_local = 0.0;
    double t = c->d.time;
    int i;
#if RL_VR_RTN >= 0
    double *rtn = r + RL_VR_RTN;
#else
    double *rtn = &rtn_local;
#endif
#if RL_VR_ESTIMATED_M >= 0
    double *m_hat = r + RL_VR_ESTIMATED_M;
#else
    double *m_hat = &m_local;
#endif
    (void)rtn_local;
    (void)m_local;
#if RL_VEHICLE
    double *veh = r + RL_VR_ROTOR_COMMAND;
#else
    double *veh = NULL;
#endif
    if (rl_controller_call(c, t, r + RL_VR_STATES, r + RL_VR_U, r + RL_VR_LYAPUNOV,
                           r + RL_VR_LYAPUNOV_RATE, r + RL_VR_POSITION_ERROR, rtn,
                           r + RL_VR_DERIVATIVES, m_hat, veh) != 0) {
        rl_controller_fail_outputs(c);
        return 1;
    }
#if RL_VR_RTN >= 0
    /* problem 2: the domain of U^cl (56) is r^T n > 0 */
    if (!(r[RL_VR_RTN] > r[RL_VR_MIN_ALIGNMENT])) {
        rl_error(c, "outside the controller's domain at t = %g: r^T n = (r e3)^T (R e3) = %g <= "
                    "min_alignment = %g (the rod axis is too far from the thrust axis; U^cl of "
                    "(56) is undefined at r^T n = 0)", t, r[RL_VR_RTN], r[RL_VR_MIN_ALIGNMENT]);
        rl_controller_fail_outputs(c);
        return 1;
    }
#endif
    for (i = RL_VR_OUTPUTS; i < RL_VR_OUTPUTS + RL_N_OUTPUTS; ++i) {
        if (!rl_finite(r[i])) {
            rl_error(c, "the controller output %s is not finite (%g) at t = %g", RL_REALS[i].name,
                     r[i], t);
            rl_controller_fail_outputs(c);
            return 1;
        }
    }
    for (i = 0; i < RL_N_STATES; ++i) {
        if (!rl_finite(r[RL_VR_DERIVATIVES + i])) {
            rl_error(c, "the derivative %s is not finite (%g) at t = %g",
                     RL_REALS[RL_VR_DERIVATIVES + i].name, r[RL_VR_DERIVATIVES + i], t);
            rl_controller_fail_outputs(c);
            return 1;
        }
    }
    return 0;
}

static int rl_model_check(RLInstance *c) {
    (void)c;
    return 0; /* every parameter was checked when it was set */
}

#if RL_ROBUST && RL_SAMPLED
/* The flight computer's step of xi from the communication point t over h: xi_next of
 * the generated xi_update_function at the x given at t, the reference at t and xi,
 * h the step itself (the controller period at the default step). 0 on success. */
static int rl_model_step(RLInstance *c, double t, double h) {
    double *xi = c->scratch + 2 * RL_N_JET + RL_N_FB_OUT;
    const double *jet = rl_controller_jet_at(c, t, c->scratch);
    int i;
    if (jet == NULL) return 1; /* logged */
    /* (x, jet, gains, params, xi, robust_gains) as the feedback's, then h */
    rl_fb_inputs(c->arg, c->d.r, jet, c->d.r + RL_VR_STATES);
    c->arg[6] = &h;
    c->res[0] = xi;
    if (RL_FN_XI((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "doStep: the controller state's step could not be evaluated at t = %g", t);
        return 1;
    }
    for (i = 0; i < RL_N_STATES; ++i) {
        if (!rl_finite(xi[i])) {
            rl_error(c, "doStep: the controller state %s became non-finite (%g) in the flight "
                        "computer's step from t = %g over h = %g",
                     RL_REALS[RL_VR_STATES + i].name, xi[i], t, h);
            return 1;
        }
    }
    memcpy(c->d.r + RL_VR_STATES, xi, RL_N_STATES * sizeof(double));
    return 0;
}
#elif RL_ROBUST
/* xi' at (t, xi) with x held; 0 on success */
static int rl_controller_rate(RLInstance *c, double t, const double *xi, double *xidot) {
    double *o = c->scratch + 2 * RL_N_JET; /* the substep's outputs, discarded */
    return rl_controller_call(c, t, xi, o, o + RL_N_U, o + RL_N_U + 1, o + RL_N_U + 2,
                              o + RL_N_U + 5, xidot, o + RL_N_U + 6, o + RL_N_U + 8);
}

static int rl_model_step(RLInstance *c, double t, double h) {
    double *xi = c->scratch + 2 * RL_N_JET + RL_N_FB_OUT, *work = xi + RL_N_STATES, dt;
    long n = rl_substeps(c, h, c->d.r[RL_VR_MAX_STEP]), s;
    int i;
    if (n == 0) return 1;
    dt = h / (double)n;
    memcpy(xi, c->d.r + RL_VR_STATES, RL_N_STATES * sizeof(double));
    for (s = 0; s < n; ++s) {
        if (rl_rk4_substep(c, rl_controller_rate, t + (double)s * dt, dt, xi, RL_N_STATES,
                           work) != 0)
            goto fail;
        for (i = 0; i < RL_N_STATES; ++i) {
            if (!rl_finite(xi[i])) {
                rl_error(c, "doStep: the controller state %s became non-finite in the step "
                            "from t = %g (substep %ld of %ld)",
                         RL_REALS[RL_VR_STATES + i].name, t, s + 1, n);
                return 1;
            }
        }
    }
    memcpy(c->d.r + RL_VR_STATES, xi, RL_N_STATES * sizeof(double));
    return 0;
fail:
    rl_error(c, "doStep: the controller state's rate could not be evaluated in the step from "
                "t = %g", t);
    return 1;
}
#else
static int rl_model_step(RLInstance *c, double t, double h) {
    (void)c;
    (void)t;
    (void)h;
    return 0; /* stateless */
}
#endif

/* The jet the controller used: the jet.* inputs, or the built-in reference at t
 * (into buf). NULL if the reference cannot be evaluated. */
static const double *rl_controller_jet(RLInstance *c, double *buf) {
    double t = c->d.time;
    if (c->d.b[RL_VB_USE_EXTERNAL_REFERENCE]) return c->d.r + RL_VR_JET;
    c->arg[0] = &t;
    c->arg[1] = c->d.r + RL_VR_REFERENCE;
    c->res[0] = buf;
    if (RL_FN_REF((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0)
        return NULL;
    return buf;
}

/* sens[outputs] = d outputs / d (x, jet, gains, params, reference) . seed; 0 on success */
static int rl_model_forward(RLInstance *c, const double *seed, double *sens) {
    double *r = c->d.r;
    double *djet_buf = c->scratch + RL_N_JET;
    double t = c->d.time, drtn_local = 0.0;
    const double *jet = rl_controller_jet(c, c->scratch), *djet;
    int n;
    if (jet == NULL) return 1;
    if (c->d.b[RL_VB_USE_EXTERNAL_REFERENCE]) {
        djet = seed + RL_VR_JET;
    } else {
        c->arg[0] = &t;
        c->arg[1] = r + RL_VR_REFERENCE;
        c->arg[2] = seed + RL_VR_REFERENCE;
        c->res[0] = djet_buf;
        if (RL_FN_REF_FWD((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0)
            return 1;
        djet = djet_buf;
    }
    n = rl_fb_inputs(c->arg, r, jet, r + RL_VR_STATES);
    rl_fb_inputs(c->arg + n, seed, djet, seed + RL_VR_STATES);
#if RL_ROBUST
    c->res[5] = sens + RL_VR_DERIVATIVES;
#if RL_VR_ESTIMATED_M >= 0
    c->res[6] = sens + RL_VR_ESTIMATED_M;
#endif
#endif
#if RL_VEHICLE
    c->res[RL_FB_VEHICLE_OUT] = sens + RL_VR_ROTOR_COMMAND;
#endif
    c->res[0] = sens + RL_VR_U;
    c->res[1] = sens + RL_VR_LYAPUNOV;
    c->res[2] = sens + RL_VR_LYAPUNOV_RATE;
    c->res[3] = sens + RL_VR_POSITION_ERROR;
#if RL_VR_RTN >= 0
    c->res[4] = sens + RL_VR_RTN;
#else
    c->res[4] = &drtn_local;
#endif
    (void)drtn_local;
    return RL_FN_FB_FWD((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0;
}

/* sens[knowns] = (d outputs / d knowns)^T . adj[outputs]; 0 on success */
static int rl_model_reverse(RLInstance *c, const double *adj, double *sens) {
    double *r = c->d.r;
    double *ajet_buf = c->scratch + RL_N_JET;
    double t = c->d.time, artn_zero = 0.0;
    const double *jet = rl_controller_jet(c, c->scratch);
    int external = c->d.b[RL_VB_USE_EXTERNAL_REFERENCE], adj0, k;
    if (jet == NULL) return 1;
    /* the output adjoints follow the inputs; the inputs' adjoints in the inputs' order */
    adj0 = rl_fb_inputs(c->arg, r, jet, r + RL_VR_STATES);
    k = 4;
#if RL_ROBUST
    c->arg[adj0 + 5] = adj + RL_VR_DERIVATIVES;
#if RL_VR_ESTIMATED_M >= 0
    c->arg[adj0 + 6] = adj + RL_VR_ESTIMATED_M;
#endif
    c->res[k++] = sens + RL_VR_STATES;
    c->res[k++] = sens + RL_VR_ROBUST_GAINS;
#endif
#if RL_VEHICLE
    c->arg[adj0 + RL_FB_VEHICLE_OUT] = adj + RL_VR_ROTOR_COMMAND;
    c->res[k++] = sens + RL_VR_VEHICLE;
#if RL_VR_ROTOR_THRUST >= 0
    c->res[k++] = sens + RL_VR_ROTOR_THRUST;
#endif
#endif
    (void)k;
    c->arg[adj0 + 0] = adj + RL_VR_U;
    c->arg[adj0 + 1] = adj + RL_VR_LYAPUNOV;
    c->arg[adj0 + 2] = adj + RL_VR_LYAPUNOV_RATE;
    c->arg[adj0 + 3] = adj + RL_VR_POSITION_ERROR;
#if RL_VR_RTN >= 0
    c->arg[adj0 + 4] = adj + RL_VR_RTN;
#else
    c->arg[adj0 + 4] = &artn_zero; /* rTn is no output of problem 1 */
#endif
    (void)artn_zero;
    c->res[0] = sens + RL_VR_X;
    c->res[1] = external ? sens + RL_VR_JET : ajet_buf;
    c->res[2] = sens + RL_VR_GAINS;
    c->res[3] = sens + RL_VR_PARAMS;
    if (RL_FN_FB_ADJ((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0)
        return 1;
    if (external) return 0;
    c->arg[0] = &t;
    c->arg[1] = r + RL_VR_REFERENCE;
    c->arg[2] = ajet_buf;
    c->res[0] = sens + RL_VR_REFERENCE;
    return RL_FN_REF_ADJ((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0;
}
