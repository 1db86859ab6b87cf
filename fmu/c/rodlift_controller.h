/* rodlift controller FMU: the whole controller, measured state in, plant input out,
 *   u = ubar_x(v_cl(t, f([x]))), paper (20), (37), (66),
 * evaluated by two CasADi-generated functions of rodlift_drake.model.functions:
 *   RL_FN_REF(t, reference[9]) -> jet        (reference_jet_function: the paper's family)
 *   RL_FN_FB(x[36], jet, gains[17], params[9]) -> (u, V, W, position_error[3], rTn)
 *                                            (feedback_function with jet_input=True)
 * and their generated forward (Jacobian-vector) and reverse (transposed) products
 *   RL_FN_REF_FWD(t, reference, d reference) -> d jet
 *   RL_FN_REF_ADJ(t, reference, jet adjoint) -> reference adjoint
 *   RL_FN_FB_FWD(x, jet, gains, params, dx, d jet, d gains, d params) -> d outputs
 *   RL_FN_FB_ADJ(x, jet, gains, params, output adjoints) -> adjoints of x, jet, gains, params
 * With use_external_reference = true the jet comes from the jet.* inputs instead.
 * Stateless: doStep only advances time; outputs are recomputed when an input, a
 * parameter or the time changed (direct feedthrough).
 *
 * Included by rodlift_core.h (one translation unit); everything is static.
 */

static int rl_model_setup(RLInstance *c) {
    RLWork need = {9, 5, 0, 0};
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
    /* the jet and a jet derivative/adjoint */
    return rl_work_alloc(c, &need, 2 * RL_N_JET);
}

static void rl_controller_fail_outputs(RLInstance *c) {
    int i;
    for (i = RL_VR_OUTPUTS; i < RL_VR_OUTPUTS + RL_N_OUTPUTS; ++i) c->d.r[i] = NAN;
}

/* 0 on success; logs and returns 1 on failure */
static int rl_model_compute(RLInstance *c) {
    double *r = c->d.r;
    double *jet_buf = c->scratch;
    double rtn_local = 0.0;
    const double *jet;
    double t = c->d.time;
    int i;
    if (c->d.b[RL_VB_USE_EXTERNAL_REFERENCE]) {
        jet = r + RL_VR_JET;
    } else {
        c->arg[0] = &t;
        c->arg[1] = r + RL_VR_REFERENCE;
        c->res[0] = jet_buf;
        if (RL_FN_REF((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
            rl_error(c, "the reference jet could not be evaluated at t = %g", t);
            rl_controller_fail_outputs(c);
            return 1;
        }
        jet = jet_buf;
    }
    c->arg[0] = r + RL_VR_X;
    c->arg[1] = jet;
    c->arg[2] = r + RL_VR_GAINS;
    c->arg[3] = r + RL_VR_PARAMS;
    c->res[0] = r + RL_VR_U;
    c->res[1] = r + RL_VR_LYAPUNOV;
    c->res[2] = r + RL_VR_LYAPUNOV_RATE;
    c->res[3] = r + RL_VR_POSITION_ERROR;
#if RL_VR_RTN >= 0
    c->res[4] = r + RL_VR_RTN;
#else
    c->res[4] = &rtn_local;
#endif
    if (RL_FN_FB((const casadi_real **)c->arg, c->res, (casadi_int *)c->iw, c->w, 0) != 0) {
        rl_error(c, "the controller could not be evaluated at t = %g", t);
        rl_controller_fail_outputs(c);
        return 1;
    }
    (void)rtn_local;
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
    return 0;
}

static int rl_model_check(RLInstance *c) {
    (void)c;
    return 0; /* every parameter was checked when it was set */
}

static int rl_model_step(RLInstance *c, double t, double h) {
    (void)c;
    (void)t;
    (void)h;
    return 0; /* stateless */
}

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
    c->arg[0] = r + RL_VR_X;
    c->arg[1] = jet;
    c->arg[2] = r + RL_VR_GAINS;
    c->arg[3] = r + RL_VR_PARAMS;
    c->arg[4] = seed + RL_VR_X;
    c->arg[5] = djet;
    c->arg[6] = seed + RL_VR_GAINS;
    c->arg[7] = seed + RL_VR_PARAMS;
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
    int external = c->d.b[RL_VB_USE_EXTERNAL_REFERENCE];
    if (jet == NULL) return 1;
    c->arg[0] = r + RL_VR_X;
    c->arg[1] = jet;
    c->arg[2] = r + RL_VR_GAINS;
    c->arg[3] = r + RL_VR_PARAMS;
    c->arg[4] = adj + RL_VR_U;
    c->arg[5] = adj + RL_VR_LYAPUNOV;
    c->arg[6] = adj + RL_VR_LYAPUNOV_RATE;
    c->arg[7] = adj + RL_VR_POSITION_ERROR;
#if RL_VR_RTN >= 0
    c->arg[8] = adj + RL_VR_RTN;
#else
    c->arg[8] = &artn_zero; /* rTn is no output of problem 1 */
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
