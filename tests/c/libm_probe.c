/* The C runtime's exp, expm1, pow, tanh, sin and cos on 200 000 pseudo-random arguments in the
 * ranges the models use, printed as bits: built for Linux and for Windows and run on both, it
 * shows how often the Windows C runtime (zig's compiler-rt for exp, sin, cos; the UCRT for
 * expm1, pow, tanh) rounds differently from glibc. The wine stage prints the counts: they are
 * why the Windows loop is bounded rather than bit for bit. */
#include <math.h>
#include <stdio.h>
#include <string.h>

static unsigned long long bits(double x) {
    unsigned long long b;
    memcpy(&b, &x, sizeof b);
    return b;
}

int main(void) {
    unsigned long long state = 88172645463325252ULL;
    int i;
    for (i = 0; i < 200000; i++) {
        double u, a, b;
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        u = (double)(state >> 11) / 9007199254740992.0;
        a = -20.0 * u;
        b = 4.0 * u - 2.0;
        printf("%016llx %016llx %016llx %016llx %016llx %016llx\n", bits(exp(a)),
               bits(expm1(a * 1e-3)), bits(pow(1.0 + u, b)), bits(tanh(b)), bits(sin(10.0 * b)),
               bits(cos(10.0 * b)));
    }
    return 0;
}
