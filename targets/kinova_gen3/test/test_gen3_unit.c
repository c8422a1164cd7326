/* test_gen3_unit.c - unit tests of the kinova_gen3 robif: CRC, frames, units, clamping, config,
 * config files, and the lifecycle against a scripted robot behind the transport vtable (mode
 * changes, a transport closed by its peer), plus the SLCAN transport on a pty whose peer closes.
 *   test_gen3_unit          run the checks (exit 0 when all pass)
 *   test_gen3_unit --dump   print reference frames as hex (compared with Python by the tests) */
#define _XOPEN_SOURCE 700
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "exsce_gen3.h"

static int failures = 0;
#define CHECK(cond)                                                          \
    do {                                                                     \
        if (!(cond)) {                                                       \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
            ++failures;                                                      \
        }                                                                    \
    } while (0)

static void reference_cmd(struct exsce_gen3_wire_cmd *c)
{
    int j;
    memset(c, 0, sizeof *c);
    c->frame_id = 65535;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        c->torque[j] = -1.5 + 0.25 * j;
        c->position[j] = 10.0f * (float)j + 0.5f;
        c->command_id[j] = 65535;
        c->flags[j] = EXSCE_GEN3_CMD_SERVO_ENABLE;
    }
}

static void reference_fb(struct exsce_gen3_wire_fb *f)
{
    int j;
    memset(f, 0, sizeof *f);
    f->frame_id = 42;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        f->position[j] = 359.75 - 30.0 * j;
        f->velocity[j] = 1.25f * (float)j;
        f->torque[j] = -2.0f + (float)j;
        f->command_id[j] = 42;
        f->status_flags[j] = EXSCE_GEN3_ST_SERVOING | EXSCE_GEN3_ST_MOTOR_INDEXED;
        f->fault_bank_a[j] = (uint16_t)j;
    }
    f->servoing_mode = EXSCE_GEN3_SERVOING_LOW_LEVEL;
    f->torque_mode_mask = 0x7F;
}

static void hex(const char *name, const uint8_t *d, size_t n)
{
    size_t i;
    printf("%s ", name);
    for (i = 0; i < n; ++i) printf("%02x", d[i]);
    printf("\n");
}

/* ---- a scripted robot behind the transport vtable ------------------------------------ */

struct fake_robot {
    uint8_t servoing, mask;          /* the robot's modes, as reported in every feedback */
    unsigned long steps;             /* distinct command frames stepped */
    unsigned long change_at;         /* at this step, before answering: apply the change below */
    int change_servoing;             /* 1: switch to single-level servoing (all actuators to position) */
    int change_actuator;             /* 1..7: this actuator to position mode */
    unsigned long changed_step;      /* the step the change happened at (0: not yet) */
    unsigned long nonzero_after;     /* non-zero torque commands stepped after the change */
    unsigned long zero_after;        /* zero-torque commands stepped after the change */
    int position_requests, single_level_requests;
    int closed;                      /* 1: the peer is gone: send and recv fail */
    unsigned long nonfinite_from;    /* from this step on: joint 4's velocity NaN, joint 2's position +Inf */
    unsigned long nonfinite_once;    /* only the first answer to this step is non-finite */
    unsigned long badid_from;        /* from this step on: actuator 5 echoes command id F+1 */
    unsigned long fault_from;        /* from this step on: actuator 2 reports a major fault */
    unsigned long fast_from;         /* from this step on: joint 5 turns at fast_deg_s */
    double fast_deg_s;
    int refuse_actuator;             /* 1..7: SetControlMode(TORQUE) of this actuator is rejected */
    unsigned wire;                   /* its wire version (0: EXSCE_GEN3_VERSION, float64) */
    unsigned long wire_mismatch;     /* frames of another wire version it was sent */
    unsigned long answers;           /* feedback sets sent (with retransmissions) */
    double torque[EXSCE_GEN3_NJ];    /* of the last CMD_TORQUE frame */
    uint16_t stepped_fid;
    int have_step;
    unsigned long grip_cmds;         /* gripper command frames (0x112) received */
    unsigned long grip_early;        /* ... of which came before the torque frame of their frame id */
    float grip_position;             /* the last gripper command's position, % */
    uint16_t grip_fid;               /* frame id of the last gripper command */
    long torque_fid;                 /* ... of the last torque frame (-1: none yet) */
    int grip_detected;               /* its feedback reports an object */
    struct { uint32_t id; uint8_t d[64]; size_t len; } q[32];
    unsigned qh, qt;
};

static void fake_push(struct fake_robot *f, uint32_t id, const uint8_t *d, size_t len)
{
    f->q[f->qt % 32].id = id;
    memcpy(f->q[f->qt % 32].d, d, len);
    f->q[f->qt % 32].len = len;
    f->qt++;
}

static int fake_open(void *ctx, const char *device, char *err, size_t errlen)
{
    (void)ctx; (void)device; (void)err; (void)errlen;
    return EXSCE_GEN3_TP_OK;
}

static unsigned fake_wire(const struct fake_robot *f) { return f->wire ? f->wire : EXSCE_GEN3_VERSION; }

static void fake_step(struct fake_robot *f, uint16_t fid)
{
    struct exsce_gen3_wire_fb fb;
    uint8_t p[64], v[64], st[64];
    int j, zero = 1;
    if (!f->have_step || fid != f->stepped_fid) {
        f->steps++;
        f->have_step = 1;
        f->stepped_fid = fid;
        if (f->change_at && f->steps == f->change_at) {
            if (f->change_servoing) {
                f->servoing = EXSCE_GEN3_SERVOING_SINGLE_LEVEL;
                f->mask = 0;
            }
            if (f->change_actuator) f->mask &= (uint8_t)~(1u << (f->change_actuator - 1));
            f->changed_step = f->steps;
        }
        for (j = 0; j < EXSCE_GEN3_NJ; ++j)
            if (f->torque[j] != 0.0) zero = 0;
        if (f->changed_step && f->steps > f->changed_step) {
            if (zero) f->zero_after++;
            else f->nonzero_after++;
        }
    }
    memset(&fb, 0, sizeof fb);
    fb.frame_id = fid;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        fb.position[j] = 10.0 * j + 5.0;
        fb.torque[j] = (float)f->torque[j];
        fb.command_id[j] = fid;
        fb.status_flags[j] = EXSCE_GEN3_ST_SERVOING | EXSCE_GEN3_ST_MOTOR_INDEXED;
    }
    f->answers++;
    if ((f->nonfinite_from && f->steps >= f->nonfinite_from) || (f->nonfinite_once && f->steps == f->nonfinite_once)) {
        fb.velocity[3] = (float)NAN;
        fb.position[1] = INFINITY;
        if (f->nonfinite_once) f->nonfinite_once = 0;
    }
    if (f->badid_from && f->steps >= f->badid_from) fb.command_id[4] = (uint16_t)(fid + 1u);
    if (f->fault_from && f->steps >= f->fault_from) fb.status_flags[1] |= EXSCE_GEN3_ST_MAJOR_FAULT;
    if (f->fast_from && f->steps >= f->fast_from) fb.velocity[4] = (float)f->fast_deg_s;
    fb.servoing_mode = f->servoing;
    fb.torque_mode_mask = f->mask;
    exsce_gen3_encode_fb_v(&fb, fake_wire(f), p, v, st);
    if (f->grip_cmds) { /* the gripper's feedback first: the controller has it when the cycle's feedback is read */
        struct exsce_gen3_wire_gripper g;
        uint8_t gb[24];
        memset(&g, 0, sizeof g);
        g.frame_id = fid;
        g.position = f->grip_position;
        g.force = 12.5f;
        g.motor_id = 1;
        g.flags = (uint8_t)(EXSCE_GEN3_GRIP_ST_COMMANDED | (f->grip_detected ? EXSCE_GEN3_GRIP_ST_DETECTED : 0u));
        exsce_gen3_encode_gripper(EXSCE_GEN3_ID_FB_GRIPPER, &g, gb);
        fake_push(f, EXSCE_GEN3_ID_FB_GRIPPER, gb, 24);
    }
    fake_push(f, EXSCE_GEN3_ID_FB_POS, p, 64);
    fake_push(f, EXSCE_GEN3_ID_FB_VT, v, 64);
    fake_push(f, EXSCE_GEN3_ID_FB_STATUS, st, 64);
}

static int fake_send(void *ctx, uint32_t id, const uint8_t *data, size_t len)
{
    struct fake_robot *f = (struct fake_robot *)ctx;
    uint16_t fid;
    if (f->closed) {
        errno = 0; /* like a pty write after the peer is gone: nothing useful in errno */
        return EXSCE_GEN3_TP_ERROR;
    }
    if (id == EXSCE_GEN3_ID_CFG_REQ) {
        struct exsce_gen3_wire_cfg c;
        uint8_t out[16];
        if (exsce_gen3_decode_cfg(id, data, len, &c) != EXSCE_GEN3_DEC_OK) return EXSCE_GEN3_TP_OK;
        if (c.version != fake_wire(f)) {
            f->wire_mismatch++;
            c.result = EXSCE_GEN3_RES_WIRE_MISMATCH;
            exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REP, &c, fake_wire(f), out);
            fake_push(f, EXSCE_GEN3_ID_CFG_REP, out, 16);
            return EXSCE_GEN3_TP_OK;
        }
        if (c.op == EXSCE_GEN3_OP_SET_SERVOING_MODE) {
            f->servoing = c.value;
            if (c.value != EXSCE_GEN3_SERVOING_LOW_LEVEL) {
                f->mask = 0;
                f->single_level_requests++;
            }
        } else if (c.op == EXSCE_GEN3_OP_SET_CONTROL_MODE && c.device >= 1 && c.device <= EXSCE_GEN3_NJ) {
            if (c.value == EXSCE_GEN3_CONTROL_TORQUE && c.device == f->refuse_actuator) {
                c.result = EXSCE_GEN3_RES_REJECTED;
                exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REP, &c, fake_wire(f), out);
                fake_push(f, EXSCE_GEN3_ID_CFG_REP, out, 16);
                return EXSCE_GEN3_TP_OK;
            }
            if (c.value == EXSCE_GEN3_CONTROL_TORQUE) f->mask |= (uint8_t)(1u << (c.device - 1));
            else {
                f->mask &= (uint8_t)~(1u << (c.device - 1));
                f->position_requests++;
            }
        }
        c.result = EXSCE_GEN3_RES_OK;
        exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REP, &c, fake_wire(f), out);
        fake_push(f, EXSCE_GEN3_ID_CFG_REP, out, 16);
    } else if (id == EXSCE_GEN3_ID_CMD_GRIPPER) {
        struct exsce_gen3_wire_gripper g;
        if (exsce_gen3_decode_gripper(id, data, len, &g) != EXSCE_GEN3_DEC_OK) return EXSCE_GEN3_TP_OK;
        f->grip_cmds++;
        if ((long)g.frame_id != f->torque_fid) f->grip_early++;
        f->grip_fid = g.frame_id;
        f->grip_position = g.position;
    } else if (id == EXSCE_GEN3_ID_CMD_TORQUE || id == EXSCE_GEN3_ID_CMD_AUX) {
        int rc = exsce_gen3_check_cyclic_v(id, data, len, fake_wire(f), &fid);
        if (rc == EXSCE_GEN3_DEC_MISMATCH) f->wire_mismatch++;
        if (rc != EXSCE_GEN3_DEC_OK) return EXSCE_GEN3_TP_OK;
        if (id == EXSCE_GEN3_ID_CMD_TORQUE) {
            exsce_gen3_decode_cmd_torque(data, f->torque);
            f->torque_fid = fid;
        }
        else fake_step(f, fid);
    }
    return EXSCE_GEN3_TP_OK;
}

static int fake_recv(void *ctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s)
{
    struct fake_robot *f = (struct fake_robot *)ctx;
    (void)timeout_s;
    if (f->closed) {
        errno = 0;
        return EXSCE_GEN3_TP_ERROR;
    }
    if (f->qh == f->qt) return EXSCE_GEN3_TP_TIMEOUT;
    *id = f->q[f->qh % 32].id;
    *len = f->q[f->qh % 32].len;
    memcpy(data, f->q[f->qh % 32].d, *len);
    f->qh++;
    return EXSCE_GEN3_TP_OK;
}

static void fake_close(void *ctx) { (void)ctx; }

static const char *fake_error(void *ctx)
{
    return ((struct fake_robot *)ctx)->closed ? "device closed by its peer (bridge gone?)" : "";
}

static void fake_transport(struct exsce_gen3_transport *tp, struct fake_robot *f);

/* configure, connect and start against the fake; then up to `cycles` read/write cycles of a
   constant 1 N.m; returns the first non-OK code (or OK) and the number of cycles read */
static int run_fake_with(struct exsce_gen3 *r, struct fake_robot *f, int cycles, int *done, const char *extra_key,
                         const char *extra_value)
{
    char *args[] = {"x", "--device", "fake", "--watchdog-ms", "200", NULL, NULL};
    struct exsce_gen3_transport tp;
    double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ], cmd[EXSCE_GEN3_NJ];
    int rc, c, j, argc = 5;
    if (extra_key) {
        args[argc++] = (char *)extra_key;
        args[argc++] = (char *)extra_value;
    }
    *done = 0;
    f->servoing = EXSCE_GEN3_SERVOING_SINGLE_LEVEL;
    fake_transport(&tp, f);
    if ((rc = exsce_gen3_configure(r, argc, args, NULL, NULL)) != EXSCE_GEN3_OK) return rc;
    exsce_gen3_set_transport(r, &tp);
    if ((rc = exsce_gen3_connect(r)) != EXSCE_GEN3_OK) return rc;
    if ((rc = exsce_gen3_start(r)) != EXSCE_GEN3_OK) return rc;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) cmd[j] = 1.0;
    for (c = 0; c < cycles; ++c) {
        if ((rc = exsce_gen3_read(r, q, qd, tau)) != EXSCE_GEN3_OK) return rc;
        ++*done;
        if ((rc = exsce_gen3_write(r, cmd)) != EXSCE_GEN3_OK) return rc;
    }
    return exsce_gen3_read(r, q, qd, tau);
}

static int run_fake(struct exsce_gen3 *r, struct fake_robot *f, int cycles, int *done)
{
    return run_fake_with(r, f, cycles, done, NULL, NULL);
}

static void fake_transport(struct exsce_gen3_transport *tp, struct fake_robot *f)
{
    tp->name = "fake";
    tp->ctx = f;
    tp->open = fake_open;
    tp->send = fake_send;
    tp->recv = fake_recv;
    tp->close = fake_close;
    tp->error = fake_error;
}

static int all_zero(const double *v)
{
    int j;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j)
        if (v[j] != 0.0) return 0;
    return 1;
}

/* every safety stop of the robif against the scripted robot: the code, the message, the
   zero-torque frame last on the robot, and the actuators back in position mode */
static void test_safety_stops_against_a_scripted_robot(void)
{
    static struct exsce_gen3 r;
    static struct fake_robot f;
    int rc, done;

    /* non-finite feedback is rejected (counted), never used: persistent, the watchdog stops */
    memset(&f, 0, sizeof f);
    f.nonfinite_from = 10;
    rc = run_fake(&r, &f, 1000, &done);
    CHECK(rc == EXSCE_GEN3_E_WATCHDOG && done == 8 && r.stats.nonfinite_fb >= 2 && r.stats.bad_command_id == 0);
    CHECK(strstr(r.message, "watchdog: no valid feedback for frame") != NULL);
    CHECK(r.state == 3 && all_zero(f.torque) && all_zero(r.tau_cmd) && f.mask == 0 && f.position_requests == 7);
    CHECK(isfinite(r.q[1]) && isfinite(r.qd[3]));
    exsce_gen3_shutdown(&r);
    /* once: rejected, the retransmission's good answer is taken, the run goes on */
    memset(&f, 0, sizeof f);
    f.nonfinite_once = 10;
    rc = run_fake(&r, &f, 50, &done);
    CHECK(rc == EXSCE_GEN3_OK && done == 50 && r.stats.nonfinite_fb == 1 && r.stats.retransmits >= 1);
    CHECK(exsce_gen3_stop(&r) == EXSCE_GEN3_OK && r.error == 0);
    exsce_gen3_shutdown(&r);

    /* feedback echoing a wrong command id: rejected, counted, the watchdog stops */
    memset(&f, 0, sizeof f);
    f.badid_from = 10;
    rc = run_fake(&r, &f, 1000, &done);
    CHECK(rc == EXSCE_GEN3_E_WATCHDOG && done == 8 && r.stats.bad_command_id >= 2 && r.stats.nonfinite_fb == 0);
    CHECK(r.state == 3 && all_zero(f.torque) && f.mask == 0);
    exsce_gen3_shutdown(&r);

    /* a major fault of actuator 2: stop on that very feedback */
    memset(&f, 0, sizeof f);
    f.fault_from = 10;
    rc = run_fake(&r, &f, 1000, &done);
    CHECK(rc == EXSCE_GEN3_E_FAULT && done == 8 && r.error == EXSCE_GEN3_E_FAULT);
    CHECK(strstr(r.message, "actuator 2 reports a major fault") != NULL);
    CHECK(f.nonzero_after == 0 && all_zero(f.torque) && f.mask == 0 && f.single_level_requests == 1);
    exsce_gen3_shutdown(&r);

    /* the velocity limit: joint 5 at 11.5 deg/s (0.2 rad/s) is within the model's 1.2218 rad/s,
       over a configured 0.1 rad/s */
    memset(&f, 0, sizeof f);
    f.fast_from = 10;
    f.fast_deg_s = 11.459155902616464;
    rc = run_fake(&r, &f, 50, &done);
    CHECK(rc == EXSCE_GEN3_OK && done == 50);
    CHECK(exsce_gen3_stop(&r) == EXSCE_GEN3_OK);
    exsce_gen3_shutdown(&r);
    memset(&f, 0, sizeof f);
    f.fast_from = 10;
    f.fast_deg_s = 11.459155902616464;
    rc = run_fake_with(&r, &f, 1000, &done, "--velocity-limits", "1,1,1,1,0.1,1,1");
    CHECK(rc == EXSCE_GEN3_E_VELOCITY && done == 8);
    CHECK(strstr(r.message, "protective stop: joint 5 speed 0.2000 rad/s over its limit 0.1000") != NULL);
    CHECK(all_zero(f.torque) && f.mask == 0);
    exsce_gen3_shutdown(&r);

    /* the robot refuses torque mode for actuator 7 at start: fault, and 1-6 are put back */
    memset(&f, 0, sizeof f);
    f.refuse_actuator = 7;
    rc = run_fake(&r, &f, 10, &done);
    CHECK(rc == EXSCE_GEN3_E_FAULT && done == 0 && r.error == EXSCE_GEN3_E_FAULT);
    CHECK(strstr(r.message, "torque mode on actuator 7: rejected by the robot") != NULL);
    CHECK(r.state == 3 && f.mask == 0 && f.position_requests == 7 && f.single_level_requests == 1);
    CHECK(all_zero(f.torque));
    exsce_gen3_shutdown(&r);

    /* infinite commands stop like NaN: +Inf and -Inf */
    {
        double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ], cmd[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
        int k;
        for (k = 0; k < 2; ++k) {
            unsigned long steps;
            memset(&f, 0, sizeof f);
            rc = run_fake(&r, &f, 5, &done);
            CHECK(rc == EXSCE_GEN3_OK);
            steps = f.steps;
            cmd[k ? 6 : 2] = k ? -INFINITY : INFINITY;
            rc = exsce_gen3_write(&r, cmd);
            CHECK(rc == EXSCE_GEN3_E_NONFINITE && r.error == EXSCE_GEN3_E_NONFINITE);
            CHECK(strstr(r.message, k ? "non-finite torque on joint 7" : "non-finite torque on joint 3") != NULL);
            CHECK(f.steps == steps + 1 && all_zero(f.torque) && f.mask == 0); /* only the zero frame went out */
            CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_E_NONFINITE); /* the error sticks */
            cmd[k ? 6 : 2] = 0.0;
            exsce_gen3_shutdown(&r);
        }
    }
}

/* API misuse: each wrong call returns E_STATE, names the call, and sends nothing */
static void test_api_misuse_is_e_state(void)
{
    static struct exsce_gen3 r;
    static struct fake_robot f;
    static char *args[] = {"x", "--device", "fake"};
    struct exsce_gen3_transport tp;
    double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ], cmd[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
    unsigned long steps;
    memset(&f, 0, sizeof f);
    f.servoing = EXSCE_GEN3_SERVOING_SINGLE_LEVEL;
    fake_transport(&tp, &f);
    CHECK(exsce_gen3_configure(&r, 3, args, NULL, NULL) == EXSCE_GEN3_OK);
    exsce_gen3_set_transport(&r, &tp);
    CHECK(exsce_gen3_start(&r) == EXSCE_GEN3_E_STATE && strstr(r.message, "start: not connected"));
    CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_E_STATE && strstr(r.message, "read: not started"));
    CHECK(exsce_gen3_write(&r, cmd) == EXSCE_GEN3_E_STATE && strstr(r.message, "write: not started"));
    CHECK(f.steps == 0 && r.stats.cfg_requests == 0);
    CHECK(exsce_gen3_connect(&r) == EXSCE_GEN3_OK);
    CHECK(exsce_gen3_connect(&r) == EXSCE_GEN3_E_STATE && strstr(r.message, "connect: not in the configured state"));
    CHECK(exsce_gen3_write(&r, cmd) == EXSCE_GEN3_E_STATE && f.steps == 0);
    CHECK(exsce_gen3_start(&r) == EXSCE_GEN3_OK && f.mask == 0x7F);
    CHECK(exsce_gen3_start(&r) == EXSCE_GEN3_E_STATE);
    CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_OK);
    CHECK(exsce_gen3_write(&r, cmd) == EXSCE_GEN3_OK);
    steps = f.steps;
    CHECK(exsce_gen3_write(&r, cmd) == EXSCE_GEN3_E_STATE);
    CHECK(strstr(r.message, "write: the previous command was not read yet") != NULL);
    CHECK(f.steps == steps && r.error == 0); /* nothing sent; no safety stop latched */
    CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_OK);
    CHECK(exsce_gen3_stop(&r) == EXSCE_GEN3_OK && f.mask == 0 && f.single_level_requests == 1);
    CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_E_STATE && exsce_gen3_write(&r, cmd) == EXSCE_GEN3_E_STATE);
    exsce_gen3_shutdown(&r);
}

static void test_lifecycle_against_a_scripted_robot(void)
{
    static struct exsce_gen3 r;
    static struct fake_robot f;
    int rc, done;

    /* all well: 50 cycles, an orderly stop (which changes the modes itself) without an error */
    memset(&f, 0, sizeof f);
    rc = run_fake(&r, &f, 50, &done);
    CHECK(rc == EXSCE_GEN3_OK && done == 50 && f.mask == 0x7F && f.servoing == EXSCE_GEN3_SERVOING_LOW_LEVEL);
    CHECK(exsce_gen3_stop(&r) == EXSCE_GEN3_OK && r.error == 0);
    CHECK(f.mask == 0 && f.position_requests == 7 && f.single_level_requests == 1);
    exsce_gen3_shutdown(&r);

    /* another client switches the robot to single-level servoing at step 10 (the two start
       exchanges are steps 1 and 2, the first read returns their state, so cycle 9 reads step
       10): read() of that very frame stops, and the robot gets a zero-torque frame next */
    memset(&f, 0, sizeof f);
    f.change_at = 10;
    f.change_servoing = 1;
    rc = run_fake(&r, &f, 1000, &done);
    CHECK(rc == EXSCE_GEN3_E_MODE && r.error == EXSCE_GEN3_E_MODE && done == 8);
    CHECK(strstr(r.message, "robot left torque mode: servoing mode changed to single-level") != NULL);
    CHECK(r.state == 3 && f.nonzero_after == 0 && f.zero_after == 1);
    CHECK(r.tau_cmd[0] == 0.0 && r.tau_cmd[6] == 0.0);
    fprintf(stderr, "(expected above: the servoing-mode stop)\n");
    exsce_gen3_shutdown(&r);

    /* actuator 3 alone drops to position mode */
    memset(&f, 0, sizeof f);
    f.change_at = 20;
    f.change_actuator = 3;
    rc = run_fake(&r, &f, 1000, &done);
    CHECK(rc == EXSCE_GEN3_E_MODE && done == 18);
    CHECK(strstr(r.message, "robot left torque mode: actuator 3 no longer in torque mode") != NULL);
    CHECK(f.nonzero_after == 0 && f.zero_after == 1 && f.position_requests == 7 && f.single_level_requests == 1);
    fprintf(stderr, "(expected above: the actuator-3 stop)\n");
    exsce_gen3_shutdown(&r);

    /* the peer closes the transport mid-run (errno tells nothing): a message in words, the
       transport-failure code, and the stop path ran (state stopped) */
    memset(&f, 0, sizeof f);
    f.change_at = 0;
    {
        double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ];
        static const double zero[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
        rc = run_fake(&r, &f, 5, &done);
        CHECK(rc == EXSCE_GEN3_OK);
        CHECK(exsce_gen3_write(&r, zero) == EXSCE_GEN3_OK);
        f.closed = 1;
        errno = 0;
        rc = exsce_gen3_read(&r, q, qd, tau);
        CHECK(rc == EXSCE_GEN3_E_IO && r.state == 3);
        CHECK(strstr(r.message, "receive failed: device closed by its peer (bridge gone?)") != NULL);
        CHECK(strstr(r.message, "Success") == NULL);
        fprintf(stderr, "(expected above: the closed-transport stop)\n");
    }
    exsce_gen3_shutdown(&r);
}

/* the gripper frames (0x112, 0x213): encode/decode, the checks, and the channel against the scripted robot */
static void test_gripper_channel(void)
{
    static struct exsce_gen3 r;
    static struct fake_robot f;
    struct exsce_gen3_wire_gripper g, h;
    uint8_t b[24];
    int rc, done;

    memset(&g, 0, sizeof g);
    g.frame_id = 513;
    g.position = 37.5f;
    g.velocity = 100.0f;
    g.force = 17.0f;
    g.motor_id = 1;
    g.flags = EXSCE_GEN3_GRIP_CMD_ENABLE;
    exsce_gen3_encode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, &g, b);
    CHECK(b[0] == EXSCE_GEN3_MAGIC && b[1] == EXSCE_GEN3_GRIPPER_VERSION && b[18] == 0 && b[21] == 0);
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, b, 24, &h) == EXSCE_GEN3_DEC_OK);
    CHECK(h.frame_id == 513 && h.position == 37.5f && h.velocity == 100.0f && h.force == 17.0f && h.flags == 1);
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_FB_GRIPPER, b, 24, &h) == EXSCE_GEN3_DEC_CORRUPT); /* CRC has the id */
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_TORQUE, b, 24, &h) == EXSCE_GEN3_DEC_FOREIGN);
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, b, 23, &h) == EXSCE_GEN3_DEC_CORRUPT);
    b[5] ^= 0x10;
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, b, 24, &h) == EXSCE_GEN3_DEC_CORRUPT);
    g.force = (float)NAN; /* a well-formed frame with a NaN is refused too */
    exsce_gen3_encode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, &g, b);
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, b, 24, &h) == EXSCE_GEN3_DEC_CORRUPT);
    g.force = 17.0f;
    exsce_gen3_encode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, &g, b);
    b[1] = 2; /* another layout version */
    CHECK(exsce_gen3_decode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, b, 24, &h) == EXSCE_GEN3_DEC_CORRUPT);

    /* bounds: just inside and just outside [0, 100] %, NaN */
    memset(&r, 0, sizeof r);
    CHECK(exsce_gen3_set_gripper(&r, 0.0, 100.0, 100.0) == EXSCE_GEN3_OK);
    CHECK(exsce_gen3_set_gripper(&r, 100.0 + 1e-9, 50.0, 50.0) == EXSCE_GEN3_E_CONFIG);
    CHECK(exsce_gen3_set_gripper(&r, 50.0, -1e-9, 50.0) == EXSCE_GEN3_E_CONFIG);
    CHECK(exsce_gen3_set_gripper(&r, 50.0, 50.0, NAN) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "[0, 100]") != NULL);

    /* without the channel no gripper frame goes out and none comes back */
    memset(&f, 0, sizeof f);
    rc = run_fake(&r, &f, 5, &done);
    CHECK(rc == EXSCE_GEN3_OK && f.grip_cmds == 0 && !exsce_gen3_gripper_feedback(&r, &h));
    exsce_gen3_stop(&r);
    exsce_gen3_shutdown(&r);

    /* with it: every command set carries 0x112 first, with the cycle's frame id; the feedback is kept */
    memset(&f, 0, sizeof f);
    memset(&r, 0, sizeof r);
    {
        char *args[] = {"x", "--device", "fake", "--watchdog-ms", "200", NULL};
        struct exsce_gen3_transport tp;
        double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ];
        static const double zero[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
        int c;
        f.servoing = EXSCE_GEN3_SERVOING_SINGLE_LEVEL;
        f.grip_detected = 1;
        f.torque_fid = -1;
        fake_transport(&tp, &f);
        CHECK(exsce_gen3_configure(&r, 5, args, NULL, NULL) == EXSCE_GEN3_OK);
        exsce_gen3_set_transport(&r, &tp);
        CHECK(exsce_gen3_set_gripper(&r, 62.5, 40.0, 10.0) == EXSCE_GEN3_OK);
        CHECK(exsce_gen3_connect(&r) == EXSCE_GEN3_OK && exsce_gen3_start(&r) == EXSCE_GEN3_OK);
        for (c = 0; c < 10; ++c) {
            CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_OK);
            CHECK(exsce_gen3_write(&r, zero) == EXSCE_GEN3_OK);
        }
        CHECK(exsce_gen3_read(&r, q, qd, tau) == EXSCE_GEN3_OK);
        CHECK(f.grip_cmds >= 10 && f.grip_early == f.grip_cmds && f.grip_fid == r.frame_id);
        CHECK(f.grip_position == 62.5f);
        CHECK(exsce_gen3_gripper_feedback(&r, &h) == 1 && h.frame_id == r.frame_id && h.position == 62.5f);
        CHECK((h.flags & EXSCE_GEN3_GRIP_ST_DETECTED) && h.force == 12.5f && r.stats.gripper_feedback >= 10);
        CHECK(r.stats.gripper_rejected == 0 && r.stats.foreign == 0);
        exsce_gen3_stop(&r);
        exsce_gen3_shutdown(&r);
    }
}

/* the SLCAN transport on a pty slave (device mode, as with `exsce-hil up`) whose master closes */
static void test_slcan_peer_closed(void)
{
    struct exsce_gen3_transport tp;
    static struct exsce_gen3_slcan sl;
    char err[300];
    uint32_t id;
    uint8_t d[64];
    size_t len;
    int m = posix_openpt(O_RDWR | O_NOCTTY), rc;
    const char *slave;
    CHECK(m >= 0 && grantpt(m) == 0 && unlockpt(m) == 0 && (slave = ptsname(m)) != NULL);
    if (m < 0 || !slave) return;
    exsce_gen3_slcan_transport(&tp, &sl, 0);
    CHECK(tp.open(tp.ctx, slave, err, sizeof err) == EXSCE_GEN3_TP_OK);
    CHECK(write(m, "b2100\r", 6) == 6); /* one frame first: it is still delivered */
    rc = tp.recv(tp.ctx, &id, d, &len, 1.0);
    CHECK(rc == EXSCE_GEN3_TP_OK && id == 0x210 && len == 0);
    close(m);
    errno = 0;
    rc = tp.recv(tp.ctx, &id, d, &len, 1.0);
    CHECK(rc == EXSCE_GEN3_TP_ERROR);
    CHECK(tp.error && strstr(tp.error(tp.ctx), "closed by its peer") != NULL);
    CHECK(tp.send(tp.ctx, 0x110, d, 8) == EXSCE_GEN3_TP_ERROR && strstr(tp.error(tp.ctx), "closed by its peer"));
    tp.close(tp.ctx);
}

/* ---- configuration files ------------------------------------------------------------- */

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    CHECK(f != NULL);
    if (!f) return;
    fputs(text, f);
    fclose(f);
}

static int configure_with(struct exsce_gen3 *r, const char *file, const char *a1, const char *a2, const char *a3)
{
    char *args[8];
    int n = 0;
    args[n++] = "x";
    args[n++] = "--device";
    args[n++] = "d";
    if (file) {
        args[n++] = "--config";
        args[n++] = (char *)file;
    }
    if (a1) args[n++] = (char *)a1;
    if (a2) args[n++] = (char *)a2;
    if (a3) args[n++] = (char *)a3;
    return exsce_gen3_configure(r, n, args, NULL, NULL);
}

static void test_config_files_and_limits(void)
{
    static struct exsce_gen3 r;
    static char text[80000];
    char dir[] = "/tmp/gen3-unit-XXXXXX", path[64], fifo[64];
    static const char *const not_decimal[] = {"0x10", "0X10", "0x1p4", "inf", "nan", "infinity", "+16", "1e",
                                              "16ms", "-", ".", ""};
    static const char *const decimal[] = {"16", "16.", "16.0", "1.6e1", "1.6E+1", "160e-1", ".016e3"};
    size_t n;
    int i;
    if (!mkdtemp(dir)) {
        CHECK(0);
        return;
    }
    snprintf(path, sizeof path, "%s/robot.conf", dir);

    /* a long comment is one comment, whatever text sits at its end (it used to be split at
       511 characters and its tail read as an option) */
    text[0] = '#';
    for (n = 1; n < 510; ++n) text[n] = 'x';
    snprintf(text + n, sizeof text - n, "watchdog-ms = 5\nretransmit-ms = 7\n");
    write_file(path, text);
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_OK);
    CHECK(r.cfg.watchdog_s == 0.5 && r.cfg.retransmit_s == 0.007);
    /* a line of 1024 characters is read whole; 1025 is an error naming the line */
    memset(text, ' ', 1100);
    memcpy(text, "# ok\nwatchdog-ms = 250", 22);
    text[1024 + 5] = '\n';
    text[1024 + 6] = '\0';
    write_file(path, text);
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_OK && r.cfg.watchdog_s == 0.25);
    text[1024 + 5] = ' ';
    text[1024 + 6] = '\n';
    text[1024 + 7] = '\0';
    write_file(path, text);
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "robot.conf:2: line longer than 1024 characters") != NULL);
    /* not a regular file: refused unopened (/dev/zero used to loop forever, a FIFO without a
       writer to block in open() forever) */
    CHECK(configure_with(&r, "/dev/zero", NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "/dev/zero: not a regular file (a character device)") != NULL);
    snprintf(fifo, sizeof fifo, "%s/fifo", dir);
    CHECK(mkfifo(fifo, 0600) == 0);
    CHECK(configure_with(&r, fifo, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "fifo: not a regular file (a FIFO)") != NULL);
    unlink(fifo);
    /* not text: control bytes */
    write_file(path, "# fine\nwatchdog-ms = 100\x01\n");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG && strstr(r.message, ":2: control"));
    /* too large */
    for (n = 0, i = 0; n + 10 < sizeof text && i < 7000; ++i, n += 10) memcpy(text + n, "#23456789\n", 10);
    text[n] = '\0';
    write_file(path, text);
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG && strstr(r.message, "larger than 65536"));
    /* a directory */
    CHECK(configure_with(&r, dir, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG && strstr(r.message, "(a directory)"));
    /* each key once ('_' and '-' are the same); param once per member */
    write_file(path, "watchdog-ms = 100\n# again\nwatchdog_ms = 200\n");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "robot.conf:3: 'watchdog_ms' is set twice (first on line 1)") != NULL);
    write_file(path, "watchdog-ms = 100\nretransmit-ms = 5\n");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_OK);
    /* decimal numbers only, in files and on the command line */
    for (i = 0; i < (int)(sizeof not_decimal / sizeof not_decimal[0]); ++i) {
        snprintf(text, sizeof text, "watchdog-ms = %s\n", not_decimal[i]);
        write_file(path, text);
        CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
        CHECK(strstr(r.message, "robot.conf:1: watchdog-ms: expected milliseconds") != NULL);
        CHECK(configure_with(&r, NULL, "--retransmit-ms", not_decimal[i], NULL) == EXSCE_GEN3_E_CONFIG);
    }
    CHECK(configure_with(&r, NULL, "--velocity-limits", "1,1,1,1,1,1,0x1", NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(configure_with(&r, NULL, "--velocity-limits", "1, 1,1,1 ,1,1e-1,.5", NULL) == EXSCE_GEN3_OK);
    CHECK(r.cfg.velocity_limit[5] == 0.1 && r.cfg.velocity_limit[6] == 0.5);
    for (i = 0; i < (int)(sizeof decimal / sizeof decimal[0]); ++i) {
        CHECK(configure_with(&r, NULL, "--watchdog-ms", decimal[i], NULL) == EXSCE_GEN3_OK);
        CHECK(r.cfg.watchdog_s == 0.016);
    }
    /* CRLF line ends and no final newline are fine */
    write_file(path, "watchdog-ms = 300\r\nretransmit-ms = 3");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_OK && r.cfg.watchdog_s == 0.3 &&
          r.cfg.retransmit_s == 0.003);

    /* limits: the shipped model header holds the Gen3 hardware limits; config may only tighten */
    CHECK(exsce_gen3_model_torque_limit[0] == 39.0 && exsce_gen3_model_torque_limit[6] == 9.0);
    CHECK(exsce_gen3_model_velocity_limit[0] == 1.3963 && exsce_gen3_model_velocity_limit[6] == 1.2218);
    write_file(path, "torque-limits = 1000,39,39,39,9,9,9\n");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "robot.conf:1: torque-limits: joint 1: 1000 N.m is above the model's limit 39 N.m"));
    CHECK(configure_with(&r, NULL, "--velocity-limits", "1,1,1,1,1,1,100", NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "command line: velocity-limits: joint 7: 100 rad/s is above the model's limit 1.2218"));
    CHECK(configure_with(&r, NULL, "--velocity-limits", "1,1,1,1,1,1,1.2218", NULL) == EXSCE_GEN3_OK);
    CHECK(r.cfg.velocity_limit[0] == 1.0 && r.cfg.velocity_limit[6] == 1.2218);
    /* the loud override, before or after the file */
    fprintf(stderr, "(expected below: three loosening warnings)\n");
    CHECK(configure_with(&r, path, "--allow-loosening-limits", NULL, NULL) == EXSCE_GEN3_OK);
    CHECK(r.cfg.torque_limit[0] == 1000.0 && r.cfg.allow_loosening_limits == 1);
    CHECK(configure_with(&r, NULL, "--velocity-limits", "1,1,1,1,1,1,100", "--allow-loosening-limits") ==
          EXSCE_GEN3_OK && r.cfg.velocity_limit[6] == 100.0);
    write_file(path, "allow-loosening-limits = 1\ntorque-limits = 1000,39,39,39,9,9,9\n");
    CHECK(configure_with(&r, path, NULL, NULL, NULL) == EXSCE_GEN3_E_CONFIG && strstr(r.message, "only as the"));

    /* the watchdog: at most 1000 ms; up to 10 s with the override; a 10-minute one never */
    CHECK(configure_with(&r, NULL, "--watchdog-ms", "1000", NULL) == EXSCE_GEN3_OK && r.cfg.watchdog_s == 1.0);
    CHECK(configure_with(&r, NULL, "--watchdog-ms", "600000", NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "watchdog-ms") != NULL);
    CHECK(configure_with(&r, NULL, "--watchdog-ms", "1001", NULL) == EXSCE_GEN3_E_CONFIG);
    CHECK(strstr(r.message, "above the maximum of 1000 ms") != NULL);
    CHECK(configure_with(&r, NULL, "--watchdog-ms", "8000", "--allow-loosening-limits") == EXSCE_GEN3_OK);
    CHECK(configure_with(&r, NULL, "--watchdog-ms", "600000", "--allow-loosening-limits") == EXSCE_GEN3_E_CONFIG);
    CHECK(configure_with(&r, NULL, "--request-timeout-ms", "600000", NULL) == EXSCE_GEN3_E_CONFIG);

    unlink(path);
    rmdir(dir);
}

/* the float32 wire format (version 2): frames, round trips, and a lifecycle against a robot
   speaking it; a mismatch of the two sides fails connect with a message naming it */
static void test_wire_float32(void)
{
    static struct exsce_gen3 r;
    static struct fake_robot f;
    struct exsce_gen3_wire_cmd c;
    struct exsce_gen3_wire_fb fb, g;
    struct exsce_gen3_wire_cfg cfg, back;
    uint8_t t[64], a[64], p[64], v[64], s[64], k[16];
    double torque[EXSCE_GEN3_NJ];
    uint16_t fid = 0;
    int j, rc, done, zeros = 1;

    reference_cmd(&c);
    c.torque[2] = 0.1; /* not a binary32 number: rounded on the wire */
    exsce_gen3_encode_cmd_v(&c, EXSCE_GEN3_VERSION_F32, t, a);
    CHECK(t[1] == EXSCE_GEN3_VERSION_F32 && a[1] == EXSCE_GEN3_VERSION_F32);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, EXSCE_GEN3_VERSION_F32, &fid) ==
              EXSCE_GEN3_DEC_OK && fid == 65535);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_CMD_AUX, a, 64, EXSCE_GEN3_VERSION_F32, &fid) == EXSCE_GEN3_DEC_OK);
    /* the other side's version: a mismatch, never decoded as its own layout */
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, &fid) == EXSCE_GEN3_DEC_MISMATCH);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, EXSCE_GEN3_VERSION, &fid) ==
              EXSCE_GEN3_DEC_MISMATCH);
    t[9] ^= 1; /* a corrupted frame stays corrupt, whatever its version byte says */
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, EXSCE_GEN3_VERSION_F32, &fid) ==
              EXSCE_GEN3_DEC_CORRUPT);
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, &fid) == EXSCE_GEN3_DEC_CORRUPT);
    t[9] ^= 1;
    exsce_gen3_decode_cmd_torque(t, torque);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        CHECK(torque[j] == (double)exsce_gen3_f32_toward_zero(c.torque[j]));
        CHECK(exsce_gen3_get_f32(t + 4 + 4 * j) == (float)torque[j]); /* binary32 at 4 + 4j */
        if (j != 2) CHECK(torque[j] == c.torque[j]);                   /* binary32 numbers pass exactly */
    }
    /* 0.1 is not a binary32 number: the nearest is 0.100000001, above it; toward zero 0.0999999940 */
    CHECK(torque[2] < 0.1 && 0.1 - torque[2] < 1e-8 && (float)0.1 > 0.1);
    CHECK(exsce_gen3_f32_toward_zero(-0.1) == -(float)torque[2] && exsce_gen3_f32_toward_zero(39.0) == 39.0f);
    CHECK(isnan(exsce_gen3_f32_toward_zero(NAN)) && isinf(exsce_gen3_f32_toward_zero(INFINITY)));
    CHECK(exsce_gen3_f32_toward_zero(1e39) == FLT_MAX && exsce_gen3_f32_toward_zero(-1e300) == -FLT_MAX);
    for (j = 4 + 4 * EXSCE_GEN3_NJ; j < 62; ++j) zeros &= t[j] == 0;
    CHECK(zeros);
    /* version 1 keeps binary64 torques */
    exsce_gen3_encode_cmd(&c, t, a);
    exsce_gen3_decode_cmd_torque(t, torque);
    CHECK(torque[2] == 0.1 && t[1] == EXSCE_GEN3_VERSION);

    reference_fb(&fb);
    fb.position[6] = 359.999999999; /* rounds to 360 in binary32: sent as 0 */
    exsce_gen3_encode_fb_v(&fb, EXSCE_GEN3_VERSION_F32, p, v, s);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_FB_POS, p, 64, EXSCE_GEN3_VERSION_F32, &fid) == EXSCE_GEN3_DEC_OK);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_FB_VT, v, 64, EXSCE_GEN3_VERSION_F32, &fid) == EXSCE_GEN3_DEC_OK);
    CHECK(exsce_gen3_check_cyclic_v(EXSCE_GEN3_ID_FB_STATUS, s, 64, EXSCE_GEN3_VERSION_F32, &fid) ==
              EXSCE_GEN3_DEC_OK && fid == 42);
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_FB_POS, p, 64, &fid) == EXSCE_GEN3_DEC_MISMATCH);
    memset(&g, 0, sizeof g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_POS, p, &g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_VT, v, &g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_STATUS, s, &g);
    for (j = 0; j < 6; ++j) CHECK(g.position[j] == (double)(float)fb.position[j]);
    CHECK(g.position[6] == 0.0);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) CHECK(g.velocity[j] == fb.velocity[j] && g.status_flags[j] == fb.status_flags[j]);
    CHECK(g.servoing_mode == fb.servoing_mode && g.torque_mode_mask == fb.torque_mode_mask);

    memset(&cfg, 0, sizeof cfg);
    cfg.seq = 9;
    cfg.op = EXSCE_GEN3_OP_PING;
    exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REQ, &cfg, EXSCE_GEN3_VERSION_F32, k);
    CHECK(exsce_gen3_decode_cfg(EXSCE_GEN3_ID_CFG_REQ, k, 16, &back) == EXSCE_GEN3_DEC_OK);
    CHECK(back.version == EXSCE_GEN3_VERSION_F32 && back.seq == 9 && back.op == EXSCE_GEN3_OP_PING);
    exsce_gen3_encode_cfg(EXSCE_GEN3_ID_CFG_REQ, &cfg, k);
    CHECK(exsce_gen3_decode_cfg(EXSCE_GEN3_ID_CFG_REQ, k, 16, &back) == EXSCE_GEN3_DEC_OK);
    CHECK(back.version == EXSCE_GEN3_VERSION);
    k[1] = 7; /* an unknown version: corrupt (the CRC does not cover a changed byte either) */
    CHECK(exsce_gen3_decode_cfg(EXSCE_GEN3_ID_CFG_REQ, k, 16, &back) == EXSCE_GEN3_DEC_CORRUPT);
    CHECK(strcmp(exsce_gen3_wire_name(EXSCE_GEN3_VERSION_F32), "float32") == 0 && exsce_gen3_wire_name(7) == NULL);

    /* a whole run in float32 against a robot speaking it */
    memset(&f, 0, sizeof f);
    f.wire = EXSCE_GEN3_VERSION_F32;
    rc = run_fake_with(&r, &f, 30, &done, "--wire", "float32");
    CHECK(rc == EXSCE_GEN3_OK && done == 30 && r.cfg.wire == EXSCE_GEN3_VERSION_F32);
    CHECK(f.wire_mismatch == 0 && r.stats.corrupted == 0 && f.torque[0] == 1.0 && f.steps >= 30);
    CHECK(fabs(r.q[1] - 15.0 * 3.14159265358979323846 / 180.0) < 1e-6); /* fake's position 10j + 5 deg */
    CHECK(exsce_gen3_stop(&r) == EXSCE_GEN3_OK);
    exsce_gen3_shutdown(&r);
    /* mismatches: either way round, connect fails with a message naming the wire format */
    memset(&f, 0, sizeof f);
    f.wire = EXSCE_GEN3_VERSION_F32;
    rc = run_fake(&r, &f, 5, &done);
    CHECK(rc == EXSCE_GEN3_E_CONFIG && done == 0 && f.wire_mismatch >= 1 && f.steps == 0);
    CHECK(strstr(r.message, "wire format mismatch: this main speaks float64 (wire version 1)") != NULL);
    exsce_gen3_shutdown(&r);
    memset(&f, 0, sizeof f);
    rc = run_fake_with(&r, &f, 5, &done, "--wire", "float32");
    CHECK(rc == EXSCE_GEN3_E_CONFIG && done == 0 && f.wire_mismatch >= 1 && f.steps == 0);
    CHECK(strstr(r.message, "wire format mismatch: this main speaks float32 (wire version 2)") != NULL);
    exsce_gen3_shutdown(&r);
    /* a bad value is a configuration error */
    memset(&f, 0, sizeof f);
    rc = run_fake_with(&r, &f, 5, &done, "--wire", "float16");
    CHECK(rc == EXSCE_GEN3_E_CONFIG && strstr(r.message, "unknown wire format 'float16' (float64 or float32)") != NULL);
}

int main(int argc, char **argv)
{
    struct exsce_gen3_wire_cmd c;
    struct exsce_gen3_wire_fb f, g;
    struct exsce_gen3_wire_cfg cfg, cfg2;
    uint8_t t[64], a[64], p[64], v[64], s[64], k[16];
    uint16_t fid = 0;
    int j;

    reference_cmd(&c);
    exsce_gen3_encode_cmd(&c, t, a);
    reference_fb(&f);
    exsce_gen3_encode_fb(&f, p, v, s);
    cfg.seq = 7; cfg.op = EXSCE_GEN3_OP_SET_CONTROL_MODE; cfg.device = 3; cfg.value = EXSCE_GEN3_CONTROL_TORQUE;
    cfg.result = 0;
    exsce_gen3_encode_cfg(EXSCE_GEN3_ID_CFG_REQ, &cfg, k);
    if (argc > 1 && strcmp(argv[1], "--dump") == 0) {
        hex("cmd_torque", t, 64);
        hex("cmd_aux", a, 64);
        hex("fb_pos", p, 64);
        hex("fb_vt", v, 64);
        hex("fb_status", s, 64);
        hex("cfg_req", k, 16);
        {
            struct exsce_gen3_wire_gripper gc = {513, 37.5f, 100.0f, 17.0f, 1, EXSCE_GEN3_GRIP_CMD_ENABLE};
            struct exsce_gen3_wire_gripper gf = {514, 99.25f, -3.5f, 42.0f, 1, EXSCE_GEN3_GRIP_ST_DETECTED};
            uint8_t gb[24];
            exsce_gen3_encode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, &gc, gb);
            hex("cmd_gripper", gb, 24);
            exsce_gen3_encode_gripper(EXSCE_GEN3_ID_FB_GRIPPER, &gf, gb);
            hex("fb_gripper", gb, 24);
        }
        /* the same in the float32 wire format (version 2), with a torque that is no binary32 number */
        c.torque[2] = 0.1;
        exsce_gen3_encode_cmd_v(&c, EXSCE_GEN3_VERSION_F32, t, a);
        exsce_gen3_encode_fb_v(&f, EXSCE_GEN3_VERSION_F32, p, v, s);
        exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REQ, &cfg, EXSCE_GEN3_VERSION_F32, k);
        hex("f32_cmd_torque", t, 64);
        hex("f32_cmd_aux", a, 64);
        hex("f32_fb_pos", p, 64);
        hex("f32_fb_vt", v, 64);
        hex("f32_fb_status", s, 64);
        hex("f32_cfg_req", k, 16);
        return 0;
    }

    /* CRC-16/CCITT-FALSE check value: "123456789" -> 0x29B1 (with the id bytes folded in
       first, so check via an id whose two bytes are '1' '2' and data "3456789") */
    CHECK(exsce_gen3_crc16(0x3231u, (const uint8_t *)"3456789", 7) == 0x29B1u);

    /* frames check and decode */
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_CMD_TORQUE, t, 64, &fid) == EXSCE_GEN3_DEC_OK && fid == 65535);
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_FB_POS, p, 64, &fid) == EXSCE_GEN3_DEC_OK && fid == 42);
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_FB_VT, p, 64, &fid) == EXSCE_GEN3_DEC_CORRUPT); /* wrong id */
    CHECK(exsce_gen3_check_cyclic(0x123, p, 64, &fid) == EXSCE_GEN3_DEC_FOREIGN);
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_FB_POS, p, 63, &fid) == EXSCE_GEN3_DEC_CORRUPT);
    p[20] ^= 1;
    CHECK(exsce_gen3_check_cyclic(EXSCE_GEN3_ID_FB_POS, p, 64, &fid) == EXSCE_GEN3_DEC_CORRUPT);
    p[20] ^= 1;
    memset(&g, 0, sizeof g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_POS, p, &g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_VT, v, &g);
    exsce_gen3_decode_fb_part(EXSCE_GEN3_ID_FB_STATUS, s, &g);
    CHECK(memcmp(&f.position, &g.position, sizeof f.position) == 0);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        CHECK(f.velocity[j] == g.velocity[j] && f.torque[j] == g.torque[j]);
        CHECK(f.command_id[j] == g.command_id[j] && f.status_flags[j] == g.status_flags[j]);
        CHECK(f.fault_bank_a[j] == g.fault_bank_a[j]);
    }
    CHECK(g.servoing_mode == f.servoing_mode && g.torque_mode_mask == f.torque_mode_mask && g.frame_id == 42);
    CHECK(exsce_gen3_decode_cfg(EXSCE_GEN3_ID_CFG_REQ, k, 16, &cfg2) == EXSCE_GEN3_DEC_OK);
    CHECK(cfg2.seq == 7 && cfg2.op == cfg.op && cfg2.device == 3 && cfg2.value == cfg.value);
    CHECK(exsce_gen3_decode_cfg(EXSCE_GEN3_ID_CFG_REP, k, 16, &cfg2) == EXSCE_GEN3_DEC_CORRUPT);

    /* units: wrap and unwrap */
    CHECK(fabs(exsce_gen3_rad_to_wire_deg(-0.1) - (360.0 - 5.729577951308232)) < 1e-12);
    CHECK(exsce_gen3_rad_to_wire_deg(0.0) == 0.0);
    CHECK(fabs(exsce_gen3_rad_to_wire_deg(7.0) - fmod(7.0 * 180.0 / 3.14159265358979323846, 360.0)) < 1e-9);
    CHECK(fabs(exsce_gen3_deg_to_rad_unwrapped(354.27042204869176, 0.0, 0) - (-0.1)) < 1e-12);
    CHECK(fabs(exsce_gen3_deg_to_rad_unwrapped(1.0, 6.2, 1) - (2 * 3.14159265358979323846 + 0.017453292519943295)) < 1e-12);
    CHECK(fabs(exsce_gen3_deg_to_rad_unwrapped(359.0, 0.01, 1) - (-0.017453292519943295)) < 1e-12);
    {
        /* a joint turning through the wrap many times stays continuous */
        double qtrue = -20.0, q = 0.0;
        int have = 0, i;
        for (i = 0; i < 4000; ++i) {
            qtrue += 0.01;
            q = exsce_gen3_deg_to_rad_unwrapped(exsce_gen3_rad_to_wire_deg(qtrue), have ? q : qtrue, 1);
            have = 1;
            CHECK(fabs(q - qtrue) < 1e-9);
            if (fabs(q - qtrue) >= 1e-9) break;
        }
    }

    /* clamping */
    {
        double x = 50.0, y = -10.0, z = 3.0, n = NAN;
        CHECK(exsce_gen3_clamp(&x, 39.0) == 1 && x == 39.0);
        CHECK(exsce_gen3_clamp(&y, 9.0) == 1 && y == -9.0);
        CHECK(exsce_gen3_clamp(&z, 9.0) == 0 && z == 3.0);
        CHECK(exsce_gen3_clamp(&n, 9.0) == 0 && isnan(n));
    }

    /* configuration */
    {
        static struct exsce_gen3 r;
        char *args1[] = {"x", "--device", "/dev/null", "--watchdog-ms=250", "--transport", "slcan-pty"};
        char *args2[] = {"x", "--device", "/dev/null", "--watchdog-ms", "abc"};
        char *args3[] = {"x", "--device", "/dev/null", "--frobnicate", "1"};
        char *args4[] = {"x", "--transport", "carrier-pigeon", "--device", "a"};
        char *args5[] = {"x", "--device", "a", "--torque-limits", "1,2,3,4,5,6,7"};
        char *args6[] = {"x", "--device"};
        CHECK(exsce_gen3_configure(&r, 6, args1, NULL, NULL) == EXSCE_GEN3_OK);
        CHECK(r.cfg.watchdog_s == 0.25 && r.cfg.transport == EXSCE_GEN3_SLCAN_PTY);
        CHECK(r.cfg.torque_limit[0] == 39.0 && r.cfg.torque_limit[6] == 9.0);
        CHECK(r.cfg.velocity_limit[3] == 1.3963 && r.cfg.velocity_limit[4] == 1.2218);
        CHECK(exsce_gen3_configure(&r, 5, args2, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
        CHECK(exsce_gen3_configure(&r, 5, args3, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
        CHECK(strstr(r.message, "frobnicate") != NULL);
        CHECK(exsce_gen3_configure(&r, 5, args4, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
        CHECK(exsce_gen3_configure(&r, 5, args5, NULL, NULL) == EXSCE_GEN3_OK && r.cfg.torque_limit[6] == 7.0);
        CHECK(exsce_gen3_configure(&r, 2, args6, NULL, NULL) == EXSCE_GEN3_E_CONFIG);
        CHECK(exsce_gen3_configure(&r, 1, args6, NULL, NULL) == EXSCE_GEN3_E_CONFIG); /* no device */
    }

    test_lifecycle_against_a_scripted_robot();
    test_gripper_channel();
    test_safety_stops_against_a_scripted_robot();
    test_api_misuse_is_e_state();
    test_slcan_peer_closed();
    test_config_files_and_limits();
    test_wire_float32();

    if (failures) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    printf("test_gen3_unit: all checks passed\n");
    return 0;
}
