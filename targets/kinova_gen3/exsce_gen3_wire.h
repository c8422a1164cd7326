/*
 * exsce_gen3_wire.h - the HIL frame layout of the kinova_gen3 target (see README.md).
 *
 * Every frame is a CAN FD frame with an 11-bit identifier and bit-rate switch. All
 * multi-byte fields are little-endian; floats are IEEE 754 (binary32 or binary64).
 * Each payload starts with a 4-byte header (magic, version, frame id or sequence) and
 * ends with a CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final
 * xor) computed over the identifier (2 bytes, little-endian) followed by the payload
 * bytes before the CRC. Units are the Kortex BaseCyclic units: degrees in [0, 360),
 * degrees per second, newton metres.
 *
 * Two wire formats, told apart by the version byte of every frame (README.md, "Wire format"):
 * version 1 (float64, the default) carries the commanded torques (0x110) and the measured
 * positions (0x210) as binary64; version 2 (float32) carries them as binary32 (torques rounded
 * toward zero, so that a clamped torque stays within its limit), as Kortex's
 * ActuatorCommand/ActuatorFeedback, the rest of those frames zero. All other fields, lengths,
 * the CRC and the sequence rules are the same. The functions without a version argument
 * speak version 1. A well-formed cyclic frame of the other version is EXSCE_GEN3_DEC_MISMATCH,
 * never decoded; configuration frames decode in either version (their layout is the same) and
 * report the sender's; a robot side answers a request of another version RES_WIRE_MISMATCH.
 */
#ifndef EXSCE_GEN3_WIRE_H
#define EXSCE_GEN3_WIRE_H

#include <stddef.h>
#include <stdint.h>

#define EXSCE_GEN3_NJ 7

#define EXSCE_GEN3_MAGIC 0xE3u
#define EXSCE_GEN3_VERSION 0x01u     /* wire format float64 (default) */
#define EXSCE_GEN3_VERSION_F32 0x02u /* wire format float32 (Kortex) */

/* CAN identifiers */
#define EXSCE_GEN3_ID_CMD_TORQUE 0x110u /* controller -> robot, 64 B */
#define EXSCE_GEN3_ID_CMD_AUX 0x111u    /* controller -> robot, 64 B */
#define EXSCE_GEN3_ID_CFG_REQ 0x120u    /* controller -> robot, 16 B */
#define EXSCE_GEN3_ID_FB_POS 0x210u     /* robot -> controller, 64 B */
#define EXSCE_GEN3_ID_FB_VT 0x211u      /* robot -> controller, 64 B */
#define EXSCE_GEN3_ID_FB_STATUS 0x212u  /* robot -> controller, 64 B */
#define EXSCE_GEN3_ID_CFG_REP 0x220u    /* robot -> controller, 16 B */

#define EXSCE_GEN3_CYCLIC_LEN 64u
#define EXSCE_GEN3_CFG_LEN 16u

/* Kortex ActuatorCyclic.CommandFlags (low 16 bits) */
#define EXSCE_GEN3_CMD_SERVO_ENABLE 0x1u
#define EXSCE_GEN3_CMD_CLEAR_MAJOR_FAULT 0x4u
#define EXSCE_GEN3_CMD_PROTECTIVE_STOP 0x10u
#define EXSCE_GEN3_CMD_IGNORE 0x40u

/* Kortex ActuatorCyclic.StatusFlags */
#define EXSCE_GEN3_ST_STABILIZED 0x10u
#define EXSCE_GEN3_ST_MOTOR_INDEXED 0x20u
#define EXSCE_GEN3_ST_BRAKING 0x400u
#define EXSCE_GEN3_ST_SERVOING 0x800u
#define EXSCE_GEN3_ST_MAJOR_FAULT 0x1000u
#define EXSCE_GEN3_ST_MINOR_FAULT 0x2000u

/* Kortex Base.ServoingMode and ActuatorConfig.ControlMode */
#define EXSCE_GEN3_SERVOING_SINGLE_LEVEL 2u
#define EXSCE_GEN3_SERVOING_LOW_LEVEL 3u
#define EXSCE_GEN3_CONTROL_POSITION 1u
#define EXSCE_GEN3_CONTROL_TORQUE 3u

/* configuration requests (frame 0x120) and replies (0x220) */
#define EXSCE_GEN3_OP_PING 1u
#define EXSCE_GEN3_OP_SET_SERVOING_MODE 2u
#define EXSCE_GEN3_OP_SET_CONTROL_MODE 3u
#define EXSCE_GEN3_OP_CLEAR_FAULTS 4u
#define EXSCE_GEN3_RES_OK 0u
#define EXSCE_GEN3_RES_REJECTED 1u
#define EXSCE_GEN3_RES_NO_ROBOT 2u
#define EXSCE_GEN3_RES_WIRE_MISMATCH 3u /* the request's wire version is not the robot side's */

/* one cycle's command in wire units */
struct exsce_gen3_wire_cmd {
    uint16_t frame_id;
    double torque[EXSCE_GEN3_NJ];   /* N.m */
    float position[EXSCE_GEN3_NJ];  /* deg, [0, 360) */
    uint16_t command_id[EXSCE_GEN3_NJ];
    uint16_t flags[EXSCE_GEN3_NJ];
};

/* one cycle's feedback in wire units */
struct exsce_gen3_wire_fb {
    uint16_t frame_id;
    double position[EXSCE_GEN3_NJ]; /* deg, [0, 360) */
    float velocity[EXSCE_GEN3_NJ];  /* deg/s */
    float torque[EXSCE_GEN3_NJ];    /* N.m */
    uint16_t command_id[EXSCE_GEN3_NJ];
    uint32_t status_flags[EXSCE_GEN3_NJ];
    uint16_t fault_bank_a[EXSCE_GEN3_NJ];
    uint8_t servoing_mode;
    uint8_t torque_mode_mask; /* bit j: actuator j+1 is in torque mode */
};

struct exsce_gen3_wire_cfg {
    uint16_t seq;
    uint8_t op, device, value, result;
    uint8_t version; /* set by exsce_gen3_decode_cfg: the sender's wire version */
};

/* result of decoding one frame */
enum exsce_gen3_decode {
    EXSCE_GEN3_DEC_OK = 0,
    EXSCE_GEN3_DEC_FOREIGN = 1, /* an identifier this protocol does not use: ignore */
    EXSCE_GEN3_DEC_CORRUPT = 2, /* wrong length, magic, version or CRC */
    EXSCE_GEN3_DEC_MISMATCH = 3 /* a well-formed frame of the other wire version: not decoded */
};

uint16_t exsce_gen3_crc16(uint32_t can_id, const uint8_t *data, size_t len);

void exsce_gen3_put_u16(uint8_t *p, uint16_t v);
void exsce_gen3_put_u32(uint8_t *p, uint32_t v);
void exsce_gen3_put_f32(uint8_t *p, float v);
void exsce_gen3_put_f64(uint8_t *p, double v);
uint16_t exsce_gen3_get_u16(const uint8_t *p);
uint32_t exsce_gen3_get_u32(const uint8_t *p);
float exsce_gen3_get_f32(const uint8_t *p);
double exsce_gen3_get_f64(const uint8_t *p);

/* encode the two command frames (64 bytes each); _v: in wire version (EXSCE_GEN3_VERSION or _VERSION_F32) */
void exsce_gen3_encode_cmd(const struct exsce_gen3_wire_cmd *c, uint8_t torque_frame[64], uint8_t aux_frame[64]);
void exsce_gen3_encode_cmd_v(const struct exsce_gen3_wire_cmd *c, unsigned version, uint8_t torque_frame[64],
                             uint8_t aux_frame[64]);
/* encode / decode a configuration frame (16 bytes) with the given identifier; decode accepts
   both wire versions and stores the frame's in c->version (encode ignores c->version) */
void exsce_gen3_encode_cfg(uint32_t can_id, const struct exsce_gen3_wire_cfg *c, uint8_t out[16]);
void exsce_gen3_encode_cfg_v(uint32_t can_id, const struct exsce_gen3_wire_cfg *c, unsigned version, uint8_t out[16]);
int exsce_gen3_decode_cfg(uint32_t can_id, const uint8_t *data, size_t len, struct exsce_gen3_wire_cfg *c);
/* encode the three feedback frames (the robot side; used by tests and stand-ins) */
void exsce_gen3_encode_fb(const struct exsce_gen3_wire_fb *f, uint8_t pos_frame[64], uint8_t vt_frame[64],
                          uint8_t status_frame[64]);
void exsce_gen3_encode_fb_v(const struct exsce_gen3_wire_fb *f, unsigned version, uint8_t pos_frame[64],
                            uint8_t vt_frame[64], uint8_t status_frame[64]);
/* check one cyclic frame (length, magic, version, CRC); on success store its frame id. _v: of
   wire `version`; a well-formed frame of the other version is EXSCE_GEN3_DEC_MISMATCH */
int exsce_gen3_check_cyclic(uint32_t can_id, const uint8_t *data, size_t len, uint16_t *frame_id);
int exsce_gen3_check_cyclic_v(uint32_t can_id, const uint8_t *data, size_t len, unsigned version, uint16_t *frame_id);
/* decode the fields of a checked feedback frame into fb (only the fields that frame carries;
   the layout of the frame's own version) */
void exsce_gen3_decode_fb_part(uint32_t can_id, const uint8_t *data, struct exsce_gen3_wire_fb *fb);
/* the torques of a checked command torque frame (the layout of the frame's own version) */
void exsce_gen3_decode_cmd_torque(const uint8_t *data, double torque[EXSCE_GEN3_NJ]);
/* v as a binary32, rounded toward zero: a float32 torque command is never larger than the
   (clamped) binary64 one; NaN stays NaN, an infinity stays infinite */
float exsce_gen3_f32_toward_zero(double v);
/* "float64", "float32" or NULL for another version byte */
const char *exsce_gen3_wire_name(unsigned version);

/* ---- set-point frame (bridge -> controller), self-contained ---------------------------------
 * 0x230, 64 bytes: magic 0xE3, layout version EXSCE_GEN3_SETPOINT_VERSION, seq (u16: the
 * targets one bridge run forwarded, from 1), q[7] (binary64, rad, unwrapped: SI, not Kortex
 * degrees), epoch (u16: that bridge run, random, nonzero), CRC as every frame. The bridge
 * forwards a target an operator published on zenoh "<prefix>/setpoint". */
#define EXSCE_GEN3_ID_SETPOINT 0x230u /* robot side -> controller, 64 B */
#define EXSCE_GEN3_SETPOINT_LEN 64u
#define EXSCE_GEN3_SETPOINT_VERSION 0x01u

struct exsce_gen3_wire_setpoint {
    uint16_t seq;
    uint16_t epoch;
    double q[EXSCE_GEN3_NJ]; /* rad */
};

void exsce_gen3_encode_setpoint(const struct exsce_gen3_wire_setpoint *s, uint8_t out[64]);
/* EXSCE_GEN3_DEC_OK, _FOREIGN (another identifier) or _CORRUPT (length, magic, version, CRC) */
int exsce_gen3_decode_setpoint(uint32_t can_id, const uint8_t *data, size_t len, struct exsce_gen3_wire_setpoint *s);

/* ---- gripper frames (the Gen3's interconnect: a Robotiq 2F-85 class gripper), self-contained ------
 * As Kortex's GripperCyclic MotorCommand / MotorFeedback: position, velocity and force in percent,
 * always sent together. Position: 0 % = fully open, 100 % = closed (Robotiq's convention); velocity:
 * % of the gripper's maximum speed; force: % of its maximum force, positive squeezing (closing).
 * 0x112, 24 bytes, controller -> robot, sent before the cycle's torque frames with the cycle's frame
 * id: magic 0xE3, layout version EXSCE_GEN3_GRIPPER_VERSION, frame id (u16), position, velocity, force
 * (binary32, %), motor id (u8, 1), flags (u8: EXSCE_GEN3_GRIP_CMD_ENABLE: apply it; without, the
 * command in force stays), 4 bytes reserved (0), CRC as every frame.
 * 0x213, 24 bytes, robot -> controller, the feedback of the stepped frame id: the same header, the
 * measured position (%), velocity (% of the maximum speed per second, + opening) and force (% of the
 * maximum, + squeezing), motor id, status (u8: EXSCE_GEN3_GRIP_ST_*), 4 bytes reserved, CRC. */
#define EXSCE_GEN3_ID_CMD_GRIPPER 0x112u /* controller -> robot, 24 B */
#define EXSCE_GEN3_ID_FB_GRIPPER 0x213u  /* robot -> controller, 24 B */
#define EXSCE_GEN3_GRIPPER_LEN 24u
#define EXSCE_GEN3_GRIPPER_VERSION 0x01u
#define EXSCE_GEN3_GRIP_CMD_ENABLE 0x1u     /* apply the command (else the one in force stays) */
#define EXSCE_GEN3_GRIP_ST_DETECTED 0x1u    /* closing stopped on an object at the force limit */
#define EXSCE_GEN3_GRIP_ST_COMMANDED 0x2u   /* the robot has taken a command (else it holds) */

struct exsce_gen3_wire_gripper {
    uint16_t frame_id;
    float position; /* %: 0 open .. 100 closed */
    float velocity; /* %: of the maximum speed (feedback: per second, + opening) */
    float force;    /* %: of the maximum force (+ squeezing) */
    uint8_t motor_id;
    uint8_t flags; /* command: EXSCE_GEN3_GRIP_CMD_*; feedback: EXSCE_GEN3_GRIP_ST_* */
};

/* encode a gripper frame with identifier can_id (EXSCE_GEN3_ID_CMD_GRIPPER or _FB_GRIPPER) */
void exsce_gen3_encode_gripper(uint32_t can_id, const struct exsce_gen3_wire_gripper *g, uint8_t out[24]);
/* EXSCE_GEN3_DEC_OK, _FOREIGN (another identifier) or _CORRUPT (length, magic, version, CRC, a
   non-finite value) */
int exsce_gen3_decode_gripper(uint32_t can_id, const uint8_t *data, size_t len, struct exsce_gen3_wire_gripper *g);

#endif
