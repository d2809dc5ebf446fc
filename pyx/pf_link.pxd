# Mirrors csrc/pf_link.h.
from libc.stdint cimport uint8_t, int8_t, int16_t, uint16_t, uint32_t, int32_t
from pf_math cimport pf_quat_t, pf_status_t
from pf_calib cimport pf_calib_affine_t

cdef extern from "pf_link.h" nogil:
    enum:
        PF_LINK_PROTOCOL_VERSION
        PF_LINK_SYNC0
        PF_LINK_SYNC1
        PF_LINK_HEADER_LEN
        PF_LINK_CRC_LEN
        PF_LINK_OVERHEAD
        PF_LINK_MAX_PAYLOAD
        PF_LINK_MAX_FRAME
        PF_LINK_MSG_RAW
        PF_LINK_MSG_ATTITUDE
        PF_LINK_MSG_INFO
        PF_LINK_MSG_CAL
        PF_LINK_MSG_ACK
        PF_LINK_CMD_STREAM
        PF_LINK_CMD_INFO
        PF_LINK_CMD_CAL_READ
        PF_LINK_CMD_CAL_WRITE
        PF_LINK_STREAM_RAW
        PF_LINK_STREAM_ATTITUDE
        PF_LINK_RAW_MAG_NEW
        PF_LINK_RAW_MAG_OVERFLOW
        PF_LINK_RAW_SATURATED
        PF_LINK_MAG_NONE
        PF_LINK_MAG_HMC5883L
        PF_LINK_MAG_QMC5883L
        PF_LINK_BUILD_FIXED
        PF_LINK_BUILD_ROBUST
        PF_LINK_CAL_DEFAULT
        PF_LINK_CAL_FLASH
        PF_LINK_CAL_BUILTIN
        PF_LINK_ACK_OK
        PF_LINK_ACK_LENGTH
        PF_LINK_ACK_UNKNOWN
        PF_LINK_ACK_REFUSED
        PF_LINK_ACK_FLASH
        PF_LINK_RAW_LEN
        PF_LINK_ATTITUDE_LEN
        PF_LINK_INFO_LEN
        PF_LINK_ACK_LEN
        PF_LINK_CAL_FORMAT
        PF_LINK_CAL_LEN
        PF_LINK_SLOT_LEN
        PF_LINK_SLOT_COMMIT_OFFSET
        PF_LINK_SLOT_MAGIC

    uint16_t pf_link_crc16(const uint8_t *p, uint32_t n, uint16_t crc)
    uint32_t pf_link_encode(uint8_t type, uint8_t seq, const uint8_t *payload, uint32_t len,
                            uint8_t *out)

    ctypedef struct pf_link_frame_t:
        uint8_t type
        uint8_t seq
        uint8_t len
        const uint8_t *payload
    ctypedef struct pf_link_rx_t:
        uint8_t buf[PF_LINK_MAX_FRAME]
        uint32_t n
        uint32_t pending
        uint32_t frames
        uint32_t crc_errors
        uint32_t bad_length
        uint32_t skipped
    void pf_link_rx_init(pf_link_rx_t *rx)
    void pf_link_rx_push(pf_link_rx_t *rx, uint8_t byte)
    int pf_link_rx_next(pf_link_rx_t *rx, pf_link_frame_t *f)

    ctypedef struct pf_link_raw_t:
        uint32_t t_us
        int16_t acc[3]
        int16_t temp
        int16_t gyr[3]
        int16_t mag[3]
        uint8_t flags
    ctypedef struct pf_link_attitude_t:
        uint32_t t_us
        pf_quat_t q
        int8_t status
        uint8_t flags
    ctypedef struct pf_link_info_t:
        uint8_t fw_major
        uint8_t fw_minor
        uint8_t fw_patch
        uint8_t build
        uint8_t who_am_i
        uint8_t mag_chip
        uint8_t gyro_fs
        uint8_t accel_fs
        uint8_t mag_range
        uint8_t mag_rate
        int8_t init_status
        uint8_t cal_source
        uint8_t stream
        uint16_t rate_hz
        uint32_t cal_seq
        uint32_t rx_frames
        uint32_t rx_crc_errors
        uint32_t rx_skipped
        uint32_t rx_rejected
        uint32_t tx_dropped
        uint32_t i2c_errors
        uint32_t mag_rejected
        uint32_t saturated
    uint32_t pf_link_raw_pack(const pf_link_raw_t *m, uint8_t *out)
    uint32_t pf_link_attitude_pack(const pf_link_attitude_t *m, uint8_t *out)
    uint32_t pf_link_info_pack(const pf_link_info_t *m, uint8_t *out)

    ctypedef struct pf_link_cal_t:
        uint8_t gyro_fs
        uint8_t accel_fs
        uint8_t mag_chip
        uint8_t mag_range
        pf_calib_affine_t gyro
        pf_calib_affine_t acc
        pf_calib_affine_t mag
    void pf_link_cal_pack(const pf_link_cal_t *c, uint8_t *out)
    pf_status_t pf_link_cal_unpack(const uint8_t *inp, pf_link_cal_t *c)
    void pf_link_slot_encode(const uint8_t *record, uint32_t seq, uint8_t *slot)
    int32_t pf_link_page_scan(const uint8_t *page, uint32_t page_len, uint32_t *seq,
                              int32_t *free_offset)
