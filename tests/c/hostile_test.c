/* Hostile input for every function of include/btvol.h, from strict C99.
 *
 * One CASE line per hostile call: the function it exercises, the status it must
 * return and the call. For every case the harness checks that
 *   - the status is the expected one (the one documented in btvol.h),
 *   - a failure leaves a non-empty btv_last_error_message() and a success an empty one,
 *   - a failure leaves every output untouched (handles and caller buffers),
 *   - the call returns within MAX_SECONDS (sizes are refused before any allocation).
 * Nothing may abort: a crash fails the test. At the end every function declared in the
 * header (argv[1]) must have at least one case; the number of cases is printed.
 * Built with -std=c99 -Wall -Wextra -Werror -pedantic; also under ASan/UBSan
 * (ctest -L sanitize). BTVOL_TEST_NO_GPU=1 skips the cases that need a GPU context. */

#define _POSIX_C_SOURCE 200809L

#include "btvol.h"

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* A refused request must come back at once, not after trying to allocate. */
#define MAX_SECONDS 5.0

#define OK BTV_STATUS_OK
#define NULLP BTV_STATUS_NULL_POINTER
#define INVAL BTV_STATUS_INVALID_ARGUMENT
#define BIG BTV_STATUS_TOO_LARGE
#define SMALL BTV_STATUS_BUFFER_TOO_SMALL
#define IOERR BTV_STATUS_IO
#define FORMAT BTV_STATUS_FORMAT
#define UNSUP BTV_STATUS_UNSUPPORTED

/* ---- the harness ----------------------------------------------------------------- */

typedef struct {
  char name[64];
  int cases;
} fn_count;

static fn_count g_fns[64];
static int g_nfns = 0;
static int g_cases = 0;
static int g_failures = 0;
static int g_skipped = 0;

/* Outputs of the calls under test, reset to sentinels before every case. */
static char g_sentinel_obj;
#define SENTINEL ((void *)&g_sentinel_obj)
static btv_volume *o_vol;
static btv_filter *o_filter;
static btv_bt *o_bt;
static btv_mesh *o_mesh;
static btv_reconstruction *o_rec;
static btv_gpu_context *o_ctx;
static btv_gpu_renderer *o_renderer;
/* Caller buffers for outputs (doubles for alignment), filled with a pattern. */
enum { BUF_DOUBLES = 1 << 15 };
static double g_buf[BUF_DOUBLES];
static double g_buf2[BUF_DOUBLES];
static unsigned char g_pattern[sizeof g_buf];
#define BUF ((void *)g_buf)
#define BUF2 ((void *)g_buf2)

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void reset_outputs(void) {
  o_vol = SENTINEL;
  o_filter = SENTINEL;
  o_bt = SENTINEL;
  o_mesh = SENTINEL;
  o_rec = SENTINEL;
  o_ctx = SENTINEL;
  o_renderer = SENTINEL;
  memcpy(g_buf, g_pattern, sizeof g_buf);
  memcpy(g_buf2, g_pattern, sizeof g_buf2);
}

static int outputs_untouched(void) {
  return o_vol == SENTINEL && o_filter == SENTINEL && o_bt == SENTINEL && o_mesh == SENTINEL &&
         o_rec == SENTINEL && o_ctx == SENTINEL && o_renderer == SENTINEL &&
         memcmp(g_buf, g_pattern, sizeof g_buf) == 0 &&
         memcmp(g_buf2, g_pattern, sizeof g_buf2) == 0;
}

/* Frees whatever a successful case made. */
static void free_outputs(void) {
  if (o_vol != SENTINEL) btv_volume_free(o_vol);
  if (o_filter != SENTINEL) btv_filter_free(o_filter);
  if (o_bt != SENTINEL) btv_bt_free(o_bt);
  if (o_mesh != SENTINEL) btv_mesh_free(o_mesh);
  if (o_rec != SENTINEL) btv_reconstruction_free(o_rec);
  if (o_renderer != SENTINEL) btv_gpu_renderer_free(o_renderer);
  if (o_ctx != SENTINEL) btv_gpu_context_free(o_ctx);
  reset_outputs();
}

static void count_case(const char *fn) {
  int i;
  g_cases++;
  for (i = 0; i < g_nfns; i++) {
    if (strcmp(g_fns[i].name, fn) == 0) {
      g_fns[i].cases++;
      return;
    }
  }
  if (g_nfns < (int)(sizeof g_fns / sizeof g_fns[0])) {
    strncpy(g_fns[g_nfns].name, fn, sizeof g_fns[0].name - 1);
    g_fns[g_nfns].cases = 1;
    g_nfns++;
  }
}

static void fail(int line, const char *call, const char *why) {
  fprintf(stderr, "hostile_test.c:%d: %s: %s\n", line, call, why);
  g_failures++;
}

static void check_case(const char *fn, int line, const char *call, btv_status got, btv_status want,
                       double secs) {
  const char *msg = btv_last_error_message();
  char why[512];
  count_case(fn);
  if (msg == NULL) {
    fail(line, call, "btv_last_error_message() is NULL");
    return;
  }
  if (got != want) {
    snprintf(why, sizeof why, "returned %s, expected %s (%s)", btv_status_name((int)got),
             btv_status_name((int)want), msg);
    fail(line, call, why);
  } else if (want != OK && msg[0] == '\0') {
    fail(line, call, "empty error message");
  } else if (want == OK && msg[0] != '\0') {
    fail(line, call, "error message not cleared after success");
  }
  if (got != OK && !outputs_untouched()) fail(line, call, "a failed call wrote an output");
  if (secs > MAX_SECONDS) {
    snprintf(why, sizeof why, "took %.1f s (more than %.0f s)", secs, MAX_SECONDS);
    fail(line, call, why);
  }
  free_outputs();
}

/* One hostile call of `fn` that must return `want`. */
#define CASE(fn, want, call)                                                        \
  do {                                                                              \
    double t0_;                                                                     \
    btv_status s_;                                                                  \
    reset_outputs();                                                                \
    t0_ = now();                                                                    \
    s_ = (call);                                                                    \
    check_case(#fn, __LINE__, #call, s_, (want), now() - t0_);                      \
  } while (0)

/* A case of a function without a status (free, static strings): `cond` must hold. */
#define CASE_TRUE(fn, cond)                                                         \
  do {                                                                              \
    count_case(#fn);                                                                \
    if (!(cond)) fail(__LINE__, #cond, "does not hold");                            \
  } while (0)

/* ---- callbacks ------------------------------------------------------------------- */

static double nan_fn(void *u, double x, double y, double z) {
  (void)u, (void)x, (void)y, (void)z;
  return NAN;
}
static double inf_fn(void *u, double x, double y, double z) {
  (void)u, (void)x, (void)y, (void)z;
  return -INFINITY;
}
/* Finite, but beyond f32: the ordinates would be infinite. */
static double huge_fn(void *u, double x, double y, double z) {
  (void)u, (void)x, (void)y, (void)z;
  return 1e300;
}
/* NaN at one point only (the kernel centre, or a point of the fit box). */
static double nan_at_origin_fn(void *u, double x, double y, double z) {
  (void)u;
  return (x == 0.0 && y == 0.0 && z == 0.0) ? NAN : 1.0;
}
static double tent_fn(void *u, double x, double y, double z) {
  (void)u;
  return (fabs(x) < 1 ? 1 - fabs(x) : 0) * (fabs(y) < 1 ? 1 - fabs(y) : 0) *
         (fabs(z) < 1 ? 1 - fabs(z) : 0);
}
static double linear_fn(void *u, double x, double y, double z) {
  (void)u;
  return x + 2 * y - z;
}

/* Progress callbacks: one that cancels at once, one that cancels only on a fraction
 * outside [0, 1] (so it never does, unless btvol reports garbage). */
static int g_bad_fractions = 0;
static int cancel_cb(double f, void *u) {
  (void)f, (void)u;
  return 1;
}
static int range_cb(double f, void *u) {
  (void)u;
  if (!(f >= 0.0 && f <= 1.0)) g_bad_fractions++;
  return !(f >= 0.0 && f <= 1.0);
}

/* ---- fixtures -------------------------------------------------------------------- */

enum { NX = 8, NY = 7, NZ = 6, NV = NX * NY * NZ };
static float g_samples[NV];
static btv_volume *g_vol;
static btv_volume *g_flat_vol; /* 1 sample along z */
static btv_filter *g_tent;
static btv_filter *g_custom;
static btv_filter *g_tent_r4;
static btv_bt *g_bt;
static btv_mesh *g_mesh;
static btv_mesh *g_empty_mesh;
static btv_camera g_cam;
static btv_iso_level g_level;
static const double ISO = 2.5;
static size_t g_mesh_vertices, g_mesh_triangles;

static void must(btv_status s, const char *what) {
  if (s != OK) {
    fprintf(stderr, "fixture %s failed: %s: %s\n", what, btv_status_name((int)s),
            btv_last_error_message());
    exit(2);
  }
}

static void make_fixtures(void) {
  size_t x, y, z;
  btv_kernel_desc tent = {BTV_KERNEL_TYPE_TENT, 0, 0, 1.0, 1, BTV_FIT_MODE_INTERPOLATE, 1};
  double view[3] = {-1, -0.5, -0.7}, up[3] = {0, 0, 1};
  for (z = 0; z < NZ; z++)
    for (y = 0; y < NY; y++)
      for (x = 0; x < NX; x++) {
        double dx = (double)x - 3.5, dy = (double)y - 3.0, dz = (double)z - 2.5;
        g_samples[x + NX * (y + NY * z)] = (float)sqrt(dx * dx + dy * dy + dz * dz);
      }
  must(btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &g_vol), "volume");
  must(btv_volume_new(BTV_DTYPE_F32, g_samples, NX * NY, NX, NY, 1, NULL, NULL, &g_flat_vol),
       "flat volume");
  must(btv_filter_new(&tent, &g_tent), "tent filter");
  tent.refinement = 4;
  must(btv_filter_new(&tent, &g_tent_r4), "tent filter r4");
  must(btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &g_custom),
       "custom filter");
  must(btv_convolve(g_vol, g_tent, NULL, &g_bt), "convolve");
  must(btv_mesh_extract(g_bt, ISO, 0, &g_mesh), "mesh");
  must(btv_mesh_counts(g_mesh, &g_mesh_vertices, &g_mesh_triangles), "mesh counts");
  if (g_mesh_triangles == 0 || 3 * g_mesh_vertices > BUF_DOUBLES) {
    fprintf(stderr, "fixture mesh has %zu triangles, %zu vertices\n", g_mesh_triangles,
            g_mesh_vertices);
    exit(2);
  }
  must(btv_mesh_extract(g_bt, 1e6, 0, &g_empty_mesh), "empty mesh");
  must(btv_camera_frame(g_bt, view, up, 0, 16, 12, &g_cam), "camera");
  g_level.value = ISO;
  g_level.color[0] = 1.0f;
  g_level.color[1] = 0.5f;
  g_level.color[2] = 0.25f;
  g_level.opacity = 1.0f;
  memset(g_pattern, 0xA5, sizeof g_pattern);
}

static void free_fixtures(void) {
  btv_mesh_free(g_empty_mesh);
  btv_mesh_free(g_mesh);
  btv_bt_free(g_bt);
  btv_filter_free(g_custom);
  btv_filter_free(g_tent_r4);
  btv_filter_free(g_tent);
  btv_volume_free(g_flat_vol);
  btv_volume_free(g_vol);
}

/* ---- the cases, one group per header function ------------------------------------ */

static void basics(void) {
  const char *m = btv_last_error_message();
  size_t limit = 0;
  CASE_TRUE(btv_last_error_message, m != NULL);
  CASE(btv_get_defaults, OK, btv_get_defaults((btv_defaults *)BUF));
  CASE(btv_get_defaults, NULLP, btv_get_defaults(NULL));
  CASE_TRUE(btv_version, btv_version() != NULL && btv_version()[0] != '\0');
  CASE_TRUE(btv_status_name, strcmp(btv_status_name(OK), "BTV_STATUS_OK") == 0);
  CASE_TRUE(btv_status_name,
            strcmp(btv_status_name(BTV_STATUS_INTERNAL), "BTV_STATUS_INTERNAL") == 0);
  CASE_TRUE(btv_status_name, strcmp(btv_status_name(-1), "BTV_STATUS_UNKNOWN") == 0);
  CASE_TRUE(btv_status_name,
            strcmp(btv_status_name(BTV_STATUS_CANCELLED), "BTV_STATUS_CANCELLED") == 0);
  CASE_TRUE(btv_status_name, strcmp(btv_status_name(12), "BTV_STATUS_UNKNOWN") == 0);
  CASE_TRUE(btv_status_name, strcmp(btv_status_name(INT_MAX), "BTV_STATUS_UNKNOWN") == 0);
  CASE_TRUE(btv_status_name, strcmp(btv_status_name(INT_MIN), "BTV_STATUS_UNKNOWN") == 0);
  CASE(btv_get_memory_limit, NULLP, btv_get_memory_limit(NULL));
  CASE(btv_get_memory_limit, OK, btv_get_memory_limit(&limit));
  CASE_TRUE(btv_get_memory_limit, limit > ((size_t)1 << 20));
  CASE(btv_set_memory_limit, OK, btv_set_memory_limit(SIZE_MAX));
  CASE(btv_set_memory_limit, OK, btv_set_memory_limit(1));
  CASE(btv_set_memory_limit, OK, btv_set_memory_limit(0));
}

static void volumes(void) {
  const double zero_sp[3] = {1, 0, 1}, neg_sp[3] = {1, 1, -2}, nan_sp[3] = {NAN, 1, 1},
               inf_sp[3] = {1, INFINITY, 1}, nan_or[3] = {0, 0, NAN}, inf_or[3] = {-INFINITY, 0, 0};
  static float nanf[NV], inff[NV];
  static double big64[NV], nan64[NV];
  static uint16_t u16[NV + 1];
  const size_t p21 = (size_t)1 << 21;
  size_t i;
  for (i = 0; i < NV; i++) {
    nanf[i] = inff[i] = g_samples[i];
    big64[i] = nan64[i] = (double)g_samples[i];
  }
  nanf[NV / 2] = NAN;
  inff[NV - 1] = INFINITY;
  big64[3] = 1e300; /* finite in f64, infinite as f32 */
  nan64[0] = -NAN;
  /* NULL pointers. */
  CASE(btv_volume_new, NULLP, btv_volume_new(BTV_DTYPE_F32, NULL, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, NULLP, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, NULL));
  CASE(btv_volume_new, OK, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  /* Zero dimensions. */
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, 0, 0, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, 0, NX, 0, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, 0, NX, NY, 0, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, 0, 0, 0, 0, NULL, NULL, &o_vol));
  /* count is not the product (also: a count beyond the buffer is never read). */
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV - 1, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, SIZE_MAX, NX, NY, NZ, NULL, NULL, &o_vol));
  /* Products beyond 2^32 samples or size_t, with a tiny buffer: refused before reading. */
  CASE(btv_volume_new, BIG, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, p21, p21, p21, NULL, NULL, &o_vol));
  CASE(btv_volume_new, BIG, btv_volume_new(BTV_DTYPE_U8, g_samples, NV, SIZE_MAX, SIZE_MAX, SIZE_MAX, NULL, NULL, &o_vol));
  CASE(btv_volume_new, BIG, btv_volume_new(BTV_DTYPE_U8, g_samples, NV, ((size_t)1 << 32) + 1, 1, 1, NULL, NULL, &o_vol));
  CASE(btv_volume_new, BIG, btv_volume_new(BTV_DTYPE_F64, g_samples, 0, SIZE_MAX / 2 + 1, 2, 1, NULL, NULL, &o_vol));
  /* Bad dtype values. */
  CASE(btv_volume_new, INVAL, btv_volume_new(5, g_samples, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(UINT32_MAX, g_samples, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(0x80000000u, g_samples, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  /* Spacing zero, negative, NaN, infinite; origin NaN, infinite. */
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, zero_sp, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, neg_sp, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, nan_sp, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, inf_sp, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, nan_or, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, inf_or, &o_vol));
  /* NaN / Inf samples, and f64 samples beyond the f32 range. */
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, nanf, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F32, inff, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F64, big64, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_F64, nan64, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  /* A misaligned u16 buffer. */
  CASE(btv_volume_new, INVAL, btv_volume_new(BTV_DTYPE_U16, (const char *)u16 + 1, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  /* Within 2^32 samples but beyond a (lowered) memory limit. */
  btv_set_memory_limit(1024);
  CASE(btv_volume_new, BIG, btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &o_vol));
  btv_set_memory_limit(0);

  CASE(btv_volume_new_synthetic, NULLP, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 8, NULL));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(2, 8, &o_vol));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(UINT32_MAX, 8, &o_vol));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 0, &o_vol));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 1, &o_vol));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_MARSCHNER_LOBB, 513, &o_vol));
  CASE(btv_volume_new_synthetic, INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, SIZE_MAX, &o_vol));
  CASE(btv_volume_new_synthetic, OK, btv_volume_new_synthetic(BTV_SYNTHETIC_MARSCHNER_LOBB, 2, &o_vol));

  CASE(btv_volume_info, NULLP, btv_volume_info(NULL, (size_t *)BUF, BUF2));
  CASE(btv_volume_info, OK, btv_volume_info(g_vol, NULL, NULL));
  CASE(btv_volume_info, INVAL, btv_volume_info(g_vol, (size_t *)((char *)BUF + 1), NULL));
  /* A good first output and a misaligned second: nothing is written. */
  CASE(btv_volume_info, INVAL, btv_volume_info(g_vol, (size_t *)BUF, (double *)((char *)BUF2 + 1)));

  CASE(btv_volume_copy_samples, NULLP, btv_volume_copy_samples(NULL, BUF, NV));
  CASE(btv_volume_copy_samples, NULLP, btv_volume_copy_samples(g_vol, NULL, NV));
  CASE(btv_volume_copy_samples, SMALL, btv_volume_copy_samples(g_vol, BUF, 0));
  CASE(btv_volume_copy_samples, SMALL, btv_volume_copy_samples(g_vol, BUF, NV - 1));
  CASE(btv_volume_copy_samples, BIG, btv_volume_copy_samples(g_vol, BUF, SIZE_MAX));
  CASE(btv_volume_copy_samples, INVAL, btv_volume_copy_samples(g_vol, (float *)((char *)BUF + 2), NV));
  CASE(btv_volume_copy_samples, OK, btv_volume_copy_samples(g_vol, BUF, NV));

  btv_volume_free(NULL);
  CASE_TRUE(btv_volume_free, 1);
}

static void filters(void) {
  btv_kernel_desc ok = {BTV_KERNEL_TYPE_TENT, 0, 0, 1.0, 2, BTV_FIT_MODE_INTERPOLATE, 1};
  btv_kernel_desc d;
#define DESC(field, value) (d = ok, d.field = (value), &d)
#define GAUSS(field, value) \
  (d = ok, d.kind = BTV_KERNEL_TYPE_GAUSSIAN, d.sigma = 1.0, d.radius = 2, d.field = (value), &d)
#define MITCHELL(field, value) \
  (d = ok, d.kind = BTV_KERNEL_TYPE_MITCHELL_NETRAVALI, d.b = 1.0 / 3, d.c = 1.0 / 3, d.field = (value), &d)
  CASE(btv_filter_new, NULLP, btv_filter_new(NULL, &o_filter));
  CASE(btv_filter_new, NULLP, btv_filter_new(&ok, NULL));
  CASE(btv_filter_new, OK, btv_filter_new(&ok, &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(kind, 8), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(kind, UINT32_MAX), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(fit, 2), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(fit, UINT32_MAX), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(refinement, 5), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(DESC(refinement, UINT32_MAX), &o_filter));
  /* Gaussian: radius 0, > 16, huge; sigma zero, negative, NaN, Inf. */
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(radius, 0), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(radius, 17), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(radius, UINT32_MAX), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(sigma, 0.0), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(sigma, -1.0), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(sigma, NAN), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(sigma, INFINITY), &o_filter));
  /* A sigma so small the kernel's peak overflows. */
  CASE(btv_filter_new, INVAL, btv_filter_new(GAUSS(sigma, 1e-300), &o_filter));
  /* Lanczos: lobes 0, > 16. */
  CASE(btv_filter_new, INVAL, btv_filter_new((d = ok, d.kind = BTV_KERNEL_TYPE_LANCZOS, d.radius = 0, &d), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new((d = ok, d.kind = BTV_KERNEL_TYPE_LANCZOS, d.radius = 17, &d), &o_filter));
  /* Mitchell-Netravali: NaN / Inf / overflowing B and C. */
  CASE(btv_filter_new, INVAL, btv_filter_new(MITCHELL(b, NAN), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(MITCHELL(c, INFINITY), &o_filter));
  CASE(btv_filter_new, INVAL, btv_filter_new(MITCHELL(b, 1e308), &o_filter));
  /* Unused fields are ignored, whatever they hold. */
  CASE(btv_filter_new, OK, btv_filter_new((d = ok, d.b = NAN, d.c = NAN, d.sigma = NAN, d.radius = UINT32_MAX, &d), &o_filter));

  CASE(btv_filter_new_custom, NULLP, btv_filter_new_custom(NULL, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, NULLP, btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, NULL));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, 0, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, 17, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, UINT32_MAX, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, 1, 2, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 5, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, UINT32_MAX, &o_filter));
  /* Callbacks returning NaN, -Inf, 1e300 (beyond f32), NaN at one point; both fit modes. */
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(nan_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(nan_fn, NULL, 1, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(inf_fn, NULL, 2, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(huge_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_filter_new_custom, INVAL, btv_filter_new_custom(nan_at_origin_fn, NULL, 1, BTV_FIT_MODE_LEAST_SQUARES, 2, &o_filter));
  CASE(btv_filter_new_custom, OK, btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_LEAST_SQUARES, 0, &o_filter));

  CASE(btv_filter_error, NULLP, btv_filter_error(NULL, g_buf, g_buf + 1, g_buf + 2));
  CASE(btv_filter_error, OK, btv_filter_error(g_tent, NULL, NULL, NULL));
  CASE(btv_filter_error, INVAL, btv_filter_error(g_tent, (double *)((char *)BUF + 4), NULL, NULL));
  CASE(btv_filter_error, INVAL, btv_filter_error(g_tent, g_buf, NULL, (double *)((char *)BUF2 + 4)));

  btv_filter_free(NULL);
  CASE_TRUE(btv_filter_free, 1);
#undef DESC
#undef GAUSS
#undef MITCHELL
}

static void convolution(void) {
  btv_convolve_options o = {BTV_BOUNDARY_CLAMP, BTV_METHOD_LATTICE, BTV_PRECISION_F32};
  btv_convolve_options d;
  static float big[NV];
  const size_t n_long = 2200000; /* 2 x 2 x n_long samples: refinement 4 passes 2^32 */
  uint8_t *longvol;
  btv_volume *vlong = NULL;
  size_t i;
#define OPT(field, value) (d = o, d.field = (value), &d)
  CASE(btv_convolve, NULLP, btv_convolve(NULL, g_tent, NULL, &o_bt));
  CASE(btv_convolve, NULLP, btv_convolve(g_vol, NULL, NULL, &o_bt));
  CASE(btv_convolve, NULLP, btv_convolve(g_vol, g_tent, NULL, NULL));
  CASE(btv_convolve, OK, btv_convolve(g_vol, g_tent, &o, &o_bt));
  CASE(btv_convolve, INVAL, btv_convolve(g_vol, g_tent, OPT(boundary, 3), &o_bt));
  CASE(btv_convolve, INVAL, btv_convolve(g_vol, g_tent, OPT(boundary, UINT32_MAX), &o_bt));
  CASE(btv_convolve, INVAL, btv_convolve(g_vol, g_tent, OPT(method, 4), &o_bt));
  CASE(btv_convolve, OK, btv_convolve(g_vol, g_tent, OPT(method, BTV_METHOD_ON_DEMAND), &o_bt));
  CASE(btv_convolve, INVAL, btv_convolve(g_vol, g_tent, OPT(precision, 2), &o_bt));
  /* Fewer than 2 samples along an axis. */
  CASE(btv_convolve, INVAL, btv_convolve(g_flat_vol, g_tent, NULL, &o_bt));
  /* The separable method with a custom kernel. */
  CASE(btv_convolve, INVAL, btv_convolve(g_vol, g_custom, OPT(method, BTV_METHOD_SEPARABLE), &o_bt));
  /* Ordinates beyond f16. */
  for (i = 0; i < NV; i++) big[i] = 1e6f * g_samples[i];
  if (btv_volume_new(BTV_DTYPE_F32, big, NV, NX, NY, NZ, NULL, NULL, &vlong) == OK) {
    CASE(btv_convolve, UNSUP, btv_convolve(vlong, g_tent, OPT(precision, BTV_PRECISION_F16), &o_bt));
    btv_volume_free(vlong);
    vlong = NULL;
  }
  /* An output lattice beyond 2^32 ordinates from an 8.8 MB volume at refinement 4. */
  longvol = calloc(4 * n_long, 1);
  if (longvol != NULL &&
      btv_volume_new(BTV_DTYPE_U8, longvol, 4 * n_long, 2, 2, n_long, NULL, NULL, &vlong) == OK) {
    CASE(btv_convolve, BIG, btv_convolve(vlong, g_tent_r4, NULL, &o_bt));
    btv_volume_free(vlong);
  } else {
    g_skipped++;
  }
  free(longvol);
  /* Beyond a lowered memory limit. */
  btv_set_memory_limit(4096);
  CASE(btv_convolve, BIG, btv_convolve(g_vol, g_tent, NULL, &o_bt));
  btv_set_memory_limit(0);
  /* Giving the volume up: NULL arguments and bad options free nothing; once the
     arguments are checked the volume is freed and cleared, whatever the outcome. */
  {
    btv_volume *v = NULL, *none = NULL;
    size_t dims[3];
    CASE(btv_convolve_consume, NULLP, btv_convolve_consume(NULL, g_tent, NULL, &o_bt));
    CASE(btv_convolve_consume, NULLP, btv_convolve_consume(&none, g_tent, NULL, &o_bt));
    if (btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &v) == OK) {
      CASE(btv_convolve_consume, NULLP, btv_convolve_consume(&v, NULL, NULL, &o_bt));
      CASE(btv_convolve_consume, NULLP, btv_convolve_consume(&v, g_tent, NULL, NULL));
      CASE(btv_convolve_consume, INVAL, btv_convolve_consume(&v, g_tent, OPT(method, 4), &o_bt));
      CASE_TRUE(btv_convolve_consume, v != NULL && btv_volume_info(v, dims, NULL) == OK);
      btv_set_memory_limit(4096);
      CASE(btv_convolve_consume, BIG, btv_convolve_consume(&v, g_tent, NULL, &o_bt));
      btv_set_memory_limit(0);
      CASE_TRUE(btv_convolve_consume, v == NULL);
    } else {
      g_skipped++;
    }
    if (btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &v) == OK) {
      CASE(btv_convolve_consume, OK,
           btv_convolve_consume(&v, g_tent, OPT(method, BTV_METHOD_ON_DEMAND), &o_bt));
      CASE_TRUE(btv_convolve_consume, v == NULL);
    } else {
      g_skipped++;
    }
  }
#undef OPT
}

static void fitting(void) {
  const double sp[3] = {0.5, 0.5, 0.5}, bad_sp[3] = {0.5, -0.5, 0.5}, nan_or[3] = {NAN, 0, 0};
  const size_t wrap = (size_t)0x5555555555555556ull; /* 3 * wrap + 1 wraps to 3 in 64 bits */
  double t0;
  CASE(btv_fit_function, NULLP, btv_fit_function(NULL, NULL, 4, 4, 4, sp, NULL, 0, 1, &o_bt));
  CASE(btv_fit_function, NULLP, btv_fit_function(linear_fn, NULL, 4, 4, 4, sp, NULL, 0, 1, NULL));
  CASE(btv_fit_function, OK, btv_fit_function(linear_fn, NULL, 3, 3, 3, sp, NULL, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 0, 4, 4, sp, NULL, 0, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 4, 4, 0, sp, NULL, 0, 1, &o_bt));
  /* Boxes so large the lattice overflows or passes 2^32 points: refused at once. */
  t0 = now();
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, 100000, 100000, 100000, sp, NULL, 0, 1, &o_bt));
  CASE_TRUE(btv_fit_function, now() - t0 < 1.0);
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, SIZE_MAX, SIZE_MAX, SIZE_MAX, sp, NULL, 0, 1, &o_bt));
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, wrap, 1, 1, sp, NULL, 0, 1, &o_bt));
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, SIZE_MAX / 8, 1, 1, sp, NULL, 0, 16, &o_bt));
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, 1000, 1000, 1000, sp, NULL, BTV_FIT_MODE_INTERPOLATE, 1, &o_bt));
  /* Refinement and mode out of range. */
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, sp, NULL, 0, 17, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, sp, NULL, 0, UINT32_MAX, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, sp, NULL, 2, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, sp, NULL, UINT32_MAX, 1, &o_bt));
  /* Bad spacing / origin. */
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, bad_sp, NULL, 0, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, NULL, nan_or, 0, 1, &o_bt));
  /* Callbacks returning NaN, -Inf, 1e300, NaN at one point: both modes. */
  CASE(btv_fit_function, INVAL, btv_fit_function(nan_fn, NULL, 3, 3, 3, NULL, NULL, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(nan_fn, NULL, 3, 3, 3, NULL, NULL, BTV_FIT_MODE_INTERPOLATE, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(inf_fn, NULL, 3, 3, 3, NULL, NULL, BTV_FIT_MODE_LEAST_SQUARES, 2, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(huge_fn, NULL, 3, 3, 3, NULL, NULL, BTV_FIT_MODE_INTERPOLATE, 1, &o_bt));
  CASE(btv_fit_function, INVAL, btv_fit_function(nan_at_origin_fn, NULL, 3, 3, 3, NULL, NULL, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_bt));
  /* Within 2^32 points but beyond a lowered memory limit (and beyond RAM: 500^3 LS). */
  btv_set_memory_limit(1 << 16);
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, 16, 16, 16, NULL, NULL, 0, 1, &o_bt));
  btv_set_memory_limit(0);
  CASE(btv_fit_function, BIG, btv_fit_function(linear_fn, NULL, 500, 500, 500, NULL, NULL, BTV_FIT_MODE_LEAST_SQUARES, 1, &o_bt));
}

static void bt_queries(void) {
  const double p[3] = {3, 3, 2}, nanp[3] = {0, NAN, 0}, infp[3] = {INFINITY, 0, 0},
               farp[3] = {1e308, -1e308, 1e300};
  const double isos[2] = {ISO, 1.0}, nan_isos[2] = {ISO, NAN}, inf_isos[1] = {-INFINITY};
  CASE(btv_bt_value, NULLP, btv_bt_value(NULL, p, g_buf));
  CASE(btv_bt_value, NULLP, btv_bt_value(g_bt, NULL, g_buf));
  CASE(btv_bt_value, NULLP, btv_bt_value(g_bt, p, NULL));
  CASE(btv_bt_value, INVAL, btv_bt_value(g_bt, nanp, g_buf));
  CASE(btv_bt_value, INVAL, btv_bt_value(g_bt, infp, g_buf));
  CASE(btv_bt_value, OK, btv_bt_value(g_bt, farp, g_buf)); /* clamped into the volume */
  CASE(btv_bt_value_gradient, NULLP, btv_bt_value_gradient(NULL, p, g_buf, g_buf2));
  CASE(btv_bt_value_gradient, NULLP, btv_bt_value_gradient(g_bt, NULL, g_buf, g_buf2));
  CASE(btv_bt_value_gradient, NULLP, btv_bt_value_gradient(g_bt, p, NULL, g_buf2));
  CASE(btv_bt_value_gradient, INVAL, btv_bt_value_gradient(g_bt, nanp, g_buf, g_buf2));
  CASE(btv_bt_value_gradient, OK, btv_bt_value_gradient(g_bt, p, g_buf, NULL));
  CASE(btv_bt_value_gradient, OK, btv_bt_value_gradient(g_bt, farp, g_buf, g_buf2));

  CASE(btv_bt_get_info, NULLP, btv_bt_get_info(NULL, (btv_bt_info *)BUF));
  CASE(btv_bt_get_info, NULLP, btv_bt_get_info(g_bt, NULL));
  CASE(btv_bt_get_info, OK, btv_bt_get_info(g_bt, (btv_bt_info *)BUF));

  CASE(btv_bt_set_cache_budget, NULLP, btv_bt_set_cache_budget(NULL, 1u << 20));
  CASE(btv_bt_set_cache_budget, INVAL, btv_bt_set_cache_budget(g_bt, 1u << 20));
  CASE(btv_bt_get_cache_stats, NULLP, btv_bt_get_cache_stats(NULL, (btv_cache_stats *)BUF));
  CASE(btv_bt_get_cache_stats, NULLP, btv_bt_get_cache_stats(g_bt, NULL));
  CASE(btv_bt_get_cache_stats, INVAL, btv_bt_get_cache_stats(g_bt, (btv_cache_stats *)BUF));
  {
    btv_convolve_options od = {BTV_BOUNDARY_CLAMP, BTV_METHOD_ON_DEMAND, BTV_PRECISION_F32};
    btv_bt *lazy = NULL;
    if (btv_convolve(g_vol, g_tent, &od, &lazy) == OK) {
      CASE(btv_bt_set_cache_budget, BIG, btv_bt_set_cache_budget(lazy, 0));
      CASE(btv_bt_set_cache_budget, BIG, btv_bt_set_cache_budget(lazy, 1));
      CASE(btv_bt_set_cache_budget, OK, btv_bt_set_cache_budget(lazy, SIZE_MAX));
      CASE(btv_bt_get_cache_stats, OK, btv_bt_get_cache_stats(lazy, (btv_cache_stats *)BUF));
      btv_bt_free(lazy);
    }
  }
  CASE(btv_bt_count_active_tets, NULLP, btv_bt_count_active_tets(NULL, isos, 2, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, NULLP, btv_bt_count_active_tets(g_bt, NULL, 2, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, NULLP, btv_bt_count_active_tets(g_bt, isos, 2, NULL));
  CASE(btv_bt_count_active_tets, OK, btv_bt_count_active_tets(g_bt, NULL, 0, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, INVAL, btv_bt_count_active_tets(g_bt, nan_isos, 2, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, INVAL, btv_bt_count_active_tets(g_bt, inf_isos, 1, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, BIG, btv_bt_count_active_tets(g_bt, isos, SIZE_MAX, (size_t *)BUF));
  CASE(btv_bt_count_active_tets, BIG, btv_bt_count_active_tets(g_bt, isos, SIZE_MAX / 4, (size_t *)BUF));

  btv_bt_free(NULL);
  CASE_TRUE(btv_bt_free, 1);
}

/* The render cases shared by the CPU and GPU renderers. */
typedef btv_status (*render_fn)(const void *target, const btv_camera *camera,
                                const btv_iso_level *levels, size_t n_levels,
                                const btv_render_options *options, uint8_t *rgba, size_t rgba_len,
                                float *depth, size_t depth_len);

static btv_status cpu_render(const void *t, const btv_camera *c, const btv_iso_level *l, size_t n,
                             const btv_render_options *o, uint8_t *rgba, size_t rl, float *d,
                             size_t dl) {
  return btv_render_cpu((const btv_bt *)t, c, l, n, o, rgba, rl, d, dl);
}

static btv_status gpu_render(const void *t, const btv_camera *c, const btv_iso_level *l, size_t n,
                             const btv_render_options *o, uint8_t *rgba, size_t rl, float *d,
                             size_t dl) {
  return btv_gpu_render((const btv_gpu_renderer *)t, c, l, n, o, rgba, rl, d, dl);
}

/* btv_render_cpu_colored with a good map and scalar: the render cases apply to it too. */
static const float g_map_rgb[6] = {0.1f, 0.2f, 0.9f, 0.9f, 0.2f, 0.1f};
static const btv_color_map g_map = {g_map_rgb, 2, {0.0, 10.0}, {0.5f, 0.5f, 0.5f}};
static int z_scalar(const double *p, size_t n, double *v, void *u) {
  size_t i;
  (void)u;
  for (i = 0; i < n; i++) v[i] = p[3 * i + 2];
  return 0;
}
static int stop_scalar(const double *p, size_t n, double *v, void *u) {
  (void)p;
  (void)n;
  (void)v;
  (void)u;
  return 1;
}
static btv_status colored_render(const void *t, const btv_camera *c, const btv_iso_level *l,
                                 size_t n, const btv_render_options *o, uint8_t *rgba, size_t rl,
                                 float *d, size_t dl) {
  return btv_render_cpu_colored((const btv_bt *)t, c, l, n, o, &g_map, z_scalar, NULL, rgba, rl,
                                d, dl);
}

#define R(fn, cam, lv, n, opt, rl, dl) \
  fn(target, cam, lv, n, opt, (uint8_t *)BUF, rl, (float *)BUF2, dl)

static void render_cases(const char *name, render_fn fn, const void *target) {
  const size_t px = (size_t)g_cam.width * g_cam.height;
  btv_camera c;
  btv_iso_level l, five[5];
  btv_render_options o = {{1, 1, 1, 1}, 1}, p;
  int i;
  for (i = 0; i < 5; i++) five[i] = g_level;
#define CAM(field, value) (c = g_cam, c.field = (value), &c)
#define LVL(field, value) (l = g_level, l.field = (value), &l)
#define OPTS(field, value) (p = o, p.field = (value), &p)
#define RCASE(want, call)                                                           \
  do {                                                                              \
    double t0_;                                                                     \
    btv_status s_;                                                                  \
    reset_outputs();                                                                \
    t0_ = now();                                                                    \
    s_ = (call);                                                                    \
    check_case(name, __LINE__, #call, s_, (want), now() - t0_);                     \
  } while (0)
  RCASE(OK, R(fn, &g_cam, &g_level, 1, NULL, 4 * px, px));
  RCASE(OK, fn(target, &g_cam, &g_level, 1, &o, (uint8_t *)BUF, 4 * px, NULL, 0));
  RCASE(NULLP, fn(NULL, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF, 4 * px, NULL, 0));
  RCASE(NULLP, R(fn, NULL, &g_level, 1, NULL, 4 * px, px));
  RCASE(NULLP, R(fn, &g_cam, NULL, 1, NULL, 4 * px, px));
  RCASE(NULLP, fn(target, &g_cam, &g_level, 1, NULL, NULL, 4 * px, NULL, 0));
  /* No levels: the background only. */
  RCASE(OK, R(fn, &g_cam, NULL, 0, NULL, 4 * px, px));
  /* Image size zero, beyond 32768, huge. */
  RCASE(INVAL, R(fn, CAM(width, 0), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(height, 0), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(width, 32769), &g_level, 1, NULL, SIZE_MAX / 2, SIZE_MAX / 8));
  RCASE(INVAL, R(fn, CAM(height, UINT32_MAX), &g_level, 1, NULL, SIZE_MAX / 2, SIZE_MAX / 8));
  /* The largest image with a small buffer: refused before any work. */
  c = g_cam;
  c.width = c.height = 32768;
  RCASE(SMALL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  RCASE(SMALL, R(fn, &c, &g_level, 1, NULL, (size_t)UINT32_MAX, 0)); /* one byte short */
  /* Short buffers. */
  RCASE(SMALL, R(fn, &g_cam, &g_level, 1, NULL, 4 * px - 1, px));
  RCASE(SMALL, R(fn, &g_cam, &g_level, 1, NULL, 0, px));
  RCASE(SMALL, R(fn, &g_cam, &g_level, 1, NULL, 4 * px, px - 1));
  RCASE(BIG, R(fn, &g_cam, &g_level, 1, NULL, 4 * px, SIZE_MAX));
  /* NaN / Inf camera, degenerate camera, bad projection and its parameters. */
  RCASE(INVAL, R(fn, CAM(eye[0], NAN), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(target[1], INFINITY), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(up[2], -INFINITY), &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  memcpy(c.target, c.eye, sizeof c.eye);
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  c.up[0] = c.target[0] - c.eye[0];
  c.up[1] = c.target[1] - c.eye[1];
  c.up[2] = c.target[2] - c.eye[2];
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  c.up[0] = c.up[1] = c.up[2] = 0.0;
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(projection, 2), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(projection, UINT32_MAX), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(ortho_height, 0.0), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(ortho_height, -1.0), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(ortho_height, NAN), &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(ortho_height, INFINITY), &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  c.projection = BTV_PROJECTION_PERSPECTIVE;
  c.fov_y_degrees = 0.0;
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c.fov_y_degrees = 180.0;
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c.fov_y_degrees = NAN;
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  /* A view direction whose length overflows; up of overflowing length. */
  c = g_cam;
  c.eye[0] = 1e300;
  c.eye[1] = -1e300;
  c.eye[2] = 1e300;
  RCASE(INVAL, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, CAM(up[0], 1e300), &g_level, 1, NULL, 4 * px, px));
  /* Extreme but finite cameras render (the surface or the background). */
  c = g_cam;
  c.eye[0] = 1e150;
  c.eye[1] = -1e150;
  c.eye[2] = 1e150;
  RCASE(OK, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  for (i = 0; i < 3; i++) c.up[i] *= 1e-150; /* a tiny up vector */
  RCASE(OK, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  RCASE(OK, R(fn, CAM(ortho_height, 1e300), &g_level, 1, NULL, 4 * px, px));
  RCASE(OK, R(fn, CAM(ortho_height, 1e-300), &g_level, 1, NULL, 4 * px, px));
  c = g_cam;
  c.projection = BTV_PROJECTION_PERSPECTIVE;
  c.fov_y_degrees = 179.999;
  RCASE(OK, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  c.fov_y_degrees = 1e-9;
  RCASE(OK, R(fn, &c, &g_level, 1, NULL, 4 * px, px));
  /* Levels: too many, NaN / Inf values, colour or opacity outside [0, 1] or NaN. */
  RCASE(INVAL, R(fn, &g_cam, five, 5, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, five, SIZE_MAX, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(value, NAN), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(value, INFINITY), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(color[0], -0.1f), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(color[2], 1.5f), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(color[1], NAN), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(opacity, NAN), 1, NULL, 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, LVL(opacity, 2.0f), 1, NULL, 4 * px, px));
  RCASE(OK, R(fn, &g_cam, LVL(value, 1e300), 1, NULL, 4 * px, px));
  RCASE(OK, R(fn, &g_cam, LVL(opacity, 0.0f), 1, NULL, 4 * px, px));
  /* Options: supersampling 0, 9, huge; background outside [0, 1] or NaN. */
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(supersample, 0), 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(supersample, 9), 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(supersample, UINT32_MAX), 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(background[3], NAN), 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(background[0], -1.0f), 4 * px, px));
  RCASE(INVAL, R(fn, &g_cam, &g_level, 1, OPTS(background[1], INFINITY), 4 * px, px));
#undef CAM
#undef LVL
#undef OPTS
#undef RCASE
}

static void rendering(void) {
  const double d[3] = {-1, -1, -1}, up[3] = {0, 0, 1}, zero[3] = {0, 0, 0},
               nan3[3] = {NAN, 0, 0}, inf3[3] = {0, INFINITY, 0}, par[3] = {2, 2, 2};
  btv_camera *cam = (btv_camera *)BUF;
  CASE(btv_camera_frame, NULLP, btv_camera_frame(NULL, d, up, 0, 16, 12, cam));
  CASE(btv_camera_frame, NULLP, btv_camera_frame(g_bt, NULL, up, 0, 16, 12, cam));
  CASE(btv_camera_frame, NULLP, btv_camera_frame(g_bt, d, NULL, 0, 16, 12, cam));
  CASE(btv_camera_frame, NULLP, btv_camera_frame(g_bt, d, up, 0, 16, 12, NULL));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, up, 0, 0, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, up, 1, 16, 0, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, up, 0, 32769, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, up, 0, 16, UINT32_MAX, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, zero, up, 0, 16, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, nan3, up, 0, 16, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, inf3, 1, 16, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, zero, 0, 16, 12, cam));
  CASE(btv_camera_frame, INVAL, btv_camera_frame(g_bt, d, par, 0, 16, 12, cam));
  CASE(btv_camera_frame, OK, btv_camera_frame(g_bt, d, up, -7, 32768, 1, cam));

  CASE(btv_render_cpu, OK, btv_render_cpu(g_bt, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF,
                                          4 * (size_t)g_cam.width * g_cam.height, NULL, 0));
  render_cases("btv_render_cpu", cpu_render, g_bt);
  render_cases("btv_render_cpu_colored", colored_render, g_bt);
  {
    const size_t px = (size_t)g_cam.width * g_cam.height;
    btv_color_map m;
    const float over[6] = {0.1f, 0.2f, 0.9f, 1.5f, 0.2f, 0.1f}, nan6[6] = {NAN, 0, 0, 0, 0, 0};
#define COLORED(map, fn) \
  btv_render_cpu_colored(g_bt, &g_cam, &g_level, 1, NULL, map, fn, NULL, (uint8_t *)BUF, 4 * px, \
                         (float *)BUF2, px)
#define MAP(field, value) (m = g_map, m.field = (value), &m)
    CASE(btv_render_cpu_colored, OK, COLORED(&g_map, z_scalar));
    CASE(btv_render_cpu_colored, NULLP, COLORED(NULL, z_scalar));
    CASE(btv_render_cpu_colored, NULLP, COLORED(&g_map, NULL));
    CASE(btv_render_cpu_colored, NULLP, COLORED(MAP(colors, NULL), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(n_colors, 0), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(n_colors, 65537), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(n_colors, SIZE_MAX / 2), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(colors, over), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(colors, nan6), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(range[0], 10.0), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(range[1], NAN), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(range[0], -INFINITY), z_scalar));
    CASE(btv_render_cpu_colored, INVAL, COLORED(MAP(nan_color[1], -1.0f), z_scalar));
    CASE(btv_render_cpu_colored, BTV_STATUS_CANCELLED, COLORED(&g_map, stop_scalar));
#undef MAP
#undef COLORED
  }
  /* The CPU renderer writes straight into the caller's buffers: no limit applies. */
  btv_set_memory_limit(1024);
  CASE(btv_render_cpu, OK, btv_render_cpu(g_bt, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF,
                                          4 * (size_t)g_cam.width * g_cam.height, NULL, 0));
  btv_set_memory_limit(0);
}

static void meshes(void) {
  const size_t nv = 3 * g_mesh_vertices, nt = 3 * g_mesh_triangles;
  uint32_t *tri = (uint32_t *)BUF2;
  CASE(btv_mesh_extract, NULLP, btv_mesh_extract(NULL, ISO, 0, &o_mesh));
  CASE(btv_mesh_extract, NULLP, btv_mesh_extract(g_bt, ISO, 0, NULL));
  CASE(btv_mesh_extract, INVAL, btv_mesh_extract(g_bt, NAN, 0, &o_mesh));
  CASE(btv_mesh_extract, INVAL, btv_mesh_extract(g_bt, -INFINITY, 0, &o_mesh));
  CASE(btv_mesh_extract, INVAL, btv_mesh_extract(g_bt, ISO, 9, &o_mesh));
  CASE(btv_mesh_extract, INVAL, btv_mesh_extract(g_bt, ISO, UINT32_MAX, &o_mesh));
  CASE(btv_mesh_extract, OK, btv_mesh_extract(g_bt, 1e300, 8, &o_mesh)); /* empty */
  CASE(btv_mesh_extract, OK, btv_mesh_extract(g_bt, ISO, 8, &o_mesh));
  /* More triangles than the (lowered) memory limit allows: stopped early. */
  btv_set_memory_limit(16 << 10);
  CASE(btv_mesh_extract, BIG, btv_mesh_extract(g_bt, ISO, 8, &o_mesh));
  btv_set_memory_limit(0);

  {
    btv_bt_info info;
    must(btv_bt_get_info(g_bt, &info), "info");
    const size_t *all = info.cubes, zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
    const size_t past_x[3] = {info.cubes[0] + 1, info.cubes[1], info.cubes[2]};
    const size_t past_y[3] = {info.cubes[0], info.cubes[1] + 1, info.cubes[2]};
    const size_t past_z[3] = {info.cubes[0], info.cubes[1], info.cubes[2] + 1};
    const size_t huge[3] = {SIZE_MAX, SIZE_MAX, SIZE_MAX};
    CASE(btv_mesh_extract_box, NULLP, btv_mesh_extract_box(NULL, ISO, 0, zero, all, &o_mesh));
    CASE(btv_mesh_extract_box, NULLP, btv_mesh_extract_box(g_bt, ISO, 0, NULL, all, &o_mesh));
    CASE(btv_mesh_extract_box, NULLP, btv_mesh_extract_box(g_bt, ISO, 0, zero, NULL, &o_mesh));
    CASE(btv_mesh_extract_box, NULLP, btv_mesh_extract_box(g_bt, ISO, 0, zero, all, NULL));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, NAN, 0, zero, all, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, INFINITY, 0, zero, all, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 9, zero, all, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, one, zero, &o_mesh)); /* min > max */
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, zero, past_x, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, zero, past_y, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, zero, past_z, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, zero, huge, &o_mesh));
    CASE(btv_mesh_extract_box, INVAL, btv_mesh_extract_box(g_bt, ISO, 0, huge, huge, &o_mesh));
    CASE(btv_mesh_extract_box, OK, btv_mesh_extract_box(g_bt, ISO, 0, one, one, &o_mesh)); /* empty box */
    CASE(btv_mesh_extract_box, OK, btv_mesh_extract_box(g_bt, ISO, 0, all, all, &o_mesh)); /* empty, far corner */
    CASE(btv_mesh_extract_box, OK, btv_mesh_extract_box(g_bt, ISO, 8, zero, all, &o_mesh));
    btv_set_memory_limit(16 << 10);
    CASE(btv_mesh_extract_box, BIG, btv_mesh_extract_box(g_bt, ISO, 8, zero, all, &o_mesh));
    btv_set_memory_limit(0);
    CASE(btv_mesh_extract_tolerance, NULLP, btv_mesh_extract_tolerance(NULL, ISO, 0.1, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, NULLP, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, NULL, NULL, NULL));
    CASE(btv_mesh_extract_tolerance, NULLP, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, zero, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, NULLP, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, NULL, all, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, 0.0, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, -0.1, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, NAN, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, INFINITY, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, NAN, 0.1, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, zero, past_x, &o_mesh));
    CASE(btv_mesh_extract_tolerance, INVAL, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, huge, huge, &o_mesh));
    CASE(btv_mesh_extract_tolerance, OK, btv_mesh_extract_tolerance(g_bt, ISO, 1e-6, NULL, NULL, &o_mesh));
    CASE(btv_mesh_extract_tolerance, OK, btv_mesh_extract_tolerance(g_bt, ISO, 1e300, zero, all, &o_mesh));
    btv_set_memory_limit(4 << 10);
    CASE(btv_mesh_extract_tolerance, BIG, btv_mesh_extract_tolerance(g_bt, ISO, 0.1, NULL, NULL, &o_mesh));
    btv_set_memory_limit(0);
  }

  CASE(btv_mesh_counts, NULLP, btv_mesh_counts(NULL, (size_t *)BUF, (size_t *)BUF2));
  CASE(btv_mesh_counts, OK, btv_mesh_counts(g_mesh, NULL, NULL));
  CASE(btv_mesh_counts, INVAL, btv_mesh_counts(g_mesh, (size_t *)BUF, (size_t *)((char *)BUF2 + 1)));

  CASE(btv_mesh_copy, NULLP, btv_mesh_copy(NULL, g_buf, nv, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, NULLP, btv_mesh_copy(g_mesh, NULL, nv, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, SMALL, btv_mesh_copy(g_mesh, g_buf, nv - 1, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, SMALL, btv_mesh_copy(g_mesh, g_buf, 0, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, SMALL, btv_mesh_copy(g_mesh, g_buf, nv, g_buf2, nv - 1, NULL, 0));
  CASE(btv_mesh_copy, SMALL, btv_mesh_copy(g_mesh, g_buf, nv, NULL, 0, tri, nt - 1));
  CASE(btv_mesh_copy, BIG, btv_mesh_copy(g_mesh, g_buf, SIZE_MAX, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, BIG, btv_mesh_copy(g_mesh, g_buf, nv, NULL, 0, tri, SIZE_MAX));
  CASE(btv_mesh_copy, INVAL, btv_mesh_copy(g_mesh, (double *)((char *)BUF + 1), nv, NULL, 0, NULL, 0));
  CASE(btv_mesh_copy, OK, btv_mesh_copy(g_mesh, g_buf, nv, NULL, 0, tri, nt));

  CASE(btv_mesh_sample, NULLP, btv_mesh_sample(NULL, g_mesh, ISO, 10, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, NULLP, btv_mesh_sample(g_bt, NULL, ISO, 10, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, NULLP, btv_mesh_sample(g_bt, g_mesh, ISO, 10, 1, NULL, 30, NULL, 0));
  CASE(btv_mesh_sample, INVAL, btv_mesh_sample(g_bt, g_mesh, ISO, 0, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, INVAL, btv_mesh_sample(g_bt, g_mesh, NAN, 10, 1, g_buf, 30, NULL, 0));
  /* The mesh is of ISO: another level would give points off any surface. */
  CASE(btv_mesh_sample, INVAL, btv_mesh_sample(g_bt, g_mesh, ISO + 1.0, 10, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, INVAL, btv_mesh_sample(g_bt, g_mesh, INFINITY, 10, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, INVAL, btv_mesh_sample(g_bt, g_empty_mesh, ISO, 10, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, SMALL, btv_mesh_sample(g_bt, g_mesh, ISO, 10, 1, g_buf, 29, NULL, 0));
  CASE(btv_mesh_sample, SMALL, btv_mesh_sample(g_bt, g_mesh, ISO, 10, 1, g_buf, 30, g_buf2, 29));
  CASE(btv_mesh_sample, BIG, btv_mesh_sample(g_bt, g_mesh, ISO, SIZE_MAX / 2, 1, g_buf, 30, NULL, 0));
  CASE(btv_mesh_sample, BIG, btv_mesh_sample(g_bt, g_mesh, ISO, 10, 1, g_buf, SIZE_MAX, NULL, 0));
  btv_set_memory_limit(1000);
  CASE(btv_mesh_sample, BIG, btv_mesh_sample(g_bt, g_mesh, ISO, 1000, 1, g_buf, 3000, NULL, 0));
  btv_set_memory_limit(0);
  CASE(btv_mesh_sample, OK, btv_mesh_sample(g_bt, g_mesh, ISO, 10, UINT64_MAX, g_buf, 30, g_buf2, 30));

  /* The exact reconstruction and samples of its surface. */
  CASE(btv_reconstruction_new, NULLP, btv_reconstruction_new(NULL, g_tent, BTV_BOUNDARY_CLAMP, &o_rec));
  CASE(btv_reconstruction_new, NULLP, btv_reconstruction_new(g_vol, NULL, BTV_BOUNDARY_CLAMP, &o_rec));
  CASE(btv_reconstruction_new, NULLP, btv_reconstruction_new(g_vol, g_tent, BTV_BOUNDARY_CLAMP, NULL));
  CASE(btv_reconstruction_new, INVAL, btv_reconstruction_new(g_vol, g_tent, 7, &o_rec));
  CASE(btv_reconstruction_new, INVAL, btv_reconstruction_new(g_vol, g_custom, BTV_BOUNDARY_CLAMP, &o_rec));
  {
    /* The tent's reconstruction reads the volume's samples in place (nothing to
       allocate); the prefiltered B-spline's needs its coefficients first. */
    btv_kernel_desc bspline = {BTV_KERNEL_TYPE_PREFILTERED_BSPLINE, 0, 0, 1.0, 2,
                               BTV_FIT_MODE_INTERPOLATE, 1};
    btv_filter *prefiltered = NULL;
    must(btv_filter_new(&bspline, &prefiltered), "prefiltered B-spline filter");
    btv_set_memory_limit(1000);
    CASE(btv_reconstruction_new, BIG,
         btv_reconstruction_new(g_vol, prefiltered, BTV_BOUNDARY_CLAMP, &o_rec));
    CASE(btv_reconstruction_new, OK, btv_reconstruction_new(g_vol, g_tent, BTV_BOUNDARY_CLAMP, &o_rec));
    btv_set_memory_limit(0);
    btv_filter_free(prefiltered);
  }
  {
    btv_reconstruction *rec = NULL, *flat = NULL;
    const double p[3] = {3.5, 3.0, 2.5}, bad[3] = {NAN, 0, 0};
    must(btv_reconstruction_new(g_vol, g_tent, BTV_BOUNDARY_CLAMP, &rec), "reconstruction");
    must(btv_reconstruction_new(g_flat_vol, g_tent, BTV_BOUNDARY_CLAMP, &flat), "flat reconstruction");
    CASE(btv_reconstruction_value_gradient, NULLP, btv_reconstruction_value_gradient(NULL, p, g_buf, g_buf2));
    CASE(btv_reconstruction_value_gradient, NULLP, btv_reconstruction_value_gradient(rec, NULL, g_buf, g_buf2));
    CASE(btv_reconstruction_value_gradient, NULLP, btv_reconstruction_value_gradient(rec, p, NULL, g_buf2));
    CASE(btv_reconstruction_value_gradient, INVAL, btv_reconstruction_value_gradient(rec, bad, g_buf, g_buf2));
    CASE(btv_reconstruction_value_gradient, INVAL,
         btv_reconstruction_value_gradient(rec, p, (double *)((char *)BUF + 1), NULL));
    CASE(btv_reconstruction_value_gradient, OK, btv_reconstruction_value_gradient(rec, p, g_buf, NULL));
    CASE(btv_reconstruction_value_gradient, OK, btv_reconstruction_value_gradient(rec, p, g_buf, g_buf2));
    CASE(btv_mesh_sample_surface, NULLP,
         btv_mesh_sample_surface(NULL, g_mesh, ISO, rec, 10, 1, g_buf, 30, NULL, 0));
    CASE(btv_mesh_sample_surface, NULLP,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, rec, 10, 1, NULL, 30, NULL, 0));
    CASE(btv_mesh_sample_surface, INVAL,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, rec, 0, 1, g_buf, 30, NULL, 0));
    /* A reconstruction of another volume than the BT Volume's. */
    CASE(btv_mesh_sample_surface, INVAL,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, flat, 10, 1, g_buf, 30, NULL, 0));
    CASE(btv_mesh_sample_surface, SMALL,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, rec, 10, 1, g_buf, 29, NULL, 0));
    CASE(btv_mesh_sample_surface, OK,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, rec, 10, 1, g_buf, 30, g_buf2, 30));
    CASE(btv_mesh_sample_surface, OK,
         btv_mesh_sample_surface(g_bt, g_mesh, ISO, NULL, 10, 1, g_buf, 30, NULL, 0));
    btv_reconstruction_free(flat);
    btv_reconstruction_free(rec);
  }
  btv_reconstruction_free(NULL);
  CASE_TRUE(btv_reconstruction_free, 1);

  /* The synthetic volumes' continuous fields. */
  {
    btv_synthetic_field *sf = NULL;
    const double p[3] = {10.0, 11.0, 12.5}, bad[3] = {0, INFINITY, 0};
    CASE(btv_synthetic_field_new, NULLP, btv_synthetic_field_new(BTV_SYNTHETIC_BUCKY, 16, NULL));
    CASE(btv_synthetic_field_new, INVAL, btv_synthetic_field_new(BTV_SYNTHETIC_BUCKY, 1, (btv_synthetic_field **)BUF));
    CASE(btv_synthetic_field_new, INVAL, btv_synthetic_field_new(BTV_SYNTHETIC_BUCKY, 513, (btv_synthetic_field **)BUF));
    CASE(btv_synthetic_field_new, INVAL, btv_synthetic_field_new(9, 16, (btv_synthetic_field **)BUF));
    must(btv_synthetic_field_new(BTV_SYNTHETIC_BUCKY, 16, &sf), "synthetic field");
    CASE(btv_synthetic_field_value_gradient, NULLP, btv_synthetic_field_value_gradient(NULL, p, g_buf, g_buf2));
    CASE(btv_synthetic_field_value_gradient, NULLP, btv_synthetic_field_value_gradient(sf, NULL, g_buf, g_buf2));
    CASE(btv_synthetic_field_value_gradient, NULLP, btv_synthetic_field_value_gradient(sf, p, NULL, g_buf2));
    CASE(btv_synthetic_field_value_gradient, INVAL, btv_synthetic_field_value_gradient(sf, bad, g_buf, g_buf2));
    CASE(btv_synthetic_field_value_gradient, OK, btv_synthetic_field_value_gradient(sf, p, g_buf, NULL));
    CASE(btv_synthetic_field_value_gradient, OK, btv_synthetic_field_value_gradient(sf, p, g_buf, g_buf2));
    btv_synthetic_field_free(sf);
  }
  btv_synthetic_field_free(NULL);
  CASE_TRUE(btv_synthetic_field_free, 1);

  btv_mesh_free(NULL);
  CASE_TRUE(btv_mesh_free, 1);
}

static int file_equals(const char *path, const unsigned char *bytes, size_t n) {
  FILE *f = fopen(path, "rb");
  unsigned char *buf;
  size_t got;
  int same;
  if (!f) return 0;
  buf = malloc(n + 1);
  got = buf ? fread(buf, 1, n + 1, f) : 0;
  fclose(f);
  same = buf && got == n && memcmp(buf, bytes, n) == 0;
  free(buf);
  return same;
}

static void write_file(const char *path, const void *bytes, size_t n) {
  FILE *f = fopen(path, "wb");
  if (f) {
    if (n) fwrite(bytes, 1, n, f);
    fclose(f);
  }
}

/* btv_volume_read on hostile files and paths in the folder `dir` (removed after). */
static void volume_files(const char *dir) {
  char nrrd[160], nhdr[160], raw[160], unknown[160], fifo[160], trunc[160], folder[160];
  const char not_utf8[] = {'/', 't', 'm', 'p', '/', (char)0xff, (char)0xfe, 0};
  const char *head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n";
  const char *outside = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                        "data file: /etc/passwd\n\n";
  char bytes[128];
  size_t n = strlen(head);
  btv_read_options ro = {0, NULL}, allow = {1, NULL}, npz_bad = {0, NULL};
  const char bad_name[] = {(char)0xff, 0};
  snprintf(nrrd, sizeof nrrd, "%s/v.nrrd", dir);
  snprintf(nhdr, sizeof nhdr, "%s/v.nhdr", dir);
  snprintf(raw, sizeof raw, "%s/v.raw", dir);
  snprintf(unknown, sizeof unknown, "%s/v.xyz", dir);
  snprintf(fifo, sizeof fifo, "%s/f.nrrd", dir);
  snprintf(trunc, sizeof trunc, "%s/t.nrrd", dir);
  snprintf(folder, sizeof folder, "%s/d.nrrd", dir);
  memcpy(bytes, head, n);
  memset(bytes + n, 7, 8);
  write_file(nrrd, bytes, n + 8);
  write_file(trunc, bytes, n + 5);
  write_file(nhdr, outside, strlen(outside));
  write_file(raw, bytes, 8);
  write_file(unknown, bytes, n + 8);
  CASE(btv_volume_read, NULLP, btv_volume_read(NULL, NULL, &o_vol));
  CASE(btv_volume_read, NULLP, btv_volume_read(nrrd, NULL, NULL));
  CASE(btv_volume_read, OK, btv_volume_read(nrrd, NULL, &o_vol));
  CASE(btv_volume_read, OK, btv_volume_read(nrrd, &ro, &o_vol));
  {
    btv_volume *v = NULL;
    double sp[3] = {0, 0, 0}, org[3] = {9, 9, 9};
    if (btv_volume_read(nrrd, NULL, &v) == OK) {
      CASE(btv_volume_get_transform, NULLP, btv_volume_get_transform(NULL, sp, org));
      CASE(btv_volume_get_transform, OK, btv_volume_get_transform(v, NULL, NULL));
      CASE(btv_volume_get_transform, OK, btv_volume_get_transform(v, sp, org));
      CASE_TRUE(btv_volume_get_transform, sp[0] == 1.0 && sp[2] == 1.0 && org[1] == 0.0);
      CASE(btv_volume_get_transform, INVAL,
           btv_volume_get_transform(v, (double *)((char *)g_buf + 1), NULL));
      {
        /* A rotation about z by 90 degrees with y flipped: a reflection. */
        const double mirror[9] = {0, 1, 0, 1, 0, 0, 0, 0, 1};
        const double shear[9] = {1, 0.5, 0, 0, 1, 0, 0, 0, 1};
        const double nan9[9] = {NAN, 0, 0, 0, 1, 0, 0, 0, 1};
        const double zero9[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
        double d[9];
        btv_volume *tv = NULL;
        btv_bt *tb = NULL;
        CASE(btv_volume_get_direction, NULLP, btv_volume_get_direction(NULL, d));
        CASE(btv_volume_get_direction, NULLP, btv_volume_get_direction(v, NULL));
        CASE(btv_volume_get_direction, INVAL,
             btv_volume_get_direction(v, (double *)((char *)g_buf + 1)));
        CASE(btv_volume_get_direction, OK, btv_volume_get_direction(v, d));
        CASE_TRUE(btv_volume_get_direction, d[0] == 1 && d[1] == 0 && d[4] == 1 && d[8] == 1);
        CASE(btv_volume_set_direction, NULLP, btv_volume_set_direction(NULL, mirror));
        CASE(btv_volume_set_direction, NULLP, btv_volume_set_direction(v, NULL));
        CASE(btv_volume_set_direction, INVAL, btv_volume_set_direction(v, shear));
        CASE(btv_volume_set_direction, INVAL, btv_volume_set_direction(v, nan9));
        CASE(btv_volume_set_direction, INVAL, btv_volume_set_direction(v, zero9));
        /* Refused matrices leave the volume as it was. */
        CASE(btv_volume_get_direction, OK, btv_volume_get_direction(v, d));
        CASE_TRUE(btv_volume_set_direction, d[0] == 1 && d[1] == 0 && d[4] == 1);
        if (btv_volume_new(BTV_DTYPE_F32, g_samples, NV, NX, NY, NZ, NULL, NULL, &tv) == OK) {
          CASE(btv_volume_set_direction, OK, btv_volume_set_direction(tv, mirror));
          if (btv_convolve(tv, g_tent, NULL, &tb) == OK) {
            CASE(btv_bt_get_direction, NULLP, btv_bt_get_direction(NULL, d));
            CASE(btv_bt_get_direction, NULLP, btv_bt_get_direction(tb, NULL));
            CASE(btv_bt_get_direction, OK, btv_bt_get_direction(tb, d));
            CASE_TRUE(btv_bt_get_direction, d[1] == 1 && d[3] == 1 && d[0] == 0 && d[8] == 1);
          } else {
            g_skipped++;
          }
        } else {
          g_skipped++;
        }
        btv_bt_free(tb);
        btv_volume_free(tv);
      }
    } else {
      g_skipped++;
    }
    btv_volume_free(v);
  }
  CASE(btv_volume_read, INVAL, btv_volume_read(not_utf8, NULL, &o_vol));
  npz_bad.npz_array = bad_name;
  CASE(btv_volume_read, INVAL, btv_volume_read(nrrd, &npz_bad, &o_vol));
  CASE(btv_volume_read, INVAL, btv_volume_read(raw, NULL, &o_vol));
  CASE(btv_volume_read, UNSUP, btv_volume_read(unknown, NULL, &o_vol));
  CASE(btv_volume_read, FORMAT, btv_volume_read(trunc, NULL, &o_vol));
  if (mkdir(folder, 0700) == 0) {
    CASE(btv_volume_read, IOERR, btv_volume_read(folder, NULL, &o_vol));
    rmdir(folder);
  } else {
    g_skipped++;
  }
  CASE(btv_volume_read, IOERR, btv_volume_read("/nonexistent/v.nrrd", NULL, &o_vol));
  /* A detached header naming a file outside its folder: refused by default; with the
   * option, /etc/passwd is read as the header asks (8 bytes) or is an IO error. */
  CASE(btv_volume_read, UNSUP, btv_volume_read(nhdr, NULL, &o_vol));
  {
    btv_status s;
    reset_outputs();
    s = btv_volume_read(nhdr, &allow, &o_vol);
    CASE_TRUE(btv_volume_read, s == OK || s == IOERR);
    free_outputs();
  }
  /* A FIFO with no writer: an error at once, not a hang. */
  if (mkfifo(fifo, 0600) == 0) {
    CASE(btv_volume_read, IOERR, btv_volume_read(fifo, NULL, &o_vol));
    remove(fifo);
  } else {
    g_skipped++;
  }
  remove(nrrd);
  remove(nhdr);
  remove(raw);
  remove(unknown);
  remove(trunc);
}

static void files(void) {
  char dir[] = "/tmp/btvol-hostile-XXXXXX";
  char good[128], bad[128], missing[160], trunc[128], empty[128];
  const char not_utf8[] = {'/', 't', 'm', 'p', '/', (char)0xff, (char)0xfe, 0};
  btv_save_options so = {0, 0, 0, 0.0, 0.0, 0.0f}, s;
  unsigned char *saved = NULL;
  size_t saved_len = 0;
  FILE *f;
  static float huge[NV];
  btv_volume *hv = NULL;
  btv_bt *hbt = NULL;
  size_t i;
#define SO(field, value) (s = so, s.field = (value), &s)
  if (mkdtemp(dir) == NULL) {
    fprintf(stderr, "mkdtemp failed\n");
    g_failures++;
    return;
  }
  snprintf(good, sizeof good, "%s/good.btv", dir);
  snprintf(bad, sizeof bad, "%s/garbage.btv", dir);
  snprintf(missing, sizeof missing, "%s/no/such/dir/x.btv", dir);
  snprintf(trunc, sizeof trunc, "%s/trunc.btv", dir);
  snprintf(empty, sizeof empty, "%s/empty.btv", dir);

  CASE(btv_bt_save, NULLP, btv_bt_save(NULL, good, NULL));
  CASE(btv_bt_save, NULLP, btv_bt_save(g_bt, NULL, NULL));
  CASE(btv_bt_save, OK, btv_bt_save(g_bt, good, NULL));
  /* Keep the saved bytes: every failed save below must leave them intact. */
  f = fopen(good, "rb");
  if (f) {
    fseek(f, 0, SEEK_END);
    saved_len = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    saved = malloc(saved_len);
    if (saved && fread(saved, 1, saved_len, f) != saved_len) saved_len = 0;
    fclose(f);
  }
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, not_utf8, NULL));
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, (so.set_precision = 1, SO(precision, 2))));
  so.set_precision = 0;
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, (so.cull = 1, SO(cull_lo, NAN))));
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, (so.cull = 1, so.cull_lo = 2, SO(cull_hi, 1))));
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, (so.cull = 1, so.cull_lo = 0, SO(cull_hi, INFINITY))));
  so.cull = 0;
  so.cull_lo = so.cull_hi = 0;
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, SO(flat_threshold, -1.0f)));
  CASE(btv_bt_save, INVAL, btv_bt_save(g_bt, good, SO(flat_threshold, NAN)));
  CASE(btv_bt_save, IOERR, btv_bt_save(g_bt, missing, NULL));
  CASE(btv_bt_save, IOERR, btv_bt_save(g_bt, dir, NULL));
  CASE(btv_bt_save, IOERR, btv_bt_save(g_bt, "", NULL));
  /* Ordinates beyond f16, written as f16. */
  for (i = 0; i < NV; i++) huge[i] = 1e6f * g_samples[i];
  if (btv_volume_new(BTV_DTYPE_F32, huge, NV, NX, NY, NZ, NULL, NULL, &hv) == OK &&
      btv_convolve(hv, g_tent, NULL, &hbt) == OK) {
    CASE(btv_bt_save, UNSUP, btv_bt_save(hbt, good, (so.set_precision = 1, SO(precision, BTV_PRECISION_F16))));
    so.set_precision = 0;
  } else {
    g_skipped++;
  }
  btv_bt_free(hbt);
  btv_volume_free(hv);
  CASE_TRUE(btv_bt_save, saved != NULL && saved_len > 0 && file_equals(good, saved, saved_len));

  /* Samples files: the samples and the recipe; they load on demand with the ordinates
   * btv_convolve gives. */
  {
    char sfile[160];
    btv_convolve_options sbad = {99, BTV_METHOD_LATTICE, BTV_PRECISION_F32};
    btv_bt *sbt = NULL;
    double p[3] = {1.3, 2.2, 1.7}, a = 0, b = 1;
    snprintf(sfile, sizeof sfile, "%s/samples.btv", dir);
    CASE(btv_save_samples, NULLP, btv_save_samples(NULL, g_tent, NULL, sfile));
    CASE(btv_save_samples, NULLP, btv_save_samples(g_vol, NULL, NULL, sfile));
    CASE(btv_save_samples, NULLP, btv_save_samples(g_vol, g_tent, NULL, NULL));
    CASE(btv_save_samples, INVAL, btv_save_samples(g_vol, g_tent, &sbad, sfile));
    CASE(btv_save_samples, INVAL, btv_save_samples(g_vol, g_custom, NULL, sfile));
    CASE(btv_save_samples, INVAL, btv_save_samples(g_vol, g_tent, NULL, not_utf8));
    CASE(btv_save_samples, IOERR, btv_save_samples(g_vol, g_tent, NULL, missing));
    CASE(btv_save_samples, OK, btv_save_samples(g_vol, g_tent, NULL, sfile));
    if (btv_bt_load(sfile, &sbt) == OK) {
      CASE(btv_bt_value, OK, btv_bt_value(sbt, p, &a));
      CASE(btv_bt_value, OK, btv_bt_value(g_bt, p, &b));
      CASE_TRUE(btv_save_samples, a == b);
    } else {
      g_failures++;
      fprintf(stderr, "btv_bt_load of a samples file failed: %s\n", btv_last_error_message());
    }
    btv_bt_free(sbt);
  }

  CASE(btv_bt_load, NULLP, btv_bt_load(NULL, &o_bt));
  CASE(btv_bt_load, NULLP, btv_bt_load(good, NULL));
  CASE(btv_bt_load, OK, btv_bt_load(good, &o_bt));
  CASE(btv_bt_load, INVAL, btv_bt_load(not_utf8, &o_bt));
  CASE(btv_bt_load, IOERR, btv_bt_load(missing, &o_bt));
  CASE(btv_bt_load, IOERR, btv_bt_load(dir, &o_bt));
  write_file(bad, "BTVOL but not really a BT Volume file at all", 44);
  CASE(btv_bt_load, FORMAT, btv_bt_load(bad, &o_bt));
  write_file(empty, "", 0);
  CASE(btv_bt_load, FORMAT, btv_bt_load(empty, &o_bt));
  if (saved && saved_len > 10) {
    write_file(trunc, saved, saved_len - 1);
    CASE(btv_bt_load, FORMAT, btv_bt_load(trunc, &o_bt));
    write_file(trunc, saved, saved_len / 2);
    CASE(btv_bt_load, FORMAT, btv_bt_load(trunc, &o_bt));
    saved[saved_len / 2] ^= 0x10; /* a flipped bit: the checksum catches it */
    write_file(trunc, saved, saved_len);
    CASE(btv_bt_load, FORMAT, btv_bt_load(trunc, &o_bt));
    saved[saved_len / 2] ^= 0x10;
    saved[8] = 0x7f; /* a future format version */
    write_file(trunc, saved, saved_len);
    CASE(btv_bt_load, FORMAT, btv_bt_load(trunc, &o_bt));
  }
  free(saved);
  remove(good);
  remove(bad);
  remove(trunc);
  remove(empty);
  volume_files(dir);
  rmdir(dir);
#undef SO
}

static void gpu(void) {
  btv_gpu_context *ctx = NULL;
  btv_gpu_renderer *r = NULL;
  btv_status s;
  char name[8] = "xxxxxxx";
  CASE(btv_gpu_context_new, NULLP, btv_gpu_context_new(NULL));
  CASE(btv_gpu_context_adapter_name, NULLP, btv_gpu_context_adapter_name(NULL, (char *)BUF, 64));
  CASE(btv_gpu_renderer_new, NULLP, btv_gpu_renderer_new(NULL, g_bt, &o_renderer));
  CASE(btv_gpu_render, NULLP, btv_gpu_render(NULL, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF, 4 * 16 * 12, NULL, 0));
  CASE(btv_gpu_renderer_drawn_tets, NULLP, btv_gpu_renderer_drawn_tets(NULL, (uint32_t *)BUF));
  btv_gpu_context_free(NULL);
  CASE_TRUE(btv_gpu_context_free, 1);
  btv_gpu_renderer_free(NULL);
  CASE_TRUE(btv_gpu_renderer_free, 1);
  s = getenv("BTVOL_TEST_NO_GPU") ? BTV_STATUS_NO_ADAPTER : btv_gpu_context_new(&ctx);
  if (s != OK) {
    printf("hostile: no GPU context (%s): GPU cases that need one skipped\n",
           getenv("BTVOL_TEST_NO_GPU") ? "BTVOL_TEST_NO_GPU is set" : btv_last_error_message());
    CASE_TRUE(btv_gpu_context_new, s == BTV_STATUS_NO_ADAPTER || s == UNSUP);
    g_skipped++;
    return;
  }
  CASE(btv_gpu_context_adapter_name, NULLP, btv_gpu_context_adapter_name(ctx, NULL, 64));
  CASE(btv_gpu_context_adapter_name, SMALL, btv_gpu_context_adapter_name(ctx, (char *)BUF, 0));
  CASE(btv_gpu_context_adapter_name, OK, btv_gpu_context_adapter_name(ctx, name, 1));
  CASE_TRUE(btv_gpu_context_adapter_name, name[0] == '\0');
  CASE(btv_gpu_context_adapter_name, OK, btv_gpu_context_adapter_name(ctx, name, sizeof name));
  CASE_TRUE(btv_gpu_context_adapter_name, strlen(name) < sizeof name && name[0] != '\0');
  CASE(btv_gpu_renderer_new, NULLP, btv_gpu_renderer_new(ctx, NULL, &o_renderer));
  CASE(btv_gpu_renderer_new, NULLP, btv_gpu_renderer_new(ctx, g_bt, NULL));
  if (btv_gpu_renderer_new(ctx, g_bt, &r) == OK) {
    CASE(btv_gpu_renderer_drawn_tets, NULLP, btv_gpu_renderer_drawn_tets(r, NULL));
    CASE(btv_gpu_renderer_drawn_tets, OK, btv_gpu_renderer_drawn_tets(r, (uint32_t *)BUF));
    render_cases("btv_gpu_render", gpu_render, r);
    /* The GPU frame's buffers are allocated per call: a lowered limit refuses them. */
    btv_set_memory_limit(1024);
    CASE(btv_gpu_render, BIG, btv_gpu_render(r, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF, 4 * 16 * 12, NULL, 0));
    btv_set_memory_limit(0);
    btv_gpu_renderer_free(r);
  } else {
    g_skipped++;
  }
  btv_gpu_context_free(ctx);
}

/* ---- every header function has a case -------------------------------------------- */

static int covered(const char *fn) {
  int i;
  for (i = 0; i < g_nfns; i++)
    if (strcmp(g_fns[i].name, fn) == 0) return g_fns[i].cases;
  return 0;
}

static int check_header(const char *path) {
  static const char *prefixes[] = {"enum btv_status btv_", "void btv_", "const char *btv_"};
  char line[1024];
  int functions = 0;
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "cannot open %s\n", path);
    g_failures++;
    return 0;
  }
  while (fgets(line, sizeof line, f)) {
    size_t k;
    for (k = 0; k < sizeof prefixes / sizeof prefixes[0]; k++) {
      const char *p = strstr(line, prefixes[k]);
      if (p == line) {
        char name[64];
        size_t n = 0;
        p = strstr(line, "btv_");
        if (k == 0) p = strstr(p + 4, "btv_");
        while (p[n] && p[n] != '(' && n < sizeof name - 1) {
          name[n] = p[n];
          n++;
        }
        name[n] = '\0';
        functions++;
        if (!covered(name)) {
          fprintf(stderr, "hostile_test.c: %s (in %s) has no hostile case\n", name, path);
          g_failures++;
        }
      }
    }
  }
  fclose(f);
  return functions;
}

/* Every long call under a cancelling callback: CANCELLED, outputs untouched; bad
 * arguments are still reported as such; a callback that goes on changes nothing. */
static void progress_calls(void) {
  const double sp[3] = {1, 1, 1};
  const size_t zero[3] = {0, 0, 0}, all[3] = {NX - 1, NY - 1, NZ - 1};
  btv_kernel_desc tent = {BTV_KERNEL_TYPE_TENT, 0, 0, 1.0, 1, BTV_FIT_MODE_INTERPOLATE, 1};
  const size_t px = (size_t)g_cam.width * g_cam.height;
  int u = 0;
  CASE(btv_set_progress_callback, OK, btv_set_progress_callback(NULL, NULL));
  CASE(btv_set_progress_callback, OK, btv_set_progress_callback(NULL, &u));
  CASE(btv_set_progress_callback, OK, btv_set_progress_callback(cancel_cb, NULL));
  CASE(btv_convolve, BTV_STATUS_CANCELLED, btv_convolve(g_vol, g_tent, NULL, &o_bt));
  CASE(btv_filter_new, BTV_STATUS_CANCELLED, btv_filter_new(&tent, &o_filter));
  CASE(btv_filter_new_custom, BTV_STATUS_CANCELLED,
       btv_filter_new_custom(tent_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &o_filter));
  CASE(btv_fit_function, BTV_STATUS_CANCELLED,
       btv_fit_function(linear_fn, NULL, 4, 4, 4, sp, NULL, 0, 1, &o_bt));
  CASE(btv_mesh_extract, BTV_STATUS_CANCELLED, btv_mesh_extract(g_bt, ISO, 0, &o_mesh));
  CASE(btv_mesh_extract_box, BTV_STATUS_CANCELLED,
       btv_mesh_extract_box(g_bt, ISO, 0, zero, all, &o_mesh));
  CASE(btv_render_cpu, BTV_STATUS_CANCELLED,
       btv_render_cpu(g_bt, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF, 4 * px, (float *)BUF2,
                      px));
  /* NULL pointers and short buffers come first. */
  CASE(btv_convolve, NULLP, btv_convolve(g_vol, g_tent, NULL, NULL));
  CASE(btv_mesh_extract, NULLP, btv_mesh_extract(NULL, ISO, 0, &o_mesh));
  CASE(btv_render_cpu, SMALL,
       btv_render_cpu(g_bt, &g_cam, &g_level, 1, NULL, (uint8_t *)BUF, 4 * px - 1, NULL, 0));
  /* Quick calls do not report (and cannot be cancelled). */
  CASE(btv_mesh_counts, OK, btv_mesh_counts(g_mesh, (size_t *)BUF, (size_t *)BUF2));
  CASE(btv_set_progress_callback, OK, btv_set_progress_callback(range_cb, NULL));
  CASE(btv_convolve, OK, btv_convolve(g_vol, g_tent, NULL, &o_bt));
  CASE(btv_mesh_extract, OK, btv_mesh_extract(g_bt, ISO, 0, &o_mesh));
  CASE_TRUE(btv_set_progress_callback, g_bad_fractions == 0);
  CASE(btv_set_progress_callback, OK, btv_set_progress_callback(NULL, NULL));
}

int main(int argc, char **argv) {
  int functions = 0, i;
  make_fixtures();
  basics();
  volumes();
  filters();
  convolution();
  fitting();
  bt_queries();
  rendering();
  meshes();
  files();
  gpu();
  progress_calls();
  free_fixtures();
  if (argc > 1) functions = check_header(argv[1]);
  for (i = 0; i < g_nfns; i++) printf("  %-32s %3d cases\n", g_fns[i].name, g_fns[i].cases);
  printf("hostile: %d cases over %d functions (%d in the header), %d skipped, %d failed\n",
         g_cases, g_nfns, functions, g_skipped, g_failures);
  return g_failures == 0 ? 0 : 1;
}
