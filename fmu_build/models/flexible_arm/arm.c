/* Physics of the flexible arm: a motor hub, a uniform Euler-Bernoulli link
 * clamped to it and a payload (mass and rotary inertia) at the tip.
 *
 * Coordinates: hub angle theta and n elastic coordinates q_k of the link's
 * deflection relative to the rotating hub frame, w(x,t) = sum phi_k(x) q_k(t).
 * The shape functions phi_k are the exact eigenfunctions of the link clamped
 * at the hub and carrying the payload, mass-normalised:
 *     rho_l int phi_j phi_k dx + m_tip phi_j(L) phi_k(L)
 *                             + J_tip phi_j'(L) phi_k'(L) = delta_jk,
 *     EI int phi_j'' phi_k'' dx = omega_k^2 delta_jk.
 * So the hub-clamped frequencies (zeros of torque -> hub angle) are exact for
 * every n, and the hub-free frequencies converge fast (Rayleigh-Ritz).
 *
 * Equations of motion (M x'' + D x' + K x = [1 0 ... 0]^T (tau + tau_dist)):
 *     M = [[J_t, c^T], [c, I]],  K = diag(0, omega_k^2),
 *     D = diag(b_hub, 2 zeta omega_k),
 *     J_t = J_hub + rho_l L^3/3 + m_tip L^2 + J_tip,
 *     c_k = rho_l int x phi_k dx + m_tip L phi_k(L) + J_tip phi_k'(L).
 * The motor applies u = tau + tau_dist, saturated at +-tau_max when
 * tau_max > 0, and the hub has Coulomb friction hub_coulomb tanh(theta' /
 * coulomb_speed), smooth so that the model stays Lipschitz:
 *     M x'' + D x' + K x = [1 0 ... 0]^T (sat(u) - hub_coulomb tanh(theta' / v_c)).
 *
 * Without friction the step is the exact zero-order-hold discretisation
 * exp(A h) of the linear system (the saturated input is held like any
 * other), recomputed whenever the step size changes by more than round-off
 * (1e-12 relative). With friction the step is taken in fourth-order Lawson
 * (integrating-factor) Runge-Kutta substeps: the linear part and the held
 * input are integrated exactly by exp(A s/2) and exp(A s), only the
 * friction torque by the Runge-Kutta stages, so the link's stiff high modes
 * set no step limit and with hub_coulomb = 0 the scheme is the exact step.
 * The substeps are chosen by step doubling: one substep of s against two of
 * s/2, the pair kept when they differ by at most FRICTION_TOLERANCE in
 * every state, otherwise s halved. The sizes are the step's part divided by
 * powers of two, so exp(A s) is computed once per level and step size. The
 * finest level is at most SUBSTEP_MAX and STIFFNESS_LIMIT / lambda_f
 * (lambda_f = hub_coulomb / (coulomb_speed (J_t - c.c)), the friction's
 * largest rate), where the two half substeps are always kept: the fixed
 * substep the arm took before the error control. Where the hub turns fast
 * the friction torque is nearly constant and a few substeps take the step;
 * where it reverses, the substeps shrink to the finest. The level of the
 * last kept substep starts the next step; it is part of the FMU state, so a
 * restored state steps exactly as the original did.
 *
 * The eigenfunctions are written in the basis cos(bx), sin(bx), exp(-bx),
 * exp(-b(L-x)): every term is bounded by 1 on [0, L], so high modes keep
 * their digits (cosh/sinh would grow like exp(bL)). */
#include "model.h"
#include "nothing_at_end.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"

#define N_MODES_MAX 8
#define N_DOF_MAX (N_MODES_MAX + 1)
#define N_STATE_MAX (2 * N_DOF_MAX)
#define N_AUG_MAX (N_STATE_MAX + 1)
#define QUAD_POINTS 48
#define QUAD_PANELS 4
#define SUBSTEP_MAX 1e-4        /* s: finest substep of a step with friction is at most this */
#define STIFFNESS_LIMIT 0.5     /* finest substep times the friction's largest rate */
#define SUBSTEPS_MAX 100000000L /* a step that could need more finest substeps is refused */
#define LEVELS 8                /* substep sizes part / 2^k, k = 0 .. LEVELS - 1, and their halves */
#define FRICTION_TOLERANCE 1e-9 /* largest difference of a kept substep pair, in each state's unit */

struct ModelData {
    int n;                         /* number of elastic modes */
    double length;                 /* L, m */
    double beta[N_MODES_MAX];      /* wave numbers of the clamped modes, 1/m */
    double coef[N_MODES_MAX][4];   /* basis coefficients of phi_k */
    double omega[N_MODES_MAX];     /* clamped natural frequencies, rad/s */
    double phi_tip[N_MODES_MAX];   /* phi_k(L) */
    double a[N_STATE_MAX * N_STATE_MAX]; /* continuous-time system matrix */
    double b[N_STATE_MAX];         /* input column */
    double h_cached;               /* step size of phi_d/gamma_d, 0 if none */
    double phi_d[N_STATE_MAX * N_STATE_MAX];
    double gamma_d[N_STATE_MAX];
    double z[N_STATE_MAX];         /* state: theta, q_1..q_n, theta', q_1'..q_n' */
    double coulomb;                /* hub_coulomb, N.m */
    double coulomb_speed;          /* v_c, rad/s */
    double tau_max;                /* N.m, 0: no saturation */
    double h_substep_cached;       /* step size the substep matrices are for, 0 if none */
    long parts;                    /* equal parts of that step, each taken in substeps */
    int finest;                    /* finest level: part / 2^finest <= the fixed substep limit */
    int level;                     /* level of the last kept substep, where the next step starts */
    double e_level[LEVELS + 2][N_STATE_MAX * N_STATE_MAX]; /* exp(A part / 2^k) */
    double g_level[LEVELS + 2][N_STATE_MAX];               /* its input column */
};

size_t model_data_size(void)
{
    return sizeof(ModelData);
}

/* Physical parameters in SI units. */
typedef struct {
    double length, ei, rho, j_hub, m_tip, j_tip, zeta, b_hub, coulomb, coulomb_speed, tau_max;
} ArmParameters;

/* basis functions and their derivatives divided by beta^k, at u = beta x */
static void basis(double u, double lambda, int deriv, double out[4])
{
    double c = cos(u), s = sin(u), e1 = exp(-u), e2 = exp(-(lambda - u));
    switch (deriv) {
    case 0: out[0] = c;  out[1] = s;  out[2] = e1;  out[3] = e2; break;
    case 1: out[0] = -s; out[1] = c;  out[2] = -e1; out[3] = e2; break;
    case 2: out[0] = -c; out[1] = -s; out[2] = e1;  out[3] = e2; break;
    default: out[0] = s; out[1] = -c; out[2] = -e1; out[3] = e2; break;
    }
}

/* Boundary-condition matrix of the clamped link with payload, in terms of
 * the dimensionless wave number lambda = beta L; rows normalised to norm 1.
 *   x = 0: phi = 0, phi' = 0
 *   x = L: EI phi'' - J_tip w^2 phi' = 0,  EI phi''' + m_tip w^2 phi = 0 */
static void clamped_bc_matrix(const ArmParameters *p, double lambda, double m[16])
{
    double r0[4], r1[4], d1[4], d2[4], d3[4], d0[4];
    double jt = p->j_tip / (p->rho * p->length * p->length * p->length);
    double mt = p->m_tip / (p->rho * p->length);
    basis(0.0, lambda, 0, r0);
    basis(0.0, lambda, 1, r1);
    basis(lambda, lambda, 0, d0);
    basis(lambda, lambda, 1, d1);
    basis(lambda, lambda, 2, d2);
    basis(lambda, lambda, 3, d3);
    for (int j = 0; j < 4; j++) {
        m[0 * 4 + j] = r0[j];
        m[1 * 4 + j] = r1[j];
        m[2 * 4 + j] = d2[j] - jt * lambda * lambda * lambda * d1[j];
        m[3 * 4 + j] = d3[j] + mt * lambda * d0[j];
    }
    for (int i = 0; i < 4; i++) {
        double s = 0.0;
        for (int j = 0; j < 4; j++) {
            s += m[i * 4 + j] * m[i * 4 + j];
        }
        s = sqrt(s);
        for (int j = 0; j < 4; j++) {
            m[i * 4 + j] /= s;
        }
    }
}

static double clamped_det(const ArmParameters *p, double lambda)
{
    double m[16];
    clamped_bc_matrix(p, lambda, m);
    return det_small(4, m);
}

/* Null vector of the singular 4x4 matrix: the largest of its rows of
 * cofactors. */
static void null_vector(const double m[16], double v[4])
{
    double best = -1.0;
    for (int r = 0; r < 4; r++) {
        double cof[4], nrm = 0.0;
        for (int j = 0; j < 4; j++) {
            double minor[9];
            int k = 0;
            for (int i2 = 0; i2 < 4; i2++) {
                if (i2 == r) continue;
                for (int j2 = 0; j2 < 4; j2++) {
                    if (j2 == j) continue;
                    minor[k++] = m[i2 * 4 + j2];
                }
            }
            cof[j] = (((r + j) % 2) ? -1.0 : 1.0) * det_small(3, minor);
            nrm += cof[j] * cof[j];
        }
        if (nrm > best) {
            best = nrm;
            memcpy(v, cof, sizeof(cof));
        }
    }
}

/* Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n). */
static void gauss_legendre(int n, double *x, double *w)
{
    const double pi = 3.14159265358979323846;
    for (int i = 0; i < n; i++) {
        double z = cos(pi * (i + 0.75) / (n + 0.5));
        double dp = 1.0;
        for (int it = 0; it < 100; it++) {
            double p0 = 1.0, p1 = z;
            for (int k = 2; k <= n; k++) {
                double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            dp = n * (z * p1 - p0) / (z * z - 1.0);
            double dz = p1 / dp;
            z -= dz;
            if (fabs(dz) < 1e-16) break;
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
}

static double eval_mode(const ModelData *m, int k, double x, int deriv)
{
    double bs[4];
    double lambda = m->beta[k] * m->length;
    basis(m->beta[k] * x, lambda, deriv, bs);
    double s = 0.0;
    for (int j = 0; j < 4; j++) s += m->coef[k][j] * bs[j];
    return s * pow(m->beta[k], deriv);
}

/* Find the first n roots lambda of the clamped frequency equation.
 *
 * The scan starts below Dunkerley's lower bound on the fundamental,
 *   1/lambda_1^4 <= 1/1.8751^4 + (m_tip/(rho_l L))/3 + J_tip/(rho_l L^3),
 * so a heavy payload's low first mode is not missed, and steps by at most
 * 0.2 % of lambda (0.005 absolute at most), so roots closer than that are
 * the only ones a scan could miss. Each bracket is bisected to round-off. */
static int find_clamped_roots(const ArmParameters *p, int n, double *lambda,
                              char *msg, size_t msg_len)
{
    const double lambda_max = 200.0;
    double mu = p->m_tip / (p->rho * p->length);
    double jt = p->j_tip / (p->rho * p->length * p->length * p->length);
    double lower_bound = pow(1.0 / 12.3624 + mu / 3.0 + jt, -0.25);
    double lo = 0.5 * lower_bound, flo = clamped_det(p, lo);
    int found = 0;
    while (found < n && lo < lambda_max) {
        double hi = lo + fmin(0.005, 0.002 * lo), fhi = clamped_det(p, hi);
        if ((flo < 0.0) != (fhi < 0.0)) {
            double a = lo, fa = flo, b = hi;
            for (int it = 0; it < 200 && b - a > 4e-16 * b; it++) {
                double mid = 0.5 * (a + b), fm = clamped_det(p, mid);
                if ((fm < 0.0) == (fa < 0.0)) { a = mid; fa = fm; } else { b = mid; }
            }
            lambda[found++] = 0.5 * (a + b);
        }
        lo = hi;
        flo = fhi;
    }
    if (found < n) {
        snprintf(msg, msg_len, "found only %d of n_modes = %d clamped modes "
                 "below beta*L = %g; check the parameters", found, n, lambda_max);
        return 1;
    }
    return 0;
}

static void read_parameters(const double *reals, ArmParameters *p)
{
    const double pi = 3.14159265358979323846;
    double d = reals[R_d];
    p->length = reals[R_L];
    p->ei = reals[R_E] * pi * d * d * d * d / 64.0;
    p->rho = reals[R_rho_l];
    p->j_hub = reals[R_J_hub];
    p->m_tip = reals[R_m_tip];
    p->j_tip = reals[R_J_tip];
    p->zeta = reals[R_zeta];
    p->b_hub = reals[R_b_hub];
    p->coulomb = reals[R_hub_coulomb];
    p->coulomb_speed = reals[R_coulomb_speed];
    p->tau_max = reals[R_tau_max];
}

/* Hub-free natural frequencies: roots of the secular equation
 *   J_t + sum_k c_k^2 mu / (omega_k^2 - mu) = 0,  mu = w^2,
 * one in each interval (omega_k^2, omega_{k+1}^2) and one above omega_n^2. */
static double secular(double jt, const double *c, const double *omega, int n, double mu)
{
    double s = jt;
    for (int k = 0; k < n; k++) s += c[k] * c[k] * mu / (omega[k] * omega[k] - mu);
    return s;
}

static void hub_free_frequencies(double jt, const double *c, const double *omega,
                                 int n, double *out)
{
    for (int k = 0; k < n; k++) {
        double a = omega[k] * omega[k];
        double b;
        if (k + 1 < n) {
            b = omega[k + 1] * omega[k + 1];
        } else {
            b = 2.0 * a;
            while (secular(jt, c, omega, n, b) < 0.0) b *= 2.0;
        }
        /* secular -> -inf just above a, positive just below b */
        for (int it = 0; it < 300; it++) {
            double mid = 0.5 * (a + b);
            if (mid <= a || mid >= b) break;
            if (secular(jt, c, omega, n, mid) < 0.0) a = mid; else b = mid;
        }
        out[k] = sqrt(0.5 * (a + b));
    }
}

static void update_outputs(const ModelData *m, double *reals)
{
    int n = m->n;
    double w_tip = 0.0;
    for (int k = 0; k < n; k++) w_tip += m->phi_tip[k] * m->z[1 + k];
    reals[R_hub_angle] = m->z[0];
    reals[R_hub_speed] = m->z[n + 1];
    reals[R_tip_deflection] = w_tip;
    reals[R_tip_angle] = m->z[0] + w_tip / m->length;
}

int model_setup(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                char *msg, size_t msg_len)
{
    (void)strings;
    const double pi = 3.14159265358979323846;
    ArmParameters p;
    double lambda[N_MODES_MAX], c[N_MODES_MAX];
    double xg[QUAD_POINTS], wg[QUAD_POINTS];
    int n = ints[I_n_modes];

    memset(m, 0, sizeof(*m));
    if (n < 1 || n > N_MODES_MAX) {
        snprintf(msg, msg_len, "n_modes = %d is outside 1..%d", n, N_MODES_MAX);
        return 1;
    }
    read_parameters(reals, &p);
    if (!(p.length > 0.0) || !(p.ei > 0.0) || !(p.rho > 0.0)) {
        snprintf(msg, msg_len, "the link needs L > 0, E > 0, d > 0, rho_l > 0 "
                 "(L = %g m, E*I = %g N.m2, rho_l = %g kg/m)", p.length, p.ei, p.rho);
        return 1;
    }
    if (find_clamped_roots(&p, n, lambda, msg, msg_len)) return 1;

    m->n = n;
    m->length = p.length;
    m->coulomb = p.coulomb;
    m->coulomb_speed = p.coulomb_speed;
    m->tau_max = p.tau_max;
    gauss_legendre(QUAD_POINTS, xg, wg);
    for (int k = 0; k < n; k++) {
        double bc[16];
        m->beta[k] = lambda[k] / p.length;
        m->omega[k] = m->beta[k] * m->beta[k] * sqrt(p.ei / p.rho);
        clamped_bc_matrix(&p, lambda[k], bc);
        null_vector(bc, m->coef[k]);

        /* modal mass and hub coupling by composite Gauss-Legendre */
        double mass = 0.0, coupling = 0.0;
        double panel = p.length / QUAD_PANELS;
        for (int q = 0; q < QUAD_PANELS; q++) {
            for (int i = 0; i < QUAD_POINTS; i++) {
                double x = panel * (q + 0.5 * (xg[i] + 1.0));
                double wq = 0.5 * panel * wg[i];
                double phi = eval_mode(m, k, x, 0);
                mass += wq * p.rho * phi * phi;
                coupling += wq * p.rho * x * phi;
            }
        }
        double tip = eval_mode(m, k, p.length, 0), slope = eval_mode(m, k, p.length, 1);
        mass += p.m_tip * tip * tip + p.j_tip * slope * slope;
        coupling += p.m_tip * p.length * tip + p.j_tip * slope;
        double scale = 1.0 / sqrt(mass);
        if (tip < 0.0) scale = -scale; /* sign convention: phi_k(L) >= 0 */
        for (int j = 0; j < 4; j++) m->coef[k][j] *= scale;
        c[k] = coupling * scale;
        m->phi_tip[k] = tip * scale;
    }

    double jt = p.j_hub + p.rho * p.length * p.length * p.length / 3.0
              + p.m_tip * p.length * p.length + p.j_tip;
    double schur = jt;
    for (int k = 0; k < n; k++) schur -= c[k] * c[k];
    if (!(schur > 1e-14 * jt)) {
        snprintf(msg, msg_len, "the mass matrix is singular (J_hub = %g kg.m2 "
                 "is too small for n_modes = %d)", p.j_hub, n);
        return 1;
    }

    /* A = [[0, I], [-Minv K, -Minv D]], b = [0; Minv e0] with
     * Minv = [[1/s, -c^T/s], [-c/s, I + c c^T/s]], s = J_t - c.c */
    int dof = n + 1, ns = 2 * dof;
    double minv[N_DOF_MAX * N_DOF_MAX], kd[N_DOF_MAX], dd[N_DOF_MAX];
    for (int i = 0; i < dof; i++) {
        for (int j = 0; j < dof; j++) {
            double ci = (i == 0) ? -1.0 : c[i - 1];
            double cj = (j == 0) ? -1.0 : c[j - 1];
            minv[i * dof + j] = ci * cj / schur + ((i == j && i > 0) ? 1.0 : 0.0);
        }
    }
    kd[0] = 0.0;
    dd[0] = p.b_hub;
    for (int k = 0; k < n; k++) {
        kd[k + 1] = m->omega[k] * m->omega[k];
        dd[k + 1] = 2.0 * p.zeta * m->omega[k];
    }
    for (int i = 0; i < dof; i++) {
        m->a[i * ns + dof + i] = 1.0;
        for (int j = 0; j < dof; j++) {
            m->a[(dof + i) * ns + j] = -minv[i * dof + j] * kd[j];
            m->a[(dof + i) * ns + dof + j] = -minv[i * dof + j] * dd[j];
        }
        m->b[dof + i] = minv[i * dof + 0];
    }

    /* first Markov parameters of the velocities: column 0 of Minv, seen by each output */
    double tip_coupling = 0.0;
    for (int k = 0; k < n; k++) tip_coupling += m->phi_tip[k] * c[k];
    reals[R_hub_accel_per_torque] = 1.0 / schur;
    reals[R_tip_accel_per_torque] = (1.0 - tip_coupling / p.length) / schur;

    double f_free[N_MODES_MAX];
    hub_free_frequencies(jt, c, m->omega, n, f_free);
    for (int k = 0; k < N_MODES_MAX; k++) {
        reals[R_f_clamped_1 + k] = (k < n) ? m->omega[k] / (2.0 * pi) : 0.0;
        reals[R_f_free_1 + k] = (k < n) ? f_free[k] / (2.0 * pi) : 0.0;
    }
    update_outputs(m, reals);
    return 0;
}

/* phi = exp(A h) and gamma = int_0^h exp(A s) b ds, from the exponential of
 * the augmented matrix [[A h, b h], [0, 0]]. */
static void zero_order_hold(const ModelData *m, double h, double *phi, double *gamma)
{
    int ns = 2 * (m->n + 1), na = ns + 1;
    double aug[N_AUG_MAX * N_AUG_MAX], e[N_AUG_MAX * N_AUG_MAX];
    double work[3 * N_AUG_MAX * N_AUG_MAX];
    memset(aug, 0, sizeof(aug));
    for (int i = 0; i < ns; i++) {
        for (int j = 0; j < ns; j++) aug[i * na + j] = m->a[i * ns + j] * h;
        aug[i * na + ns] = m->b[i] * h;
    }
    mat_exp((size_t)na, aug, e, work);
    for (int i = 0; i < ns; i++) {
        for (int j = 0; j < ns; j++) phi[i * ns + j] = e[i * na + j];
        gamma[i] = e[i * na + ns];
    }
}

/* y = e x + g u for an ns-by-ns e; y = e x when g is NULL. */
static void affine(int ns, const double *e, const double *g, const double *x, double u, double *y)
{
    for (int i = 0; i < ns; i++) {
        double s = g != NULL ? g[i] * u : 0.0;
        for (int j = 0; j < ns; j++) s += e[i * ns + j] * x[j];
        y[i] = s;
    }
}

/* The state rate the friction adds at state z: -b hub_coulomb tanh(theta' / v_c). */
static void friction_rate(const ModelData *m, const double *z, double *k)
{
    int ns = 2 * (m->n + 1);
    double torque = m->coulomb * tanh(z[m->n + 1] / m->coulomb_speed);
    for (int i = 0; i < ns; i++) k[i] = -m->b[i] * torque;
}

/* The levels of the substeps of a step of h with friction, and their matrices. */
static int prepare_substeps(ModelData *m, double h, char *msg, size_t msg_len)
{
    double rate = m->coulomb * m->b[m->n + 1] / m->coulomb_speed; /* b[n+1] = 1 / (J_t - c.c) */
    double longest = fmin(SUBSTEP_MAX, STIFFNESS_LIMIT / rate);
    double count = ceil(h / longest * (1.0 - 1e-12));
    if (!(count <= (double)SUBSTEPS_MAX)) {
        snprintf(msg, msg_len, "a step of h = %g s with hub_coulomb = %g N.m and coulomb_speed = %g rad/s "
                 "needs %g substeps of at most %g s (more than %ld): take shorter steps or a larger "
                 "coulomb_speed", h, m->coulomb, m->coulomb_speed, count, longest, SUBSTEPS_MAX);
        return 1;
    }
    double parts = ceil(count / (double)(1L << (LEVELS - 1)));
    m->parts = parts < 1.0 ? 1 : (long)parts;
    double part = h / (double)m->parts;
    m->finest = 0;
    while (part / (double)(1L << m->finest) > longest * (1.0 + 1e-12)) m->finest++;
    for (int k = 0; k <= m->finest + 2; k++) {
        zero_order_hold(m, part / (double)(1L << k), m->e_level[k], m->g_level[k]);
    }
    m->level = m->level > m->finest ? m->finest : m->level;
    m->h_substep_cached = h;
    return 0;
}

/* One Lawson Runge-Kutta substep of s = part / 2^k with the held input u:
 *   k1 = f(z),                      z2 = E (z + s/2 k1) + G' u,
 *   k2 = f(z2),                     z3 = E z + G' u + s/2 k2,
 *   k3 = f(z3),                     z4 = E^2 z + G u + s E k3,
 *   k4 = f(z4),
 *   z+ = E^2 z + G u + s/6 (E^2 k1 + 2 E (k2 + k3) + k4),
 * with E = exp(A s/2) (level k + 1), E^2 = exp(A s) (level k), G' and G
 * their input columns and f the friction's rate: classic RK4 on
 * v = exp(-A t) (z - Gamma(t) u). */
static void lawson_substep(const ModelData *m, int k, double s, double u, double *z)
{
    int ns = 2 * (m->n + 1);
    const double *e_half = m->e_level[k + 1], *g_half = m->g_level[k + 1];
    const double *e_full = m->e_level[k], *g_full = m->g_level[k];
    double k1[N_STATE_MAX], k2[N_STATE_MAX], k3[N_STATE_MAX], k4[N_STATE_MAX];
    double x[N_STATE_MAX] = {0.0}, half[N_STATE_MAX], full[N_STATE_MAX], y[N_STATE_MAX], w[N_STATE_MAX];
    friction_rate(m, z, k1);
    for (int i = 0; i < ns; i++) x[i] = z[i] + 0.5 * s * k1[i];
    affine(ns, e_half, g_half, x, u, y);
    friction_rate(m, y, k2);
    affine(ns, e_half, g_half, z, u, half);
    for (int i = 0; i < ns; i++) y[i] = half[i] + 0.5 * s * k2[i];
    friction_rate(m, y, k3);
    affine(ns, e_full, g_full, z, u, full);
    affine(ns, e_half, NULL, k3, 0.0, w);
    for (int i = 0; i < ns; i++) y[i] = full[i] + s * w[i];
    friction_rate(m, y, k4);
    affine(ns, e_full, NULL, k1, 0.0, x);
    for (int i = 0; i < ns; i++) y[i] = k2[i] + k3[i];
    affine(ns, e_half, NULL, y, 0.0, w);
    for (int i = 0; i < ns; i++) z[i] = full[i] + s / 6.0 * (x[i] + 2.0 * w[i] + k4[i]);
}

/* A step of h with friction from z, in parts of h / parts, each in substeps
 * chosen by step doubling (see the head of this file). Positions count
 * finest substeps, so a substep of level k starts where 2^(finest - k)
 * divides the position. */
static void friction_step(ModelData *m, double h, double u, double *z)
{
    int ns = 2 * (m->n + 1);
    double part = h / (double)m->parts;
    long end = 1L << m->finest;
    double one[N_STATE_MAX], two[N_STATE_MAX];
    for (long p = 0; p < m->parts; p++) {
        long position = 0;
        int k = m->level;
        while (position < end) {
            long width = 1L << (m->finest - k);
            double s = part / (double)(1L << k);
            memcpy(one, z, (size_t)ns * sizeof(double));
            memcpy(two, z, (size_t)ns * sizeof(double));
            lawson_substep(m, k, s, u, one);
            lawson_substep(m, k + 1, 0.5 * s, u, two);
            lawson_substep(m, k + 1, 0.5 * s, u, two);
            double difference = 0.0;
            for (int i = 0; i < ns; i++) difference = fmax(difference, fabs(two[i] - one[i]));
            if (difference > FRICTION_TOLERANCE && k < m->finest) {
                k++;
                continue;
            }
            memcpy(z, two, (size_t)ns * sizeof(double));
            position += width;
            /* the error of a substep grows as s^5: twice s would keep it if 32 times it does */
            if (difference * 32.0 <= FRICTION_TOLERANCE && k > 0 && position % (2 * width) == 0) k--;
        }
        m->level = k;
    }
}

int model_step(ModelData *m, double *reals, const int32_t *ints, double h,
               char *msg, size_t msg_len)
{
    int ns = 2 * (m->n + 1);
    double u = reals[R_tau] + reals[R_tau_dist];
    double znew[N_STATE_MAX];
    (void)ints;
    if (m->tau_max > 0.0) u = fmax(-m->tau_max, fmin(m->tau_max, u));
    if (m->coulomb > 0.0) {
        if (!(fabs(h - m->h_substep_cached) <= 1e-12 * h) && prepare_substeps(m, h, msg, msg_len)) return 1;
        memcpy(znew, m->z, (size_t)ns * sizeof(double));
        friction_step(m, h, u, znew);
    } else {
        /* A step size that differs from the cached one only by round-off (as
         * t[k+1] - t[k] of a time grid does) reuses the cached matrices: the
         * difference is below 1e-12 h, an error at the level of round-off. */
        if (!(fabs(h - m->h_cached) <= 1e-12 * h)) {
            zero_order_hold(m, h, m->phi_d, m->gamma_d);
            m->h_cached = h;
        }
        affine(ns, m->phi_d, m->gamma_d, m->z, u, znew);
    }
    for (int i = 0; i < ns; i++) {
        if (!isfinite(znew[i])) {
            snprintf(msg, msg_len, "state %d became %g after a step of h = %g s "
                     "with tau + tau_dist = %g N.m", i, znew[i], h, u);
            return 1;
        }
    }
    memcpy(m->z, znew, (size_t)ns * sizeof(double));
    update_outputs(m, reals);
    return 0;
}

int model_outputs(ModelData *m, double *reals, const int32_t *ints, char *msg, size_t msg_len)
{
    (void)m; (void)reals; (void)ints; (void)msg; (void)msg_len;
    return 0; /* no direct feedthrough: the arm's outputs depend on its state only */
}
