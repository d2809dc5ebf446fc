/* A batch told it has more rows than it was given: it reads past the heap
 * buffer, and the sanitizer build must stop it (tests/test_sanitizers.py:
 * the build really instruments). */
#include <stdlib.h>
#include "pf.h"

int main(void)
{
    pf_fusion_t f;
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    float *g = calloc(3, sizeof *g);
    float a[6] = {0, 0, 1, 0, 0, 1};
    float q[8];
    int8_t st[2];
    (void)pf_fusion_init(&f, &p);
    (void)pf_fusion_update_batch(&f, 2u, g, a, NULL, NULL, q, st);
    free(g);
    return 0;
}
