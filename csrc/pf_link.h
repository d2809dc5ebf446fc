/*
 * pf_link.h - the framed serial protocol between a board and a host, and
 * the calibration record it carries and the board keeps in flash.
 *
 * Pure code: bytes in, bytes out, no hardware. The board's UART and flash
 * drivers (examples/stm32f103/) call it; the host side is written again,
 * independently, in Python (pyfusion/link.py), and each is tested against
 * the other. The protocol is specified in docs/protocol.md.
 *
 * Frame: 0xA5 0x5A, length (payload bytes, 0..PF_LINK_MAX_PAYLOAD), type,
 * sequence number, payload, CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF,
 * little-endian) over length, type, sequence and payload. Every multi-byte
 * field is little-endian; floats are IEEE-754 binary32.
 *
 * Receiving: pf_link_rx_push() one byte at a time, then pf_link_rx_next()
 * until it returns 0. A corrupted, truncated or wrong-CRC frame is counted
 * and skipped: the receiver searches the bytes after its first sync byte
 * again, so a good frame that follows a bad one is not lost.
 */
#ifndef PF_LINK_H
#define PF_LINK_H

#include <stdint.h>

#include "pf_calib.h"
#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PF_LINK_PROTOCOL_VERSION 1u

#define PF_LINK_SYNC0 0xA5u
#define PF_LINK_SYNC1 0x5Au
#define PF_LINK_HEADER_LEN 5u   /* sync, sync, length, type, sequence */
#define PF_LINK_CRC_LEN 2u
#define PF_LINK_OVERHEAD (PF_LINK_HEADER_LEN + PF_LINK_CRC_LEN)
#define PF_LINK_MAX_PAYLOAD 160u
#define PF_LINK_MAX_FRAME (PF_LINK_OVERHEAD + PF_LINK_MAX_PAYLOAD)

/* Messages, board to host. */
#define PF_LINK_MSG_RAW 0x01u      /* pf_link_raw_t: one sample's counts */
#define PF_LINK_MSG_ATTITUDE 0x02u /* pf_link_attitude_t: the filter's output */
#define PF_LINK_MSG_INFO 0x03u     /* pf_link_info_t: chips, ranges, rates, counters */
#define PF_LINK_MSG_CAL 0x04u      /* source (u8), record sequence (u32), calibration */
#define PF_LINK_MSG_ACK 0x05u      /* command type, command sequence, result (i8) */
/* Commands, host to board. */
#define PF_LINK_CMD_STREAM 0x81u    /* u8: PF_LINK_STREAM_* mask */
#define PF_LINK_CMD_INFO 0x82u      /* no payload: answered by PF_LINK_MSG_INFO */
#define PF_LINK_CMD_CAL_READ 0x83u  /* no payload: answered by PF_LINK_MSG_CAL */
#define PF_LINK_CMD_CAL_WRITE 0x84u /* the calibration (PF_LINK_CAL_LEN bytes): stored,
                                       applied, answered by PF_LINK_MSG_ACK */

#define PF_LINK_STREAM_RAW 0x01u
#define PF_LINK_STREAM_ATTITUDE 0x02u

/* Flags of pf_link_raw_t. */
#define PF_LINK_RAW_MAG_NEW 0x01u       /* a new magnetometer sample this step */
#define PF_LINK_RAW_MAG_OVERFLOW 0x02u  /* ... which overflowed (not used by the filter) */
#define PF_LINK_RAW_SATURATED 0x04u     /* an MPU6050 axis at a rail */

/* Magnetometer chips (pf_link_info_t.mag_chip, pf_link_cal_t.mag_chip). */
#define PF_LINK_MAG_NONE 0u
#define PF_LINK_MAG_HMC5883L 1u
#define PF_LINK_MAG_QMC5883L 2u

/* pf_link_info_t.build bits. */
#define PF_LINK_BUILD_FIXED 0x01u  /* PF_FIXED=1: the fixed-point filter */
#define PF_LINK_BUILD_ROBUST 0x02u /* the robust mode (else the paper's) */

/* pf_link_info_t.cal_source and the read-back's source byte. */
#define PF_LINK_CAL_DEFAULT 0u  /* data-sheet scales, no offsets */
#define PF_LINK_CAL_FLASH 1u    /* the record stored in flash */
#define PF_LINK_CAL_BUILTIN 2u  /* constants compiled into the image */

/* Results of PF_LINK_MSG_ACK. */
#define PF_LINK_ACK_OK 0
#define PF_LINK_ACK_LENGTH (-1)   /* payload length wrong for the command */
#define PF_LINK_ACK_UNKNOWN (-2)  /* unknown command */
#define PF_LINK_ACK_REFUSED (-3)  /* calibration refused (format, values, chips, ranges) */
#define PF_LINK_ACK_FLASH (-4)    /* the flash write failed; the old record stays */

/* ---- frames --------------------------------------------------------------- */

/* CRC-16/CCITT-FALSE of n bytes continuing from crc (start with 0xFFFF). */
uint16_t pf_link_crc16(const uint8_t *p, uint32_t n, uint16_t crc);

/* Writes a frame to out (room for PF_LINK_OVERHEAD + len bytes). Returns
 * the frame's length, or 0 when len exceeds PF_LINK_MAX_PAYLOAD. */
uint32_t pf_link_encode(uint8_t type, uint8_t seq, const uint8_t *payload, uint32_t len,
                        uint8_t *out);

/* A received frame; payload points into the receiver's buffer and stays
 * valid until the next pf_link_rx_push / pf_link_rx_next. */
typedef struct {
    uint8_t type;
    uint8_t seq;
    uint8_t len;
    const uint8_t *payload;
} pf_link_frame_t;

/* Receiver state; every field is written by pf_link_rx_init. */
typedef struct {
    uint8_t buf[PF_LINK_MAX_FRAME];
    uint32_t n;           /* bytes held */
    uint32_t pending;     /* bytes of the frame last returned, dropped on the next call */
    uint32_t frames;      /* frames accepted */
    uint32_t crc_errors;  /* frames whose CRC did not match */
    uint32_t bad_length;  /* headers with a length above PF_LINK_MAX_PAYLOAD */
    uint32_t skipped;     /* bytes discarded while searching for a sync pattern */
} pf_link_rx_t;

void pf_link_rx_init(pf_link_rx_t *rx);

/* Appends one received byte (when the buffer is full its oldest byte is
 * discarded and counted in skipped). */
void pf_link_rx_push(pf_link_rx_t *rx, uint8_t byte);

/* 1 and *f when a complete frame with a good CRC is held, else 0. */
int pf_link_rx_next(pf_link_rx_t *rx, pf_link_frame_t *f);

/* ---- messages -------------------------------------------------------------- */

#define PF_LINK_RAW_LEN 25u
#define PF_LINK_ATTITUDE_LEN 22u
#define PF_LINK_INFO_LEN 52u
#define PF_LINK_ACK_LEN 3u

/* One sample as read: MPU6050 counts, the magnetometer counts in X, Y, Z
 * (the last sample, held between new ones), flags. */
typedef struct {
    uint32_t t_us;     /* sample time, microseconds since start (wraps after 71 min) */
    int16_t acc[3];
    int16_t temp;
    int16_t gyr[3];
    int16_t mag[3];
    uint8_t flags;     /* PF_LINK_RAW_* */
} pf_link_raw_t;

/* The filter's output after a sample. */
typedef struct {
    uint32_t t_us;
    pf_quat_t q;       /* body to earth, [w, x, y, z] */
    int8_t status;     /* pf_status_t of the step */
    uint8_t flags;     /* PF_FUSION_FLAG_* (rest, disturbances, ...) */
} pf_link_attitude_t;

/* What the board is and how it is doing. */
typedef struct {
    uint8_t fw_major, fw_minor, fw_patch;
    uint8_t build;         /* PF_LINK_BUILD_* */
    uint8_t who_am_i;      /* MPU6050 WHO_AM_I as read */
    uint8_t mag_chip;      /* PF_LINK_MAG_* */
    uint8_t gyro_fs;       /* FS_SEL */
    uint8_t accel_fs;      /* AFS_SEL */
    uint8_t mag_range;     /* HMC5883L gain (config B 7:5) or QMC5883L RNG */
    uint8_t mag_rate;      /* HMC5883L config A 4:2 or QMC5883L ODR */
    int8_t init_status;    /* 0, or which chip did not answer at start-up */
    uint8_t cal_source;    /* PF_LINK_CAL_* */
    uint8_t stream;        /* PF_LINK_STREAM_* in force */
    uint16_t rate_hz;      /* IMU and filter rate */
    uint32_t cal_seq;      /* sequence number of the stored record in use (0: none) */
    uint32_t rx_frames;    /* commands received with a good CRC */
    uint32_t rx_crc_errors;
    uint32_t rx_skipped;   /* bytes discarded while seeking a frame */
    uint32_t rx_rejected;  /* well-framed commands refused (unknown, bad length, bad values) */
    uint32_t tx_dropped;   /* frames not sent because the transmit buffer was full */
    uint32_t i2c_errors;
    uint32_t mag_rejected; /* magnetometer samples that overflowed */
    uint32_t saturated;    /* MPU6050 samples with an axis at a rail */
} pf_link_info_t;

/* Each writes the message's payload to out and returns its length. */
uint32_t pf_link_raw_pack(const pf_link_raw_t *m, uint8_t out[PF_LINK_RAW_LEN]);
uint32_t pf_link_attitude_pack(const pf_link_attitude_t *m, uint8_t out[PF_LINK_ATTITUDE_LEN]);
uint32_t pf_link_info_pack(const pf_link_info_t *m, uint8_t out[PF_LINK_INFO_LEN]);

/* ---- the calibration record ------------------------------------------------ */

#define PF_LINK_CAL_FORMAT 1u
#define PF_LINK_CAL_LEN 152u

/* One affine map per sensor (pf_calib_affine_t: c = M (raw - b)) and the
 * chip settings the counts were taken with, so a calibration is never
 * applied to counts of another range or another magnetometer. */
typedef struct {
    uint8_t gyro_fs;
    uint8_t accel_fs;
    uint8_t mag_chip;   /* PF_LINK_MAG_* */
    uint8_t mag_range;
    pf_calib_affine_t gyro; /* counts -> rad/s */
    pf_calib_affine_t acc;  /* counts -> any unit (only directions enter the filter) */
    pf_calib_affine_t mag;  /* counts -> any unit */
} pf_link_cal_t;

/* Format byte, the four settings, three reserved zero bytes, then for gyro,
 * accelerometer and magnetometer b[3] and M[3][3] row-major. */
void pf_link_cal_pack(const pf_link_cal_t *c, uint8_t out[PF_LINK_CAL_LEN]);

/* Checks and reads a record. Returns PF_OK, or leaves *c unchanged and
 * returns PF_E_LINK_FORMAT (format byte or reserved bytes wrong) or
 * PF_E_LINK_VALUE (a value not finite, |b| above 65536 counts, |M| entry
 * above 1e6 or all of a matrix zero). */
pf_status_t pf_link_cal_unpack(const uint8_t in[PF_LINK_CAL_LEN], pf_link_cal_t *c);

/* ---- the calibration pages -------------------------------------------------- */

/* A flash page holds slots written one after another; the newest committed
 * slot with a good CRC is the calibration. A slot: magic "PFC1", sequence
 * number (u32), the record, CRC-16 of those, then a commit half-word that
 * stays 0xFFFF (erased) until everything before it has been written and read
 * back, and is then programmed to 0x0000. A power cut before the commit
 * leaves a slot that is skipped, never half a record in use. A device keeps
 * two such pages and erases only the one without the newest record
 * (docs/protocol.md), so a cut during an erase loses nothing in use. */
#define PF_LINK_SLOT_LEN 164u
#define PF_LINK_SLOT_COMMIT_OFFSET 162u
#define PF_LINK_SLOT_MAGIC 0x31434650u /* "PFC1" little-endian */

/* The slot image of a record, commit half-word still 0xFFFF. */
void pf_link_slot_encode(const uint8_t record[PF_LINK_CAL_LEN], uint32_t seq,
                         uint8_t slot[PF_LINK_SLOT_LEN]);

/* Scans a page image of page_len bytes. Returns the offset of the newest
 * valid committed slot, or -1 when there is none; *seq gets its sequence
 * number (0 when none), *free_offset the offset of the first blank slot
 * after every used one, or -1 when the page must be erased first. */
int32_t pf_link_page_scan(const uint8_t *page, uint32_t page_len, uint32_t *seq,
                          int32_t *free_offset);

#ifdef __cplusplus
}
#endif

#endif /* PF_LINK_H */
