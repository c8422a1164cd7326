/* setpoint_rx.c - the kinova_gen3 robif's set-point frames (0x230) against a scripted robot
 * behind the transport vtable (tests/test_hil_setpoint.py).
 *
 *   setpoint_rx HEX...     each HEX: a 64-byte frame 0x230, delivered in one cycle just before
 *                          that cycle's feedback
 *
 * Prints one JSON line: the targets exsce_gen3_take_setpoint handed out, the robif's counters,
 * the cycles whose feedback was accepted, and the C encoding of a fixed set-point frame. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "exsce_gen3.h"

#define QLEN 32

struct script {
    uint32_t id[QLEN];
    uint8_t data[QLEN][64];
    size_t len[QLEN];
    int head, tail;
    uint8_t servoing, torque_mask;
    const uint8_t *inject; /* a frame to deliver before the next feedback */
};

static void push(struct script *s, uint32_t id, const uint8_t *d, size_t len)
{
    s->id[s->tail % QLEN] = id;
    memcpy(s->data[s->tail % QLEN], d, len);
    s->len[s->tail % QLEN] = len;
    s->tail++;
}

static int tp_open(void *ctx, const char *device, char *err, size_t errlen)
{
    (void)ctx; (void)device; (void)err; (void)errlen;
    return EXSCE_GEN3_TP_OK;
}

static int tp_send(void *ctx, uint32_t id, const uint8_t *data, size_t len)
{
    struct script *s = (struct script *)ctx;
    if (id == EXSCE_GEN3_ID_CFG_REQ) {
        struct exsce_gen3_wire_cfg c;
        uint8_t out[16];
        if (exsce_gen3_decode_cfg(id, data, len, &c) != EXSCE_GEN3_DEC_OK) return EXSCE_GEN3_TP_ERROR;
        if (c.op == EXSCE_GEN3_OP_SET_SERVOING_MODE) s->servoing = c.value;
        if (c.op == EXSCE_GEN3_OP_SET_CONTROL_MODE) {
            uint8_t bit = (uint8_t)(1u << (c.device - 1u));
            s->torque_mask = c.value == EXSCE_GEN3_CONTROL_TORQUE ? (uint8_t)(s->torque_mask | bit)
                                                                   : (uint8_t)(s->torque_mask & ~bit);
        }
        c.result = EXSCE_GEN3_RES_OK;
        exsce_gen3_encode_cfg(EXSCE_GEN3_ID_CFG_REP, &c, out);
        push(s, EXSCE_GEN3_ID_CFG_REP, out, 16);
    } else if (id == EXSCE_GEN3_ID_CMD_AUX) {
        struct exsce_gen3_wire_fb f;
        uint8_t p[64], v[64], st[64];
        int j;
        memset(&f, 0, sizeof f);
        f.frame_id = exsce_gen3_get_u16(data + 2);
        for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
            f.position[j] = 10.0 * j;
            f.command_id[j] = f.frame_id;
            f.status_flags[j] = EXSCE_GEN3_ST_SERVOING;
        }
        f.servoing_mode = s->servoing;
        f.torque_mode_mask = s->torque_mask;
        exsce_gen3_encode_fb(&f, p, v, st);
        if (s->inject) {
            push(s, EXSCE_GEN3_ID_SETPOINT, s->inject, 64);
            s->inject = NULL;
        }
        push(s, EXSCE_GEN3_ID_FB_POS, p, 64);
        push(s, EXSCE_GEN3_ID_FB_VT, v, 64);
        push(s, EXSCE_GEN3_ID_FB_STATUS, st, 64);
    }
    return EXSCE_GEN3_TP_OK;
}

static int tp_recv(void *ctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s)
{
    struct script *s = (struct script *)ctx;
    (void)timeout_s;
    if (s->head == s->tail) return EXSCE_GEN3_TP_TIMEOUT;
    *id = s->id[s->head % QLEN];
    *len = s->len[s->head % QLEN];
    memcpy(data, s->data[s->head % QLEN], *len);
    s->head++;
    return EXSCE_GEN3_TP_OK;
}

static void tp_close(void *ctx) { (void)ctx; }

static int unhex(const char *h, uint8_t out[64])
{
    int i;
    if (strlen(h) != 128) return -1;
    for (i = 0; i < 64; ++i) {
        unsigned v;
        if (sscanf(h + 2 * i, "%2x", &v) != 1) return -1;
        out[i] = (uint8_t)v;
    }
    return 0;
}

static struct exsce_gen3 g_robot;
static struct script g_script;

int main(int argc, char **argv)
{
    static const double zero[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
    char *args[] = {"setpoint_rx", "--device", "scripted", "--watchdog-ms", "200"};
    struct exsce_gen3_transport tp = {"scripted", &g_script, tp_open, tp_send, tp_recv, tp_close, NULL};
    struct exsce_gen3_wire_setpoint fixed;
    uint8_t frame[64];
    double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ], t_rx;
    int a, j, taken = 0, ok = 0;
    if (exsce_gen3_configure(&g_robot, 5, args, NULL, NULL) != EXSCE_GEN3_OK ||
        (exsce_gen3_set_transport(&g_robot, &tp), exsce_gen3_connect(&g_robot)) != EXSCE_GEN3_OK ||
        exsce_gen3_start(&g_robot) != EXSCE_GEN3_OK) {
        fprintf(stderr, "setpoint_rx: %s\n", g_robot.message);
        return 1;
    }
    printf("{\"taken\": [");
    for (a = 1; a < argc; ++a) {
        if (unhex(argv[a], frame) != 0) {
            fprintf(stderr, "setpoint_rx: argument %d is not 64 bytes of hex\n", a);
            return 1;
        }
        g_script.inject = frame;
        if (exsce_gen3_write(&g_robot, zero) != EXSCE_GEN3_OK) break;
        if (exsce_gen3_read(&g_robot, q, qd, tau) != EXSCE_GEN3_OK) break;
        ++ok;
        if (exsce_gen3_take_setpoint(&g_robot, q, &t_rx)) {
            printf("%s[", taken++ ? ", " : "");
            for (j = 0; j < EXSCE_GEN3_NJ; ++j) printf("%s%.17g", j ? ", " : "", q[j]);
            printf("]");
        }
        if (exsce_gen3_take_setpoint(&g_robot, q, &t_rx)) return 3; /* handed out once only */
    }
    fixed.seq = 513;
    fixed.epoch = 4242;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) fixed.q[j] = 0.125 * (j - 3);
    exsce_gen3_encode_setpoint(&fixed, frame);
    printf("], \"setpoints\": %lu, \"setpoints_stale\": %lu, \"setpoints_rejected\": %lu, \"corrupted\": %lu, "
           "\"cycles_ok\": %d, \"encoded\": \"",
           g_robot.stats.setpoints, g_robot.stats.setpoints_stale, g_robot.stats.setpoints_rejected,
           g_robot.stats.corrupted, ok);
    for (j = 0; j < 64; ++j) printf("%02x", frame[j]);
    printf("\"}\n");
    exsce_gen3_stop(&g_robot);
    exsce_gen3_shutdown(&g_robot);
    return g_robot.message[0] && ok < argc - 1 ? 2 : 0;
}
