/* vectors.h - the firmware's flash test vector (generated vectors.c). */
#ifndef PF_BENCH_VECTORS_H
#define PF_BENCH_VECTORS_H

#define PF_BENCH_VEC_N 64

extern const float pf_bench_vec_dt_s;
extern const float pf_bench_vec[PF_BENCH_VEC_N][9]; /* gyr[3], acc[3], mag[3] */

#endif /* PF_BENCH_VECTORS_H */
