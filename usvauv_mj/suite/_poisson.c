/* Poisson draws of a NumPy bit generator, with NumPy's own sampler (usvauv_mj/suite/poisson.py).
 *
 * random_poisson is NumPy's (numpy/random/src/distributions/distributions.c: the
 * multiplication method below lam = 10, Hormann's PTRS above), taken from the static library
 * NumPy ships for extensions (numpy/random/lib/libnpyrandom.a). RandomState.poisson runs the
 * same function (its legacy_random_poisson returns random_poisson), so the same draws come
 * out of the same stream; what is saved is RandomState's per-call work around it (argument
 * checks through NumPy reductions, broadcasting, the output array), ~15 us for 30 values.
 */
#include <stdint.h>

struct bitgen; /* NumPy's bitgen_t, only handed through */
extern int64_t random_poisson(struct bitgen* bitgen_state, double lam);

/* out[i] = a draw with mean lam[i], i = 0 .. n-1 in order, and -1; or, if some lam is NaN,
 * negative or above lam_max (what RandomState.poisson refuses), nothing is drawn and the
 * index of the first such lam is returned. */
int poisson_fill(struct bitgen* bg, const double* lam, int64_t* out, int n, double lam_max) {
  for (int i = 0; i < n; i++) {
    if (!(lam[i] >= 0.0 && lam[i] <= lam_max)) return i;
  }
  for (int i = 0; i < n; i++) out[i] = random_poisson(bg, lam[i]);
  return -1;
}
