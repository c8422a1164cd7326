/*
 * exsce_gen3.c - the kinova_gen3 robif: configuration, lifecycle, one exchange per cycle,
 * unit conversion and safety (see exsce_gen3.h for the contract, README.md for the frames).
 */
#define _POSIX_C_SOURCE 200809L
#include "exsce_gen3.h"
#include "exsce_gen3_model_limits.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define PI 3.14159265358979323846
#define FB_ALL 0x7u

static volatile sig_atomic_t g_stop_signal = 0;

const double exsce_gen3_model_torque_limit[EXSCE_GEN3_NJ] = EXSCE_GEN3_MODEL_TORQUE_LIMITS;
const double exsce_gen3_model_velocity_limit[EXSCE_GEN3_NJ] = EXSCE_GEN3_MODEL_VELOCITY_LIMITS;
const char exsce_gen3_model_name[] = EXSCE_GEN3_MODEL_NAME;

static void on_signal(int sig) { g_stop_signal = sig; }

void exsce_gen3_install_signal_handlers(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: a blocking poll() returns EINTR */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGHUP, &sa, NULL);
}

int exsce_gen3_stop_requested(void) { return (int)g_stop_signal; }

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void say(const struct exsce_gen3 *r, const char *fmt, ...)
{
    va_list ap;
    if (!r->cfg.verbose) return;
    va_start(ap, fmt);
    fputs("exsce-gen3: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static int fail(struct exsce_gen3 *r, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->message, sizeof r->message, fmt, ap);
    va_end(ap);
    return code;
}

/* ---- units ---------------------------------------------------------------------------- */

double exsce_gen3_deg_to_rad_unwrapped(double deg, double previous_rad, int have_previous)
{
    double a = deg * (PI / 180.0);
    if (!have_previous) {
        if (a > PI) a -= 2.0 * PI;
        return a;
    }
    return a + 2.0 * PI * floor((previous_rad - a) / (2.0 * PI) + 0.5);
}

double exsce_gen3_rad_to_wire_deg(double rad)
{
    double d = fmod(rad * (180.0 / PI), 360.0);
    if (d < 0.0) d += 360.0;
    if (d >= 360.0) d -= 360.0;
    return d;
}

int exsce_gen3_clamp(double *v, double limit)
{
    if (*v > limit) {
        *v = limit;
        return 1;
    }
    if (*v < -limit) {
        *v = -limit;
        return 1;
    }
    return 0;
}

/* ---- configuration -------------------------------------------------------------------- */

void exsce_gen3_config_defaults(struct exsce_gen3_config *c)
{
    memset(c, 0, sizeof *c);
    c->transport = EXSCE_GEN3_SLCAN;
    c->watchdog_s = 0.5;
    c->retransmit_s = 0.02;
    c->connect_timeout_s = 5.0;
    c->request_timeout_s = 1.0;
    c->wire = EXSCE_GEN3_VERSION;
    memcpy(c->torque_limit, exsce_gen3_model_torque_limit, sizeof c->torque_limit);
    memcpy(c->velocity_limit, exsce_gen3_model_velocity_limit, sizeof c->velocity_limit);
}

double exsce_gen3_strtod(const char *s, char **end)
{
    const char *p = s;
    int digits = 0;
    double v;
    if (*p == '-') ++p;
    for (; isdigit((unsigned char)*p); ++p) ++digits;
    if (*p == '.')
        for (++p; isdigit((unsigned char)*p); ++p) ++digits;
    if (digits && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        if (*q == '+' || *q == '-') ++q;
        if (isdigit((unsigned char)*q))
            for (p = q; isdigit((unsigned char)*p);) ++p;
    }
    v = strtod(s, end);
    if (!digits || *end != p) { /* not decimal, or strtod read more (0x10, 0x1p4) */
        *end = (char *)s;
        return 0.0;
    }
    return v;
}

static int parse_double(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v;
    if (!s || !*s) return -1;
    errno = 0;
    v = exsce_gen3_strtod(s, &end);
    while (*end && isspace((unsigned char)*end)) ++end;
    if (errno || *end || !(v >= lo && v <= hi)) return -1;
    *out = v;
    return 0;
}

static int parse_list7(const char *s, double lo, double hi, double out[EXSCE_GEN3_NJ])
{
    double tmp[EXSCE_GEN3_NJ];
    int j;
    const char *p = s;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        char *end;
        errno = 0;
        tmp[j] = exsce_gen3_strtod(p, &end);
        if (errno || end == p || !(tmp[j] >= lo && tmp[j] <= hi)) return -1;
        p = end;
        while (*p == ' ') ++p;
        if (j < EXSCE_GEN3_NJ - 1) {
            if (*p != ',') return -1;
            for (++p; *p == ' ';) ++p;
        }
    }
    while (*p == ' ') ++p;
    if (*p) return -1;
    memcpy(out, tmp, sizeof tmp);
    return 0;
}

static int key_is(const char *key, const char *want)
{
    for (; *key && *want; ++key, ++want) {
        char a = *key == '_' ? '-' : *key;
        if (a != *want) return 0;
    }
    return *key == '\0' && *want == '\0';
}

int exsce_gen3_config_option(struct exsce_gen3_config *c, const char *key, const char *value, char *err,
                             size_t errlen)
{
    double v;
    if (key_is(key, "transport")) {
        if (strcmp(value, "slcan") == 0) c->transport = EXSCE_GEN3_SLCAN;
        else if (strcmp(value, "slcan-pty") == 0) c->transport = EXSCE_GEN3_SLCAN_PTY;
        else if (strcmp(value, "socketcan") == 0) c->transport = EXSCE_GEN3_SOCKETCAN;
        else {
            snprintf(err, errlen, "unknown transport '%s' (slcan, slcan-pty or socketcan)", value);
            return -1;
        }
        return 1;
    }
    if (key_is(key, "wire")) {
        if (strcmp(value, "float64") == 0) c->wire = EXSCE_GEN3_VERSION;
        else if (strcmp(value, "float32") == 0) c->wire = EXSCE_GEN3_VERSION_F32;
        else {
            snprintf(err, errlen, "unknown wire format '%s' (float64 or float32)", value);
            return -1;
        }
        return 1;
    }
    if (key_is(key, "device")) {
        if (!value[0] || strlen(value) >= sizeof c->device) {
            snprintf(err, errlen, "device: empty or longer than %d characters", EXSCE_GEN3_PATH_MAX - 1);
            return -1;
        }
        snprintf(c->device, sizeof c->device, "%s", value);
        return 1;
    }
#define MS_OPTION(name, field, lo, hi)                                                        \
    if (key_is(key, name)) {                                                                  \
        if (parse_double(value, lo, hi, &v) != 0) {                                           \
            snprintf(err, errlen, "%s: expected milliseconds in [%g, %g], got '%s'", name, (double)(lo), \
                     (double)(hi), value);                                                    \
            return -1;                                                                        \
        }                                                                                     \
        c->field = v / 1000.0;                                                                \
        return 1;                                                                             \
    }
    if (key_is(key, "watchdog-ms")) {
        double hi = c->allow_loosening_limits ? EXSCE_GEN3_WATCHDOG_LOOSE_MAX_MS : EXSCE_GEN3_WATCHDOG_MAX_MS;
        if (parse_double(value, 1, hi, &v) != 0) {
            if (parse_double(value, 1, EXSCE_GEN3_WATCHDOG_LOOSE_MAX_MS, &v) == 0)
                snprintf(err, errlen,
                         "watchdog-ms: %s ms is above the maximum of %g ms (a longer watchdog needs "
                         "--allow-loosening-limits, up to %g ms)",
                         value, EXSCE_GEN3_WATCHDOG_MAX_MS, EXSCE_GEN3_WATCHDOG_LOOSE_MAX_MS);
            else
                snprintf(err, errlen, "watchdog-ms: expected milliseconds in [1, %g], got '%s'", hi, value);
            return -1;
        }
        c->watchdog_s = v / 1000.0;
        return 1;
    }
    MS_OPTION("retransmit-ms", retransmit_s, 1, 600000)
    MS_OPTION("connect-timeout-ms", connect_timeout_s, 1, 600000)
    MS_OPTION("request-timeout-ms", request_timeout_s, 1, EXSCE_GEN3_REQUEST_TIMEOUT_MAX_MS)
#undef MS_OPTION
    if (key_is(key, "initial-frame-id")) {
        if (parse_double(value, 0, 65535, &v) != 0 || v != floor(v)) {
            snprintf(err, errlen, "initial-frame-id: expected an integer in [0, 65535], got '%s'", value);
            return -1;
        }
        c->initial_frame_id = (unsigned)v;
        return 1;
    }
    if (key_is(key, "verbose")) {
        if (parse_double(value, 0, 9, &v) != 0) {
            snprintf(err, errlen, "verbose: expected 0 or 1, got '%s'", value);
            return -1;
        }
        c->verbose = (int)v;
        return 1;
    }
    if (key_is(key, "torque-limits") || key_is(key, "velocity-limits")) {
        int torque = key_is(key, "torque-limits"), j;
        const char *name = torque ? "torque-limits" : "velocity-limits", *unit = torque ? "N.m" : "rad/s";
        const double *model = torque ? exsce_gen3_model_torque_limit : exsce_gen3_model_velocity_limit;
        double tmp[EXSCE_GEN3_NJ];
        if (parse_list7(value, 0.0, torque ? 1000.0 : 100.0, tmp) != 0) {
            snprintf(err, errlen, "%s: expected 7 comma-separated values in %s, got '%s'", name, unit, value);
            return -1;
        }
        for (j = 0; j < EXSCE_GEN3_NJ && !c->allow_loosening_limits; ++j)
            if (tmp[j] > model[j]) {
                snprintf(err, errlen,
                         "%s: joint %d: %g %s is above the model's limit %g %s (%s); configuration may only "
                         "tighten the model's limits (--allow-loosening-limits overrides)",
                         name, j + 1, tmp[j], unit, model[j], unit, exsce_gen3_model_name);
                return -1;
            }
        memcpy(torque ? c->torque_limit : c->velocity_limit, tmp, sizeof tmp);
        return 1;
    }
    if (key_is(key, "allow-loosening-limits")) {
        snprintf(err, errlen, "allow-loosening-limits: only as the command-line flag --allow-loosening-limits");
        return -1;
    }
    return 0;
}

/* the loud part of --allow-loosening-limits: say on every start what is above the model */
static void warn_loosened(const struct exsce_gen3_config *c)
{
    int j, n = 0;
    fprintf(stderr, "exsce-gen3: WARNING: --allow-loosening-limits: limits above the model's (%s) are accepted",
            exsce_gen3_model_name);
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        if (c->torque_limit[j] > exsce_gen3_model_torque_limit[j])
            fprintf(stderr, "%s joint %d torque %g > %g N.m", n++ ? "," : ":", j + 1, c->torque_limit[j],
                    exsce_gen3_model_torque_limit[j]);
        if (c->velocity_limit[j] > exsce_gen3_model_velocity_limit[j])
            fprintf(stderr, "%s joint %d velocity %g > %g rad/s", n++ ? "," : ":", j + 1, c->velocity_limit[j],
                    exsce_gen3_model_velocity_limit[j]);
    }
    if (c->watchdog_s * 1000.0 > EXSCE_GEN3_WATCHDOG_MAX_MS)
        fprintf(stderr, "%s watchdog %g > %g ms", n++ ? "," : ":", c->watchdog_s * 1000.0,
                EXSCE_GEN3_WATCHDOG_MAX_MS);
    fprintf(stderr, "%s\n", n ? "" : " (none is loosened now)");
    fflush(stderr);
}

static int apply(struct exsce_gen3 *r, const char *where, const char *key, const char *value,
                 exsce_gen3_option_fn app, void *user)
{
    char err[200];
    int k;
    err[0] = '\0';
    k = exsce_gen3_config_option(&r->cfg, key, value, err, sizeof err);
    if (k == 0 && app) k = app(user, key, value, err, sizeof err);
    if (k == 0) return fail(r, EXSCE_GEN3_E_CONFIG, "%s: unknown option '%s'", where, key);
    if (k < 0) return fail(r, EXSCE_GEN3_E_CONFIG, "%s: %s", where, err[0] ? err : "bad value");
    return EXSCE_GEN3_OK;
}

/* the keys a config file has set, with their lines: a key may be set once (param once per member) */
#define SEEN_MAX 64
#define SEEN_KEY 64
struct seen_keys {
    char key[SEEN_MAX][SEEN_KEY];
    int line[SEEN_MAX];
    int n;
};

/* the line that set key (with param: its member NAME) before, else 0; records it when new */
static int seen_before(struct seen_keys *seen, const char *key, const char *value, int lineno)
{
    char id[SEEN_KEY];
    int i, n = 0;
    for (; key[n] && n < SEEN_KEY - 1; ++n) id[n] = key[n] == '_' ? '-' : key[n];
    id[n] = '\0';
    if (strcmp(id, "param") == 0) {
        const char *eq = strchr(value, '=');
        snprintf(id, sizeof id, "param %.*s", eq ? (int)(eq - value) : 0, value);
    }
    for (i = 0; i < seen->n; ++i)
        if (strcmp(seen->key[i], id) == 0) return seen->line[i];
    if (seen->n < SEEN_MAX) { /* more distinct keys than options exist: the unknown ones fail anyway */
        snprintf(seen->key[seen->n], SEEN_KEY, "%s", id);
        seen->line[seen->n++] = lineno;
    }
    return 0;
}

/* apply one "key = value" line (in place); blank lines and '#' comments are skipped */
static int file_line(struct exsce_gen3 *r, const char *path, int lineno, char *p, exsce_gen3_option_fn app,
                     void *user, struct seen_keys *seen)
{
    int first;
    char *eq, *k, *v, *e;
    char where[EXSCE_GEN3_PATH_MAX + 24];
    while (isspace((unsigned char)*p)) ++p;
    if (*p == '#' || *p == '\0') return EXSCE_GEN3_OK;
    eq = strchr(p, '=');
    if (!eq) return fail(r, EXSCE_GEN3_E_CONFIG, "%s:%d: expected 'key = value'", path, lineno);
    *eq = '\0';
    k = p;
    v = eq + 1;
    e = eq;
    while (e > k && isspace((unsigned char)e[-1])) *--e = '\0';
    while (isspace((unsigned char)*v)) ++v;
    e = v + strlen(v);
    while (e > v && isspace((unsigned char)e[-1])) *--e = '\0';
    snprintf(where, sizeof where, "%s:%d", path, lineno);
    first = seen_before(seen, k, v, lineno);
    if (first) return fail(r, EXSCE_GEN3_E_CONFIG, "%s: '%s' is set twice (first on line %d)", where, k, first);
    return apply(r, where, k, v, app, user);
}

static const char *file_kind(mode_t m)
{
    return S_ISDIR(m) ? "a directory" : S_ISFIFO(m) ? "a FIFO" : S_ISCHR(m) ? "a character device"
         : S_ISBLK(m) ? "a block device" : S_ISSOCK(m) ? "a socket" : "not a regular file";
}

/* A regular file opened for reading, else NULL with the reason in why. A FIFO, a device or a
   directory is refused before it is opened (open() of a FIFO without a writer blocks forever,
   opening a device may act on it); the descriptor is opened without blocking and checked again,
   so a file replaced by a FIFO in between is refused too. */
static FILE *open_regular(const char *path, char *why, size_t whylen)
{
    struct stat st;
    FILE *f;
    int fd, flags;
    if (stat(path, &st) != 0) {
        snprintf(why, whylen, "%s", strerror(errno));
        return NULL;
    }
    if (!S_ISREG(st.st_mode)) {
        snprintf(why, whylen, "not a regular file (%s)", file_kind(st.st_mode));
        return NULL;
    }
    fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY);
    if (fd < 0) {
        snprintf(why, whylen, "%s", strerror(errno));
        return NULL;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || (flags = fcntl(fd, F_GETFL)) == -1 ||
        fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) == -1 || (f = fdopen(fd, "r")) == NULL) {
        snprintf(why, whylen, "not a regular file (%s)", file_kind(st.st_mode));
        close(fd);
        return NULL;
    }
    return f;
}

/* Read a config file: whole lines (at most EXSCE_GEN3_CONFIG_LINE_MAX characters), text only
   (no NUL or other control bytes but tab and CR), at most EXSCE_GEN3_CONFIG_FILE_MAX bytes. */
static int load_file(struct exsce_gen3 *r, const char *path, exsce_gen3_option_fn app, void *user)
{
    char line[EXSCE_GEN3_CONFIG_LINE_MAX + 1];
    size_t n = 0;
    long total = 0;
    int lineno = 1, ch, rc = EXSCE_GEN3_OK;
    char why[80];
    struct seen_keys seen;
    FILE *f = open_regular(path, why, sizeof why);
    if (!f) return fail(r, EXSCE_GEN3_E_CONFIG, "cannot read config file %s: %s", path, why);
    seen.n = 0;
    for (;;) {
        errno = 0;
        ch = getc(f);
        if (ch == EOF) {
            if (ferror(f)) {
                rc = fail(r, EXSCE_GEN3_E_CONFIG, "cannot read config file %s: %s", path,
                          errno ? strerror(errno) : "read error");
                break;
            }
            line[n] = '\0';
            rc = file_line(r, path, lineno, line, app, user, &seen);
            break;
        }
        if (++total > EXSCE_GEN3_CONFIG_FILE_MAX) {
            rc = fail(r, EXSCE_GEN3_E_CONFIG, "%s: larger than %ld bytes; not a robot configuration file", path,
                      EXSCE_GEN3_CONFIG_FILE_MAX);
            break;
        }
        if (ch == '\n') {
            line[n] = '\0';
            rc = file_line(r, path, lineno, line, app, user, &seen);
            if (rc != EXSCE_GEN3_OK) break;
            n = 0;
            ++lineno;
            continue;
        }
        if (ch == '\0' || (ch < 0x20 && ch != '\t' && ch != '\r') || ch == 0x7f) {
            rc = fail(r, EXSCE_GEN3_E_CONFIG, "%s:%d: %s byte 0x%02x; not a text file", path, lineno,
                      ch == 0 ? "NUL" : "control", (unsigned)ch);
            break;
        }
        if (n >= EXSCE_GEN3_CONFIG_LINE_MAX) {
            rc = fail(r, EXSCE_GEN3_E_CONFIG, "%s:%d: line longer than %d characters", path, lineno,
                      EXSCE_GEN3_CONFIG_LINE_MAX);
            break;
        }
        line[n++] = (char)ch;
    }
    fclose(f);
    return rc;
}

int exsce_gen3_configure(struct exsce_gen3 *r, int argc, char **argv, exsce_gen3_option_fn app, void *user)
{
    static const char *const env_keys[][2] = {
        {"EXSCE_GEN3_TRANSPORT", "transport"},
        {"EXSCE_GEN3_DEVICE", "device"},
        {"EXSCE_GEN3_WATCHDOG_MS", "watchdog-ms"},
        {"EXSCE_GEN3_RETRANSMIT_MS", "retransmit-ms"},
        {"EXSCE_GEN3_CONNECT_TIMEOUT_MS", "connect-timeout-ms"},
        {"EXSCE_GEN3_REQUEST_TIMEOUT_MS", "request-timeout-ms"},
        {"EXSCE_GEN3_INITIAL_FRAME_ID", "initial-frame-id"},
        {"EXSCE_GEN3_VERBOSE", "verbose"},
        {"EXSCE_GEN3_WIRE", "wire"},
    };
    const char *file = getenv("EXSCE_GEN3_CONFIG");
    size_t i;
    int a, rc;
    memset(r, 0, sizeof *r);
    exsce_gen3_config_defaults(&r->cfg);
    r->tstore.slcan.fd = -1;
    /* find --config first: the file sits below the environment and the other options */
    for (a = 1; a < argc; ++a) {
        if (strcmp(argv[a], "--config") == 0 && a + 1 < argc) file = argv[++a];
        else if (strncmp(argv[a], "--config=", 9) == 0) file = argv[a] + 9;
        else if (strcmp(argv[a], "--allow-loosening-limits") == 0) r->cfg.allow_loosening_limits = 1;
    }
    if (file && *file) {
        rc = load_file(r, file, app, user);
        if (rc != EXSCE_GEN3_OK) return rc;
    }
    for (i = 0; i < sizeof env_keys / sizeof env_keys[0]; ++i) {
        const char *v = getenv(env_keys[i][0]);
        if (v && *v) {
            rc = apply(r, env_keys[i][0], env_keys[i][1], v, app, user);
            if (rc != EXSCE_GEN3_OK) return rc;
        }
    }
    for (a = 1; a < argc; ++a) {
        char key[64];
        const char *val, *arg = argv[a], *eq;
        if (strncmp(arg, "--", 2) != 0) return fail(r, EXSCE_GEN3_E_CONFIG, "unexpected argument '%s'", arg);
        arg += 2;
        if (strcmp(arg, "allow-loosening-limits") == 0) continue; /* a flag, taken above */
        eq = strchr(arg, '=');
        if (eq) {
            size_t n = (size_t)(eq - arg);
            if (n >= sizeof key) return fail(r, EXSCE_GEN3_E_CONFIG, "option too long: %s", argv[a]);
            memcpy(key, arg, n);
            key[n] = '\0';
            val = eq + 1;
        } else {
            if (strlen(arg) >= sizeof key) return fail(r, EXSCE_GEN3_E_CONFIG, "option too long: %s", argv[a]);
            snprintf(key, sizeof key, "%s", arg);
            if (a + 1 >= argc) return fail(r, EXSCE_GEN3_E_CONFIG, "option --%s needs a value", key);
            val = argv[++a];
        }
        if (strcmp(key, "config") == 0) continue;
        rc = apply(r, "command line", key, val, app, user);
        if (rc != EXSCE_GEN3_OK) return rc;
    }
    if (!r->cfg.device[0])
        return fail(r, EXSCE_GEN3_E_CONFIG,
                    "no device configured: give --device (a serial device or pty path for slcan, the link "
                    "path to create for slcan-pty, an interface name for socketcan) or EXSCE_GEN3_DEVICE");
    if (r->cfg.retransmit_s > r->cfg.watchdog_s) r->cfg.retransmit_s = r->cfg.watchdog_s;
    if (r->cfg.allow_loosening_limits) warn_loosened(&r->cfg);
    r->state = 0;
    return EXSCE_GEN3_OK;
}

/* ---- frame exchange ------------------------------------------------------------------- */

/* the transport's own words for its last failure (errno is not reliable after it returns) */
static const char *tp_error(const struct exsce_gen3 *r)
{
    const char *e = r->tp.error ? r->tp.error(r->tp.ctx) : NULL;
    return e && *e ? e : "transport error";
}

static int send_cmd(struct exsce_gen3 *r)
{
    if (r->gripper.enabled &&
        r->tp.send(r->tp.ctx, EXSCE_GEN3_ID_CMD_GRIPPER, r->gripper.frame, EXSCE_GEN3_GRIPPER_LEN) != EXSCE_GEN3_TP_OK)
        return fail(r, EXSCE_GEN3_E_IO, "transport %s: send failed: %s", r->tp.name, tp_error(r));
    if (r->tp.send(r->tp.ctx, EXSCE_GEN3_ID_CMD_TORQUE, r->cmd_torque, 64) != EXSCE_GEN3_TP_OK ||
        r->tp.send(r->tp.ctx, EXSCE_GEN3_ID_CMD_AUX, r->cmd_aux, 64) != EXSCE_GEN3_TP_OK)
        return fail(r, EXSCE_GEN3_E_IO, "transport %s: send failed: %s", r->tp.name, tp_error(r));
    r->stats.frames_sent++;
    return EXSCE_GEN3_OK;
}

/* build and send the command of a new frame id */
static int issue(struct exsce_gen3 *r, uint16_t frame_id, const double tau[EXSCE_GEN3_NJ], uint16_t flags)
{
    struct exsce_gen3_wire_cmd c;
    int j;
    c.frame_id = frame_id;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        float p = (float)(r->have_q ? r->fb.position[j] : 0.0);
        if (p >= 360.0f) p = 0.0f; /* rounding to binary32 may reach 360 */
        c.torque[j] = tau[j];
        c.position[j] = p;
        c.command_id[j] = frame_id;
        c.flags[j] = flags;
    }
    exsce_gen3_encode_cmd_v(&c, r->cfg.wire, r->cmd_torque, r->cmd_aux);
    if (r->gripper.enabled) {
        struct exsce_gen3_wire_gripper g;
        g.frame_id = frame_id;
        g.position = r->gripper.position;
        g.velocity = r->gripper.velocity;
        g.force = r->gripper.force;
        g.motor_id = 1;
        g.flags = EXSCE_GEN3_GRIP_CMD_ENABLE;
        exsce_gen3_encode_gripper(EXSCE_GEN3_ID_CMD_GRIPPER, &g, r->gripper.frame);
    }
    r->frame_id = frame_id;
    r->awaiting = 1;
    r->t_sent = now_s();
    return send_cmd(r);
}

static int finite7(const double *v)
{
    int j;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j)
        if (!isfinite(v[j])) return 0;
    return 1;
}

/* accept a complete feedback set: convert, unwrap, check */
static int accept_fb(struct exsce_gen3 *r, const struct exsce_gen3_wire_fb *f)
{
    int j;
    double t = now_s();
    r->fb = *f;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        r->q[j] = exsce_gen3_deg_to_rad_unwrapped(f->position[j], r->q[j], r->have_q);
        r->qd[j] = (double)f->velocity[j] * (PI / 180.0);
        r->tau[j] = (double)f->torque[j];
    }
    r->have_q = 1;
    r->awaiting = 0;
    r->have_answer = 1;
    r->answered = f->frame_id;
    r->t_valid = t;
    r->stats.cycles++;
    r->stats.rtt_last_s = t - r->t_sent;
    if (r->stats.rtt_last_s > r->stats.rtt_max_s) r->stats.rtt_max_s = r->stats.rtt_last_s;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j)
        if (f->status_flags[j] & EXSCE_GEN3_ST_MAJOR_FAULT)
            return fail(r, EXSCE_GEN3_E_FAULT, "actuator %d reports a major fault (status 0x%lx, fault 0x%x)", j + 1,
                        (unsigned long)f->status_flags[j], (unsigned)f->fault_bank_a[j]);
    if (r->watch_modes) {
        /* torque control is only what it claims while every actuator is in torque mode under
           low-level servoing; anyone (another client, the robot's own safety) may change that */
        if (f->servoing_mode != EXSCE_GEN3_SERVOING_LOW_LEVEL)
            return fail(r, EXSCE_GEN3_E_MODE, "robot left torque mode: servoing mode changed to %s (%u)",
                        f->servoing_mode == EXSCE_GEN3_SERVOING_SINGLE_LEVEL ? "single-level" : "an unknown mode",
                        (unsigned)f->servoing_mode);
        for (j = 0; j < EXSCE_GEN3_NJ; ++j)
            if (!(f->torque_mode_mask & (1u << j)))
                return fail(r, EXSCE_GEN3_E_MODE,
                            "robot left torque mode: actuator %d no longer in torque mode (torque-mode mask 0x%02x)",
                            j + 1, (unsigned)f->torque_mode_mask);
    }
    for (j = 0; j < EXSCE_GEN3_NJ; ++j)
        if (fabs(r->qd[j]) > r->cfg.velocity_limit[j])
            return fail(r, EXSCE_GEN3_E_VELOCITY, "protective stop: joint %d speed %.4f rad/s over its limit %.4f",
                        j + 1, r->qd[j], r->cfg.velocity_limit[j]);
    return EXSCE_GEN3_OK;
}

/* a set-point frame (0x230) received in an exchange: check and keep it (exsce_gen3.h) */
static void take_setpoint_frame(struct exsce_gen3 *r, const uint8_t *d, size_t len)
{
    struct exsce_gen3_wire_setpoint sp;
    int j;
    if (exsce_gen3_decode_setpoint(EXSCE_GEN3_ID_SETPOINT, d, len, &sp) != EXSCE_GEN3_DEC_OK) {
        r->stats.corrupted++;
        return;
    }
    if (!finite7(sp.q)) {
        r->stats.setpoints_rejected++;
        return;
    }
    if (r->setpoint.have && sp.epoch == r->setpoint.epoch) {
        unsigned ahead = (unsigned)(uint16_t)(sp.seq - r->setpoint.seq);
        if (ahead == 0u || ahead >= 0x8000u) {
            r->stats.setpoints_stale++;
            return;
        }
    }
    r->setpoint.have = 1;
    r->setpoint.fresh = 1;
    r->setpoint.seq = sp.seq;
    r->setpoint.epoch = sp.epoch;
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) r->setpoint.q[j] = sp.q[j];
    r->setpoint.t_rx = now_s();
    r->stats.setpoints++;
}

/* a gripper feedback frame (0x213): keep the newest */
static void take_gripper_frame(struct exsce_gen3 *r, const uint8_t *d, size_t len)
{
    struct exsce_gen3_wire_gripper g;
    if (exsce_gen3_decode_gripper(EXSCE_GEN3_ID_FB_GRIPPER, d, len, &g) != EXSCE_GEN3_DEC_OK) {
        r->stats.gripper_rejected++;
        return;
    }
    r->gripper.fb = g;
    r->gripper.have_fb = 1;
    r->stats.gripper_feedback++;
}

int exsce_gen3_set_gripper(struct exsce_gen3 *r, double position, double velocity, double force)
{
    if (!(position >= 0.0 && position <= 100.0 && velocity >= 0.0 && velocity <= 100.0 && force >= 0.0 &&
          force <= 100.0))
        return fail(r, EXSCE_GEN3_E_CONFIG, "gripper: position, velocity and force must be in [0, 100] %%");
    r->gripper.position = (float)position;
    r->gripper.velocity = (float)velocity;
    r->gripper.force = (float)force;
    r->gripper.enabled = 1;
    return EXSCE_GEN3_OK;
}

int exsce_gen3_gripper_feedback(const struct exsce_gen3 *r, struct exsce_gen3_wire_gripper *out)
{
    if (!r->gripper.have_fb) return 0;
    *out = r->gripper.fb;
    return 1;
}

int exsce_gen3_take_setpoint(struct exsce_gen3 *r, double q[EXSCE_GEN3_NJ], double *t_rx)
{
    if (!r->setpoint.fresh) return 0;
    memcpy(q, r->setpoint.q, sizeof r->setpoint.q);
    if (t_rx) *t_rx = r->setpoint.t_rx;
    r->setpoint.fresh = 0;
    return 1;
}

/* wait for the feedback of r->frame_id, retransmitting; the watchdog runs from t_valid */
static int await_fb(struct exsce_gen3 *r, double watchdog_s)
{
    struct exsce_gen3_wire_fb pend;
    unsigned mask = 0;
    double next_tx = r->t_sent + r->cfg.retransmit_s;
    double deadline = r->t_valid + watchdog_s; /* a stalled controller trips it too */
    memset(&pend, 0, sizeof pend);
    for (;;) {
        uint32_t id;
        uint8_t d[64];
        size_t len;
        uint16_t fid;
        double t = now_s(), wait;
        int rc;
        if (t >= deadline)
            return fail(r, EXSCE_GEN3_E_WATCHDOG, "watchdog: no valid feedback for frame %u within %.0f ms",
                        (unsigned)r->frame_id, watchdog_s * 1000.0);
        if (t >= next_tx) {
            rc = send_cmd(r);
            if (rc != EXSCE_GEN3_OK) return rc;
            r->stats.retransmits++;
            next_tx = t + r->cfg.retransmit_s;
        }
        wait = (next_tx < deadline ? next_tx : deadline) - t;
        rc = r->tp.recv(r->tp.ctx, &id, d, &len, wait > 0 ? wait : 0);
        if (rc == EXSCE_GEN3_TP_INTR) {
            if (g_stop_signal) return fail(r, EXSCE_GEN3_E_SIGNAL, "stopped by signal %d", (int)g_stop_signal);
            continue;
        }
        if (rc == EXSCE_GEN3_TP_ERROR)
            return fail(r, EXSCE_GEN3_E_IO, "transport %s: receive failed: %s", r->tp.name, tp_error(r));
        if (g_stop_signal) return fail(r, EXSCE_GEN3_E_SIGNAL, "stopped by signal %d", (int)g_stop_signal);
        if (rc == EXSCE_GEN3_TP_TIMEOUT) continue;
        if (id == EXSCE_GEN3_ID_SETPOINT) {
            take_setpoint_frame(r, d, len);
            continue;
        }
        if (id == EXSCE_GEN3_ID_FB_GRIPPER) {
            take_gripper_frame(r, d, len);
            continue;
        }
        if (id != EXSCE_GEN3_ID_FB_POS && id != EXSCE_GEN3_ID_FB_VT && id != EXSCE_GEN3_ID_FB_STATUS) {
            if (id != EXSCE_GEN3_ID_CFG_REP) r->stats.foreign++;
            continue;
        }
        if (exsce_gen3_check_cyclic_v(id, d, len, r->cfg.wire, &fid) != EXSCE_GEN3_DEC_OK) {
            r->stats.corrupted++;
            continue;
        }
        if (fid != r->frame_id) {
            if (r->have_answer && fid == r->answered) r->stats.duplicates++;
            else r->stats.stale++;
            continue;
        }
        {
            unsigned bit = id == EXSCE_GEN3_ID_FB_POS ? 1u : id == EXSCE_GEN3_ID_FB_VT ? 2u : 4u;
            if (mask & bit) {
                r->stats.duplicates++;
                continue;
            }
            exsce_gen3_decode_fb_part(id, d, &pend);
            mask |= bit;
        }
        if (mask == FB_ALL) {
            double v[3 * EXSCE_GEN3_NJ];
            int j, ok = 1;
            for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
                v[j] = pend.position[j];
                v[EXSCE_GEN3_NJ + j] = (double)pend.velocity[j];
                v[2 * EXSCE_GEN3_NJ + j] = (double)pend.torque[j];
            }
            if (!finite7(v) || !finite7(v + EXSCE_GEN3_NJ) || !finite7(v + 2 * EXSCE_GEN3_NJ)) {
                r->stats.nonfinite_fb++;
                ok = 0;
            }
            for (j = 0; ok && j < EXSCE_GEN3_NJ; ++j)
                if (pend.command_id[j] != r->frame_id) {
                    r->stats.bad_command_id++;
                    ok = 0;
                }
            if (ok) return accept_fb(r, &pend);
            mask = 0; /* wait for a good answer to the retransmission */
        }
    }
}

/* one configuration request; returns the robot's result code (>= 0) or -1 on timeout */
static int cfg_request(struct exsce_gen3 *r, uint8_t op, uint8_t device, uint8_t value, double timeout_s,
                       double resend_s)
{
    struct exsce_gen3_wire_cfg c;
    uint8_t frame[16];
    double t0 = now_s(), next = t0;
    c.seq = ++r->cfg_seq;
    c.op = op;
    c.device = device;
    c.value = value;
    c.result = 0;
    exsce_gen3_encode_cfg_v(EXSCE_GEN3_ID_CFG_REQ, &c, r->cfg.wire, frame);
    r->stats.cfg_requests++;
    for (;;) {
        uint32_t id;
        uint8_t d[64];
        size_t len;
        struct exsce_gen3_wire_cfg rep;
        double t = now_s(), wait;
        int rc;
        if (t - t0 >= timeout_s) return -1;
        if (t >= next) {
            if (r->tp.send(r->tp.ctx, EXSCE_GEN3_ID_CFG_REQ, frame, 16) != EXSCE_GEN3_TP_OK) return -2;
            next = t + resend_s;
        }
        wait = (next < t0 + timeout_s ? next : t0 + timeout_s) - t;
        rc = r->tp.recv(r->tp.ctx, &id, d, &len, wait > 0 ? wait : 0);
        if (rc == EXSCE_GEN3_TP_ERROR) return -2;
        if (rc == EXSCE_GEN3_TP_INTR && g_stop_signal) return -3;
        if (rc == EXSCE_GEN3_TP_OK && id == EXSCE_GEN3_ID_SETPOINT) take_setpoint_frame(r, d, len);
        if (rc == EXSCE_GEN3_TP_OK && id == EXSCE_GEN3_ID_FB_GRIPPER) take_gripper_frame(r, d, len);
        if (rc != EXSCE_GEN3_TP_OK || id != EXSCE_GEN3_ID_CFG_REP) continue;
        if (exsce_gen3_decode_cfg(id, d, len, &rep) != EXSCE_GEN3_DEC_OK) {
            r->stats.corrupted++;
            continue;
        }
        if (rep.seq == c.seq && rep.op == op && rep.device == device) return rep.result;
    }
}

static const char *result_text(int res)
{
    switch (res) {
    case EXSCE_GEN3_RES_OK: return "ok";
    case EXSCE_GEN3_RES_REJECTED: return "rejected by the robot";
    case EXSCE_GEN3_RES_NO_ROBOT: return "the bridge reaches no robot";
    case EXSCE_GEN3_RES_WIRE_MISMATCH: return "the robot side uses the other wire format";
    case -1: return "no answer";
    case -2: return "transport failure (see above)";
    case -3: return "interrupted";
    default: return "unknown result";
    }
}

/* ---- lifecycle ------------------------------------------------------------------------ */

void exsce_gen3_set_transport(struct exsce_gen3 *r, const struct exsce_gen3_transport *tp)
{
    r->tp = *tp;
    r->cfg.transport = EXSCE_GEN3_CUSTOM;
}

int exsce_gen3_connect(struct exsce_gen3 *r)
{
    char err[300];
    int res;
    if (r->state != 0) return fail(r, EXSCE_GEN3_E_STATE, "connect: not in the configured state");
    if (r->cfg.transport == EXSCE_GEN3_SOCKETCAN) exsce_gen3_socketcan_transport(&r->tp, &r->tstore.socketcan);
    else if (r->cfg.transport != EXSCE_GEN3_CUSTOM)
        exsce_gen3_slcan_transport(&r->tp, &r->tstore.slcan, r->cfg.transport == EXSCE_GEN3_SLCAN_PTY);
    err[0] = '\0';
    if (r->tp.open(r->tp.ctx, r->cfg.device, err, sizeof err) != EXSCE_GEN3_TP_OK) {
        r->tp.close(r->tp.ctx);
        return fail(r, EXSCE_GEN3_E_CONFIG, "%s", err);
    }
    r->state = 1;
    if (r->cfg.transport == EXSCE_GEN3_SLCAN_PTY) {
        fprintf(stderr, "exsce-gen3: pty %s -> %s\n", r->cfg.device, r->tstore.slcan.slave_path);
        fflush(stderr);
    }
    say(r, "connecting over %s %s", r->tp.name, r->cfg.device);
    res = cfg_request(r, EXSCE_GEN3_OP_PING, 0, 0, r->cfg.connect_timeout_s, 0.25);
    if (res == -2)
        return fail(r, EXSCE_GEN3_E_CONFIG, "no robot answers over %s %s: %s", r->tp.name, r->cfg.device,
                    tp_error(r));
    if (res == EXSCE_GEN3_RES_WIRE_MISMATCH)
        return fail(r, EXSCE_GEN3_E_CONFIG,
                    "wire format mismatch: this main speaks %s (wire version %u), the robot side does not; "
                    "configure the same on both (main --wire / 'wire =' in the config file, exsce-hil up --wire)",
                    exsce_gen3_wire_name(r->cfg.wire), r->cfg.wire);
    if (res != EXSCE_GEN3_RES_OK) {
        int code = res == -3 ? EXSCE_GEN3_E_SIGNAL : EXSCE_GEN3_E_CONFIG;
        return fail(r, code, "no robot answers over %s %s within %.0f ms (%s)", r->tp.name, r->cfg.device,
                    r->cfg.connect_timeout_s * 1000.0, result_text(res));
    }
    say(r, "robot answers");
    return EXSCE_GEN3_OK;
}

static int safety_stop(struct exsce_gen3 *r, int code);

static int exchange(struct exsce_gen3 *r, uint16_t frame_id, const double tau[EXSCE_GEN3_NJ], uint16_t flags)
{
    int rc = issue(r, frame_id, tau, flags);
    if (rc != EXSCE_GEN3_OK) return rc;
    return await_fb(r, r->cfg.watchdog_s);
}

int exsce_gen3_start(struct exsce_gen3 *r)
{
    static const double zero[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
    int rc, res, j;
    if (r->state != 1) return fail(r, EXSCE_GEN3_E_STATE, "start: not connected");
    res = cfg_request(r, EXSCE_GEN3_OP_SET_SERVOING_MODE, 0, EXSCE_GEN3_SERVOING_LOW_LEVEL,
                      r->cfg.request_timeout_s, r->cfg.retransmit_s * 5);
    if (res == -2) return fail(r, EXSCE_GEN3_E_IO, "low-level servoing: transport %s: %s", r->tp.name, tp_error(r));
    if (res == -3) return fail(r, EXSCE_GEN3_E_SIGNAL, "stopped by signal %d", (int)g_stop_signal);
    if (res != EXSCE_GEN3_RES_OK)
        return fail(r, res == -1 ? EXSCE_GEN3_E_WATCHDOG : EXSCE_GEN3_E_FAULT, "low-level servoing: %s",
                    result_text(res));
    /* refresh: a frame whose commands every actuator ignores, to learn the positions */
    r->t_valid = now_s();
    rc = exchange(r, (uint16_t)r->cfg.initial_frame_id, zero, EXSCE_GEN3_CMD_IGNORE);
    if (rc != EXSCE_GEN3_OK) return rc;
    /* the first real command holds the measured position (actuators still in position mode) */
    rc = exchange(r, (uint16_t)(r->frame_id + 1u), zero, EXSCE_GEN3_CMD_SERVO_ENABLE);
    if (rc != EXSCE_GEN3_OK) return rc;
    for (j = 1; j <= EXSCE_GEN3_NJ; ++j) {
        res = cfg_request(r, EXSCE_GEN3_OP_SET_CONTROL_MODE, (uint8_t)j, EXSCE_GEN3_CONTROL_TORQUE,
                          r->cfg.request_timeout_s, r->cfg.retransmit_s * 5);
        if (res != EXSCE_GEN3_RES_OK) {
            int code = res == -1   ? EXSCE_GEN3_E_WATCHDOG
                       : res == -2 ? EXSCE_GEN3_E_IO
                       : res == -3 ? EXSCE_GEN3_E_SIGNAL
                                   : EXSCE_GEN3_E_FAULT;
            if (res == -2) fail(r, code, "torque mode on actuator %d: transport %s: %s", j, r->tp.name, tp_error(r));
            else fail(r, code, "torque mode on actuator %d: %s", j, result_text(res));
            r->state = 2; /* some actuators may be in torque mode: the safety stop path */
            return safety_stop(r, code);
        }
    }
    r->state = 2;
    r->watch_modes = 1;
    r->t_valid = now_s();
    say(r, "torque mode on all actuators; first frame id %u", (unsigned)r->frame_id);
    return EXSCE_GEN3_OK;
}

/* zero torque now; then leave torque mode. Records the first error. */
static int safety_stop(struct exsce_gen3 *r, int code)
{
    char msg[sizeof r->message];
    if (!r->error) r->error = code;
    memcpy(msg, r->message, sizeof msg);
    fprintf(stderr, "exsce-gen3: %s; commanding zero torque and stopping\n", r->message);
    (void)exsce_gen3_stop(r);
    memcpy(r->message, msg, sizeof msg);
    return r->error;
}

int exsce_gen3_read(struct exsce_gen3 *r, double q[EXSCE_GEN3_NJ], double qd[EXSCE_GEN3_NJ],
                    double tau[EXSCE_GEN3_NJ])
{
    int rc;
    if (r->error) return r->error;
    if (r->state != 2) return fail(r, EXSCE_GEN3_E_STATE, "read: not started");
    if (g_stop_signal) {
        fail(r, EXSCE_GEN3_E_SIGNAL, "stopped by signal %d", (int)g_stop_signal);
        return safety_stop(r, EXSCE_GEN3_E_SIGNAL);
    }
    if (r->awaiting) {
        rc = await_fb(r, r->cfg.watchdog_s);
        if (rc != EXSCE_GEN3_OK) return safety_stop(r, rc);
    }
    memcpy(q, r->q, sizeof r->q);
    memcpy(qd, r->qd, sizeof r->qd);
    memcpy(tau, r->tau, sizeof r->tau);
    return EXSCE_GEN3_OK;
}

int exsce_gen3_write(struct exsce_gen3 *r, const double tau_cmd[EXSCE_GEN3_NJ])
{
    double t[EXSCE_GEN3_NJ];
    int j, clamped = 0, rc;
    if (r->error) return r->error;
    if (r->state != 2) return fail(r, EXSCE_GEN3_E_STATE, "write: not started");
    if (r->awaiting) return fail(r, EXSCE_GEN3_E_STATE, "write: the previous command was not read yet");
    if (g_stop_signal) {
        fail(r, EXSCE_GEN3_E_SIGNAL, "stopped by signal %d", (int)g_stop_signal);
        return safety_stop(r, EXSCE_GEN3_E_SIGNAL);
    }
    for (j = 0; j < EXSCE_GEN3_NJ; ++j) {
        t[j] = tau_cmd[j];
        if (!isfinite(t[j])) {
            fail(r, EXSCE_GEN3_E_NONFINITE, "the controller commanded a non-finite torque on joint %d", j + 1);
            return safety_stop(r, EXSCE_GEN3_E_NONFINITE);
        }
        if (exsce_gen3_clamp(&t[j], r->cfg.torque_limit[j])) {
            r->stats.clamped++;
            clamped = 1;
        }
    }
    if (clamped) r->stats.clamped_cycles++;
    memcpy(r->tau_cmd, t, sizeof t);
    rc = issue(r, (uint16_t)(r->frame_id + 1u), t, EXSCE_GEN3_CMD_SERVO_ENABLE);
    if (rc != EXSCE_GEN3_OK) return safety_stop(r, rc);
    return EXSCE_GEN3_OK;
}

static void zero_torque_frame(struct exsce_gen3 *r)
{
    static const double zero[EXSCE_GEN3_NJ] = {0, 0, 0, 0, 0, 0, 0};
    memcpy(r->tau_cmd, zero, sizeof zero);
    if (issue(r, (uint16_t)(r->frame_id + 1u), zero, EXSCE_GEN3_CMD_SERVO_ENABLE) == EXSCE_GEN3_OK) {
        double wd = r->error == EXSCE_GEN3_E_WATCHDOG ? r->cfg.retransmit_s : 5.0 * r->cfg.retransmit_s;
        r->t_valid = now_s();
        (void)await_fb(r, wd < 0.2 ? wd : 0.2);
    }
    r->awaiting = 0;
}

/* Orderly stop (done, or SIGINT/SIGTERM): actuators back to position mode first, so they hold
   the measured position, then a zero-torque frame, then single-level servoing. Safety stop
   (any other error): the zero-torque frame first, then the mode changes. Best effort: the
   requests give up on silence. */
int exsce_gen3_stop(struct exsce_gen3 *r)
{
    int j, res = 0, orderly = r->error == 0 || r->error == EXSCE_GEN3_E_SIGNAL;
    double budget;
    if (r->state != 1 && r->state != 2) return EXSCE_GEN3_OK;
    r->watch_modes = 0; /* the stop itself changes the modes */
    budget = r->error == EXSCE_GEN3_E_WATCHDOG ? 0.1 : r->cfg.request_timeout_s;
    if (r->state == 2 && !orderly) zero_torque_frame(r);
    for (j = 1; j <= EXSCE_GEN3_NJ && r->state == 2; ++j) {
        res = cfg_request(r, EXSCE_GEN3_OP_SET_CONTROL_MODE, (uint8_t)j, EXSCE_GEN3_CONTROL_POSITION, budget,
                          budget / 4.0);
        if (res < 0) break;
    }
    if (r->state == 2 && orderly) zero_torque_frame(r);
    if (res >= 0)
        (void)cfg_request(r, EXSCE_GEN3_OP_SET_SERVOING_MODE, 0, EXSCE_GEN3_SERVOING_SINGLE_LEVEL, budget,
                          budget / 4.0);
    r->state = 3;
    say(r, "stopped");
    return EXSCE_GEN3_OK;
}

void exsce_gen3_shutdown(struct exsce_gen3 *r)
{
    if (r->state >= 1 && r->tp.close) r->tp.close(r->tp.ctx);
    r->state = 4;
}

const struct exsce_gen3_wire_fb *exsce_gen3_feedback(const struct exsce_gen3 *r) { return &r->fb; }

const char *exsce_gen3_pty_slave(const struct exsce_gen3 *r)
{
    return r->cfg.transport == EXSCE_GEN3_SLCAN_PTY ? r->tstore.slcan.slave_path : "";
}

int exsce_gen3_stats_json(const struct exsce_gen3 *r, char *out, size_t outlen)
{
    const struct exsce_gen3_stats *s = &r->stats;
    return snprintf(out, outlen,
                    "{\"cycles\": %lu, \"frames_sent\": %lu, \"retransmits\": %lu, \"corrupted\": %lu, "
                    "\"stale\": %lu, \"duplicates\": %lu, \"nonfinite_feedback\": %lu, \"bad_command_id\": %lu, "
                    "\"foreign\": %lu, \"clamped\": %lu, \"clamped_cycles\": %lu, \"cfg_requests\": %lu, "
                    "\"rtt_max_us\": %.1f, \"last_frame_id\": %u, \"error\": %d, \"setpoints\": %lu, "
                    "\"setpoints_stale\": %lu, \"setpoints_rejected\": %lu, \"gripper_feedback\": %lu, "
                    "\"gripper_rejected\": %lu}",
                    s->cycles, s->frames_sent, s->retransmits, s->corrupted, s->stale, s->duplicates,
                    s->nonfinite_fb, s->bad_command_id, s->foreign, s->clamped, s->clamped_cycles, s->cfg_requests,
                    s->rtt_max_s * 1e6, (unsigned)r->frame_id, r->error, s->setpoints, s->setpoints_stale,
                    s->setpoints_rejected, s->gripper_feedback, s->gripper_rejected);
}
