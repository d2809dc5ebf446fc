// pf.h has its extern "C" guards: a C++ firmware can include it and call
// the API (tests/test_compile.py).
#include "pf.h"

int main()
{
    pf_fusion_t f;
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    return (int)pf_fusion_init(&f, &p);
}
