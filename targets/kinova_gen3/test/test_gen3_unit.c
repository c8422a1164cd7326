/* test_gen3_unit.c - unit tests of the kinova_gen3 robif: CRC, frames, units, clamping, config.
 *   test_gen3_unit          run the checks (exit 0 when all pass)
 *   test_gen3_unit --dump   print reference frames as hex (compared with Python by the tests) */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

    if (failures) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    printf("test_gen3_unit: all checks passed\n");
    return 0;
}
