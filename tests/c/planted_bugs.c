/* Bugs planted for tests/test_static_analysis.py: an out-of-bounds read
 * (cppcheck's arrayIndexOutOfBounds) and a null dereference
 * (clang-analyzer-core.NullDereference). The tools must report both, so
 * a clean run on csrc/ means they looked. */
#include <stdint.h>
#include <stddef.h>
float planted_oob(const float *p)
{
    float a[3] = { 0.0f, 1.0f, 2.0f };
    return a[3] + p[0];
}
int planted_null(int k)
{
    int *p = NULL;
    if (k > 2) {
        return *p;
    }
    return 0;
}
