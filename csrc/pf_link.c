/*
 * pf_link.c - frames, messages and the calibration record of the serial
 * link (docs/protocol.md).
 *
 * Everything is written byte by byte in little-endian order, so the result
 * does not depend on the target's byte order or struct padding; floats go
 * through their bit patterns (IEEE-754 binary32 on every target we build).
 */
#include <stddef.h>

#include "pf_link.h"

/* ---- byte order ------------------------------------------------------------ */

static void put16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
}

static void put32(uint8_t *p, uint32_t v)
{
    put16(p, v & 0xFFFFu);
    put16(p + 2, v >> 16);
}

static void putf(uint8_t *p, float f)
{
    put32(p, pf_float_bits(f));
}

static void puti16(uint8_t *p, int16_t v)
{
    /* two's complement without an implementation-defined conversion */
    put16(p, v < 0 ? (uint32_t)((int32_t)v + 65536) : (uint32_t)v);
}

static uint32_t get16(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8);
}

static uint32_t get32(const uint8_t *p)
{
    return get16(p) | (get16(p + 2) << 16);
}

static float getf(const uint8_t *p)
{
    return pf_bits_float(get32(p));
}

/* ---- frames ----------------------------------------------------------------- */

/* The CRC of each 4-bit value (polynomial 0x1021), for a nibble at a time:
 * a 32-byte table instead of 512, about a third of the bitwise loop's work. */
static const uint16_t k_crc_nibble[16] = {
    0x0000u, 0x1021u, 0x2042u, 0x3063u, 0x4084u, 0x50A5u, 0x60C6u, 0x70E7u,
    0x8108u, 0x9129u, 0xA14Au, 0xB16Bu, 0xC18Cu, 0xD1ADu, 0xE1CEu, 0xF1EFu};

uint16_t pf_link_crc16(const uint8_t *p, uint32_t n, uint16_t crc)
{
    uint32_t c = crc;
    uint32_t i;
    PF_ASSERT(p != NULL || n == 0u);
    for (i = 0u; i < n; ++i) {
        c ^= (uint32_t)p[i] << 8;
        c = ((c << 4) & 0xFFFFu) ^ k_crc_nibble[(c >> 12) & 0xFu];
        c = ((c << 4) & 0xFFFFu) ^ k_crc_nibble[(c >> 12) & 0xFu];
    }
    return (uint16_t)c;
}

uint32_t pf_link_encode(uint8_t type, uint8_t seq, const uint8_t *payload, uint32_t len,
                        uint8_t *out)
{
    uint32_t i;
    uint16_t crc;
    PF_ASSERT(out != NULL && (payload != NULL || len == 0u));
    if (len > PF_LINK_MAX_PAYLOAD) {
        return 0u;
    }
    out[0] = PF_LINK_SYNC0;
    out[1] = PF_LINK_SYNC1;
    out[2] = (uint8_t)len;
    out[3] = type;
    out[4] = seq;
    for (i = 0u; i < len; ++i) {
        out[PF_LINK_HEADER_LEN + i] = payload[i];
    }
    crc = pf_link_crc16(out + 2, len + 3u, 0xFFFFu);
    put16(out + PF_LINK_HEADER_LEN + len, crc);
    return len + PF_LINK_OVERHEAD;
}

void pf_link_rx_init(pf_link_rx_t *rx)
{
    uint32_t i;
    PF_ASSERT(rx != NULL);
    for (i = 0u; i < PF_LINK_MAX_FRAME; ++i) {
        rx->buf[i] = 0u;
    }
    rx->n = 0u;
    rx->pending = 0u;
    rx->frames = 0u;
    rx->crc_errors = 0u;
    rx->bad_length = 0u;
    rx->skipped = 0u;
}

/* Drops the first k held bytes. */
static void rx_drop(pf_link_rx_t *rx, uint32_t k)
{
    uint32_t i;
    for (i = k; i < rx->n; ++i) {
        rx->buf[i - k] = rx->buf[i];
    }
    rx->n -= k;
}

void pf_link_rx_push(pf_link_rx_t *rx, uint8_t byte)
{
    PF_ASSERT(rx != NULL);
    if (rx->pending != 0u) {
        rx_drop(rx, rx->pending);
        rx->pending = 0u;
    }
    if (rx->n == PF_LINK_MAX_FRAME) {
        rx_drop(rx, 1u);
        rx->skipped++;
    }
    rx->buf[rx->n++] = byte;
}

int pf_link_rx_next(pf_link_rx_t *rx, pf_link_frame_t *f)
{
    PF_ASSERT(rx != NULL && f != NULL);
    if (rx->pending != 0u) {
        rx_drop(rx, rx->pending);
        rx->pending = 0u;
    }
    while (rx->n > 0u) {
        uint32_t len, total;
        if (rx->buf[0] != PF_LINK_SYNC0 || (rx->n > 1u && rx->buf[1] != PF_LINK_SYNC1)) {
            rx_drop(rx, 1u);
            rx->skipped++;
            continue;
        }
        if (rx->n < 3u) {
            return 0;
        }
        len = rx->buf[2];
        if (len > PF_LINK_MAX_PAYLOAD) {
            rx_drop(rx, 1u);
            rx->bad_length++;
            continue;
        }
        total = len + PF_LINK_OVERHEAD;
        if (rx->n < total) {
            return 0;
        }
        if (pf_link_crc16(rx->buf + 2, len + 3u, 0xFFFFu) !=
            get16(rx->buf + PF_LINK_HEADER_LEN + len)) {
            /* search again from the byte after this sync: the frame may have
             * been cut short by the start of the next one */
            rx_drop(rx, 1u);
            rx->crc_errors++;
            continue;
        }
        f->len = (uint8_t)len;
        f->type = rx->buf[3];
        f->seq = rx->buf[4];
        f->payload = rx->buf + PF_LINK_HEADER_LEN;
        rx->pending = total;
        rx->frames++;
        return 1;
    }
    return 0;
}

/* ---- messages ------------------------------------------------------------ */

uint32_t pf_link_raw_pack(const pf_link_raw_t *m, uint8_t out[PF_LINK_RAW_LEN])
{
    size_t i;
    PF_ASSERT(m != NULL && out != NULL);
    put32(out, m->t_us);
    for (i = 0u; i < 3u; ++i) {
        puti16(out + 4u + 2u * i, m->acc[i]);
        puti16(out + 12u + 2u * i, m->gyr[i]);
        puti16(out + 18u + 2u * i, m->mag[i]);
    }
    puti16(out + 10u, m->temp);
    out[24] = m->flags;
    return PF_LINK_RAW_LEN;
}

uint32_t pf_link_attitude_pack(const pf_link_attitude_t *m, uint8_t out[PF_LINK_ATTITUDE_LEN])
{
    PF_ASSERT(m != NULL && out != NULL);
    put32(out, m->t_us);
    putf(out + 4, m->q.w);
    putf(out + 8, m->q.x);
    putf(out + 12, m->q.y);
    putf(out + 16, m->q.z);
    out[20] = (uint8_t)(m->status < 0 ? m->status + 256 : m->status);
    out[21] = m->flags;
    return PF_LINK_ATTITUDE_LEN;
}

uint32_t pf_link_info_pack(const pf_link_info_t *m, uint8_t out[PF_LINK_INFO_LEN])
{
    const uint32_t counters[9] = {m->cal_seq,     m->rx_frames,  m->rx_crc_errors,
                                  m->rx_skipped,  m->rx_rejected, m->tx_dropped,
                                  m->i2c_errors,  m->mag_rejected, m->saturated};
    size_t i;
    PF_ASSERT(m != NULL && out != NULL);
    out[0] = PF_LINK_PROTOCOL_VERSION;
    out[1] = m->fw_major;
    out[2] = m->fw_minor;
    out[3] = m->fw_patch;
    out[4] = m->build;
    out[5] = m->who_am_i;
    out[6] = m->mag_chip;
    out[7] = m->gyro_fs;
    out[8] = m->accel_fs;
    out[9] = m->mag_range;
    out[10] = m->mag_rate;
    out[11] = (uint8_t)(m->init_status < 0 ? m->init_status + 256 : m->init_status);
    out[12] = m->cal_source;
    out[13] = m->stream;
    put16(out + 14, m->rate_hz);
    for (i = 0u; i < 9u; ++i) {
        put32(out + 16u + 4u * i, counters[i]);
    }
    return PF_LINK_INFO_LEN;
}

/* ---- the calibration record --------------------------------------------- */

static void put_affine(uint8_t *p, const pf_calib_affine_t *a)
{
    size_t i, j;
    putf(p, a->b.x);
    putf(p + 4, a->b.y);
    putf(p + 8, a->b.z);
    for (i = 0u; i < 3u; ++i) {
        for (j = 0u; j < 3u; ++j) {
            putf(p + 12u + 12u * i + 4u * j, a->m[i][j]);
        }
    }
}

/* Reads an affine map; 0 when a value is not finite or implausible. */
static int get_affine(const uint8_t *p, pf_calib_affine_t *a)
{
    size_t i, j;
    int ok = 1;
    int nonzero = 0;
    a->b = pf_vec3(getf(p), getf(p + 4), getf(p + 8));
    if (!pf_vec3_isfinite(a->b) || pf_absf(a->b.x) > 65536.0f || pf_absf(a->b.y) > 65536.0f ||
        pf_absf(a->b.z) > 65536.0f) {
        ok = 0;
    }
    for (i = 0u; i < 3u; ++i) {
        for (j = 0u; j < 3u; ++j) {
            float v = getf(p + 12u + 12u * i + 4u * j);
            a->m[i][j] = v;
            if (!pf_isfinite(v) || pf_absf(v) > 1.0e6f) {
                ok = 0;
            }
            if (pf_absf(v) > 0.0f) {
                nonzero = 1;
            }
        }
    }
    return ok && nonzero;
}

void pf_link_cal_pack(const pf_link_cal_t *c, uint8_t out[PF_LINK_CAL_LEN])
{
    PF_ASSERT(c != NULL && out != NULL);
    out[0] = PF_LINK_CAL_FORMAT;
    out[1] = c->gyro_fs;
    out[2] = c->accel_fs;
    out[3] = c->mag_chip;
    out[4] = c->mag_range;
    out[5] = 0u;
    out[6] = 0u;
    out[7] = 0u;
    put_affine(out + 8, &c->gyro);
    put_affine(out + 56, &c->acc);
    put_affine(out + 104, &c->mag);
}

pf_status_t pf_link_cal_unpack(const uint8_t in[PF_LINK_CAL_LEN], pf_link_cal_t *c)
{
    pf_link_cal_t t;
    int ok;
    PF_ASSERT(in != NULL && c != NULL);
    if (in[0] != PF_LINK_CAL_FORMAT || in[5] != 0u || in[6] != 0u || in[7] != 0u) {
        return PF_E_LINK_FORMAT;
    }
    t.gyro_fs = in[1];
    t.accel_fs = in[2];
    t.mag_chip = in[3];
    t.mag_range = in[4];
    ok = get_affine(in + 8, &t.gyro);
    ok &= get_affine(in + 56, &t.acc);
    ok &= get_affine(in + 104, &t.mag);
    if (!ok) {
        return PF_E_LINK_VALUE;
    }
    *c = t;
    return PF_OK;
}

/* ---- the calibration page ----------------------------------------------- */

void pf_link_slot_encode(const uint8_t record[PF_LINK_CAL_LEN], uint32_t seq,
                         uint8_t slot[PF_LINK_SLOT_LEN])
{
    uint32_t i;
    PF_ASSERT(record != NULL && slot != NULL);
    put32(slot, PF_LINK_SLOT_MAGIC);
    put32(slot + 4, seq);
    for (i = 0u; i < PF_LINK_CAL_LEN; ++i) {
        slot[8u + i] = record[i];
    }
    put16(slot + 8u + PF_LINK_CAL_LEN, pf_link_crc16(slot, 8u + PF_LINK_CAL_LEN, 0xFFFFu));
    put16(slot + PF_LINK_SLOT_COMMIT_OFFSET, 0xFFFFu);
}

static int slot_blank(const uint8_t *p)
{
    uint32_t i;
    for (i = 0u; i < PF_LINK_SLOT_LEN; ++i) {
        if (p[i] != 0xFFu) {
            return 0;
        }
    }
    return 1;
}

int32_t pf_link_page_scan(const uint8_t *page, uint32_t page_len, uint32_t *seq,
                          int32_t *free_offset)
{
    int32_t best = -1;
    uint32_t best_seq = 0u;
    uint32_t off;
    PF_ASSERT(page != NULL && seq != NULL && free_offset != NULL);
    *free_offset = -1;
    for (off = 0u; off + PF_LINK_SLOT_LEN <= page_len; off += PF_LINK_SLOT_LEN) {
        const uint8_t *p = page + off;
        if (slot_blank(p)) {
            if (*free_offset < 0) {
                *free_offset = (int32_t)off;
            }
            continue;
        }
        *free_offset = -1; /* slots are used in order: only a blank after the last used counts */
        if (get32(p) == PF_LINK_SLOT_MAGIC && get16(p + PF_LINK_SLOT_COMMIT_OFFSET) == 0u &&
            pf_link_crc16(p, 8u + PF_LINK_CAL_LEN, 0xFFFFu) == get16(p + 8u + PF_LINK_CAL_LEN) &&
            (best < 0 || get32(p + 4) > best_seq)) {
            best = (int32_t)off;
            best_seq = get32(p + 4);
        }
    }
    *seq = best_seq;
    return best;
}
