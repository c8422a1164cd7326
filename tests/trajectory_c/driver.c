/* Test driver of the generated trajectory module (tests/test_trajectory.py builds it with
 * <prefix>_trajectory.c and <prefix>_rne.c into a shared library and calls it with ctypes).
 *
 * traj_check: hold at q_start, load nw waypoints (velocities wqd, NULL: at rest), start at t = 0, and every dt sample the
 * set-point; at the times rt[k] set a new target rq[k] (during the motion or after it), first
 * multiplying the acceleration limits by acc_scale (1: unchanged; a refused target, EINVAL, is
 * counted and the motion goes on). Until the set-point has rested at its goal for a while, it
 * records (out[], 16 numbers):
 *   0 max |qd*_i| / velocity_limit_i        1 max |qdd*_i| / acceleration_limit_i
 *   2 max |q*_i(t + dt) - q*_i(t)| / (velocity_limit_i dt)   (<= 1 for a continuous q*)
 *   3 max |qd*_i(t + dt) - qd*_i(t)| / (acceleration_limit_i dt)   (<= 1 for a continuous qd*)
 *   4 max |q* before - q* after| of a set_target at the same instant, 5 the same of qd*
 *   6 max |q* - goal| at the end, 7 max |qd*| at the end, 8 t_end, 9 samples,
 *   10 stretched segments of the waypoints, 11 effort_unmet,
 *   12 max (q*_i - upper_i, lower_i - q*_i) (<= 0: within the position limits), 13 non-finite samples,
 *   14 refused set_targets, 15 samples with q* at or past a position limit and qd* pointing outward
 *      (> 1e-9 rad/s: an overshoot even where the module clamps q*)
 * Returns 0, or the failing call's (negative) code.
 */
#include <math.h>
#include <string.h>

#include TRAJ_HEADER

#define NJ TRAJ_DOF

static void state(TRAJ_T *t, double now, double q[NJ], double qd[NJ], double qdd[NJ])
{
    TRAJ_FN(state)(t, now, q, qd, qdd);
}

static double ratio_max(double r, double v)
{
    return v > r ? v : r;
}

int traj_check(const double *q_start, int nw, const double *times, const double *wq, const double *wqd, int nr,
               const double *rt, const double *rq, double dt, double acc_scale, double *out)
{
    static TRAJ_T t;
    double q[NJ], qd[NJ], qdd[NJ], pq[NJ], pqd[NJ], end_time = 0.0;
    int i, k, r = 0, rc;
    long n;
    memset(out, 0, 16 * sizeof out[0]);
    out[12] = -HUGE_VAL;
    if ((rc = TRAJ_FN(init)(&t, q_start)) != 0) return rc;
    for (k = 0; k < nw; k++) {
        if ((rc = TRAJ_FN(add_waypoint)(&t, times[k], &wq[k * NJ], wqd != NULL ? &wqd[k * NJ] : NULL, NULL, 0)) != 0) return rc;
    }
    if (nw > 0 && (rc = TRAJ_FN(start)(&t, 0.0, NULL, 0)) != 0) return rc;
    out[10] = t.stretched;
    out[11] = t.effort_unmet;
    for (n = 0; n < 400000; n++) {
        double now = (double)n * dt;
        if (r < nr && rt[r] <= now) {
            double q2[NJ], qd2[NJ];
            state(&t, now, q, qd, NULL);
            for (i = 0; i < NJ; i++) t.acceleration_limit[i] *= acc_scale;
            rc = TRAJ_FN(set_target)(&t, now, &rq[r * NJ], NULL, 0);
            if (rc == -1) {
                out[14] += 1.0;
            } else if (rc != 0) {
                return rc;
            }
            state(&t, now, q2, qd2, NULL);
            for (i = 0; i < NJ; i++) {
                out[4] = ratio_max(out[4], fabs(q2[i] - q[i]));
                out[5] = ratio_max(out[5], fabs(qd2[i] - qd[i]));
            }
            out[11] += t.effort_unmet;
            r++;
        }
        state(&t, now, q, qd, qdd);
        for (i = 0; i < NJ; i++) {
            if (!(q[i] - q[i] == 0.0 && qd[i] - qd[i] == 0.0 && qdd[i] - qdd[i] == 0.0)) out[13] += 1.0;
            out[12] = ratio_max(out[12], ratio_max(q[i] - TRAJ_UPPER[i], TRAJ_LOWER[i] - q[i]));
            if ((q[i] >= TRAJ_UPPER[i] && qd[i] > 1e-9) || (q[i] <= TRAJ_LOWER[i] && qd[i] < -1e-9)) out[15] += 1.0;
            out[0] = ratio_max(out[0], fabs(qd[i]) / t.velocity_limit[i]);
            out[1] = ratio_max(out[1], fabs(qdd[i]) / t.acceleration_limit[i]);
            if (n > 0) {
                out[2] = ratio_max(out[2], fabs(q[i] - pq[i]) / (t.velocity_limit[i] * dt));
                out[3] = ratio_max(out[3], fabs(qd[i] - pqd[i]) / (t.acceleration_limit[i] * dt));
            }
        }
        memcpy(pq, q, sizeof q);
        memcpy(pqd, qd, sizeof qd);
        if (r == nr && now > t.t_end) {
            if (end_time == 0.0) end_time = now;
            if (now > end_time + 0.05) break;
        }
    }
    for (i = 0; i < NJ; i++) {
        out[6] = ratio_max(out[6], fabs(q[i] - t.q_goal[i]));
        out[7] = ratio_max(out[7], fabs(qd[i]));
    }
    out[8] = t.t_end;
    out[9] = (double)n;
    return 0;
}

/* the compiled-in limits (velocity, acceleration) and the position limits, NJ each */
void traj_limits(double *velocity, double *acceleration, double *lower, double *upper)
{
    static TRAJ_T t;
    double q[NJ] = {0.0};
    TRAJ_FN(init)(&t, q);
    memcpy(velocity, t.velocity_limit, sizeof t.velocity_limit);
    memcpy(acceleration, t.acceleration_limit, sizeof t.acceleration_limit);
    memcpy(lower, TRAJ_LOWER, NJ * sizeof lower[0]);
    memcpy(upper, TRAJ_UPPER, NJ * sizeof upper[0]);
}

/* A move from q_start to q_target, with the effort check (check = 1) or without it (the effort
 * limits zeroed); out: 0 the largest |RNE_i(q*, qd*, qdd*)| / bound_i over 1 ms samples (bound_i =
 * max(share limit_i, |g_i(q*)| + 0.1 limit_i), the module's documented rule), 1 t_end, 2 effort_unmet */
int traj_effort(const double *q_start, const double *q_target, int check, double *out)
{
    static TRAJ_T t;
    static const double zero[NJ] = {0.0};
    double q[NJ], qd[NJ], qdd[NJ], tau[NJ], g[NJ], limit[NJ], share;
    int i, rc;
    long n;
    if ((rc = TRAJ_FN(init)(&t, q_start)) != 0) return rc;
    memcpy(limit, t.effort_limit, sizeof limit);
    share = t.effort_share;
    if (!check) memset(t.effort_limit, 0, sizeof t.effort_limit);
    if ((rc = TRAJ_FN(set_target)(&t, 0.0, q_target, NULL, 0)) != 0) return rc;
    out[0] = 0.0;
    for (n = 0; (double)n * 1e-3 <= t.t_end + 1e-3; n++) {
        state(&t, (double)n * 1e-3, q, qd, qdd);
        TRAJ_RNE(q, qd, qdd, tau);
        TRAJ_RNE(q, zero, zero, g);
        for (i = 0; i < NJ; i++) {
            double bound = share * limit[i];
            if (!(limit[i] > 0.0)) continue;
            if (fabs(g[i]) + 0.1 * limit[i] > bound) bound = fabs(g[i]) + 0.1 * limit[i];
            out[0] = ratio_max(out[0], fabs(tau[i]) / bound);
        }
    }
    out[1] = t.t_end;
    out[2] = t.effort_unmet;
    return 0;
}
