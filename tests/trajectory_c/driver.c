/* Test driver of the generated trajectory module (tests/test_trajectory.py builds it with
 * <prefix>_trajectory.c and <prefix>_rne.c into a shared library and calls it with ctypes).
 *
 * traj_check: hold at q_start, load nw waypoints (velocities wqd, NULL: at rest), start at t = 0, and every dt sample the
 * set-point; at the times rt[k] set a new target rq[k] (during the motion or after it). Until
 * the set-point has rested at its goal for a while, it records (out[]):
 *   0 max |qd*_i| / velocity_limit_i        1 max |qdd*_i| / acceleration_limit_i
 *   2 max |q*_i(t + dt) - q*_i(t)| / (velocity_limit_i dt)   (<= 1 for a continuous q*)
 *   3 max |qd*_i(t + dt) - qd*_i(t)| / (acceleration_limit_i dt)   (<= 1 for a continuous qd*)
 *   4 max |q* before - q* after| of a set_target at the same instant, 5 the same of qd*
 *   6 max |q* - goal| at the end, 7 max |qd*| at the end, 8 t_end, 9 samples,
 *   10 stretched segments of the waypoints, 11 effort_unmet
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
               const double *rt, const double *rq, double dt, double *out)
{
    static TRAJ_T t;
    double q[NJ], qd[NJ], qdd[NJ], pq[NJ], pqd[NJ], end_time = 0.0;
    int i, k, r = 0, rc;
    long n;
    memset(out, 0, 12 * sizeof out[0]);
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
            if ((rc = TRAJ_FN(set_target)(&t, now, &rq[r * NJ], NULL, 0)) != 0) return rc;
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
