/*
 * gravity_gen3_test.c - TEST-ONLY gravity compensation for the Kinova Gen3 7-DoF, written by
 * hand for the HIL tests until exsce-gen generates gen3_gravity(). Numbers: the embedded
 * default model (exsce.model.load_default_model(), from the public Kinova URDF): joint
 * placements in the parent body frame (rotation rows, translation in m), all joint axes z,
 * link mass (kg) and centre of mass (m) in the link frame. Gravity (0, 0, -9.81) m/s^2 in the
 * base frame. Serial chain, qd = qdd = 0, so RNE needs only linear accelerations and moments.
 * Do not ship: the product's gravity compensation is the generated solver.
 */
#include <math.h>

#define NJ 7

static const double R0[NJ][3][3] = {
    {{1.0, 0.0, 0.0}, {0.0, -1.0, 0.0}, {0.0, 0.0, -1.0}}, /* joint_1 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, -1.0}, {0.0, 1.0, 0.0}}, /* joint_2 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, -1.0, 0.0}}, /* joint_3 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, -1.0}, {0.0, 1.0, 0.0}}, /* joint_4 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, -1.0, 0.0}}, /* joint_5 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, -1.0}, {0.0, 1.0, 0.0}}, /* joint_6 */
    {{1.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, -1.0, 0.0}}, /* joint_7 */
};
static const double P0[NJ][3] = {
    {0.0, 0.0, 0.15643},
    {0.0, 0.005375, -0.12838},
    {0.0, -0.21038, -0.006375},
    {0.0, 0.006375, -0.21038},
    {0.0, -0.20843, -0.006375},
    {0.0, 0.00017505, -0.10593},
    {0.0, -0.10593, -0.00017505},
};
static const double MASS[NJ] = {1.377, 1.163, 1.163, 0.93, 0.678, 0.678, 0.364};
static const double COM[NJ][3] = {
    {-2.3e-05, -0.010364, -0.07336},
    {-4.4e-05, -0.09958, -0.013278},
    {-4.4e-05, -0.006641, -0.117892},
    {-1.8e-05, -0.075478, -0.015006},
    {1e-06, -0.009432, -0.063883},
    {1e-06, -0.045483, -0.00965},
    {-9.3e-05, 0.000132, -0.022905},
};

static void cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

void gen3_gravity(const double *q, double *tau);

void gen3_gravity(const double *q, double *tau)
{
    double rot[NJ][3][3]; /* body k axes in the parent body frame (columns) */
    double acc[NJ][3];    /* linear acceleration of body k's origin, in body k (fictitious: -g) */
    double f[NJ][3], n[NJ][3];
    double prev[3] = {0.0, 0.0, 9.81};
    int k, i, r;
    for (k = 0; k < NJ; ++k) {
        double c = cos(q[k]), s = sin(q[k]);
        for (r = 0; r < 3; ++r) {
            rot[k][r][0] = R0[k][r][0] * c + R0[k][r][1] * s;
            rot[k][r][1] = -R0[k][r][0] * s + R0[k][r][1] * c;
            rot[k][r][2] = R0[k][r][2];
        }
        for (i = 0; i < 3; ++i) acc[k][i] = rot[k][0][i] * prev[0] + rot[k][1][i] * prev[1] + rot[k][2][i] * prev[2];
        for (i = 0; i < 3; ++i) prev[i] = acc[k][i];
    }
    for (k = NJ - 1; k >= 0; --k) {
        double fl[3], m[3];
        for (i = 0; i < 3; ++i) fl[i] = MASS[k] * acc[k][i];
        cross(COM[k], fl, m);
        for (i = 0; i < 3; ++i) {
            f[k][i] = fl[i];
            n[k][i] = m[i];
        }
        if (k + 1 < NJ) {
            double fc[3], nc[3], pf[3];
            for (i = 0; i < 3; ++i) {
                fc[i] = rot[k + 1][i][0] * f[k + 1][0] + rot[k + 1][i][1] * f[k + 1][1] + rot[k + 1][i][2] * f[k + 1][2];
                nc[i] = rot[k + 1][i][0] * n[k + 1][0] + rot[k + 1][i][1] * n[k + 1][1] + rot[k + 1][i][2] * n[k + 1][2];
            }
            cross(P0[k + 1], fc, pf);
            for (i = 0; i < 3; ++i) {
                f[k][i] += fc[i];
                n[k][i] += nc[i] + pf[i];
            }
        }
        tau[k] = n[k][2];
    }
}
