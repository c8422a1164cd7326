/* gen3_torques.c - link the generated Gen3 solvers into your own program.
 *
 * Built by the top-level CMakeLists.txt through exsce_generate(); prints the joint torques
 * that hold the embedded Kinova Gen3 still at a given configuration (gravity compensation)
 * and the inverse dynamics of a moving state.
 *
 * It is also the project's ctest: before printing it checks identities that any correct
 * rigid-body dynamics of this arm satisfies, and exits 1 (naming the failed check on stderr)
 * when one does not hold:
 *   - gravity(q) = rne(q, 0, 0), and gravity's torque on joint 1 is zero (its axis is vertical);
 *   - the mass matrix built from rne columns, M e_j = rne(q, 0, e_j) - gravity(q), equals the
 *     composite-rigid-body one, is symmetric and positive definite;
 *   - rne is affine in qdd: rne(q, qd, qdd) = rne(q, qd, 0) + M qdd;
 *   - forward dynamics inverts it: aba(q, qd, rne(q, qd, qdd)) = qdd;
 *   - energy balance of the velocity terms: qd . (rne(q, qd, 0) - gravity(q)) = qd . dM/dt qd / 2
 *     (dM/dt by a central difference of crba along qd).
 * Its printed values are compared with Pinocchio by tests/test_top_level_cmake.py.
 */
#include <math.h>
#include <stdio.h>

#include "gen3_solvers.h"

#define N GEN3_DOF

static int failures = 0;

/* |a - b| <= tol * (1 + |b|), else report ``what`` */
static void check(int ok, const char *what, double a, double b)
{
    if (!ok) {
        fprintf(stderr, "gen3_torques: check failed: %s (%.12g vs %.12g)\n", what, a, b);
        ++failures;
    }
}

static void check_close(const char *what, double a, double b, double tol)
{
    check(fabs(a - b) <= tol * (1.0 + fabs(b)), what, a, b);
}

/* M[i][j] = rne(q, 0, e_j)[i] - gravity(q)[i] */
static void mass_from_rne(const double q[N], double M[N][N])
{
    const double zero[N] = {0};
    double g[N], e[N], col[N];
    int i, j;
    gen3_gravity(q, g);
    for (j = 0; j < N; ++j) {
        for (i = 0; i < N; ++i) e[i] = (i == j) ? 1.0 : 0.0;
        gen3_rne(q, zero, e, col);
        for (i = 0; i < N; ++i) M[i][j] = col[i] - g[i];
    }
}

/* Cholesky factorisation succeeds (every pivot > 0) */
static int positive_definite(double A[N][N])
{
    double L[N][N] = {{0}};
    int i, j, k;
    for (j = 0; j < N; ++j) {
        double d = A[j][j];
        for (k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
        if (!(d > 0.0)) return 0;
        L[j][j] = sqrt(d);
        for (i = j + 1; i < N; ++i) {
            double s = A[i][j];
            for (k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
            L[i][j] = s / L[j][j];
        }
    }
    return 1;
}

static void check_identities(const double q[N], const double qd[N], const double qdd[N])
{
    const double zero[N] = {0};
    const double h = 1e-6;
    double g[N], tau0[N], tau[N], bias[N], qdd_back[N], qp[N], qm[N];
    double M[N][N], Mc[N][N], Mp[N][N], Mm[N][N];
    double power = 0.0, half_mdot = 0.0;
    int i, j;

    gen3_gravity(q, g);
    gen3_rne(q, zero, zero, tau0);
    for (i = 0; i < N; ++i) check_close("gravity(q) = rne(q, 0, 0)", g[i], tau0[i], 1e-12);
    check(fabs(g[0]) <= 1e-9, "gravity torque on the vertical joint 1 is zero", g[0], 0.0);

    mass_from_rne(q, M);
    gen3_crba(q, Mc);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            check_close("M from rne = M from crba", M[i][j], Mc[i][j], 1e-10);
            check_close("M symmetric", M[i][j], M[j][i], 1e-10);
        }
    }
    check(positive_definite(M), "M positive definite", 0.0, 0.0);

    gen3_rne(q, qd, zero, bias);
    gen3_rne(q, qd, qdd, tau);
    for (i = 0; i < N; ++i) {
        double mq = 0.0;
        for (j = 0; j < N; ++j) mq += M[i][j] * qdd[j];
        check_close("rne(q, qd, qdd) = rne(q, qd, 0) + M qdd", tau[i], bias[i] + mq, 1e-10);
    }

    gen3_aba(q, qd, tau, qdd_back);
    for (i = 0; i < N; ++i) check_close("aba(q, qd, rne(q, qd, qdd)) = qdd", qdd_back[i], qdd[i], 1e-9);

    for (i = 0; i < N; ++i) {
        qp[i] = q[i] + h * qd[i];
        qm[i] = q[i] - h * qd[i];
    }
    gen3_crba(qp, Mp);
    gen3_crba(qm, Mm);
    for (i = 0; i < N; ++i) {
        power += qd[i] * (bias[i] - g[i]);
        for (j = 0; j < N; ++j) half_mdot += 0.5 * qd[i] * (Mp[i][j] - Mm[i][j]) / (2.0 * h) * qd[j];
    }
    check_close("qd . C(q, qd) qd = qd . dM/dt qd / 2", power, half_mdot, 1e-6);
}

int main(void)
{
    const double q[N] = {0.1, -0.3, 0.5, 1.2, -0.7, 0.9, 0.4};
    const double qd[N] = {0.5, -0.4, 0.3, -0.2, 0.6, -0.1, 0.2};
    const double qdd[N] = {0.3, 0.2, -0.1, 0.4, -0.5, 0.6, -0.2};
    double tau[N];
    int j;

    check_identities(q, qd, qdd);
    if (failures) return 1;

    gen3_gravity(q, tau);
    printf("gravity:");
    for (j = 0; j < N; ++j) printf(" %.9g", tau[j]);
    gen3_rne(q, qd, qdd, tau);
    printf("\nrne:    ");
    for (j = 0; j < N; ++j) printf(" %.9g", tau[j]);
    printf("\n");
    return 0;
}
