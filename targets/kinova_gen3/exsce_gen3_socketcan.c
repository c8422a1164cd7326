/*
 * exsce_gen3_socketcan.c - Linux SocketCAN transport: a raw CAN_RAW socket with CAN FD
 * frames enabled, bound to one interface (e.g. can0 or vcan0).
 */
#define _DEFAULT_SOURCE /* struct ifreq */
#include "exsce_gen3_transport.h"

#include <stdio.h>
#include <string.h>

#ifdef __linux__
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

static int sc_open(void *vctx, const char *device, char *err, size_t errlen)
{
    struct exsce_gen3_socketcan *s = (struct exsce_gen3_socketcan *)vctx;
    struct ifreq ifr;
    struct sockaddr_can addr;
    int on = 1;
    if (!device || !device[0] || strlen(device) >= sizeof ifr.ifr_name) {
        snprintf(err, errlen, "socketcan: give an interface name (--device can0)");
        return EXSCE_GEN3_TP_ERROR;
    }
    snprintf(s->ifname, sizeof s->ifname, "%s", device);
    s->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s->fd < 0) {
        snprintf(err, errlen, "socketcan: cannot create a CAN socket: %s", strerror(errno));
        return EXSCE_GEN3_TP_ERROR;
    }
    if (setsockopt(s->fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) {
        snprintf(err, errlen, "socketcan: CAN FD frames not supported: %s", strerror(errno));
        close(s->fd);
        s->fd = -1;
        return EXSCE_GEN3_TP_ERROR;
    }
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", device);
    if (ioctl(s->fd, SIOCGIFINDEX, &ifr) != 0) {
        snprintf(err, errlen, "socketcan: unknown CAN interface %s: %s", device, strerror(errno));
        close(s->fd);
        s->fd = -1;
        return EXSCE_GEN3_TP_ERROR;
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s->fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        snprintf(err, errlen, "socketcan: cannot bind to %s: %s", device, strerror(errno));
        close(s->fd);
        s->fd = -1;
        return EXSCE_GEN3_TP_ERROR;
    }
    return EXSCE_GEN3_TP_OK;
}

static int sc_fail(struct exsce_gen3_socketcan *s, const char *what, int err)
{
    snprintf(s->error, sizeof s->error, "%s on %s: %s", what, s->ifname, err ? strerror(err) : "failed");
    return EXSCE_GEN3_TP_ERROR;
}

static int sc_send(void *vctx, uint32_t id, const uint8_t *data, size_t len)
{
    struct exsce_gen3_socketcan *s = (struct exsce_gen3_socketcan *)vctx;
    struct canfd_frame f;
    ssize_t w;
    if (len > CANFD_MAX_DLEN) return sc_fail(s, "send (frame too long)", 0);
    memset(&f, 0, sizeof f);
    f.can_id = id & CAN_SFF_MASK;
    f.len = (uint8_t)len;
    f.flags = CANFD_BRS;
    memcpy(f.data, data, len);
    do {
        w = write(s->fd, &f, sizeof f);
    } while (w < 0 && errno == EINTR);
    if (w == (ssize_t)sizeof f) return EXSCE_GEN3_TP_OK;
    return sc_fail(s, w < 0 ? "send" : "send (short write)", w < 0 ? errno : 0);
}

static int sc_recv(void *vctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s)
{
    struct exsce_gen3_socketcan *s = (struct exsce_gen3_socketcan *)vctx;
    struct pollfd p;
    struct canfd_frame f;
    ssize_t r;
    int n;
    p.fd = s->fd;
    p.events = POLLIN;
    p.revents = 0;
    n = poll(&p, 1, timeout_s > 0 ? (int)(timeout_s * 1000.0) + 1 : 0);
    if (n < 0) return errno == EINTR ? EXSCE_GEN3_TP_INTR : sc_fail(s, "poll", errno);
    if (n == 0) return EXSCE_GEN3_TP_TIMEOUT;
    if (p.revents & (POLLERR | POLLNVAL) && !(p.revents & POLLIN)) return sc_fail(s, "poll", ENETDOWN);
    r = read(s->fd, &f, sizeof f);
    if (r < 0) return errno == EINTR ? EXSCE_GEN3_TP_INTR : sc_fail(s, "receive", errno);
    if (r != (ssize_t)CANFD_MTU && r != (ssize_t)CAN_MTU) return EXSCE_GEN3_TP_TIMEOUT;
    if (f.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG)) return EXSCE_GEN3_TP_TIMEOUT;
    *id = f.can_id & ((f.can_id & CAN_EFF_FLAG) ? CAN_EFF_MASK : CAN_SFF_MASK);
    *len = f.len > 64 ? 64 : f.len;
    memcpy(data, f.data, *len);
    return EXSCE_GEN3_TP_OK;
}

static void sc_close(void *vctx)
{
    struct exsce_gen3_socketcan *s = (struct exsce_gen3_socketcan *)vctx;
    if (s->fd >= 0) close(s->fd);
    s->fd = -1;
}
#else
static int sc_open(void *vctx, const char *device, char *err, size_t errlen)
{
    (void)vctx;
    (void)device;
    snprintf(err, errlen, "socketcan: only available on Linux");
    return EXSCE_GEN3_TP_ERROR;
}
static int sc_send(void *vctx, uint32_t id, const uint8_t *data, size_t len)
{
    (void)vctx; (void)id; (void)data; (void)len;
    return EXSCE_GEN3_TP_ERROR;
}
static int sc_recv(void *vctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s)
{
    (void)vctx; (void)id; (void)data; (void)len; (void)timeout_s;
    return EXSCE_GEN3_TP_ERROR;
}
static void sc_close(void *vctx) { (void)vctx; }
#endif

static const char *sc_error(void *vctx) { return ((struct exsce_gen3_socketcan *)vctx)->error; }

void exsce_gen3_socketcan_transport(struct exsce_gen3_transport *t, struct exsce_gen3_socketcan *s)
{
    memset(s, 0, sizeof *s);
    s->fd = -1;
    t->name = "socketcan";
    t->ctx = s;
    t->open = sc_open;
    t->send = sc_send;
    t->recv = sc_recv;
    t->close = sc_close;
    t->error = sc_error;
}
