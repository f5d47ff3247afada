/* Allocation failure is a status, never an abort. Run under an address-space limit
 * (ctest runs it as `prlimit --as=2147483648 btvol_alloc_test`):
 * - with the default memory limit, which then follows the RLIMIT_AS headroom, large
 *   requests are refused by their estimate (TOO_LARGE) before anything is allocated;
 * - with the memory limit lifted (btv_set_memory_limit(SIZE_MAX)), the same requests
 *   pass their estimate and meet a failing allocator: still TOO_LARGE with the size
 *   in the message, and the process goes on to make a small BT Volume.
 * Built with -std=c99 -Wall -Wextra -Werror -pedantic; not under ASan (whose shadow
 * memory does not fit an address-space limit). */

#define _POSIX_C_SOURCE 200809L

#include "btvol.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

static int g_failures = 0;

static void expect(btv_status got, btv_status want, const char *what) {
  printf("%-44s %s: %s\n", what, btv_status_name((int)got), btv_last_error_message());
  if (got != want) {
    fprintf(stderr, "%s: got %s, expected %s\n", what, btv_status_name((int)got),
            btv_status_name((int)want));
    g_failures++;
  }
}

static double plane(void *user, double x, double y, double z) {
  (void)user;
  return x + 0.5 * y - z;
}

int main(void) {
  struct rlimit as;
  const size_t n = 768, count = n * n * n;
  unsigned char *samples;
  btv_volume *vol = NULL, *mid = NULL;
  btv_bt *bt = NULL;
  btv_filter *filter = NULL;
  btv_kernel_desc tent = {BTV_KERNEL_TYPE_TENT, 0, 0, 1.0, 1, BTV_FIT_MODE_INTERPOLATE, 1};
  size_t limit = 0;
  if (getrlimit(RLIMIT_AS, &as) != 0 || as.rlim_cur == RLIM_INFINITY ||
      as.rlim_cur > ((rlim_t)4 << 30)) {
    fprintf(stderr, "run this under an address-space limit of at most 4 GiB "
                    "(prlimit --as=2147483648 ...)\n");
    return 2;
  }
  btv_get_memory_limit(&limit);
  printf("RLIMIT_AS %llu MiB, btvol's memory limit %zu MiB\n",
         (unsigned long long)(as.rlim_cur >> 20), limit >> 20);
  if (limit >= as.rlim_cur) {
    fprintf(stderr, "the default memory limit does not follow RLIMIT_AS\n");
    g_failures++;
  }
  /* A real 768^3 u8 buffer (453 MiB): btvol's f32 copy needs 1.7 GiB. */
  samples = malloc(count);
  if (!samples) {
    fprintf(stderr, "could not allocate the test buffer\n");
    return 2;
  }
  memset(samples, 7, count);

  /* By estimate. */
  expect(btv_volume_new(BTV_DTYPE_U8, samples, count, n, n, n, NULL, NULL, &vol),
         BTV_STATUS_TOO_LARGE, "volume_new 768^3 (estimate)");
  expect(btv_fit_function(plane, NULL, 150, 150, 150, NULL, NULL, BTV_FIT_MODE_LEAST_SQUARES, 1,
                          &bt),
         BTV_STATUS_TOO_LARGE, "fit_function 150^3 (estimate)");

  /* By the allocator. */
  btv_set_memory_limit(SIZE_MAX);
  expect(btv_volume_new(BTV_DTYPE_U8, samples, count, n, n, n, NULL, NULL, &vol),
         BTV_STATUS_TOO_LARGE, "volume_new 768^3 (allocator)");
  expect(btv_fit_function(plane, NULL, 150, 150, 150, NULL, NULL, BTV_FIT_MODE_INTERPOLATE, 1,
                          &bt),
         BTV_STATUS_TOO_LARGE, "fit_function 150^3 (allocator)");
  free(samples);
  /* A 300^3 volume (108 MiB of f32) whose whole lattice (2.9 GiB) cannot be had. */
  {
    const size_t m = 300, mc = m * m * m;
    unsigned char *s = malloc(mc);
    btv_convolve_options o = {0};
    if (!s) return 2;
    memset(s, 3, mc);
    expect(btv_volume_new(BTV_DTYPE_U8, s, mc, m, m, m, NULL, NULL, &mid), BTV_STATUS_OK,
           "volume_new 300^3");
    free(s);
    expect(btv_filter_new(&tent, &filter), BTV_STATUS_OK, "filter_new");
    o.method = BTV_METHOD_LATTICE;
    expect(btv_convolve(mid, filter, &o, &bt), BTV_STATUS_TOO_LARGE, "convolve 300^3 (allocator)");
  }
  btv_set_memory_limit(0);
  btv_volume_free(mid);

  /* The process goes on: a small BT Volume works. */
  {
    float small[27];
    int i;
    for (i = 0; i < 27; i++) small[i] = (float)i;
    expect(btv_volume_new(BTV_DTYPE_F32, small, 27, 3, 3, 3, NULL, NULL, &vol), BTV_STATUS_OK,
           "volume_new 3^3");
    expect(btv_convolve(vol, filter, NULL, &bt), BTV_STATUS_OK, "convolve 3^3");
  }
  btv_bt_free(bt);
  btv_filter_free(filter);
  btv_volume_free(vol);
  printf("%d failed\n", g_failures);
  return g_failures == 0 ? 0 : 1;
}
