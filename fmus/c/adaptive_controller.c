/*
 * AdaptiveComputedTorqueC: the adaptive computed-torque controller of Fotouhi et al. 1999 as a
 * hand-written FMI 2.0 co-simulation FMU.
 *
 * C twin of the pythonfmu slave fmus/adaptive_controller_fmu.py (model AdaptiveComputedTorque):
 * same variable names, value references (Booleans estimate[k] interleaved as pythonfmu numbers
 * them), causalities, units, start values and behaviour: control law (5)-(6), filtered error
 * (14) with psi of eq. (29) unless given, update law (31) with M^-1 and the measured
 * acceleration, resets (32)-(33), constant Gamma or Gamma(t) of eq. (34) with saturation,
 * error norms e_x and e_Phi of eq. (17). Estimated-parameter slots k = 1..10 are
 * m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2; over a communication step the estimates advance
 * by explicit Euler with the inputs held.
 *
 * Every expression follows armcosim.models.adaptive / gains / tlrm (lumped_parameters,
 * mass_and_bias, computed_torque, gamma_at, parameter_rate, regressor_rows, reset,
 * estimation_norm, tracking_norm, default_psi) in Python's evaluation order, built with
 * -ffp-contract=off and without -ffast-math; cos, sin, exp and pow come from the same libm
 * Python's math module calls, so the results are bit-identical to the Python block.
 * (estimation_norm sums left to right from 0, as Python's sum() does up to 3.11; Python 3.12
 * sums floats with compensation, which may differ in the last bits of e_Phi.)
 *
 * As in the Python block: p_hat reads the working estimates, which are set from p_hat0 when
 * initialisation ends (before that they hold the default initial estimates), and the measured
 * acceleration ddphi enters only the update law.
 */
#include "model_guid.h"

#define MODEL_NAME "AdaptiveComputedTorqueC"
#define STATE_MAGIC 0x43544341u   /* "ACTC" */
#define STATE_VERSION 1u
#define MODEL_HAS_BOOLEANS
#define NP 10

enum {
    VR_KP1 = 0, VR_KP2, VR_KV1, VR_KV2, VR_PSI1, VR_PSI2,
    VR_L1, VR_L2, VR_LC1, VR_LC2, VR_G, VR_ALPHA, VR_DELTA,
    VR_SLOT0 = 13,             /* slot k (0-based): 13 + 8k + field */
    VR_INP0 = 13 + 8 * NP,     /* 93: phi1 phi2 dphi1 dphi2 ddphi1 ddphi2 phid1 phid2 dphid1 dphid2 ddphid1 ddphid2 */
    VR_TAU1 = VR_INP0 + 12,    /* 105 */
    VR_TAU2,
    VR_P_HAT0,                 /* 107..116 */
    VR_GAMMA0 = VR_P_HAT0 + NP,/* 117..126 */
    VR_E1 = VR_GAMMA0 + NP,    /* 127 */
    VR_E2, VR_DE1, VR_DE2, VR_EF1, VR_EF2, VR_EX, VR_EPHI, VR_RESETS,
    N_VR
};
/* fields of a slot */
enum { F_ESTIMATE = 0, F_P_HAT0, F_P_LOW, F_P_HIGH, F_GAMMA0, F_R1, F_GAMMA_MAX, F_P_TRUE, N_FIELDS };

typedef struct {
    double sc[13];             /* kp1 kp2 kv1 kv2 psi1 psi2 l1 l2 lc1 lc2 g alpha delta */
    int estimate[NP];
    double slot[NP][N_FIELDS]; /* field F_ESTIMATE unused */
    double inp[12];
    double theta[NP];
    double time;
    int resets;
    int mode;
} ModelData;

/* derived values, recomputed after any change (not part of the FMU state) */
typedef struct {
    int have_out;
    double out[12];            /* tau1 tau2 e1 e2 de1 de2 ef1 ef2 e_x m11 m12 m22 */
} ModelCache;

#include "fmi2_common.h"

static const double DEFAULT_P_HAT0[NP] = {3.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};

/* ------------------------------------------------------------------ equations */
static double sign_of(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

/* gains.default_psi unless psi is given */
static double psi_of(const ModelData *d, int j)
{
    double given = d->sc[VR_PSI1 + j], kp = d->sc[VR_KP1 + j], kv = d->sc[VR_KV1 + j];
    return given > 0.0 ? given : kv / (1.0 + kp);
}

/* adaptive.gamma_at */
static double gamma_at(const ModelData *d, double t, int i)
{
    double alpha = d->sc[VR_ALPHA], g0 = d->slot[i][F_GAMMA0], r1 = d->slot[i][F_R1];
    double gmax = d->slot[i][F_GAMMA_MAX];
    double g = alpha != 0.0 ? g0 + (1.0 - exp((-alpha) * t)) * r1 : g0;
    return g < gmax ? g : gmax;
}

/* AdaptiveComputedTorque._evaluate: adaptive.computed_torque, filtered error, tracking_norm */
static void evaluate(const ModelData *d, double *out)
{
    const double *u = d->inp, *th = d->theta;
    double l1 = d->sc[VR_L1], l2 = d->sc[VR_L2], lc1 = d->sc[VR_LC1], lc2 = d->sc[VR_LC2];
    double g = d->sc[VR_G];
    double e1 = u[6] - u[0], e2 = u[7] - u[1], de1 = u[8] - u[2], de2 = u[9] - u[3];
    double psi1 = psi_of(d, 0), psi2 = psi_of(d, 1);
    double p[11], m_out, c2, s2, c1, c12, a22, a12, a11, a13, a24, a14, q1, q2, a1, a2;
    double e[2], de[2], psi[2], total;
    int j;
    /* adaptive.lumped_parameters */
    m_out = (th[3] + th[0]) + th[1];
    p[0] = (th[2] * lc1) * lc1; p[1] = th[4]; p[2] = (th[3] * lc2) * lc2; p[3] = th[5];
    p[4] = (m_out * l1) * l1; p[5] = (th[1] * l2) * l2; p[6] = th[2] * lc1; p[7] = m_out * l1;
    p[8] = th[3] * lc2; p[9] = th[1] * l2; p[10] = (th[3] * lc2 + th[1] * l2) * l1;
    /* tlrm.mass_and_bias with friction (theta[6..9]) */
    c2 = cos(u[1]); s2 = sin(u[1]); c1 = cos(u[0]); c12 = cos(u[0] + u[1]);
    a22 = (p[2] + p[3]) + p[5];
    a12 = a22 + p[10] * c2;
    a11 = (((p[0] + p[1]) + p[4]) + a22) + (2.0 * p[10]) * c2;
    a13 = p[10] * s2;
    a24 = (p[8] + p[9]) * c12;
    a14 = (p[6] + p[7]) * c1 + a24;
    q1 = ((((-a13) * (2.0 * u[2] + u[3])) * u[3] + a14 * g) + th[6] * u[2]) + th[8] * sign_of(u[2]);
    q2 = (((a13 * u[2]) * u[2] + a24 * g) + th[7] * u[3]) + th[9] * sign_of(u[3]);
    a1 = (u[10] + d->sc[VR_KV1] * de1) + d->sc[VR_KP1] * e1;
    a2 = (u[11] + d->sc[VR_KV2] * de2) + d->sc[VR_KP2] * e2;
    out[0] = (a11 * a1 + a12 * a2) + q1;
    out[1] = (a12 * a1 + a22 * a2) + q2;
    out[2] = e1; out[3] = e2; out[4] = de1; out[5] = de2;
    out[6] = de1 + psi1 * e1;
    out[7] = de2 + psi2 * e2;
    /* gains.tracking_norm */
    e[0] = e1; e[1] = e2; de[0] = de1; de[1] = de2; psi[0] = psi1; psi[1] = psi2;
    total = 0.0;
    for (j = 0; j < 2; j++) {
        double kp = d->sc[VR_KP1 + j], kv = d->sc[VR_KV1 + j];
        total += ((((kp + psi[j] * kv) * e[j]) * e[j] + ((2.0 * psi[j]) * e[j]) * de[j]) + de[j] * de[j]);
    }
    out[8] = total;
    out[9] = a11; out[10] = a12; out[11] = a22;
}

static const double *outputs(Inst *a)
{
    if (!a->cache.have_out) {
        evaluate(&a->d, a->cache.out);
        a->cache.have_out = 1;
    }
    return a->cache.out;
}

/* Python's x ** 2 calls libm pow(x, 2.0), which is not always x * x (glibc's pow is within
   0.52 ulp, not correctly rounded); compilers fold pow(x, 2.0) into x * x, so it is called
   through a volatile pointer to get libm's result */
static double (*volatile libm_pow)(double, double) = pow;

/* adaptive.estimation_norm over the estimated slots, Gamma at the current time */
static double e_phi(const ModelData *d)
{
    double total = 0.0;
    int i;
    for (i = 0; i < NP; i++) {
        if (!d->estimate[i]) continue;
        total = total + libm_pow(d->slot[i][F_P_TRUE] - d->theta[i], 2.0) / gamma_at(d, d->time, i);
    }
    return total;
}

/* tlrm.regressor_rows at the measured acceleration */
static void regressor_rows(const ModelData *d, double *r1, double *r2)
{
    const double *u = d->inp;
    double l1 = d->sc[VR_L1], l2 = d->sc[VR_L2], lc1 = d->sc[VR_LC1], lc2 = d->sc[VR_LC2];
    double g = d->sc[VR_G];
    double phi1 = u[0], phi2 = u[1], dphi1 = u[2], dphi2 = u[3], dd1 = u[4], dd2 = u[5];
    double c2 = cos(phi2), s2 = sin(phi2), gc1 = g * cos(phi1), gc12 = g * cos(phi1 + phi2);
    double s = dd1 + dd2;
    double cor1 = (2.0 * dd1 + dd2) * c2 - (s2 * (2.0 * dphi1 + dphi2)) * dphi2;
    double cor2 = c2 * dd1 + (s2 * dphi1) * dphi1;
    r1[0] = ((l1 * l1) * dd1) + l1 * gc1;
    r1[1] = (((((l1 * l1) * dd1 + (l2 * l2) * s) + l1 * gc1) + l2 * gc12) + (l1 * l2) * cor1);
    r1[2] = (lc1 * lc1) * dd1 + lc1 * gc1;
    r1[3] = (((((lc2 * lc2) * s + (l1 * l1) * dd1) + l1 * gc1) + lc2 * gc12) + (lc2 * l1) * cor1);
    r1[4] = dd1; r1[5] = s; r1[6] = dphi1; r1[7] = 0.0; r1[8] = sign_of(dphi1); r1[9] = 0.0;
    r2[0] = 0.0;
    r2[1] = ((l2 * l2) * s + l2 * gc12) + (l1 * l2) * cor2;
    r2[2] = 0.0;
    r2[3] = ((lc2 * lc2) * s + lc2 * gc12) + (lc2 * l1) * cor2;
    r2[4] = 0.0; r2[5] = s; r2[6] = 0.0; r2[7] = dphi2; r2[8] = 0.0; r2[9] = sign_of(dphi2);
}

/* ------------------------------------------------------------------ model hooks */
static void model_defaults(ModelData *d)
{
    static const double sc[13] = {225.0, 225.0, 30.0, 30.0, 0.0, 0.0, 1.0, 1.0, 0.5, 0.5, 9.81, 0.0, 0.1};
    static const double p_true[NP] = {4.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i;
    memset(d, 0, sizeof *d);
    memcpy(d->sc, sc, sizeof sc);
    for (i = 0; i < NP; i++) {
        d->estimate[i] = i < 2;
        d->slot[i][F_P_HAT0] = DEFAULT_P_HAT0[i];
        d->slot[i][F_P_LOW] = i == 0 ? 2.0 : (i == 1 ? 1.0 : 0.0);
        d->slot[i][F_P_HIGH] = i == 0 ? 6.0 : (i == 1 ? 3.0 : 1e3);
        d->slot[i][F_GAMMA0] = i == 0 ? 400.0 : (i == 1 ? 180.0 : 100.0);
        d->slot[i][F_R1] = 0.0;
        d->slot[i][F_GAMMA_MAX] = 1e9;
        d->slot[i][F_P_TRUE] = p_true[i];
        d->theta[i] = DEFAULT_P_HAT0[i];
    }
}

static void model_changed(Inst *a) { a->cache.have_out = 0; }

static fmi2Status model_exit_init(Inst *a)
{
    ModelData *d = &a->d;
    char msg[1024];
    size_t len = 0;
    int i, j;
    msg[0] = '\0';
#define PROBLEM(...) do { \
        if (len && len + 2 < sizeof msg) len += (size_t)snprintf(msg + len, sizeof msg - len, "; "); \
        if (len < sizeof msg) len += (size_t)snprintf(msg + len, sizeof msg - len, __VA_ARGS__); \
    } while (0)
    for (i = 0; i < NP; i++) {
        if (d->estimate[i] && !(d->slot[i][F_P_LOW] <= d->slot[i][F_P_HIGH]))
            PROBLEM("p_low[%d] = %.17g > p_high[%d] = %.17g", i + 1, d->slot[i][F_P_LOW], i + 1,
                    d->slot[i][F_P_HIGH]);
        if (d->estimate[i] && !(d->slot[i][F_GAMMA0] > 0.0))
            PROBLEM("gamma0[%d] must be > 0 for an estimated parameter, got %.17g", i + 1,
                    d->slot[i][F_GAMMA0]);
    }
    for (j = 0; j < 2; j++) {
        if (!(d->sc[VR_KP1 + j] > 0.0 && d->sc[VR_KV1 + j] > 0.0))
            PROBLEM("kp[%d], kv[%d] must be > 0, got %.17g, %.17g", j + 1, j + 1, d->sc[VR_KP1 + j],
                    d->sc[VR_KV1 + j]);
    }
#undef PROBLEM
    if (len) return fail(a, fmi2Error, MODEL_NAME ": %s", msg);
    for (i = 0; i < NP; i++) d->theta[i] = d->slot[i][F_P_HAT0];
    d->resets = 0;
    return fmi2OK;
}

static fmi2Status model_do_step(Inst *a, double t, double h)
{
    ModelData *d = &a->d;
    const double *out = outputs(a);
    double ef1 = out[6], ef2 = out[7], m11 = out[9], m12 = out[10], m22 = out[11];
    double det, u1, u2, r1[NP], r2[NP], theta[NP], value;
    int i, resets = d->resets;
    /* adaptive.parameter_rate */
    det = m11 * m22 - m12 * m12;
    if (!(det > 0.0))
        return fail(a, fmi2Error, MODEL_NAME ": at t = %.9g s: estimated inertia matrix M^ is not "
                    "positive definite (det = %.3g)", t, det);
    u1 = (m22 * ef1 - m12 * ef2) / det;
    u2 = (m11 * ef2 - m12 * ef1) / det;
    regressor_rows(d, r1, r2);
    memcpy(theta, d->theta, sizeof theta);
    for (i = 0; i < NP; i++) {
        double low, high, delta = d->sc[VR_DELTA];
        if (!d->estimate[i]) continue;
        value = theta[i] + h * (gamma_at(d, t, i) * (r1[i] * u1 + r2[i] * u2));
        /* adaptive.reset, eqs. (32)-(33) */
        low = d->slot[i][F_P_LOW]; high = d->slot[i][F_P_HIGH];
        if (value <= low - delta) { value = low; resets++; }
        else if (value >= high + delta) { value = high; resets++; }
        theta[i] = value;
    }
    for (i = 0; i < NP; i++) {
        if (!isfinite(theta[i]))
            return fail(a, fmi2Error, MODEL_NAME ": non-finite estimates after the step from t = %.9g s "
                        "(p_hat[%d] = %g)", t, i + 1, theta[i]);
    }
    memcpy(d->theta, theta, sizeof theta);
    d->resets = resets;
    d->time = t + h;
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
static fmi2Status model_get_real(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    const ModelData *d = &a->d;
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r < VR_SLOT0) {
            v[i] = d->sc[r];
        } else if (r < VR_INP0) {
            unsigned k = (r - VR_SLOT0) / N_FIELDS, f = (r - VR_SLOT0) % N_FIELDS;
            if (f == F_ESTIMATE) return bad_vr(a, "fmi2GetReal", r, "a Real");
            v[i] = d->slot[k][f];
        } else if (r < VR_TAU1) {
            v[i] = d->inp[r - VR_INP0];
        } else if (r <= VR_TAU2) {
            v[i] = outputs(a)[r - VR_TAU1];
        } else if (r < VR_GAMMA0) {
            v[i] = d->theta[r - VR_P_HAT0];
        } else if (r < VR_E1) {
            v[i] = gamma_at(d, d->time, (int)(r - VR_GAMMA0));
        } else if (r < VR_EPHI) {
            v[i] = outputs(a)[2 + (r - VR_E1)];
        } else if (r == VR_EPHI) {
            v[i] = e_phi(d);
        } else if (r == VR_RESETS) {
            v[i] = (double)d->resets;
        } else {
            return bad_vr(a, "fmi2GetReal", r, "a Real");
        }
    }
    return fmi2OK;
}

static fmi2Status model_set_real(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    ModelData *d = &a->d;
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= VR_INP0 && r < VR_TAU1) {
            d->inp[r - VR_INP0] = v[i];
            /* the measured acceleration enters only the update law, not the outputs */
            if (r != VR_INP0 + 4 && r != VR_INP0 + 5) model_changed(a);
            continue;
        }
        if (r >= VR_INP0) return bad_vr(a, "fmi2SetReal", r, "a Real parameter or input");
        if (r >= VR_SLOT0) {
            unsigned k = (r - VR_SLOT0) / N_FIELDS, f = (r - VR_SLOT0) % N_FIELDS;
            if (f == F_ESTIMATE) return bad_vr(a, "fmi2SetReal", r, "a Real parameter or input");
            if (f != F_P_TRUE && !in_init(a))
                return fail(a, fmi2Error, MODEL_NAME ": fmi2SetReal: value reference %u is a fixed "
                            "parameter and cannot be set after initialisation", (unsigned)r);
            d->slot[k][f] = v[i];
            model_changed(a);
            continue;
        }
        if (!in_init(a))
            return fail(a, fmi2Error, MODEL_NAME ": fmi2SetReal: value reference %u is a fixed "
                        "parameter and cannot be set after initialisation", (unsigned)r);
        d->sc[r] = v[i];
        model_changed(a);
    }
    return fmi2OK;
}

static int is_estimate_vr(fmi2ValueReference r)
{
    return r >= VR_SLOT0 && r < VR_INP0 && (r - VR_SLOT0) % N_FIELDS == F_ESTIMATE;
}

static fmi2Status model_get_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (!is_estimate_vr(vr[i])) return bad_vr(a, "fmi2GetBoolean", vr[i], "a Boolean");
        v[i] = a->d.estimate[(vr[i] - VR_SLOT0) / N_FIELDS] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

static fmi2Status model_set_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (!is_estimate_vr(vr[i])) return bad_vr(a, "fmi2SetBoolean", vr[i], "a Boolean parameter");
        if (!in_init(a))
            return fail(a, fmi2Error, MODEL_NAME ": estimate[%u] is fixed and cannot be set after "
                        "initialisation", (unsigned)((vr[i] - VR_SLOT0) / N_FIELDS + 1));
        a->d.estimate[(vr[i] - VR_SLOT0) / N_FIELDS] = v[i] ? 1 : 0;
        model_changed(a);
    }
    return fmi2OK;
}
