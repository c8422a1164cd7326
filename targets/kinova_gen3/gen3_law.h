/*
 * gen3_law.h - the controller law of gen3_hold ("--law controller"): the interface between the
 * generic control loop (gen3_hold.c) and the generated src/gen3_law.c (exsce-gen --target
 * kinova_gen3), which holds the model's trajectory module and controller:
 *
 *   each cycle   setpoint = <prefix>_trajectory_sample(trajectory, now)       (q*, qd*, qdd*)
 *                tau      = <prefix>_controller(q, qd, &setpoint, &params)
 *
 * The set-point's sources: a trajectory file (--trajectory FILE, CSV with a time column), a
 * target (--target q1,...,q7: a rate-limited move there; default: the generation-time set-point
 * q*, <prefix>_controller_setpoint_default), and at run time the set-point frames
 * the bridge forwards from zenoh (gen3_law_set_target, also rate-limited); the parameters'
 * defaults are the generation-time values, --param NAME=v1,...,vn overrides them.
 * Times are gen3_hold's set-point clock: the robot's time (cycles x the cycle period), never
 * ahead of the wall clock since cycle 0 (--setpoint-clock robot: the robot's time alone).
 * Every function returning int returns 0 on success, -1 with a one-line message in err.
 */
#ifndef GEN3_LAW_H
#define GEN3_LAW_H

#include <stddef.h>

#define GEN3_LAW_NJ 7

/* an option of the law ("trajectory", "target", "param", "goal-tol"): 1 consumed,
   0 not the law's, -1 bad value (message in err) */
int gen3_law_option(const char *key, const char *value, char *err, size_t errlen);
/* check the options before the robot is touched (the trajectory file is read, targets are
   checked against the model's limits), with the velocity limits gen3_law_begin will get */
int gen3_law_check(const double velocity_limit[GEN3_LAW_NJ], double velocity_share, char *err, size_t errlen);
/* the loop starts at time now at the measured q: from there, follow the trajectory file, or
   move to the target (without either: to the generation-time set-point q*); the set-point's speeds stay within velocity_share x velocity_limit
   (the robot interface's limits, so that tracking never trips its protective stop) */
int gen3_law_begin(double now, const double q[GEN3_LAW_NJ], const double velocity_limit[GEN3_LAW_NJ],
                   double velocity_share, char *err, size_t errlen);
/* a new goal at run time (a set-point frame): a rate-limited move from the set-point of now;
   *arrival (may be NULL): when the set-point gets there */
int gen3_law_set_target(double now, const double q[GEN3_LAW_NJ], double *arrival, char *err, size_t errlen);
/* one cycle: sample the set-point at now, the controller's torques for the measured state */
void gen3_law_cycle(double now, const double q[GEN3_LAW_NJ], const double qd[GEN3_LAW_NJ],
                    double tau[GEN3_LAW_NJ]);
/* 1 when, as of the last cycle, q is within the goal tolerance of the goal and the set-point has
   arrived there (a trajectory file: its last waypoint); *since (may be NULL): the set-point clock
   time from which it stayed so (the "goal_time" of the report); else 0 */
int gen3_law_goal_reached(double *since);
/* the model's name of joint j (0-based), for the columns of gen3_hold's --log */
const char *gen3_law_joint_name(int j);
/* the parallel-jaw gripper of the law's model (its coordinate held in the controller's model, the
   gripper channel drives it): 1 and spec = {open, closed (m), maximum speed (m/s), maximum force (N)};
   0 without a gripper */
int gen3_law_gripper(double spec[4]);
/* the results as JSON members (no braces): tracking error, goal, goal_reached, ... */
int gen3_law_report(double now, const double q[GEN3_LAW_NJ], char *out, size_t outlen);

#endif
