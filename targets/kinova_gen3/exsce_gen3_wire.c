/* exsce_gen3_wire.c - encode and decode the kinova_gen3 HIL frames (layout in README.md). */
#include "exsce_gen3_wire.h"

#include <float.h>
#include <math.h>
#include <string.h>

uint16_t exsce_gen3_crc16(uint32_t can_id, const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFFu;
    uint8_t idb[2];
    size_t i;
    int k;
    idb[0] = (uint8_t)(can_id & 0xFFu);
    idb[1] = (uint8_t)((can_id >> 8) & 0xFFu);
    for (i = 0; i < len + 2u; ++i) {
        uint8_t b = i < 2u ? idb[i] : data[i - 2u];
        crc ^= (uint16_t)((uint16_t)b << 8);
        for (k = 0; k < 8; ++k)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

void exsce_gen3_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

void exsce_gen3_put_u32(uint8_t *p, uint32_t v)
{
    int i;
    for (i = 0; i < 4; ++i) p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
}

static void put_u64(uint8_t *p, uint64_t v)
{
    int i;
    for (i = 0; i < 8; ++i) p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
}

void exsce_gen3_put_f32(uint8_t *p, float v)
{
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    exsce_gen3_put_u32(p, u);
}

void exsce_gen3_put_f64(uint8_t *p, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    put_u64(p, u);
}

uint16_t exsce_gen3_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

uint32_t exsce_gen3_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

float exsce_gen3_get_f32(const uint8_t *p)
{
    uint32_t u = exsce_gen3_get_u32(p);
    float v;
    memcpy(&v, &u, sizeof v);
    return v;
}

double exsce_gen3_get_f64(const uint8_t *p)
{
    uint64_t u = 0;
    double v;
    int i;
    for (i = 7; i >= 0; --i) u = (u << 8) | p[i];
    memcpy(&v, &u, sizeof v);
    return v;
}

float exsce_gen3_f32_toward_zero(double v)
{
    float f;
    if (isnan(v)) return (float)v;
    if (v > FLT_MAX) return isinf(v) ? HUGE_VALF : FLT_MAX;
    if (v < -FLT_MAX) return isinf(v) ? -HUGE_VALF : -FLT_MAX;
    f = (float)v;
    if (v > 0.0 ? (double)f > v : (double)f < v) { /* rounding grew |v|: one binary32 step toward zero */
        uint32_t u;
        memcpy(&u, &f, sizeof u);
        u -= 1u; /* sign-magnitude: the next smaller magnitude, same sign (f != 0 here) */
        memcpy(&f, &u, sizeof f);
    }
    return f;
}

const char *exsce_gen3_wire_name(unsigned version)
{
    return version == EXSCE_GEN3_VERSION ? "float64" : version == EXSCE_GEN3_VERSION_F32 ? "float32" : NULL;
}

static void put_header(uint8_t *f, uint16_t id16, unsigned version)
{
    f[0] = (uint8_t)EXSCE_GEN3_MAGIC;
    f[1] = (uint8_t)version;
    exsce_gen3_put_u16(f + 2, id16);
}

static void seal(uint32_t can_id, uint8_t *f, size_t len)
{
    exsce_gen3_put_u16(f + len - 2u, exsce_gen3_crc16(can_id, f, len - 2u));
}

void exsce_gen3_encode_cmd(const struct exsce_gen3_wire_cmd *c, uint8_t t[64], uint8_t a[64])
{
    exsce_gen3_encode_cmd_v(c, EXSCE_GEN3_VERSION, t, a);
}

void exsce_gen3_encode_cmd_v(const struct exsce_gen3_wire_cmd *c, unsigned version, uint8_t t[64], uint8_t a[64])
{
    int j;
    memset(t, 0, 64);
    memset(a, 0, 64);
    put_header(t, c->frame_id, version);
    put_header(a, c->frame_id, version);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        if (version == EXSCE_GEN3_VERSION_F32) exsce_gen3_put_f32(t + 4 + 4 * j, exsce_gen3_f32_toward_zero(c->torque[j]));
        else exsce_gen3_put_f64(t + 4 + 8 * j, c->torque[j]);
        exsce_gen3_put_f32(a + 4 + 4 * j, c->position[j]);
        exsce_gen3_put_u16(a + 32 + 2 * j, c->command_id[j]);
        exsce_gen3_put_u16(a + 46 + 2 * j, c->flags[j]);
    }
    seal(EXSCE_GEN3_ID_CMD_TORQUE, t, 64);
    seal(EXSCE_GEN3_ID_CMD_AUX, a, 64);
}

void exsce_gen3_encode_fb(const struct exsce_gen3_wire_fb *f, uint8_t p[64], uint8_t v[64], uint8_t s[64])
{
    exsce_gen3_encode_fb_v(f, EXSCE_GEN3_VERSION, p, v, s);
}

void exsce_gen3_encode_fb_v(const struct exsce_gen3_wire_fb *f, unsigned version, uint8_t p[64], uint8_t v[64],
                            uint8_t s[64])
{
    int j;
    memset(p, 0, 64);
    memset(v, 0, 64);
    memset(s, 0, 64);
    put_header(p, f->frame_id, version);
    put_header(v, f->frame_id, version);
    put_header(s, f->frame_id, version);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        if (version == EXSCE_GEN3_VERSION_F32) {
            float deg = (float)f->position[j];
            exsce_gen3_put_f32(p + 4 + 4 * j, deg >= 360.0f ? 0.0f : deg); /* rounding may reach 360 */
        } else {
            exsce_gen3_put_f64(p + 4 + 8 * j, f->position[j]);
        }
        exsce_gen3_put_f32(v + 4 + 4 * j, f->velocity[j]);
        exsce_gen3_put_f32(v + 32 + 4 * j, f->torque[j]);
        exsce_gen3_put_u16(s + 4 + 2 * j, f->command_id[j]);
        exsce_gen3_put_u32(s + 18 + 4 * j, f->status_flags[j]);
        exsce_gen3_put_u16(s + 46 + 2 * j, f->fault_bank_a[j]);
    }
    s[60] = f->servoing_mode;
    s[61] = f->torque_mode_mask;
    seal(EXSCE_GEN3_ID_FB_POS, p, 64);
    seal(EXSCE_GEN3_ID_FB_VT, v, 64);
    seal(EXSCE_GEN3_ID_FB_STATUS, s, 64);
}

void exsce_gen3_encode_cfg(uint32_t can_id, const struct exsce_gen3_wire_cfg *c, uint8_t out[16])
{
    exsce_gen3_encode_cfg_v(can_id, c, EXSCE_GEN3_VERSION, out);
}

void exsce_gen3_encode_cfg_v(uint32_t can_id, const struct exsce_gen3_wire_cfg *c, unsigned version, uint8_t out[16])
{
    memset(out, 0, 16);
    put_header(out, c->seq, version);
    out[4] = c->op;
    out[5] = c->device;
    out[6] = c->value;
    out[7] = c->result;
    seal(can_id, out, 16);
}

/* version 0: either known version */
static int check(uint32_t can_id, const uint8_t *d, size_t len, size_t want, unsigned version)
{
    if (len != want) return EXSCE_GEN3_DEC_CORRUPT;
    if (d[0] != EXSCE_GEN3_MAGIC || !exsce_gen3_wire_name(d[1])) return EXSCE_GEN3_DEC_CORRUPT;
    if (exsce_gen3_get_u16(d + want - 2u) != exsce_gen3_crc16(can_id, d, want - 2u)) return EXSCE_GEN3_DEC_CORRUPT;
    if (version != 0u && d[1] != version) return EXSCE_GEN3_DEC_MISMATCH;
    return EXSCE_GEN3_DEC_OK;
}

int exsce_gen3_decode_cfg(uint32_t can_id, const uint8_t *d, size_t len, struct exsce_gen3_wire_cfg *c)
{
    int r;
    if (can_id != EXSCE_GEN3_ID_CFG_REQ && can_id != EXSCE_GEN3_ID_CFG_REP) return EXSCE_GEN3_DEC_FOREIGN;
    r = check(can_id, d, len, EXSCE_GEN3_CFG_LEN, 0u);
    if (r != EXSCE_GEN3_DEC_OK) return r;
    c->version = d[1];
    c->seq = exsce_gen3_get_u16(d + 2);
    c->op = d[4];
    c->device = d[5];
    c->value = d[6];
    c->result = d[7];
    return EXSCE_GEN3_DEC_OK;
}

int exsce_gen3_check_cyclic(uint32_t can_id, const uint8_t *d, size_t len, uint16_t *frame_id)
{
    return exsce_gen3_check_cyclic_v(can_id, d, len, EXSCE_GEN3_VERSION, frame_id);
}

int exsce_gen3_check_cyclic_v(uint32_t can_id, const uint8_t *d, size_t len, unsigned version, uint16_t *frame_id)
{
    int r;
    switch (can_id) {
    case EXSCE_GEN3_ID_CMD_TORQUE:
    case EXSCE_GEN3_ID_CMD_AUX:
    case EXSCE_GEN3_ID_FB_POS:
    case EXSCE_GEN3_ID_FB_VT:
    case EXSCE_GEN3_ID_FB_STATUS:
        break;
    default:
        return EXSCE_GEN3_DEC_FOREIGN;
    }
    r = check(can_id, d, len, EXSCE_GEN3_CYCLIC_LEN, version);
    if (r == EXSCE_GEN3_DEC_OK) *frame_id = exsce_gen3_get_u16(d + 2);
    return r;
}

void exsce_gen3_decode_fb_part(uint32_t can_id, const uint8_t *d, struct exsce_gen3_wire_fb *f)
{
    int j;
    f->frame_id = exsce_gen3_get_u16(d + 2);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        if (can_id == EXSCE_GEN3_ID_FB_POS) {
            f->position[j] = d[1] == EXSCE_GEN3_VERSION_F32 ? (double)exsce_gen3_get_f32(d + 4 + 4 * j)
                                                            : exsce_gen3_get_f64(d + 4 + 8 * j);
        } else if (can_id == EXSCE_GEN3_ID_FB_VT) {
            f->velocity[j] = exsce_gen3_get_f32(d + 4 + 4 * j);
            f->torque[j] = exsce_gen3_get_f32(d + 32 + 4 * j);
        } else if (can_id == EXSCE_GEN3_ID_FB_STATUS) {
            f->command_id[j] = exsce_gen3_get_u16(d + 4 + 2 * j);
            f->status_flags[j] = exsce_gen3_get_u32(d + 18 + 4 * j);
            f->fault_bank_a[j] = exsce_gen3_get_u16(d + 46 + 2 * j);
        }
    }
    if (can_id == EXSCE_GEN3_ID_FB_STATUS) {
        f->servoing_mode = d[60];
        f->torque_mode_mask = d[61];
    }
}

void exsce_gen3_decode_cmd_torque(const uint8_t *d, double torque[EXSCE_GEN3_NJ])
{
    int j;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j)
        torque[j] = d[1] == EXSCE_GEN3_VERSION_F32 ? (double)exsce_gen3_get_f32(d + 4 + 4 * j)
                                                   : exsce_gen3_get_f64(d + 4 + 8 * j);
}

/* ---- set-point frame (see exsce_gen3_wire.h) ------------------------------------------------ */

void exsce_gen3_encode_setpoint(const struct exsce_gen3_wire_setpoint *s, uint8_t out[64])
{
    int j;
    memset(out, 0, 64);
    out[0] = (uint8_t)EXSCE_GEN3_MAGIC;
    out[1] = (uint8_t)EXSCE_GEN3_SETPOINT_VERSION;
    exsce_gen3_put_u16(out + 2, s->seq);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) exsce_gen3_put_f64(out + 4 + 8 * j, s->q[j]);
    exsce_gen3_put_u16(out + 60, s->epoch);
    exsce_gen3_put_u16(out + 62, exsce_gen3_crc16(EXSCE_GEN3_ID_SETPOINT, out, 62));
}

int exsce_gen3_decode_setpoint(uint32_t can_id, const uint8_t *d, size_t len, struct exsce_gen3_wire_setpoint *s)
{
    int j;
    if (can_id != EXSCE_GEN3_ID_SETPOINT) return EXSCE_GEN3_DEC_FOREIGN;
    if (len != EXSCE_GEN3_SETPOINT_LEN || d[0] != EXSCE_GEN3_MAGIC || d[1] != EXSCE_GEN3_SETPOINT_VERSION)
        return EXSCE_GEN3_DEC_CORRUPT;
    if (exsce_gen3_get_u16(d + 62) != exsce_gen3_crc16(EXSCE_GEN3_ID_SETPOINT, d, 62)) return EXSCE_GEN3_DEC_CORRUPT;
    s->seq = exsce_gen3_get_u16(d + 2);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) s->q[j] = exsce_gen3_get_f64(d + 4 + 8 * j);
    s->epoch = exsce_gen3_get_u16(d + 60);
    return EXSCE_GEN3_DEC_OK;
}

void exsce_gen3_encode_gripper(uint32_t can_id, const struct exsce_gen3_wire_gripper *g, uint8_t out[24])
{
    memset(out, 0, EXSCE_GEN3_GRIPPER_LEN);
    out[0] = (uint8_t)EXSCE_GEN3_MAGIC;
    out[1] = (uint8_t)EXSCE_GEN3_GRIPPER_VERSION;
    exsce_gen3_put_u16(out + 2, g->frame_id);
    exsce_gen3_put_f32(out + 4, g->position);
    exsce_gen3_put_f32(out + 8, g->velocity);
    exsce_gen3_put_f32(out + 12, g->force);
    out[16] = g->motor_id;
    out[17] = g->flags;
    exsce_gen3_put_u16(out + 22, exsce_gen3_crc16(can_id, out, 22));
}

int exsce_gen3_decode_gripper(uint32_t can_id, const uint8_t *d, size_t len, struct exsce_gen3_wire_gripper *g)
{
    if (can_id != EXSCE_GEN3_ID_CMD_GRIPPER && can_id != EXSCE_GEN3_ID_FB_GRIPPER) return EXSCE_GEN3_DEC_FOREIGN;
    if (len != EXSCE_GEN3_GRIPPER_LEN || d[0] != EXSCE_GEN3_MAGIC || d[1] != EXSCE_GEN3_GRIPPER_VERSION)
        return EXSCE_GEN3_DEC_CORRUPT;
    if (exsce_gen3_get_u16(d + 22) != exsce_gen3_crc16(can_id, d, 22)) return EXSCE_GEN3_DEC_CORRUPT;
    g->frame_id = exsce_gen3_get_u16(d + 2);
    g->position = exsce_gen3_get_f32(d + 4);
    g->velocity = exsce_gen3_get_f32(d + 8);
    g->force = exsce_gen3_get_f32(d + 12);
    g->motor_id = d[16];
    g->flags = d[17];
    if (!isfinite(g->position) || !isfinite(g->velocity) || !isfinite(g->force)) return EXSCE_GEN3_DEC_CORRUPT;
    return EXSCE_GEN3_DEC_OK;
}
