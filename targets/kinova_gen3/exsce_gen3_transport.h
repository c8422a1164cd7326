/*
 * exsce_gen3_transport.h - the pluggable frame transport of the kinova_gen3 target.
 *
 * A transport moves CAN (FD) frames: one call sends one frame, one call receives one frame
 * with a timeout. The robif core does one exchange per cycle over it and never needs to know
 * whether the frames travel as SLCAN lines over a serial device or pseudo-terminal, or over a
 * Linux SocketCAN raw socket. A transport keeps its state in the caller-provided storage
 * (no heap).
 */
#ifndef EXSCE_GEN3_TRANSPORT_H
#define EXSCE_GEN3_TRANSPORT_H

#include <stddef.h>
#include <stdint.h>

#define EXSCE_GEN3_PATH_MAX 256

/* return codes of the transport functions */
#define EXSCE_GEN3_TP_OK 1
#define EXSCE_GEN3_TP_TIMEOUT 0
#define EXSCE_GEN3_TP_ERROR (-1)
#define EXSCE_GEN3_TP_INTR (-2) /* interrupted by a signal */

struct exsce_gen3_transport {
    const char *name;
    void *ctx;
    /* open the link; on failure write a message into err and return EXSCE_GEN3_TP_ERROR */
    int (*open)(void *ctx, const char *device, char *err, size_t errlen);
    /* send one frame (len <= 64); EXSCE_GEN3_TP_OK or EXSCE_GEN3_TP_ERROR */
    int (*send)(void *ctx, uint32_t id, const uint8_t *data, size_t len);
    /* receive one frame within timeout_s; OK, TIMEOUT, ERROR or INTR */
    int (*recv)(void *ctx, uint32_t *id, uint8_t data[64], size_t *len, double timeout_s);
    void (*close)(void *ctx);
    /* what the last EXSCE_GEN3_TP_ERROR of send/recv was, in words (may be NULL) */
    const char *(*error)(void *ctx);
};

/* SLCAN (Lawicel ASCII, CANable-2.0 CAN FD dialect) over a serial device or a pty */
struct exsce_gen3_slcan {
    int fd;          /* device or pty master */
    int slave_fd;    /* pty mode: our own handle on the slave */
    int create_pty;  /* 1: create a pty and publish its slave at link_path */
    int is_device;   /* 1: a real adapter, send C/S8/Y5/O on open and C on close */
    char link_path[EXSCE_GEN3_PATH_MAX];
    char slave_path[EXSCE_GEN3_PATH_MAX];
    char rbuf[4096];
    size_t rlen, rpos;
    char line[192];
    size_t llen;
    int overflow;
    unsigned long bad_lines; /* lines that looked like frames but did not parse */
    char error[160];         /* the last send/recv error in words */
};

/* SocketCAN raw CAN FD socket */
struct exsce_gen3_socketcan {
    int fd;
    char ifname[32];
    char error[160];
};

/* set up a transport object over caller storage */
void exsce_gen3_slcan_transport(struct exsce_gen3_transport *t, struct exsce_gen3_slcan *s, int create_pty);
void exsce_gen3_socketcan_transport(struct exsce_gen3_transport *t, struct exsce_gen3_socketcan *s);

#endif
