/*
 * exsce_gen3_slcan.c - SLCAN transport: CAN FD frames as Lawicel ASCII lines
 * ("bIIIL<hex>\r", CANable-2.0 dialect) over a serial device or a pseudo-terminal.
 *
 * pty mode: the program creates the pty (posix_openpt), keeps its own raw-mode handle on
 * the slave (so nothing is echoed or translated before the peer opens it, and reads on the
 * master never fail with EIO while the peer is away) and publishes the slave path as a
 * symbolic link. device mode: the program opens an existing serial device (a USB-CAN
 * adapter or the slave of a pty someone else created).
 */
#define _XOPEN_SOURCE 600
#include "exsce_gen3_transport.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static const char HEX[] = "0123456789ABCDEF";
static const int FD_LEN[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static int make_raw(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0) return -1;
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    t.c_cflag |= CS8 | CLOCAL | CREAD;
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    return tcsetattr(fd, TCSANOW, &t);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int write_all(int fd, const char *b, size_t n)
{
    while (n) {
        ssize_t w = write(fd, b, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN) {
                struct pollfd p;
                p.fd = fd;
                p.events = POLLOUT;
                (void)poll(&p, 1, 100);
                continue;
            }
            return -1;
        }
        b += w;
        n -= (size_t)w;
    }
    return 0;
}

static int sl_open(void *vctx, const char *device, char *err, size_t errlen)
{
    struct exsce_gen3_slcan *s = (struct exsce_gen3_slcan *)vctx;
    s->rlen = s->rpos = s->llen = 0;
    s->overflow = 0;
    s->bad_lines = 0;
    s->slave_fd = -1;
    s->fd = -1;
    s->link_path[0] = s->slave_path[0] = '\0';
    if (!device || !device[0]) {
        snprintf(err, errlen, "slcan: no device given (--device)");
        return EXSCE_GEN3_TP_ERROR;
    }
    if (strlen(device) >= sizeof s->link_path) {
        snprintf(err, errlen, "slcan: device path too long");
        return EXSCE_GEN3_TP_ERROR;
    }
    if (s->create_pty) {
        struct stat st;
        const char *sn;
        if (lstat(device, &st) == 0) {
            if (!S_ISLNK(st.st_mode)) {
                snprintf(err, errlen, "slcan-pty: %s exists and is not a symbolic link; refusing to replace it", device);
                return EXSCE_GEN3_TP_ERROR;
            }
            (void)unlink(device);
        }
        s->fd = posix_openpt(O_RDWR | O_NOCTTY);
        if (s->fd < 0 || grantpt(s->fd) != 0 || unlockpt(s->fd) != 0 || (sn = ptsname(s->fd)) == NULL) {
            snprintf(err, errlen, "slcan-pty: cannot create a pseudo-terminal: %s", strerror(errno));
            if (s->fd >= 0) close(s->fd);
            s->fd = -1;
            return EXSCE_GEN3_TP_ERROR;
        }
        snprintf(s->slave_path, sizeof s->slave_path, "%s", sn);
        s->slave_fd = open(s->slave_path, O_RDWR | O_NOCTTY);
        if (s->slave_fd < 0 || make_raw(s->slave_fd) != 0) {
            snprintf(err, errlen, "slcan-pty: cannot set up %s: %s", s->slave_path, strerror(errno));
            return EXSCE_GEN3_TP_ERROR;
        }
        if (symlink(s->slave_path, device) != 0) {
            snprintf(err, errlen, "slcan-pty: cannot create the link %s: %s", device, strerror(errno));
            return EXSCE_GEN3_TP_ERROR;
        }
        snprintf(s->link_path, sizeof s->link_path, "%s", device);
        s->is_device = 0;
    } else {
        s->fd = open(device, O_RDWR | O_NOCTTY | O_NONBLOCK);
        if (s->fd < 0) {
            snprintf(err, errlen, "slcan: cannot open device %s: %s", device, strerror(errno));
            return EXSCE_GEN3_TP_ERROR;
        }
        if (!isatty(s->fd) || make_raw(s->fd) != 0) {
            snprintf(err, errlen, "slcan: %s is not a serial device or pseudo-terminal", device);
            close(s->fd);
            s->fd = -1;
            return EXSCE_GEN3_TP_ERROR;
        }
        (void)tcflush(s->fd, TCIOFLUSH); /* drop what an earlier session left behind */
        s->is_device = 1;
        /* open the channel like a host does with a USB-CAN adapter: close, 1 Mbit/s nominal,
           5 Mbit/s data phase, open. A peer that is not an adapter ignores these lines. */
        if (write_all(s->fd, "C\rS8\rY5\rO\r", 10) != 0) {
            snprintf(err, errlen, "slcan: cannot write to %s: %s", device, strerror(errno));
            close(s->fd);
            s->fd = -1;
            return EXSCE_GEN3_TP_ERROR;
        }
    }
    return EXSCE_GEN3_TP_OK;
}

/* record why the link failed; returns EXSCE_GEN3_TP_ERROR */
static int sl_fail(struct exsce_gen3_slcan *s, const char *what, int err)
{
    if (s->is_device && (err == EIO || err == 0))
        snprintf(s->error, sizeof s->error, "%s: device closed by its peer (bridge gone?)", what);
    else snprintf(s->error, sizeof s->error, "%s: %s", what, err ? strerror(err) : "failed");
    return EXSCE_GEN3_TP_ERROR;
}

static const char *sl_error(void *vctx) { return ((struct exsce_gen3_slcan *)vctx)->error; }

static int sl_send(void *vctx, uint32_t id, const uint8_t *data, size_t len)
{
    struct exsce_gen3_slcan *s = (struct exsce_gen3_slcan *)vctx;
    char out[2 + 3 + 1 + 128 + 1];
    size_t n = 0, i;
    int code = 0;
    while (code < 15 && (size_t)FD_LEN[code] < len) ++code;
    if (len > 64 || id > 0x7FFu) {
        snprintf(s->error, sizeof s->error, "write: frame id 0x%lx or length %lu out of range", (unsigned long)id,
                 (unsigned long)len);
        return EXSCE_GEN3_TP_ERROR;
    }
    out[n++] = 'b';
    out[n++] = HEX[(id >> 8) & 0xFu];
    out[n++] = HEX[(id >> 4) & 0xFu];
    out[n++] = HEX[id & 0xFu];
    out[n++] = HEX[code];
    for (i = 0; i < (size_t)FD_LEN[code]; ++i) {
        uint8_t b = i < len ? data[i] : 0u;
        out[n++] = HEX[b >> 4];
        out[n++] = HEX[b & 0xFu];
    }
    out[n++] = '\r';
    return write_all(s->fd, out, n) == 0 ? EXSCE_GEN3_TP_OK : sl_fail(s, "write", errno);
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

/* 1: a data frame, 0: anything else (commands, acks, empty lines, garbage) */
static int parse_line(struct exsce_gen3_slcan *s, const char *l, size_t len, uint32_t *id, uint8_t *d, size_t *dlen)
{
    int idlen, fd = 0, i, n;
    size_t p;
    uint32_t v = 0;
    if (len < 1) return 0;
    switch (l[0]) {
    case 't': idlen = 3; break;
    case 'T': idlen = 8; break;
    case 'b': case 'd': idlen = 3; fd = 1; break;
    case 'B': case 'D': idlen = 8; fd = 1; break;
    default: return 0;
    }
    if (len < (size_t)(2 + idlen)) goto bad;
    for (i = 0; i < idlen; ++i) {
        int h = hexval(l[1 + i]);
        if (h < 0) goto bad;
        v = (v << 4) | (uint32_t)h;
    }
    if (fd) {
        int c = hexval(l[1 + idlen]);
        if (c < 0) goto bad;
        n = FD_LEN[c];
    } else {
        n = l[1 + idlen] - '0';
        if (n < 0 || n > 8) goto bad;
    }
    p = (size_t)(2 + idlen);
    if (len < p + 2u * (size_t)n) goto bad;
    for (i = 0; i < n; ++i) {
        int hi = hexval(l[p + 2u * (size_t)i]), lo = hexval(l[p + 2u * (size_t)i + 1u]);
        if (hi < 0 || lo < 0) goto bad;
        d[i] = (uint8_t)((hi << 4) | lo);
    }
    *id = v;
    *dlen = (size_t)n;
    return 1;
bad:
    s->bad_lines++;
    return 0;
}

static int sl_recv(void *vctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s)
{
    struct exsce_gen3_slcan *s = (struct exsce_gen3_slcan *)vctx;
    double deadline = now_s() + timeout_s;
    for (;;) {
        while (s->rpos < s->rlen) {
            char c = s->rbuf[s->rpos++];
            if (c == '\r' || c == '\a' || c == '\n') {
                size_t n = s->llen;
                int was_overflow = s->overflow;
                s->llen = 0;
                s->overflow = 0;
                if (was_overflow) {
                    s->bad_lines++;
                    continue;
                }
                if (parse_line(s, s->line, n, id, data, len)) return EXSCE_GEN3_TP_OK;
                continue;
            }
            if (s->llen < sizeof s->line) s->line[s->llen++] = c;
            else s->overflow = 1;
        }
        {
            struct pollfd p;
            double left = deadline - now_s();
            int ms, r;
            ssize_t got;
            if (left <= 0.0) return EXSCE_GEN3_TP_TIMEOUT;
            ms = (int)(left * 1000.0) + 1;
            p.fd = s->fd;
            p.events = POLLIN;
            p.revents = 0;
            r = poll(&p, 1, ms);
            if (r < 0) {
                if (errno == EINTR) return EXSCE_GEN3_TP_INTR;
                return sl_fail(s, "poll", errno);
            }
            if (r == 0) continue;
            if (p.revents & POLLNVAL) return sl_fail(s, "poll", EBADF);
            if (!(p.revents & POLLIN)) {
                /* POLLHUP/POLLERR without data: in device mode the other end of the serial line
                   (the bridge's pty master, a USB adapter) is gone for good */
                if (s->is_device) return sl_fail(s, "read", 0);
                if (p.revents & POLLERR) return sl_fail(s, "poll", EIO);
                {
                    struct timespec ts;
                    ts.tv_sec = 0;
                    ts.tv_nsec = 1000000L;
                    nanosleep(&ts, NULL);
                }
                continue;
            }
            got = read(s->fd, s->rbuf, sizeof s->rbuf);
            if (got < 0) {
                if (errno == EINTR) return EXSCE_GEN3_TP_INTR;
                if (errno == EAGAIN) continue;
                if (errno == EIO && !s->is_device) continue; /* our pty: nobody holds the slave */
                return sl_fail(s, "read", errno);
            }
            if (got == 0) {
                if (s->is_device) return sl_fail(s, "read", 0); /* end of file: the peer closed */
                continue;
            }
            s->rlen = (size_t)got;
            s->rpos = 0;
        }
    }
}

static void sl_close(void *vctx)
{
    struct exsce_gen3_slcan *s = (struct exsce_gen3_slcan *)vctx;
    if (s->fd >= 0 && s->is_device) (void)write_all(s->fd, "C\r", 2);
    if (s->link_path[0]) (void)unlink(s->link_path);
    if (s->slave_fd >= 0) close(s->slave_fd);
    if (s->fd >= 0) close(s->fd);
    s->fd = s->slave_fd = -1;
    s->link_path[0] = '\0';
}

void exsce_gen3_slcan_transport(struct exsce_gen3_transport *t, struct exsce_gen3_slcan *s, int create_pty)
{
    memset(s, 0, sizeof *s);
    s->fd = s->slave_fd = -1;
    s->create_pty = create_pty;
    t->name = create_pty ? "slcan-pty" : "slcan";
    t->ctx = s;
    t->open = sl_open;
    t->send = sl_send;
    t->recv = sl_recv;
    t->close = sl_close;
    t->error = sl_error;
}
