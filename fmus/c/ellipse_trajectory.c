/*
 * EllipseTrajectoryC: the desired elliptical tip path of Fotouhi et al. 1999 eq. (36) in joint
 * space, as a hand-written FMI 2.0 co-simulation FMU.
 *
 * C twin of the pythonfmu slave fmus/ellipse_trajectory_fmu.py (model EllipseTrajectory):
 * same variable names, value references, causalities, units, start values and behaviour,
 * with the floating-point operations of armcosim.models.kinematics (ellipse,
 * inverse_kinematics, jacobian, joint_trajectory, check_ellipse_reachable) in the order
 * Python evaluates them (left to right, unary minus binding tighter than '*'); built with
 * -ffp-contract=off and without -ffast-math, so on the same libm (cos, sin, acos, atan2,
 * sqrt) the outputs are bit-identical to the Python block.
 *
 * The one operation that is not the same function: the reachability check at
 * initialisation uses hypot() from libm where Python's math.hypot has its own algorithm;
 * both are within 1 ulp, and the result only decides whether a point lies more than
 * 1e-6 m inside the workspace boundary.
 *
 * Outputs depend on time only. Before initialisation ends they are the values at the start
 * time (FMI 2.0); an ellipse that leaves the workspace fails exitInitializationMode with
 * the time, the point and the reach.
 */
#include "model_guid.h"

#define MODEL_NAME "EllipseTrajectoryC"
#define STATE_MAGIC 0x43544c45u   /* "ELTC" */
#define STATE_VERSION 1u
#define MODEL_HAS_INTEGERS

enum {
    VR_Y0 = 0, VR_Z0, VR_A, VR_B, VR_THETA, VR_OMEGA, VR_L1, VR_L2,
    VR_ELBOW,                               /* Integer */
    VR_PHI_D1, VR_PHI_D2, VR_DPHI_D1, VR_DPHI_D2, VR_DDPHI_D1, VR_DDPHI_D2, VR_Y_D, VR_Z_D,
    N_VR
};

typedef struct {
    double p[8];          /* y0 z0 a b theta omega l1 l2 (value references 0..7) */
    int elbow;
    double time;
    double q[8];          /* phi1 phi2 dphi1 dphi2 ddphi1 ddphi2 y z */
    int initialized;
    int mode;
} ModelData;

typedef struct { int have_start; int start_ok; double start[8]; } ModelCache;

#include "fmi2_common.h"

static const double PI = 3.141592653589793;

/* ------------------------------------------------------------------ kinematics.py */
static double py_min(double a, double b) { return b < a ? b : a; }   /* Python min(a, b) */
static double py_max(double a, double b) { return b > a ? b : a; }   /* Python max(a, b) */

/* kinematics.ellipse: (y, z, dy, dz, ddy, ddz) */
static void ellipse(double t, const double *p, double *out)
{
    double y0 = p[0], z0 = p[1], a = p[2], b = p[3], theta = p[4], omega = p[5];
    double wt = omega * t;
    double cw = cos(wt), sw = sin(wt);
    double ct = cos(theta), st = sin(theta);
    double y1 = a * cw, z1 = b * sw;
    double dy1 = ((-a) * omega) * sw, dz1 = (b * omega) * cw;
    double w2 = omega * omega;
    double ddy1 = (-w2) * y1, ddz1 = (-w2) * z1;
    out[0] = (y0 + y1 * ct) - z1 * st;
    out[1] = (z0 + y1 * st) + z1 * ct;
    out[2] = dy1 * ct - dz1 * st;
    out[3] = dy1 * st + dz1 * ct;
    out[4] = ddy1 * ct - ddz1 * st;
    out[5] = ddy1 * st + ddz1 * ct;
}

/* kinematics.ellipse_joint_trajectory: 0, or -1 with a message in err */
static int joint_trajectory(double t, const ModelData *d, double *q, char *err, size_t nerr)
{
    double e[6], y, z, l1 = d->p[6], l2 = d->p[7];
    double r2, r, lo, hi, c2, cchi, phi1, phi2, chi, alpha;
    double s1, c1, s12, c12, ja, jb, jc, jd, det, dphi1, dphi2, w12, jd_y, jd_z, ry, rz;
    ellipse(t, d->p, e);
    y = e[0]; z = e[1];
    /* inverse_kinematics */
    r2 = y * y + z * z;
    r = sqrt(r2);
    lo = fabs(l1 - l2); hi = l1 + l2;
    if (!(lo <= r && r <= hi) || r == 0.0) {
        snprintf(err, nerr, "at t = %.6g s: point (y, z) = (%.6g, %.6g) m is at distance %.6g m "
                 "from the shoulder; the reach is [%.6g, %.6g] m", t, y, z, r, lo, hi);
        return -1;
    }
    c2 = ((r2 - l1 * l1) - l2 * l2) / ((2.0 * l1) * l2);
    cchi = ((r2 + l1 * l1) - l2 * l2) / ((2.0 * l1) * r);
    phi2 = acos(py_min(1.0, py_max(-1.0, c2)));
    chi = acos(py_min(1.0, py_max(-1.0, cchi)));
    alpha = atan2(z, y);
    if (d->elbow >= 0) { phi1 = alpha - chi; }
    else { phi1 = alpha + chi; phi2 = -phi2; }
    /* jacobian */
    s1 = sin(phi1); c1 = cos(phi1);
    s12 = sin(phi1 + phi2); c12 = cos(phi1 + phi2);
    ja = (-l1) * s1 - l2 * s12; jb = (-l2) * s12;
    jc = l1 * c1 + l2 * c12; jd = l2 * c12;
    det = ja * jd - jb * jc;
    if (fabs(det) < 1e-9) {
        snprintf(err, nerr, "at t = %.6g s: point (y, z) = (%.6g, %.6g) m is at a singular "
                 "configuration (det J = %.3g m^2, elbow angle %.6g rad)", t, y, z, det, phi2);
        return -1;
    }
    dphi1 = (jd * e[2] - jb * e[3]) / det;
    dphi2 = (ja * e[3] - jc * e[2]) / det;
    w12 = dphi1 + dphi2;
    jd_y = (((-l1) * c1) * dphi1) * dphi1 - ((l2 * c12) * w12) * w12;
    jd_z = (((-l1) * s1) * dphi1) * dphi1 - ((l2 * s12) * w12) * w12;
    ry = e[4] - jd_y;
    rz = e[5] - jd_z;
    q[0] = phi1; q[1] = phi2; q[2] = dphi1; q[3] = dphi2;
    q[4] = (jd * ry - jb * rz) / det;
    q[5] = (ja * rz - jc * ry) / det;
    q[6] = y; q[7] = z;
    return 0;
}

/* kinematics._golden_extremum of sign * distance: where sign * r(t) is largest on [a, b] */
static double golden_extremum(const double *p, double sign, double a, double b)
{
    const double g = (sqrt(5.0) - 1.0) / 2.0;
    double c = b - g * (b - a), dd = a + g * (b - a), fc, fd, e[6];
    int it;
    ellipse(c, p, e); fc = sign * hypot(e[0], e[1]);
    ellipse(dd, p, e); fd = sign * hypot(e[0], e[1]);
    for (it = 0; it < 60; it++) {
        if (fc >= fd) {
            b = dd; dd = c; fd = fc;
            c = b - g * (b - a);
            ellipse(c, p, e); fc = sign * hypot(e[0], e[1]);
        } else {
            a = c; c = dd; fc = fd;
            dd = a + g * (b - a);
            ellipse(dd, p, e); fd = sign * hypot(e[0], e[1]);
        }
    }
    return fc >= fd ? c : dd;
}

/* kinematics.check_ellipse_reachable (samples 4096, margin 1e-6 m, the extremes between
   the samples refined) */
static int check_reachable(const ModelData *d, double omega, char *err, size_t nerr)
{
    enum { samples = 4096 };
    const double margin = 1e-6;
    double l1 = d->p[6], l2 = d->p[7], lo = fabs(l1 - l2), hi = l1 + l2;
    double p[8], period, e[6], r, t, reach_between, rs[samples];
    int i, n;
    memcpy(p, d->p, sizeof p);
    p[5] = omega;
    if (p[2] < 0 || p[3] < 0) {
        snprintf(err, nerr, "ellipse semi-axes must be >= 0, got a = %.17g, b = %.17g", p[2], p[3]);
        return -1;
    }
    period = omega != 0.0 ? (2.0 * PI) / omega : 0.0;
    n = omega != 0.0 ? samples : 1;
    for (i = 0; i < n; i++) {
        t = (period * (double)i) / (double)n;
        ellipse(t, p, e);
        r = hypot(e[0], e[1]);
        rs[i] = r;
        if (r < lo + margin || r > hi - margin) {
            snprintf(err, nerr, "the ellipse leaves the workspace at t = %.6g s: point (y, z) = "
                     "(%.6g, %.6g) m is at distance %.6g m from the shoulder, outside the reach "
                     "[%.6g, %.6g] m (margin %g m)", t, e[0], e[1], r, lo, hi, margin);
            return -1;
        }
    }
    /* the extremes between the samples, as the Python check: each sampled local extremum within
       max(a, b) 4 pi / n of a boundary refined by golden section over its two intervals */
    reach_between = (p[2] > p[3] ? p[2] : p[3]) * 4.0 * PI / (double)n;
    for (i = 0; n > 2 && i < n; i++) {
        double prev = rs[(i + n - 1) % n], here = rs[i], nxt = rs[(i + 1) % n];
        int k;
        for (k = 0; k < 2; k++) {
            double sign = k == 0 ? 1.0 : -1.0, bound = k == 0 ? hi - margin : lo + margin;
            if (sign * here >= sign * prev && sign * here >= sign * nxt && fabs(bound - here) <= reach_between) {
                t = fmod(golden_extremum(p, sign, (period * (double)(i - 1)) / (double)n,
                                         (period * (double)(i + 1)) / (double)n) + period, period);
                ellipse(t, p, e);
                r = hypot(e[0], e[1]);
                if (r < lo + margin || r > hi - margin) {
                    snprintf(err, nerr, "the ellipse leaves the workspace at t = %.6g s: point (y, z) = "
                             "(%.6g, %.6g) m is at distance %.6g m from the shoulder, outside the reach "
                             "[%.6g, %.6g] m (margin %g m)", t, e[0], e[1], r, lo, hi, margin);
                    return -1;
                }
            }
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ model hooks */
static void model_defaults(ModelData *d)
{
    static const double p[8] = {0.5, 0.5, 0.5, 0.23, 0.7853981633974483, 0.5, 1.0, 1.0};
    memset(d, 0, sizeof *d);
    memcpy(d->p, p, sizeof p);
    d->elbow = 1;
}

static void model_changed(Inst *a) { a->cache.have_start = 0; }

static fmi2Status model_exit_init(Inst *a)
{
    ModelData *d = &a->d;
    char err[512];
    if (d->elbow != -1 && d->elbow != 1)
        return fail(a, fmi2Error, MODEL_NAME ": parameter elbow must be +1 or -1, got %d", d->elbow);
    if (check_reachable(d, d->p[5] != 0.0 ? d->p[5] : 1.0, err, sizeof err)
        || joint_trajectory(d->time, d, d->q, err, sizeof err))
        return fail(a, fmi2Error, MODEL_NAME ": %s", err);
    d->initialized = 1;
    return fmi2OK;
}

static fmi2Status model_do_step(Inst *a, double t, double h)
{
    char err[512];
    double q[8];
    double tn = t + h;
    if (joint_trajectory(tn, &a->d, q, err, sizeof err))
        return fail(a, fmi2Error, MODEL_NAME ": %s", err);
    memcpy(a->d.q, q, sizeof q);
    a->d.time = tn;
    return fmi2OK;
}

/* the outputs: until initialisation ends, the values at the start time (an unreachable
   start point keeps the old values: exitInitializationMode reports it) */
static const double *outputs(Inst *a)
{
    char err[512];
    if (a->d.initialized) return a->d.q;
    if (!a->cache.have_start) {
        if (joint_trajectory(a->d.time, &a->d, a->cache.start, err, sizeof err))
            memcpy(a->cache.start, a->d.q, sizeof a->cache.start);
        a->cache.have_start = 1;
    }
    return a->cache.start;
}

static fmi2Status model_get_real(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r < VR_ELBOW) v[i] = a->d.p[r];
        else if (r > VR_ELBOW && r < N_VR) v[i] = outputs(a)[r - VR_PHI_D1];
        else return bad_vr(a, "fmi2GetReal", r, "a Real");
    }
    return fmi2OK;
}

static fmi2Status model_set_real(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] >= VR_ELBOW) return bad_vr(a, "fmi2SetReal", vr[i], "a Real parameter");
        if (!in_init(a))
            return fail(a, fmi2Error, MODEL_NAME ": fmi2SetReal: value reference %u is a fixed "
                        "parameter and cannot be set after initialisation", (unsigned)vr[i]);
        a->d.p[vr[i]] = v[i];
        model_changed(a);
    }
    return fmi2OK;
}

static fmi2Status model_get_integer(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_ELBOW) return bad_vr(a, "fmi2GetInteger", vr[i], "an Integer");
        v[i] = a->d.elbow;
    }
    return fmi2OK;
}

static fmi2Status model_set_integer(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_ELBOW) return bad_vr(a, "fmi2SetInteger", vr[i], "an Integer");
        if (!in_init(a))
            return fail(a, fmi2Error, MODEL_NAME ": elbow is fixed and cannot be set after initialisation");
        a->d.elbow = v[i];
        model_changed(a);
    }
    return fmi2OK;
}
