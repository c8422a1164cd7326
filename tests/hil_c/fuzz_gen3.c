/*
 * fuzz_gen3.c - the kinova_gen3 SLCAN receive path and wire decoders on arbitrary bytes, for
 * the sanitizer and fuzz tests (tests/test_hil_fuzz.py). Includes exsce_gen3_slcan.c to reach
 * its static line parser through the real sl_recv, reading from a pipe (no pty needed).
 *
 * Persistent mode (default): records on stdin, one result line each on stdout.
 *   record = kind (1 byte: 'S' SLCAN stream, 'W' wire frame) + length (uint32 LE) + payload
 *   'S' payload: bytes as the serial line delivers them, then end of file
 *       -> "S <id>:<len>:<hex>,... bad=<n> end=<error|timeout|ok>"
 *   'W' payload: CAN id (uint16 LE) + frame bytes (any length)
 *       -> "W cyc=<r> fid=<f> cfg=<r> [fb <fields>] [cfg <seq> <op> <dev> <val> <res>]
 *           [grip=<r> [<fid> <position> <velocity> <force> <motor> <flags>]]" (grip: gripper identifiers only)
 *   'C' payload: a config file's bytes, read by exsce_gen3_configure (--config FILE --device d)
 *       -> "C rc=<r> <message, its file path as FILE, bytes outside printable ASCII as ?>"
 * Every payload is copied into a heap block of exactly its size, so that AddressSanitizer sees
 * a read past its end.
 * With -DEXSCE_FUZZ_LIBFUZZER: LLVMFuzzerTestOneInput (first byte 'W' or >= 0x80: wire, 'C': config
 * file, else SLCAN).
 */
#define _XOPEN_SOURCE 600
#include "exsce_gen3_slcan.c"

#include "exsce_gen3.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "exsce_gen3_wire.h"

static FILE *g_out;

static void run_slcan(const uint8_t *data, size_t n)
{
    struct exsce_gen3_transport tp;
    static struct exsce_gen3_slcan s;
    int fds[2], rc = EXSCE_GEN3_TP_ERROR, frames = 0, wfd, feed = 1;
    uint32_t id;
    uint8_t d[64];
    size_t len, i, off = 0;
    if (pipe(fds) != 0) return;
    exsce_gen3_slcan_transport(&tp, &s, 0);
    s.fd = fds[0];
    s.is_device = 1; /* end of file is the peer closing */
    wfd = fds[1];
    if (g_out) fputs("S", g_out);
    for (;;) {
        /* feed at most 4 KiB (below the pipe's capacity) once the parser drained the last */
        if (wfd >= 0 && feed) {
            size_t k = n - off < 4096 ? n - off : 4096;
            if (k && write(wfd, data + off, k) != (ssize_t)k) break;
            off += k;
            if (off == n) {
                close(wfd);
                wfd = -1;
            }
            feed = 0;
        }
        rc = tp.recv(tp.ctx, &id, d, &len, 0.01);
        if (rc == EXSCE_GEN3_TP_OK) {
            if (g_out) {
                fprintf(g_out, "%s%lx:%lu:", frames++ ? "," : " ", (unsigned long)id, (unsigned long)len);
                for (i = 0; i < len; ++i) fprintf(g_out, "%02x", (unsigned)d[i]);
            }
            continue;
        }
        if (rc == EXSCE_GEN3_TP_INTR) continue;
        if (rc == EXSCE_GEN3_TP_TIMEOUT && wfd >= 0) {
            feed = 1;
            continue;
        }
        break;
    }
    if (g_out)
        fprintf(g_out, " bad=%lu end=%s\n", (unsigned long)s.bad_lines,
                rc == EXSCE_GEN3_TP_ERROR ? "error" : rc == EXSCE_GEN3_TP_TIMEOUT ? "timeout" : "other");
    if (wfd >= 0) close(wfd);
    close(fds[0]);
}

static void run_wire(const uint8_t *data, size_t n)
{
    struct exsce_gen3_wire_fb f;
    struct exsce_gen3_wire_cfg c;
    uint16_t fid = 0;
    uint32_t id;
    int cyc, cfg, j;
    if (n < 2) {
        if (g_out) fputs("W short\n", g_out);
        return;
    }
    id = (uint32_t)data[0] | ((uint32_t)data[1] << 8);
    data += 2;
    n -= 2;
    cyc = exsce_gen3_check_cyclic(id, data, n, &fid);
    cfg = exsce_gen3_decode_cfg(id, data, n, &c);
    if (g_out) fprintf(g_out, "W cyc=%d fid=%u cfg=%d", cyc, cyc == EXSCE_GEN3_DEC_OK ? (unsigned)fid : 0u, cfg);
    if (cyc == EXSCE_GEN3_DEC_OK &&
        (id == EXSCE_GEN3_ID_FB_POS || id == EXSCE_GEN3_ID_FB_VT || id == EXSCE_GEN3_ID_FB_STATUS)) {
        memset(&f, 0, sizeof f);
        exsce_gen3_decode_fb_part(id, data, &f);
        if (g_out) {
            fputs(" fb", g_out);
            for (j = 0; j < EXSCE_GEN3_NJ; ++j)
                fprintf(g_out, " %.17g %.9g %.9g %u %lu %u", f.position[j], (double)f.velocity[j], (double)f.torque[j],
                        (unsigned)f.command_id[j], (unsigned long)f.status_flags[j], (unsigned)f.fault_bank_a[j]);
            fprintf(g_out, " %u %u", (unsigned)f.servoing_mode, (unsigned)f.torque_mode_mask);
        }
    }
    if (cfg == EXSCE_GEN3_DEC_OK && g_out)
        fprintf(g_out, " cfg %u %u %u %u %u", (unsigned)c.seq, (unsigned)c.op, (unsigned)c.device, (unsigned)c.value,
                (unsigned)c.result);
    if (id == EXSCE_GEN3_ID_CMD_GRIPPER || id == EXSCE_GEN3_ID_FB_GRIPPER) {
        struct exsce_gen3_wire_gripper g;
        int grip = exsce_gen3_decode_gripper(id, data, n, &g);
        if (g_out) fprintf(g_out, " grip=%d", grip);
        if (grip == EXSCE_GEN3_DEC_OK && g_out)
            fprintf(g_out, " %u %.9g %.9g %.9g %u %u", (unsigned)g.frame_id, (double)g.position, (double)g.velocity,
                    (double)g.force, (unsigned)g.motor_id, (unsigned)g.flags);
    }
    if (g_out) fputc('\n', g_out);
}

/* the config file reader on the bytes of one file (a private temporary file, removed after) */
static void run_config(const uint8_t *data, size_t n)
{
    static struct exsce_gen3 r;
    char path[] = "/tmp/fuzz-gen3-conf-XXXXXX";
    char *argv[] = {"fuzz", "--config", path, "--device", "fuzz-device", NULL};
    const char *m;
    size_t plen;
    int rc, fd = mkstemp(path);
    if (fd < 0) return;
    if (n && write(fd, data, n) != (ssize_t)n) {
        close(fd);
        unlink(path);
        return;
    }
    close(fd);
    rc = exsce_gen3_configure(&r, 5, argv, NULL, NULL);
    unlink(path);
    if (!g_out) return;
    fprintf(g_out, "C rc=%d ", rc);
    plen = strlen(path);
    for (m = r.message; *m; ++m) {
        if (strncmp(m, path, plen) == 0) {
            fputs("FILE", g_out);
            m += plen - 1;
        } else
            fputc((unsigned char)*m < 0x20 || (unsigned char)*m >= 0x7f ? '?' : *m, g_out);
    }
    fputc('\n', g_out);
}

static void run(int kind, const uint8_t *data, size_t n)
{
    /* an exact-size heap copy: a read past the end is an ASan error */
    uint8_t *copy = (uint8_t *)malloc(n ? n : 1);
    if (!copy) return;
    if (n) memcpy(copy, data, n);
    if (kind == 'S') run_slcan(copy, n);
    else if (kind == 'C') run_config(copy, n);
    else run_wire(copy, n);
    free(copy);
}

#ifdef EXSCE_FUZZ_LIBFUZZER
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    run(data[0] == 'W' || data[0] >= 0x80 ? 'W' : data[0] == 'C' ? 'C' : 'S', data + 1, size - 1);
    return 0;
}
#else
int main(void)
{
    static uint8_t buf[1u << 20];
    g_out = stdout;
    for (;;) {
        uint8_t h[5];
        size_t n;
        if (fread(h, 1, 5, stdin) != 5) return 0;
        n = (size_t)h[1] | ((size_t)h[2] << 8) | ((size_t)h[3] << 16) | ((size_t)h[4] << 24);
        if (n > sizeof buf || fread(buf, 1, n, stdin) != n) return 3;
        run(h[0], buf, n);
        fflush(stdout);
    }
}
#endif
