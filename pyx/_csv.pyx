# cython: language_level=3
"""Numeric CSV reading and writing for the command line (pyfusion.csvlog).

Host-only: nothing in csrc/ is wrapped here. A log of millions of rows is
read and written in chunks at C speed, and every number converts exactly as
Python's float() and %-formatting do:

* reading: a number of at most 15 significant digits with a decimal
  exponent within +-22 is m * 10^e or m / 10^-e of two exactly represented
  doubles, one correctly rounded IEEE operation (Clinger's fast path); any
  other token goes to Python's own correctly rounded PyOS_string_to_double.
* writing: a value (from a float64, float32 or integer column of any
  stride, as a double) is scaled to an integer of its printed digits; when
  the scaled value is further than its own rounding error from a rounding
  tie, that integer is the correctly rounded one; otherwise (rare) Python's
  PyOS_double_to_string prints it.

Both are locale independent (no strtod / printf).
"""
from libc.math cimport isfinite, fabs, signbit, NAN
from libc.stdint cimport int8_t, int16_t, int32_t, int64_t, uint8_t, uint32_t, uint64_t
from libc.string cimport memcpy, memset
from libc.stdlib cimport realloc, free
from cpython.mem cimport PyMem_Free
from cpython.exc cimport PyErr_Clear
from cpython.buffer cimport (PyBuffer_FillInfo, PyObject_GetBuffer, PyBuffer_Release,
                             PyBUF_RECORDS_RO)

from cpython.ref cimport PyObject

cdef extern from "Python.h":
    # No exception clause: a failed conversion's ValueError is cleared here
    # (the end pointer tells), never propagated.
    double PyOS_string_to_double(const char *s, char **endptr, PyObject *overflow_exception)
    char *PyOS_double_to_string(double val, char format_code, int precision, int flags,
                                int *ptype) except NULL

cdef double[23] POW10
cdef int _k
POW10[0] = 1.0
for _k in range(1, 23):
    POW10[_k] = POW10[_k - 1] * 10.0

# What parse() stopped on.
cdef enum:
    P_OK = 0
    P_FIELDS = 1   # a row with another number of fields than the header
    P_NUMBER = 2   # a used field that is not a number
    P_QUOTE = 3    # a quoted field without its closing quote on the line

OK = P_OK
E_FIELDS = P_FIELDS
E_NUMBER = P_NUMBER
E_QUOTE = P_QUOTE


cdef inline bint _eol(unsigned char c) noexcept nogil:
    return c == 10 or c == 13


cdef inline bint _blank(unsigned char c) noexcept nogil:
    return c == 32 or c == 9


cdef int _slow_number(const unsigned char *p, Py_ssize_t n, double *out) noexcept nogil:
    """Python's correctly rounded conversion of p[0:n]; 0 ok, -1 not a number."""
    cdef char buf[72]
    cdef char *end
    cdef double v
    if n <= 0 or n > 64:
        return -1
    memcpy(buf, p, <size_t>n)
    buf[n] = 0
    with gil:
        v = PyOS_string_to_double(buf, &end, NULL)
        if end != buf + n:
            PyErr_Clear()
            return -1
    out[0] = v
    return 0


cdef inline int _number(const unsigned char *p, Py_ssize_t n, double *out) noexcept nogil:
    """The number in p[0:n] (blanks around it allowed; empty: NaN) into
    *out; 0 ok, -1 not a number."""
    cdef Py_ssize_t i = 0, j
    cdef uint64_t m = 0
    cdef int nd = 0, e10 = 0, ex = 0, exs = 1, any_digit = 0
    cdef bint neg = False
    cdef unsigned char c
    cdef double v
    while n > 0 and _blank(p[n - 1]):
        n -= 1
    while i < n and _blank(p[i]):
        i += 1
    if i == n:
        out[0] = NAN
        return 0
    j = i
    c = p[i]
    if c == 45 or c == 43:  # - +
        neg = c == 45
        i += 1
    while i < n and 48 <= p[i] <= 57:
        any_digit = 1
        if m != 0 or p[i] != 48:
            if nd < 19:
                m = m * 10 + (p[i] - 48)
            else:
                e10 += 1  # digits past 19: only their count matters (slow path)
            nd += 1
        i += 1
    if i < n and p[i] == 46:  # .
        i += 1
        while i < n and 48 <= p[i] <= 57:
            any_digit = 1
            if m != 0 or p[i] != 48:
                if nd < 19:
                    m = m * 10 + (p[i] - 48)
                    e10 -= 1
                nd += 1
            else:
                e10 -= 1
            i += 1
    if not any_digit:
        return _slow_number(p + j, n - j, out)  # inf, nan, or not a number
    if i < n and (p[i] == 101 or p[i] == 69):  # e E
        i += 1
        if i < n and (p[i] == 45 or p[i] == 43):
            exs = -1 if p[i] == 45 else 1
            i += 1
        if i == n or not (48 <= p[i] <= 57):
            return -1
        while i < n and 48 <= p[i] <= 57:
            if ex < 100000:
                ex = ex * 10 + (p[i] - 48)
            i += 1
        e10 += exs * ex
    if i != n:
        return -1
    if nd > 15 or m > (<uint64_t>1 << 53):
        return _slow_number(p + j, n - j, out)
    if m == 0:
        v = 0.0
    elif 0 <= e10 <= 22:
        v = <double>m * POW10[e10]
    elif -22 <= e10 < 0:
        v = <double>m / POW10[-e10]
    else:
        return _slow_number(p + j, n - j, out)
    out[0] = -v if neg else v
    return 0


cdef uint32_t _ONE = 1
# The eight-byte digit scan reads the first character in the lowest byte.
cdef bint LITTLE_ENDIAN = (<unsigned char *>&_ONE)[0] == 1


cdef inline int _swar_digits(const unsigned char *p, uint64_t *val) noexcept nogil:
    """The run of decimal digits at p (p[0:8] readable): its length, 0 to 8,
    and (when below 8) its value in *val, from one 8-byte load. A byte is a
    digit when it minus '0' is at most 9: both tests in every byte at once
    (the borrows and carries between bytes start at a non-digit, so they
    reach only the bytes after the first one); the digits are then moved
    to the top bytes (zeros before them) and combined in pairs, fours and
    eights by three multiplications."""
    cdef uint64_t w, x, nd, v
    cdef int n
    memcpy(&w, p, 8)
    x = w - <uint64_t>0x3030303030303030
    nd = (x | (x + <uint64_t>0x7676767676767676)) & <uint64_t>0x8080808080808080
    if nd == 0:
        return 8
    # the lowest non-digit byte n: (its bit 8n + 7) >> 7 times 0x0102..08
    # has n + 1 in its top byte
    n = <int>((((nd & (0 - nd)) >> 7) * <uint64_t>0x0102030405060708) >> 56) - 1
    if n == 0:
        val[0] = 0
        return 0
    v = (w & <uint64_t>0x0F0F0F0F0F0F0F0F) << (8 * (8 - n))
    v = (v * 2561) >> 8  # 10 * 2^8 + 1
    v = ((v & <uint64_t>0x00FF00FF00FF00FF) * 6553601) >> 16  # 100 * 2^16 + 1
    val[0] = ((v & <uint64_t>0x0000FFFF0000FFFF) * <uint64_t>42949672960001) >> 32
    return n


cdef inline int _scan(const unsigned char *b, Py_ssize_t pos, Py_ssize_t end,
                      unsigned char delim, double *out, Py_ssize_t *after) noexcept nogil:
    """The common case at C speed: a plain decimal of at most 15 significant
    digits (exponent within +-22) from pos up to the field's end (blanks,
    then the delimiter, a line end or the end), or an empty field (NaN).
    Returns 1 with *out and *after (the field's end) set, or 0: anything
    else (quoted, long, inf / nan, not a number), for the general path."""
    cdef uint64_t m = 0, ia = 0, fb = 0
    cdef int nd = 0, e10 = 0, ex = 0, digits = 0, la, lb
    cdef bint neg = False, eneg = False
    cdef unsigned char c
    cdef double v
    cdef Py_ssize_t q
    while pos < end and _blank(b[pos]):
        pos += 1
    if pos == end:
        return 0
    c = b[pos]
    if c == delim or _eol(c):  # an empty field
        out[0] = NAN
        after[0] = pos
        return 1
    if c == 45 or c == 43:
        neg = c == 45
        pos += 1
    # eight bytes at a time: digits before and after the point, up to 7 each
    if LITTLE_ENDIAN and pos + 8 <= end:
        la = _swar_digits(b + pos, &ia)
        if la < 8:
            q = pos + la
            if q + 9 <= end and b[q] == 46:
                lb = _swar_digits(b + q + 1, &fb)
                if lb < 8 and la + lb > 0:
                    m = ia * POW10U[lb] + fb
                    e10 = -lb
                    digits = la + lb
                    pos = q + 1 + lb
            elif la > 0 and b[q] != 46:
                m = ia
                digits = la
                pos = q
    if digits == 0:  # byte by byte
        while pos < end:
            c = b[pos]
            if c < 48 or c > 57:
                break
            digits += 1
            if m != 0 or c != 48:
                m = m * 10 + (c - 48)
                nd += 1
            pos += 1
        if pos < end and b[pos] == 46:
            pos += 1
            while pos < end:
                c = b[pos]
                if c < 48 or c > 57:
                    break
                digits += 1
                if m != 0 or c != 48:
                    m = m * 10 + (c - 48)
                    nd += 1
                e10 -= 1
                pos += 1
        if digits == 0 or nd > 15:
            return 0
    if pos < end and (b[pos] == 101 or b[pos] == 69):
        pos += 1
        if pos < end and (b[pos] == 45 or b[pos] == 43):
            eneg = b[pos] == 45
            pos += 1
        if pos == end or b[pos] < 48 or b[pos] > 57:
            return 0
        while pos < end and 48 <= b[pos] <= 57:
            if ex < 10000:
                ex = ex * 10 + (b[pos] - 48)
            pos += 1
        e10 += -ex if eneg else ex
    while pos < end and _blank(b[pos]):
        pos += 1
    if pos < end and b[pos] != delim and not _eol(b[pos]):
        return 0
    if m == 0:
        v = 0.0
    elif 0 <= e10 <= 22:
        v = <double>m * POW10[e10]
    elif -22 <= e10 < 0:
        v = <double>m / POW10[-e10]
    else:
        return 0
    out[0] = -v if neg else v
    after[0] = pos
    return 1


def to_double(bytes token):
    """One token through the reader's conversion (for the tests): the
    float, or None when it is not a number."""
    cdef double v = 0.0
    cdef const unsigned char *p = token
    if _number(p, len(token), &v) != 0:
        return None
    return v


cdef struct _parse_t:
    Py_ssize_t row, pos
    int64_t line
    int err, field, nf


cdef _parse_t _parse(const unsigned char *b, Py_ssize_t pos, Py_ssize_t end, unsigned char delim,
                     const int32_t *colmap, Py_ssize_t nfile, double **outs, const Py_ssize_t *ld,
                     Py_ssize_t nrow, int64_t *lines_out, Py_ssize_t row,
                     int64_t line) noexcept nogil:
    cdef Py_ssize_t ls, fs, fe, field
    cdef double v
    cdef int32_t dst
    cdef _parse_t r
    r.err = P_OK
    r.field = 0
    r.nf = 0
    while pos < end and row < nrow:
        ls = pos
        while pos < end and _blank(b[pos]):
            pos += 1
        if pos == end or _eol(b[pos]) or b[pos] == 35:  # blank line or '#'
            while pos < end and not _eol(b[pos]):
                pos += 1
            if pos < end and b[pos] == 13:
                pos += 1
            if pos < end and b[pos] == 10:
                pos += 1
            line += 1
            continue
        pos = ls
        field = 0
        while True:
            if field < nfile and colmap[field] >= 0 and _scan(b, pos, end, delim, &v, &fe):
                dst = colmap[field]
                outs[dst >> 16][row * ld[dst >> 16] + (dst & 0xffff)] = v
                pos = fe
                field += 1
                if pos < end and b[pos] == delim:
                    pos += 1
                    continue
                break
            fs = pos
            while pos < end and _blank(b[pos]):
                pos += 1
            if pos < end and b[pos] == 34:  # a quoted field: "..." with "" inside
                pos += 1
                fs = pos
                while True:
                    while pos < end and b[pos] != 34 and not _eol(b[pos]):
                        pos += 1
                    if pos >= end or _eol(b[pos]):
                        r.err, r.field, r.nf = P_QUOTE, <int>field, <int>field + 1
                        r.row, r.pos, r.line = row, ls, line
                        return r
                    if pos + 1 < end and b[pos + 1] == 34:
                        pos += 2
                        continue
                    break
                fe = pos
                pos += 1
                while pos < end and _blank(b[pos]):
                    pos += 1
                if pos < end and b[pos] != delim and not _eol(b[pos]):
                    r.err, r.field, r.nf = P_QUOTE, <int>field, <int>field + 1
                    r.row, r.pos, r.line = row, ls, line
                    return r
            else:
                while pos < end and b[pos] != delim and not _eol(b[pos]):
                    pos += 1
                fe = pos
            if field < nfile:
                dst = colmap[field]
                if dst >= 0:
                    if _number(b + fs, fe - fs, &v) != 0:
                        r.err, r.field, r.nf = P_NUMBER, <int>field, <int>field + 1
                        r.row, r.pos, r.line = row, ls, line
                        return r
                    outs[dst >> 16][row * ld[dst >> 16] + (dst & 0xffff)] = v
            field += 1
            if pos < end and b[pos] == delim:
                pos += 1
                continue
            break
        if field != nfile:
            r.err, r.field, r.nf = P_FIELDS, <int>field, <int>field
            r.row, r.pos, r.line = row, ls, line
            return r
        if pos < end and b[pos] == 13:
            pos += 1
        if pos < end and b[pos] == 10:
            pos += 1
        lines_out[row] = line
        row += 1
        line += 1
    r.row, r.pos, r.line = row, pos, line
    return r


def parse(const unsigned char[::1] buf, Py_ssize_t pos, Py_ssize_t end, unsigned char delim,
          const int32_t[::1] colmap, list outs, int64_t[::1] lines_out, Py_ssize_t row,
          int64_t line):
    """Parses the lines of buf[pos:end] (end at a line end, or the end of
    the input) into the arrays outs (float64, C-contiguous, each (N, k)),
    rows from row on, one row per data line: field f of a line goes to
    outs[c >> 16][row, c & 0xffff] for c = colmap[f] >= 0 (other fields are
    skipped, not converted); empty fields are NaN. Blank lines and lines
    starting with # are skipped. line is the number of the line at pos;
    each row's line number goes to lines_out. Runs without the GIL (it
    takes it only for a number the fast path leaves to Python).

    Stops at end, when the arrays are full, or at the first error. Returns
    (row, pos, line, error, field, n_fields): the next free row, the
    position and line number after the last line taken, what stopped it
    (OK, E_FIELDS, E_NUMBER, E_QUOTE), and for an error the field index and
    the line's number of fields so far (pos and line then point at the bad
    line)."""
    cdef _parse_t r
    cdef const unsigned char *b = &buf[0] if buf.shape[0] > 0 else NULL
    cdef double *ptr[16]
    cdef Py_ssize_t ld[16]
    cdef double[:, ::1] o
    cdef Py_ssize_t nrow = lines_out.shape[0], j, k
    cdef list keep = []
    if end > buf.shape[0]:
        end = buf.shape[0]
    if not 0 < len(outs) <= 16 or colmap.shape[0] == 0:
        raise ValueError("parse: 1 to 16 output arrays and a column map")
    for j in range(len(outs)):
        o = outs[j]
        if o.shape[0] < nrow or o.shape[1] == 0:
            raise ValueError("parse: an output array shorter than lines_out")
        keep.append(o)
        ptr[j] = &o[0, 0]
        ld[j] = o.shape[1]
    for k in range(colmap.shape[0]):
        if colmap[k] >= 0 and ((colmap[k] >> 16) >= len(outs) or
                               (colmap[k] & 0xffff) >= ld[colmap[k] >> 16]):
            raise ValueError(f"parse: colmap[{k}] points outside the arrays")
    with nogil:
        r = _parse(b, pos, end, delim, &colmap[0], colmap.shape[0], ptr, ld, nrow,
                   &lines_out[0], row, line)
    return r.row, r.pos, r.line, r.err, r.field, r.nf


# ---- writing ------------------------------------------------------------------

cdef struct _out_t:
    char *p
    Py_ssize_t n, cap


# Room a value may take in the output (the fast paths write whole 16-byte
# blocks past their digits, which later values overwrite), the widest table,
# and the room of its row.
cdef enum:
    VALUE_ROOM = 48
    MAX_COLUMNS = 64
    ROW_ROOM = VALUE_ROOM * MAX_COLUMNS + 1


cdef int _reserve(_out_t *o, Py_ssize_t extra) noexcept nogil:
    """Room for extra more bytes; -1 when there is no memory (o unchanged)."""
    cdef char *q
    cdef Py_ssize_t cap
    if o.n + extra <= o.cap:
        return 0
    cap = 2 * o.cap + extra + 4096
    q = <char *>realloc(o.p, <size_t>cap)
    if q == NULL:
        return -1
    o.p = q
    o.cap = cap
    return 0


cdef int _python_format(_out_t *o, double v, char kind, int prec) noexcept nogil:
    """What Python's '%.{prec}{kind}' % v prints (with the GIL, briefly);
    -1 when there is no memory."""
    cdef char *s
    cdef Py_ssize_t k = 0
    cdef int st = 0
    with gil:
        try:
            s = PyOS_double_to_string(v, kind, prec, 0, NULL)
        except MemoryError:
            return -1
        while s[k] != 0:
            k += 1
        # and what the rest of the row may need (format_rows)
        if _reserve(o, k + ROW_ROOM) == 0:
            memcpy(o.p + o.n, s, <size_t>k)
            o.n += k
        else:
            st = -1
        PyMem_Free(s)
    return st


cdef char[200] DIGITS2  # "00" "01" ... "99"
for _k in range(100):
    DIGITS2[2 * _k] = <char>(48 + _k // 10)
    DIGITS2[2 * _k + 1] = <char>(48 + _k % 10)


cdef char[4000] DIGITS3  # "000 " "001 " ... "999 ": three digits and a spare byte
for _k in range(1000):
    DIGITS3[4 * _k] = <char>(48 + _k // 100)
    DIGITS3[4 * _k + 1] = <char>(48 + _k // 10 % 10)
    DIGITS3[4 * _k + 2] = <char>(48 + _k % 10)
    DIGITS3[4 * _k + 3] = 32


cdef double[82] P10  # P10[e + 40]: the double nearest 10^e, e in [-40, 41]
for _k in range(82):
    P10[_k] = float(f"1e{_k - 40}")

cdef uint64_t[20] POW10U
POW10U[0] = 1
for _k in range(1, 20):
    POW10U[_k] = POW10U[_k - 1] * 10

cdef double[16] INV10  # the double nearest 10^-k
for _k in range(16):
    INV10[_k] = float(f"1e-{_k}")

cdef char *ZERO_POINT = b"0.000000"


cdef inline int _ndigits(uint64_t u, int width) noexcept nogil:
    """The number of decimal digits of u, at least width (1 <= width <=
    19). Below 2^32 by a sum of comparisons (no branch to mispredict on
    values of varying size)."""
    cdef int n
    cdef uint32_t w
    if u < (<uint64_t>1 << 32):
        w = <uint32_t>u
        n = (1 + (w >= 10) + (w >= 100) + (w >= 1000) + (w >= 10000) + (w >= 100000)
             + (w >= 1000000) + (w >= 10000000) + (w >= 100000000) + (w >= 1000000000))
        return n if n > width else width
    n = width if width > 10 else 10
    while n < 20 and u >= POW10U[n]:
        n += 1
    return n


cdef inline void _put_digits(char *dst, uint64_t u, int k) noexcept nogil:
    """u (< 10^k, 1 <= k <= 20) as exactly k decimal digits, zero-padded,
    at dst[0:k]. Four digits per step from the end: the divisions by 10^4
    form the only dependency chain, each group's two pairs of digits come
    from the table independently of it."""
    cdef uint64_t q
    cdef uint32_t w, q32, g, a
    while u >= (<uint64_t>1 << 32):
        q = u // 10000
        g = <uint32_t>(u - 10000 * q)
        a = g // 100
        memcpy(dst + k - 4, &DIGITS2[2 * a], 2)
        memcpy(dst + k - 2, &DIGITS2[2 * (g - 100 * a)], 2)
        u = q
        k -= 4
    w = <uint32_t>u
    while k >= 4:
        q32 = w // 10000
        g = w - 10000 * q32
        a = g // 100
        memcpy(dst + k - 4, &DIGITS2[2 * a], 2)
        memcpy(dst + k - 2, &DIGITS2[2 * (g - 100 * a)], 2)
        w = q32
        k -= 4
    if k >= 2:
        q32 = w // 100
        memcpy(dst + k - 2, &DIGITS2[2 * (w - 100 * q32)], 2)
        w = q32
        k -= 2
    if k == 1:
        dst[0] = <char>(48 + w)


cdef inline int _put_uint(char *dst, uint64_t u) noexcept nogil:
    """u in decimal at dst; the number of digits."""
    cdef int k = _ndigits(u, 1)
    _put_digits(dst, u, k)
    return k


cdef inline double _rint(double x) noexcept nogil:
    """x rounded to the nearest integer, ties to even, for 0 <= x < 2^52:
    adding 2^52 leaves no fraction bits, so the addition rounds (in the
    default rounding mode) and the subtraction is exact."""
    return (x + 4503599627370496.0) - 4503599627370496.0


cdef inline int _floor_log10_2(int e2) noexcept nogil:
    """floor(e2 log10(2)) for |e2| < 1100, in integers (78913 / 2^18 is
    log10(2) to 6e-7)."""
    if e2 >= 0:
        return (e2 * 78913) >> 18
    return -(((-e2) * 78913 + 262143) >> 18)


cdef inline bint _near_tie(double x, double r) noexcept nogil:
    """x (a scaled value, rounded once) may round the other way than the
    exact value: its distance from the tie r +- 0.5 is within a few of its
    own ulps."""
    return fabs(fabs(x - r) - 0.5) <= 8.881784197001252e-16 * (fabs(x) + 1.0)  # 4 x 2^-52


cdef inline int _fixed(char *d, double v, int prec) noexcept nogil:
    """'%.{prec}f' % v written at d (VALUE_ROOM bytes); the length, or -1
    where Python must print it. The correctly rounded integer r of
    |v| 10^prec is split into its integer and fraction digits (r 10^-prec
    truncated is the integer part or one off, which the remainder shows),
    and both are written in place."""
    cdef double x, r
    cdef uint64_t u, ip, p10
    cdef int64_t fp
    cdef int n, s
    if not isfinite(v) or prec > 15 or fabs(v) >= 1e15:
        return -1
    x = fabs(v) * POW10[prec]
    if x >= 4503599627370496.0:  # 2^52: no fraction left to round
        return -1
    r = _rint(x)
    if _near_tie(x, r):
        return -1
    s = 1 if signbit(v) else 0
    d[0] = 45  # '-', kept only for a negative value (-0.0 included, as Python)
    d += s
    u = <uint64_t>r
    if prec == 0:
        return s + _put_uint(d, u)
    p10 = POW10U[prec]
    if r < 1099511627776.0:
        # r < 2^40: r 10^-prec (two roundings) is within 2^-12 of the exact
        # quotient, so truncated it is the integer part or one off
        ip = <uint64_t>(r * INV10[prec])
        fp = <int64_t>(u - ip * p10)
        if fp < 0:
            ip -= 1
            fp += <int64_t>p10
        elif fp >= <int64_t>p10:
            ip += 1
            fp -= <int64_t>p10
    else:
        ip = u // p10
        fp = <int64_t>(u - ip * p10)
    if ip < 1000:
        # the integer part of angles and the like: its 1 to 3 digits from
        # the table in one 4-byte copy (the byte after them is overwritten
        # by the point), no branch on its length
        n = 1 + (ip >= 10) + (ip >= 100)
        memcpy(d, &DIGITS3[4 * ip + 3 - n], 4)
    else:
        n = _put_uint(d, ip)
    d[n] = 46
    _put_digits(d + n + 1, <uint64_t>fp, prec)
    return s + n + 1 + prec


cdef inline int _general(char *d, double v, int prec, char *dig) noexcept nogil:
    """'%.{prec}g' % v written at d (VALUE_ROOM bytes), dig a scratch of 32
    bytes; the length, or -1 where Python must print it. The prec digits
    are those of the correctly rounded integer |v| 10^k (k = prec - 1 -
    floor(log10 |v|)); for |v| < 1 (after the point, the common case) they
    are written in place, else laid out from dig."""
    cdef double a, x = 0.0, r = 0.0
    cdef uint64_t bits
    cdef int e, k = 0, tries, nd, dp, n, s
    cdef char *z
    if not isfinite(v) or prec < 1 or prec > 15:
        return -1
    s = 1 if signbit(v) else 0
    d[0] = 45
    d += s
    if v == 0.0:
        d[0] = 48
        return s + 1
    a = fabs(v)
    memcpy(&bits, &a, 8)
    # floor(log2 a) from the exponent bits (subnormals: a little low, which
    # the loop below corrects), then floor(log10 a) or one less
    e = _floor_log10_2(<int>((bits >> 52) & 0x7ff) - 1023)
    if -40 < e < 40 and a >= P10[e + 41]:  # the estimate is often one low
        e += 1
    for tries in range(3):
        k = prec - 1 - e
        if k > 22 or k < -22:
            return -1
        x = a * POW10[k] if k >= 0 else a / POW10[-k]
        if x >= 4503599627370496.0:
            return -1
        r = _rint(x)
        # near a tie at any scale tried: Python. A value just below a tie
        # that rounds up to 10^prec here (0.9999999995 in 9 digits: Python
        # prints 0.999999999) is no longer near one at the next scale.
        if _near_tie(x, r):
            return -1
        if r >= POW10[prec]:
            e += 1
            continue
        if r < POW10[prec - 1]:
            e -= 1
            continue
        break
    else:
        return -1
    if -4 <= e < 0:  # 0.000ddd: -e - 1 zeros after the point (0 to 3)
        memcpy(d, ZERO_POINT, 8)
        z = d + 1 - e
        _put_digits(z, <uint64_t>r, prec)
        nd = prec  # without trailing zeros
        while nd > 1 and z[nd - 1] == 48:
            nd -= 1
        return s + 1 - e + nd
    _put_digits(dig, <uint64_t>r, prec)
    nd = prec
    while nd > 1 and dig[nd - 1] == 48:
        nd -= 1
    if e < -4 or e >= prec:  # d.ddde+XX
        d[0] = dig[0]
        n = 1
        if nd > 1:
            d[1] = 46
            memcpy(d + 2, dig + 1, 16)
            n = nd + 1
        d[n] = 101
        d[n + 1] = 45 if e < 0 else 43
        n += 2
        if e < 0:
            e = -e
        k = _ndigits(<uint64_t>e, 2)
        _put_digits(d + n, <uint64_t>e, k)
        return s + n + k
    # ddd.ddd: the point after e + 1 digits (<= prec)
    dp = e + 1
    memcpy(d, dig, 16)
    if nd <= dp:
        return s + dp
    d[dp] = 46
    memcpy(d + dp + 1, dig + dp, 16)
    return s + nd + 1


# The column types format() reads (numpy's native-order dtypes).
cdef enum:
    T_F64 = 0
    T_F32 = 1
    T_I8 = 2
    T_I16 = 3
    T_I32 = 4
    T_I64 = 5
    T_U8 = 6

cdef struct _col_t:
    const char *p      # row 0
    Py_ssize_t step    # bytes from one row to the next
    int type           # T_*
    int kind           # 'f', 'g' or 'd'
    int prec
    int scaled         # the value (as a double) is multiplied by scale
    double scale


cdef inline int _int_value(const _col_t *c, const char *p, int64_t *out) noexcept nogil:
    """An integer column's value as int64; 0, or -1 for a float column."""
    cdef int8_t i8
    cdef int16_t i16
    cdef int32_t i32
    cdef uint8_t u8
    if c.type == T_I8:
        memcpy(&i8, p, 1)
        out[0] = i8
    elif c.type == T_I16:
        memcpy(&i16, p, 2)
        out[0] = i16
    elif c.type == T_I32:
        memcpy(&i32, p, 4)
        out[0] = i32
    elif c.type == T_I64:
        memcpy(out, p, 8)
    elif c.type == T_U8:
        memcpy(&u8, p, 1)
        out[0] = u8
    else:
        return -1
    return 0


cdef inline double _value(const _col_t *c, const char *p) noexcept nogil:
    """A column's value as a double, scaled."""
    cdef double v
    cdef float f
    cdef int64_t iv = 0
    if c.type == T_F64:
        memcpy(&v, p, 8)
    elif c.type == T_F32:
        memcpy(&f, p, 4)
        v = f
    else:
        _int_value(c, p, &iv)
        v = <double>iv
    if c.scaled:
        v = v * c.scale
    return v


cdef int _format(_out_t *o, const _col_t *cols, Py_ssize_t ncol, Py_ssize_t n,
                 unsigned char delim) noexcept nogil:
    """The rows of format_rows into o; -1 when there is no memory."""
    cdef Py_ssize_t i, j
    cdef char *p
    cdef const _col_t *c
    cdef const char *src
    cdef char kind
    cdef int w
    cdef double v = 0.0
    cdef int64_t iv = 0
    cdef char tmp[32]
    memset(tmp, 48, 32)
    if _reserve(o, n * 16 * ncol + 64) != 0:
        return -1
    for i in range(n):
        if _reserve(o, ROW_ROOM) != 0:
            return -1
        p = o.p + o.n
        for j in range(ncol):
            if j:
                p[0] = <char>delim
                p += 1
            c = &cols[j]
            src = c.p + i * c.step
            kind = <char>c.kind
            if kind == 100 and not c.scaled and _int_value(c, src, &iv) == 0:  # 'd', integers
                if iv < 0:
                    p[0] = 45
                    w = 1 + _put_uint(p + 1, <uint64_t>0 - <uint64_t>iv)
                else:
                    w = _put_uint(p, <uint64_t>iv)
                p += w
                continue
            v = _value(c, src)
            if kind == 102:  # f
                w = _fixed(p, v, c.prec)
            elif kind == 103:  # g
                w = _general(p, v, c.prec, tmp)
            elif isfinite(v) and fabs(v) < 9.0e18:  # d: the integer part
                iv = <int64_t>v
                if iv < 0:
                    p[0] = 45
                    w = 1 + _put_uint(p + 1, <uint64_t>(-iv))
                else:
                    w = _put_uint(p, <uint64_t>iv)
            else:
                w = -1
                kind = 102
            if w >= 0:
                p += w
            else:
                o.n = p - o.p
                if _python_format(o, v, kind, c.prec if kind != 100 else 0) != 0:
                    return -1
                p = o.p + o.n
        p[0] = 10
        p += 1
        o.n = p - o.p
    return 0


cdef int _col_type(const Py_buffer *b) noexcept:
    """The T_* type of a buffer in native byte order ('@' or '=' or no
    prefix), -1 for any other."""
    cdef const char *f = b.format
    if f == NULL:
        return T_U8 if b.itemsize == 1 else -1  # plain bytes
    if f[0] == 64 or f[0] == 61:  # '@' '='
        f += 1
    if f[0] == 0 or f[1] != 0:
        return -1
    if f[0] == 100 and b.itemsize == 8:  # d
        return T_F64
    if f[0] == 102 and b.itemsize == 4:  # f
        return T_F32
    if f[0] == 66 and b.itemsize == 1:  # B
        return T_U8
    if f[0] in (98, 104, 105, 108, 113):  # b h i l q: signed, by size
        if b.itemsize == 1:
            return T_I8
        if b.itemsize == 2:
            return T_I16
        if b.itemsize == 4:
            return T_I32
        if b.itemsize == 8:
            return T_I64
    return -1


cdef class Formatter:
    """format_rows with a buffer of its own, kept from one call to the next
    (a log written chunk after chunk does not allocate and fault in a new
    buffer each time): format() returns a view of it, valid until the next
    call. One thread at a time."""
    cdef _out_t o

    def __cinit__(self):
        self.o.p = NULL
        self.o.n = 0
        self.o.cap = 0

    def __dealloc__(self):
        free(self.o.p)

    def format(self, list columns, bytes kinds, const int32_t[::1] precs, Py_ssize_t n,
               unsigned char delim=44, scales=None):
        """As format_rows, but a memoryview of the text in the buffer: valid
        until the next call. A column is a 1-D buffer (a numpy array, any
        stride) of float64, float32, int8, int16, int32, int64 or uint8 in
        native byte order; scales, when given, one factor per column (None: none), by
        which the value is multiplied as a float64 before it is printed
        (np.degrees(x) is x * (180 / pi), so the text equals that of the
        float64 array np.degrees(x.astype(np.float64)))."""
        cdef Py_ssize_t ncol = len(columns), j, got = 0
        cdef _col_t cols[MAX_COLUMNS]
        cdef Py_buffer views[MAX_COLUMNS]
        cdef int ok, t
        if ncol > MAX_COLUMNS:
            raise ValueError(f"format_rows: at most {MAX_COLUMNS} columns")
        if len(kinds) != ncol or precs.shape[0] != ncol:
            raise ValueError("format_rows: one kind and one precision per column")
        if scales is not None and len(scales) != ncol:
            raise ValueError("format_rows: one scale (or None) per column")
        try:
            for j in range(ncol):
                PyObject_GetBuffer(columns[j], &views[j], PyBUF_RECORDS_RO)
                got += 1
                t = _col_type(&views[j])
                if t < 0 or views[j].ndim != 1:
                    raise TypeError(f"format_rows: column {j} must be 1-D float64, float32, "
                                    "int8, int16, int32, int64 or uint8 in native byte order, "
                                    f"got {views[j].ndim}-D {memoryview(columns[j]).format!r}")
                if views[j].shape[0] < n:
                    raise ValueError(f"format_rows: column {j} has {views[j].shape[0]} rows, "
                                     f"not {n}")
                if kinds[j] not in b"fgd" or not 0 <= precs[j] <= 99:
                    raise ValueError(f"format_rows: column {j}: kind {kinds[j:j + 1]!r}, "
                                     f"precision {precs[j]}")
                cols[j].p = <const char *>views[j].buf
                cols[j].step = views[j].strides[0]
                cols[j].type = t
                cols[j].kind = kinds[j]
                cols[j].prec = precs[j]
                s = None if scales is None else scales[j]
                cols[j].scaled = s is not None
                cols[j].scale = 1.0 if s is None else float(s)
            self.o.n = 0
            with nogil:
                ok = _format(&self.o, cols, ncol, n, delim)
        finally:
            for j in range(got):
                PyBuffer_Release(&views[j])
        if ok != 0:
            raise MemoryError()
        if self.o.n == 0:
            return memoryview(b"")
        return memoryview(self)

    def __getbuffer__(self, Py_buffer *view, int flags):
        # the text of the last call, read-only; the view holds a reference
        # to the formatter, so the buffer outlives it (until the next call)
        PyBuffer_FillInfo(view, self, self.o.p, self.o.n, 1, flags)

    def __releasebuffer__(self, Py_buffer *view):
        pass


def format_rows(list columns, bytes kinds, const int32_t[::1] precs, Py_ssize_t n,
                unsigned char delim=44, scales=None):
    """n rows of CSV text: column j is columns[j] (a 1-D numpy array, as in
    Formatter.format), printed as Python's '%.{p}f' (kind 'f'), '%.{p}g'
    ('g') or '%d' ('d': an integer column as it is, a float column's
    integer part) with p = precs[j]; bytes, each row ending in a newline.
    Formats without the GIL (it takes it only for a value it leaves to
    Python's own formatting)."""
    f = Formatter()
    return bytes(f.format(columns, kinds, precs, n, delim, scales))
