/*
 * exsce_gen3.h - robif target "kinova_gen3": a Kinova Gen3 7-DoF in low-level torque mode,
 * reached through a frame transport (SLCAN over a serial device or pseudo-terminal, or
 * Linux SocketCAN). C99, no heap, no credentials.
 *
 * Lifecycle (the application main is the control loop):
 *
 *     struct exsce_gen3 robot;                     static or automatic storage
 *     exsce_gen3_configure(&robot, argc, argv, app_option, app_user);   defaults < file < env < args
 *     exsce_gen3_connect(&robot);                  open the transport, ping the robot
 *     exsce_gen3_start(&robot);                    low-level servoing, refresh, torque mode
 *     while (running) {
 *         exsce_gen3_read(&robot, q, qd, tau);     measured state of this cycle (blocking)
 *         control(q, qd, tau, tau_cmd);
 *         exsce_gen3_write(&robot, tau_cmd);       this cycle's command, sent now
 *     }
 *     exsce_gen3_stop(&robot);                     zero torque, position mode, single-level
 *     exsce_gen3_shutdown(&robot);                 close the transport
 *
 * Units at this API are SI: rad (positions unwrapped to a continuous angle), rad/s, N.m.
 * On the wire they are the Kortex units: degrees in [0, 360), degrees per second, N.m.
 *
 * Cycle semantics (Kortex BaseCyclic): write() sends the command of frame id F
 * (F = previous + 1, wrapping at 65536; every actuator's command_id is F; the position
 * field is the measured position; flags SERVO_ENABLE). read() waits for the feedback that
 * echoes F: it retransmits the same command every retransmit period (the robot answers a
 * repeated frame id from its cache without stepping again) and gives up after the
 * watchdog period without valid feedback. Feedback frames with a bad CRC, an old frame id
 * (stale), the frame id already answered (duplicate) or non-finite values are rejected
 * and counted.
 *
 * Set-points: a set-point frame (0x230, a joint-space target the bridge forwards from zenoh
 * "<prefix>/setpoint") that arrives while read() waits for feedback (or during a configuration
 * request) is checked (CRC, then its sequence number: a new bridge run (epoch) or a seq after the
 * last one accepted; a repeated or older one is stale) and kept; exsce_gen3_take_setpoint() hands
 * the newest one to the application once. It never changes the cycle: no extra wait, no send.
 *
 * Safety, all inside this library: the watchdog (at most 1000 ms); clamping of commands to
 * the effort limits (default: the model's, exsce_gen3_model_limits.h; Gen3: 39 N.m joints
 * 1-4, 9 N.m joints 5-7) with a count; a protective stop when a measured joint speed exceeds
 * its limit (Gen3: 1.3963 rad/s joints 1-4, 1.2218 rad/s joints 5-7); configuration may only
 * tighten those limits (--allow-loosening-limits overrides, loudly); a stop when the robot
 * reports a major fault; a stop when, after start, a feedback frame shows the robot out of
 * low-level servoing or an actuator out of torque mode; a stop when the transport fails or
 * the peer closes it; NaN/Inf guards on measurements and commands; a clean stop on SIGINT,
 * SIGTERM and SIGHUP (exsce_gen3_install_signal_handlers). Every safety stop first commands
 * zero torque, then leaves torque mode.
 */
#ifndef EXSCE_GEN3_H
#define EXSCE_GEN3_H

#include <stddef.h>
#include <stdint.h>

#include "exsce_gen3_transport.h"
#include "exsce_gen3_wire.h"

/* return codes; the suggested process exit status is in parentheses */
#define EXSCE_GEN3_OK 0
#define EXSCE_GEN3_E_CONFIG 2     /* bad configuration or robot unreachable at connect (2) */
#define EXSCE_GEN3_E_WATCHDOG 3   /* no valid feedback within the watchdog period (3) */
#define EXSCE_GEN3_E_VELOCITY 4   /* protective stop: joint speed over its limit (4) */
#define EXSCE_GEN3_E_FAULT 5      /* the robot reported a major fault or refused a request (5) */
#define EXSCE_GEN3_E_NONFINITE 6  /* the controller commanded NaN or Inf (6) */
#define EXSCE_GEN3_E_IO 7         /* the transport failed (7) */
#define EXSCE_GEN3_E_STATE 8      /* API misuse: wrong lifecycle state (8) */
#define EXSCE_GEN3_E_MODE 9       /* the robot left low-level servoing or torque mode (9) */
#define EXSCE_GEN3_E_SIGNAL 130   /* stopped by SIGINT, SIGTERM or SIGHUP (130 / 143 / 129) */

/* bounds of the configuration */
#define EXSCE_GEN3_WATCHDOG_MAX_MS 1000.0        /* watchdog-ms above this is refused ... */
#define EXSCE_GEN3_WATCHDOG_LOOSE_MAX_MS 10000.0 /* ... up to this with --allow-loosening-limits */
#define EXSCE_GEN3_REQUEST_TIMEOUT_MAX_MS 5000.0 /* a stop waits at most this per mode request */
#define EXSCE_GEN3_CONFIG_LINE_MAX 1024          /* characters per config file line, newline excluded */
#define EXSCE_GEN3_CONFIG_FILE_MAX 65536L        /* bytes per config file */

enum exsce_gen3_transport_kind {
    EXSCE_GEN3_SLCAN = 0,     /* open an existing serial device / pty slave (device = its path) */
    EXSCE_GEN3_SLCAN_PTY = 1, /* create a pty, publish its slave at device (a symlink path) */
    EXSCE_GEN3_SOCKETCAN = 2, /* raw CAN FD socket, device = interface name */
    EXSCE_GEN3_CUSTOM = 3     /* a transport given with exsce_gen3_set_transport (tests, adapters) */
};

struct exsce_gen3_config {
    int transport;                       /* enum exsce_gen3_transport_kind */
    char device[EXSCE_GEN3_PATH_MAX];    /* see the transport kinds; no default */
    double watchdog_s;                   /* default 0.5 */
    double retransmit_s;                 /* default 0.02 */
    double connect_timeout_s;            /* default 5.0: wait this long for the robot at connect */
    double request_timeout_s;            /* default 1.0: per configuration request */
    double torque_limit[EXSCE_GEN3_NJ];  /* N.m; default and maximum: the model's (Gen3: 39 x4, 9 x3) */
    double velocity_limit[EXSCE_GEN3_NJ]; /* rad/s; default and maximum: the model's (Gen3: 1.3963 x4, 1.2218 x3) */
    int allow_loosening_limits;          /* 1: accept limits above the model's (command line only; warns) */
    unsigned initial_frame_id;           /* default 0 */
    int verbose;                         /* 0: errors only; 1: lifecycle messages on stderr */
    unsigned wire;                       /* wire version: EXSCE_GEN3_VERSION (float64, default) or _VERSION_F32 */
};

struct exsce_gen3_stats {
    unsigned long cycles;          /* completed exchanges (valid feedback for the frame sent) */
    unsigned long frames_sent;     /* cyclic command frame pairs, retransmissions included */
    unsigned long retransmits;
    unsigned long corrupted;       /* frames with bad length, magic, version or CRC */
    unsigned long stale;           /* feedback for a frame id older than the last one answered */
    unsigned long duplicates;      /* feedback for the frame id already answered */
    unsigned long nonfinite_fb;    /* feedback frames rejected for NaN/Inf values */
    unsigned long bad_command_id;  /* feedback whose per-actuator command ids do not echo F */
    unsigned long foreign;         /* frames with identifiers of no interest */
    unsigned long clamped;         /* commanded torques clamped to the effort limit (per joint) */
    unsigned long clamped_cycles;  /* cycles in which at least one torque was clamped */
    unsigned long cfg_requests;
    unsigned long setpoints;          /* set-point frames accepted */
    unsigned long setpoints_stale;    /* set-point frames with a repeated or older seq */
    unsigned long setpoints_rejected; /* set-point frames with non-finite values */
    unsigned long gripper_feedback;   /* gripper feedback frames (0x213) accepted */
    unsigned long gripper_rejected;   /* gripper feedback frames with a bad length, version, CRC or value */
    double rtt_last_s;             /* last exchange: first send to complete feedback */
    double rtt_max_s;
};

/* state of the robot interface: give it static or automatic storage; no heap is used */
struct exsce_gen3 {
    struct exsce_gen3_config cfg;
    struct exsce_gen3_transport tp;
    union {
        struct exsce_gen3_slcan slcan;
        struct exsce_gen3_socketcan socketcan;
    } tstore;
    int state; /* 0 configured, 1 connected, 2 started (torque mode), 3 stopped */
    int watch_modes; /* 1 from the end of start() to stop(): every feedback must show torque mode */
    int error; /* first safety error met (EXSCE_GEN3_E_*), 0 while all is well */
    uint16_t frame_id;  /* frame id of the last command written */
    uint16_t cfg_seq;
    int awaiting;       /* a command was written and its feedback not yet read */
    int have_answer;
    uint16_t answered;  /* last frame id whose feedback was accepted */
    double t_sent;      /* time of the first send of the awaited frame */
    double t_valid;     /* time of the last valid feedback (watchdog reference) */
    uint8_t cmd_torque[64], cmd_aux[64];
    struct exsce_gen3_wire_fb fb;      /* last accepted feedback (wire units) */
    double q[EXSCE_GEN3_NJ], qd[EXSCE_GEN3_NJ], tau[EXSCE_GEN3_NJ]; /* SI, q unwrapped */
    double tau_cmd[EXSCE_GEN3_NJ];     /* last command sent (after clamping) */
    int have_q;
    struct exsce_gen3_stats stats;
    char message[256];                 /* last error message */
    struct {
        int have, fresh;               /* one was accepted in this run; accepted and not yet taken */
        uint16_t seq, epoch;
        double q[EXSCE_GEN3_NJ];       /* rad */
        double t_rx;                   /* arrival, CLOCK_MONOTONIC seconds */
    } setpoint;                        /* the newest set-point frame (see the file comment) */
    struct {
        int enabled;                   /* exsce_gen3_set_gripper was called: every command carries 0x112 */
        float position, velocity, force; /* the command, % (exsce_gen3_wire.h) */
        uint8_t frame[24];             /* the encoded 0x112 of the last command issued */
        int have_fb;
        struct exsce_gen3_wire_gripper fb; /* the newest gripper feedback (wire units) */
    } gripper;                         /* the gripper channel (Kortex's interconnect) */
};

/* Called for options the library does not know: return 1 if consumed, 0 if unknown
   (-> configuration error), -1 for a bad value (write a message into err). */
typedef int (*exsce_gen3_option_fn)(void *user, const char *key, const char *value, char *err, size_t errlen);

/* Configuration, lowest to highest precedence:
 *   built-in defaults;
 *   a file named by --config FILE or EXSCE_GEN3_CONFIG (lines "key = value", '#' comments);
 *   environment EXSCE_GEN3_TRANSPORT, _DEVICE, _WATCHDOG_MS, _RETRANSMIT_MS,
 *   _CONNECT_TIMEOUT_MS, _REQUEST_TIMEOUT_MS, _INITIAL_FRAME_ID, _VERBOSE, _WIRE;
 *   command-line options "--key value" or "--key=value": transport (slcan | slcan-pty |
 *   socketcan), device, watchdog-ms, retransmit-ms, connect-timeout-ms, request-timeout-ms,
 *   initial-frame-id, torque-limits (7 comma-separated N.m), velocity-limits (7 rad/s),
 *   verbose, wire (float64 | float32: the wire format, exsce_gen3_wire.h); the flag
 *   --allow-loosening-limits (no value; command line only). In files '_'
 *   and '-' are the same in keys; a file is text of at most EXSCE_GEN3_CONFIG_FILE_MAX bytes
 *   and lines of at most EXSCE_GEN3_CONFIG_LINE_MAX characters (else an error naming the line),
 *   a regular file (a FIFO, device or directory is refused unopened), each key at most once
 *   (param once per member NAME). Numbers everywhere are decimal (exsce_gen3_strtod).
 * Torque and velocity limits may only be at or below the model's (exsce_gen3_model_limits.h),
 * the watchdog at most EXSCE_GEN3_WATCHDOG_MAX_MS, unless --allow-loosening-limits is given
 * (then a warning on stderr lists what is loosened).
 * Returns EXSCE_GEN3_OK or EXSCE_GEN3_E_CONFIG (message in r->message). */
int exsce_gen3_configure(struct exsce_gen3 *r, int argc, char **argv, exsce_gen3_option_fn app_option,
                         void *app_user);
void exsce_gen3_config_defaults(struct exsce_gen3_config *c);
/* apply one option (as on the command line, key without "--"); 1 done, 0 unknown key, -1 bad value */
int exsce_gen3_config_option(struct exsce_gen3_config *c, const char *key, const char *value, char *err,
                             size_t errlen);

/* strtod for decimal numbers only: [-]digits[.digits][(e|E)[+|-]digits] with a digit before the
   exponent; hexadecimal (0x10, 0x1p4), inf, nan, a leading '+' or white space are not numbers
   (*end = s, as strtod does when it finds none). errno is strtod's (ERANGE). */
double exsce_gen3_strtod(const char *s, char **end);

/* use this transport instead of the configured kind (call after configure, before connect;
   the transport's open() still receives cfg.device) */
void exsce_gen3_set_transport(struct exsce_gen3 *r, const struct exsce_gen3_transport *tp);
/* the model's limits compiled into the library (exsce_gen3_model_limits.h) */
extern const double exsce_gen3_model_torque_limit[EXSCE_GEN3_NJ];
extern const double exsce_gen3_model_velocity_limit[EXSCE_GEN3_NJ];
extern const char exsce_gen3_model_name[];

/* open the transport and ping the robot (EXSCE_GEN3_E_CONFIG if it does not answer within
   connect_timeout_s or the device cannot be opened) */
int exsce_gen3_connect(struct exsce_gen3 *r);
/* the mode switch: low-level servoing, a refresh exchange, a first command holding the
   measured position, then torque mode on actuators 1..7 */
int exsce_gen3_start(struct exsce_gen3 *r);
/* the measured state of this cycle; blocks until the feedback of the last command arrives */
int exsce_gen3_read(struct exsce_gen3 *r, double q[EXSCE_GEN3_NJ], double qd[EXSCE_GEN3_NJ],
                    double tau[EXSCE_GEN3_NJ]);
/* this cycle's torque command (N.m), guarded and clamped, sent at once */
int exsce_gen3_write(struct exsce_gen3 *r, const double tau_cmd[EXSCE_GEN3_NJ]);
/* zero torque, actuators back to position mode, single-level servoing (best effort) */
int exsce_gen3_stop(struct exsce_gen3 *r);
void exsce_gen3_shutdown(struct exsce_gen3 *r);

/* 1 and the target (rad) of the newest set-point frame accepted since the last call, else 0;
   t_rx (may be NULL): when it arrived, CLOCK_MONOTONIC seconds */
int exsce_gen3_take_setpoint(struct exsce_gen3 *r, double q[EXSCE_GEN3_NJ], double *t_rx);

/* The gripper channel (Kortex GripperCyclic, exsce_gen3_wire.h): from now on every command frame set
   carries the gripper command position, velocity, force (%: 0 open .. 100 closed; % of the maximum
   speed; % of the maximum force), sent before the torque frames with the same frame id. Returns
   EXSCE_GEN3_OK, or EXSCE_GEN3_E_CONFIG (message in r->message) for a value outside [0, 100] */
int exsce_gen3_set_gripper(struct exsce_gen3 *r, double position, double velocity, double force);
/* 1 and the newest gripper feedback frame received (any time before), else 0 */
int exsce_gen3_gripper_feedback(const struct exsce_gen3 *r, struct exsce_gen3_wire_gripper *out);

/* SIGINT/SIGTERM/SIGHUP set a flag that read() and write() turn into a clean stop */
void exsce_gen3_install_signal_handlers(void);
int exsce_gen3_stop_requested(void); /* 0 or the signal number */

/* helpers exposed for tests */
double exsce_gen3_deg_to_rad_unwrapped(double deg, double previous_rad, int have_previous);
double exsce_gen3_rad_to_wire_deg(double rad);
/* clamp to +-limit; NaN stays NaN; returns 1 if clamped */
int exsce_gen3_clamp(double *v, double limit);
/* the last accepted feedback in wire units */
const struct exsce_gen3_wire_fb *exsce_gen3_feedback(const struct exsce_gen3 *r);
/* counters as one JSON object (no newline) */
int exsce_gen3_stats_json(const struct exsce_gen3 *r, char *out, size_t outlen);
/* the pty slave path of the slcan-pty transport ("" otherwise) */
const char *exsce_gen3_pty_slave(const struct exsce_gen3 *r);

#endif
