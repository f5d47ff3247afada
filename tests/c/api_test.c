/* The whole btvol C API from C99: every function on valid input, and the documented
 * error status (with a non-empty message) for NULL pointers, zero and mismatched sizes,
 * NaN, out-of-range enum values and short buffers. Built with -std=c99 -Wall -Wextra
 * -Werror -pedantic; prints one line per failed check and exits non-zero on any. */

#include "btvol.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int g_checks = 0;
static int g_failures = 0;

#define CHECK(cond)                                                             \
  do {                                                                          \
    g_checks++;                                                                 \
    if (!(cond)) {                                                              \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);  \
      g_failures++;                                                             \
    }                                                                           \
  } while (0)

/* The call succeeds and leaves an empty error message. */
#define EXPECT_OK(call)                                                         \
  do {                                                                          \
    btv_status s_ = (call);                                                     \
    g_checks++;                                                                 \
    if (s_ != BTV_STATUS_OK) {                                                  \
      fprintf(stderr, "%s:%d: %s -> %s: %s\n", __FILE__, __LINE__, #call,       \
              btv_status_name(s_), btv_last_error_message());                   \
      g_failures++;                                                             \
    } else if (btv_last_error_message()[0] != '\0') {                           \
      fprintf(stderr, "%s:%d: %s: message not cleared after success\n",         \
              __FILE__, __LINE__, #call);                                       \
      g_failures++;                                                             \
    }                                                                           \
  } while (0)

/* The call fails with `want` and a non-empty error message. */
#define EXPECT_STATUS(want, call)                                               \
  do {                                                                          \
    btv_status s_ = (call);                                                     \
    g_checks++;                                                                 \
    if (s_ != (want)) {                                                         \
      fprintf(stderr, "%s:%d: %s -> %s, expected %s (%s)\n", __FILE__,         \
              __LINE__, #call, btv_status_name(s_), btv_status_name(want),      \
              btv_last_error_message());                                        \
      g_failures++;                                                             \
    } else if (btv_last_error_message()[0] == '\0') {                           \
      fprintf(stderr, "%s:%d: %s: empty error message\n", __FILE__, __LINE__,   \
              #call);                                                           \
      g_failures++;                                                             \
    }                                                                           \
  } while (0)

#define NULLP BTV_STATUS_NULL_POINTER
#define INVAL BTV_STATUS_INVALID_ARGUMENT
#define SMALL BTV_STATUS_BUFFER_TOO_SMALL

static const double SPACING[3] = {0.5, 0.25, 2.0};
static const double ORIGIN[3] = {-1.0, 2.0, 0.5};

/* ---- callbacks ----------------------------------------------------------------- */

/* A separable tent of radius 2 as a custom kernel (voxel offsets). */
static double tent2(void *user, double x, double y, double z) {
  double s = user ? *(const double *)user : 1.0;
  double a = fabs(x) < 2.0 ? 1.0 - fabs(x) / 2.0 : 0.0;
  double b = fabs(y) < 2.0 ? 1.0 - fabs(y) / 2.0 : 0.0;
  double c = fabs(z) < 2.0 ? 1.0 - fabs(z) / 2.0 : 0.0;
  return s * a * b * c;
}

static double nan_fn(void *user, double x, double y, double z) {
  (void)user;
  (void)x;
  (void)y;
  (void)z;
  return NAN;
}

/* A linear world-space field: every fit reproduces it. */
static double linear_fn(void *user, double x, double y, double z) {
  (void)user;
  return 1.0 + 2.0 * x - 0.5 * y + 0.25 * z;
}

/* ---- volumes -------------------------------------------------------------------- */

enum { NX = 6, NY = 5, NZ = 4, NV = NX * NY * NZ };

static double ramp(size_t i) { return (double)(i % 97); }

static void test_volumes(void) {
  uint8_t u8[NV];
  uint16_t u16[NV];
  int16_t i16[NV];
  float f32[NV];
  double f64[NV];
  const void *bufs[5];
  float samples[NV];
  size_t i, k, dims[3];
  double range[2];
  btv_volume *v = NULL;

  for (i = 0; i < NV; i++) {
    u8[i] = (uint8_t)ramp(i);
    u16[i] = (uint16_t)(ramp(i) * 100.0);
    i16[i] = (int16_t)(ramp(i) - 50.0);
    f32[i] = (float)(ramp(i) * 0.5);
    f64[i] = ramp(i) * 0.25;
  }
  bufs[BTV_DTYPE_U8] = u8;
  bufs[BTV_DTYPE_U16] = u16;
  bufs[BTV_DTYPE_I16] = i16;
  bufs[BTV_DTYPE_F32] = f32;
  bufs[BTV_DTYPE_F64] = f64;

  for (k = 0; k < 5; k++) {
    double expect0, expect_max;
    v = NULL;
    EXPECT_OK(btv_volume_new((uint32_t)k, bufs[k], NV, NX, NY, NZ, SPACING, ORIGIN, &v));
    CHECK(v != NULL);
    EXPECT_OK(btv_volume_info(v, dims, range));
    CHECK(dims[0] == NX && dims[1] == NY && dims[2] == NZ);
    EXPECT_OK(btv_volume_copy_samples(v, samples, NV));
    switch (k) {
      case BTV_DTYPE_U8: expect0 = u8[7]; expect_max = 96.0; break;
      case BTV_DTYPE_U16: expect0 = u16[7]; expect_max = 9600.0; break;
      case BTV_DTYPE_I16: expect0 = i16[7]; expect_max = 46.0; break;
      case BTV_DTYPE_F32: expect0 = f32[7]; expect_max = 48.0; break;
      default: expect0 = f64[7]; expect_max = 24.0; break;
    }
    CHECK(samples[7] == (float)expect0);
    CHECK(range[1] == expect_max);
    /* Any output pointer of info may be NULL. */
    EXPECT_OK(btv_volume_info(v, NULL, NULL));
    EXPECT_STATUS(SMALL, btv_volume_copy_samples(v, samples, NV - 1));
    EXPECT_STATUS(NULLP, btv_volume_copy_samples(v, NULL, NV));
    btv_volume_free(v);
  }
  /* NULL spacing and origin mean (1,1,1) and (0,0,0). */
  v = NULL;
  EXPECT_OK(btv_volume_new(BTV_DTYPE_F32, f32, NV, NX, NY, NZ, NULL, NULL, &v));
  btv_volume_free(v);

  /* Errors; the out handle is left untouched. */
  v = NULL;
  EXPECT_STATUS(NULLP, btv_volume_new(BTV_DTYPE_U8, NULL, NV, NX, NY, NZ, NULL, NULL, &v));
  EXPECT_STATUS(NULLP, btv_volume_new(BTV_DTYPE_U8, u8, NV, NX, NY, NZ, NULL, NULL, NULL));
  EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, 0, 0, NY, NZ, NULL, NULL, &v));
  EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, NV, NX, 0, NZ, NULL, NULL, &v));
  EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, NV - 1, NX, NY, NZ, NULL, NULL, &v));
  EXPECT_STATUS(INVAL, btv_volume_new(5, u8, NV, NX, NY, NZ, NULL, NULL, &v));
  EXPECT_STATUS(INVAL, btv_volume_new(UINT32_MAX, u8, NV, NX, NY, NZ, NULL, NULL, &v));
  {
    double bad_spacing[3] = {1.0, -1.0, 1.0};
    double nan_origin[3] = {0.0, NAN, 0.0};
    EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, NV, NX, NY, NZ, bad_spacing, NULL, &v));
    bad_spacing[1] = 0.0;
    EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, NV, NX, NY, NZ, bad_spacing, NULL, &v));
    EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_U8, u8, NV, NX, NY, NZ, NULL, nan_origin, &v));
  }
  {
    float nanf32[NV];
    double inff64[NV];
    memcpy(nanf32, f32, sizeof nanf32);
    memcpy(inff64, f64, sizeof inff64);
    nanf32[NV / 2] = NAN;
    inff64[3] = INFINITY;
    EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_F32, nanf32, NV, NX, NY, NZ, NULL, NULL, &v));
    EXPECT_STATUS(INVAL, btv_volume_new(BTV_DTYPE_F64, inff64, NV, NX, NY, NZ, NULL, NULL, &v));
  }
  EXPECT_STATUS(BTV_STATUS_TOO_LARGE,
                btv_volume_new(BTV_DTYPE_U8, u8, NV, SIZE_MAX, 2, 1, NULL, NULL, &v));
  EXPECT_STATUS(BTV_STATUS_TOO_LARGE,
                btv_volume_new(BTV_DTYPE_U8, u8, NV, (size_t)1 << 20, (size_t)1 << 20, 1 << 4, NULL,
                               NULL, &v));
  CHECK(v == NULL);

  /* Synthetic volumes. */
  EXPECT_OK(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 16, &v));
  EXPECT_OK(btv_volume_info(v, dims, range));
  CHECK(dims[0] == 16 && dims[1] == 16 && dims[2] == 16);
  CHECK(range[0] >= 0.0 && range[1] <= 255.0 && range[1] > 100.0);
  btv_volume_free(v);
  v = NULL;
  EXPECT_OK(btv_volume_new_synthetic(BTV_SYNTHETIC_MARSCHNER_LOBB, 9, &v));
  EXPECT_OK(btv_volume_info(v, dims, range));
  CHECK(dims[0] == 9 && range[0] >= 0.0 && range[1] <= 1.0);
  btv_volume_free(v);
  v = NULL;
  /* Their continuous fields hold the samples at the grid points (both kinds), and the
     gradient is the field's derivative. */
  {
    const uint32_t kinds[2] = {BTV_SYNTHETIC_BUCKY, BTV_SYNTHETIC_MARSCHNER_LOBB};
    int k;
    for (k = 0; k < 2; k++) {
      btv_synthetic_field *sf = NULL;
      float *s = malloc(12 * 12 * 12 * sizeof *s);
      size_t i, mismatched = 0, bad_gradient = 0;
      EXPECT_OK(btv_volume_new_synthetic(kinds[k], 12, &v));
      EXPECT_OK(btv_volume_copy_samples(v, s, 12 * 12 * 12));
      EXPECT_OK(btv_synthetic_field_new(kinds[k], 12, &sf));
      for (i = 0; i < 12 * 12 * 12; i++) {
        const double p[3] = {(double)(i % 12), (double)(i / 12 % 12), (double)(i / 144)};
        double f = 0.0;
        EXPECT_OK(btv_synthetic_field_value_gradient(sf, p, &f, NULL));
        if (fabs(f - s[i]) > 1e-5 * (1.0 + fabs(f))) mismatched++;
      }
      for (i = 0; i < 20; i++) {
        double p[3] = {2.3 + 0.37 * (double)i, 5.1 + 0.11 * (double)i, 7.7 - 0.29 * (double)i};
        double f = 0.0, g[3], fa = 0.0, fb = 0.0, fd;
        const double h = 1e-5;
        EXPECT_OK(btv_synthetic_field_value_gradient(sf, p, &f, g));
        p[1] += h;
        EXPECT_OK(btv_synthetic_field_value_gradient(sf, p, &fa, NULL));
        p[1] -= 2 * h;
        EXPECT_OK(btv_synthetic_field_value_gradient(sf, p, &fb, NULL));
        fd = (fa - fb) / (2 * h);
        if (fabs(fd - g[1]) > 1e-4 * (1.0 + fabs(fd))) bad_gradient++;
      }
      CHECK(mismatched == 0);
      CHECK(bad_gradient == 0);
      btv_synthetic_field_free(sf);
      btv_volume_free(v);
      free(s);
      v = NULL;
    }
  }
  EXPECT_STATUS(INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 1, &v));
  EXPECT_STATUS(INVAL, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 513, &v));
  EXPECT_STATUS(INVAL, btv_volume_new_synthetic(2, 16, &v));
  EXPECT_STATUS(NULLP, btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 16, NULL));
  CHECK(v == NULL);
  EXPECT_STATUS(NULLP, btv_volume_info(NULL, dims, range));
  EXPECT_STATUS(NULLP, btv_volume_copy_samples(NULL, samples, NV));
}

/* ---- filters -------------------------------------------------------------------- */

static btv_kernel_desc desc_of(uint32_t kind) {
  btv_kernel_desc d;
  memset(&d, 0, sizeof d);
  d.kind = kind;
  d.b = 1.0 / 3.0;
  d.c = 1.0 / 3.0;
  d.sigma = 0.8;
  d.radius = 2;
  d.fit = BTV_FIT_MODE_INTERPOLATE;
  d.refinement = 1;
  return d;
}

static void test_filters(void) {
  uint32_t kind;
  double max_abs, rms, peak, scale = 2.0;
  btv_filter *f = NULL;
  btv_kernel_desc d;

  for (kind = BTV_KERNEL_TYPE_BOX; kind <= BTV_KERNEL_TYPE_LANCZOS; kind++) {
    d = desc_of(kind);
    f = NULL;
    EXPECT_OK(btv_filter_new(&d, &f));
    CHECK(f != NULL);
    max_abs = rms = peak = -1.0;
    EXPECT_OK(btv_filter_error(f, &max_abs, &rms, &peak));
    CHECK(peak > 0.0 && max_abs >= 0.0 && rms >= 0.0 && rms <= max_abs);
    btv_filter_free(f);
  }
  /* Least squares, refinement 2. */
  d = desc_of(BTV_KERNEL_TYPE_CATMULL_ROM);
  d.fit = BTV_FIT_MODE_LEAST_SQUARES;
  d.refinement = 2;
  f = NULL;
  EXPECT_OK(btv_filter_new(&d, &f));
  EXPECT_OK(btv_filter_error(f, NULL, &rms, NULL));
  CHECK(rms < 0.01);
  btv_filter_free(f);
  /* A custom kernel through a callback with user data. */
  f = NULL;
  EXPECT_OK(btv_filter_new_custom(tent2, &scale, 2, BTV_FIT_MODE_INTERPOLATE, 1, &f));
  EXPECT_OK(btv_filter_error(f, &max_abs, &rms, &peak));
  CHECK(peak > 1.6 && peak <= 2.0); /* the peak of samples near the centre */
  CHECK(max_abs < 0.1);
  btv_filter_free(f);

  /* Errors. */
  f = NULL;
  d = desc_of(BTV_KERNEL_TYPE_GAUSSIAN);
  EXPECT_STATUS(NULLP, btv_filter_new(NULL, &f));
  EXPECT_STATUS(NULLP, btv_filter_new(&d, NULL));
  d.sigma = 0.0;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d.sigma = NAN;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d = desc_of(BTV_KERNEL_TYPE_GAUSSIAN);
  d.radius = 0;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d.radius = 17;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d = desc_of(BTV_KERNEL_TYPE_MITCHELL_NETRAVALI);
  d.b = NAN;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d = desc_of(BTV_KERNEL_TYPE_LANCZOS + 1);
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d = desc_of(BTV_KERNEL_TYPE_TENT);
  d.fit = 2;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  d = desc_of(BTV_KERNEL_TYPE_TENT);
  d.refinement = 5;
  EXPECT_STATUS(INVAL, btv_filter_new(&d, &f));
  EXPECT_STATUS(NULLP, btv_filter_new_custom(NULL, NULL, 2, BTV_FIT_MODE_INTERPOLATE, 1, &f));
  EXPECT_STATUS(NULLP, btv_filter_new_custom(tent2, NULL, 2, BTV_FIT_MODE_INTERPOLATE, 1, NULL));
  EXPECT_STATUS(INVAL, btv_filter_new_custom(tent2, NULL, 0, BTV_FIT_MODE_INTERPOLATE, 1, &f));
  EXPECT_STATUS(INVAL, btv_filter_new_custom(tent2, NULL, 17, BTV_FIT_MODE_INTERPOLATE, 1, &f));
  EXPECT_STATUS(INVAL, btv_filter_new_custom(tent2, NULL, 2, 7, 1, &f));
  EXPECT_STATUS(INVAL, btv_filter_new_custom(tent2, NULL, 2, BTV_FIT_MODE_INTERPOLATE, 5, &f));
  EXPECT_STATUS(INVAL, btv_filter_new_custom(nan_fn, NULL, 1, BTV_FIT_MODE_INTERPOLATE, 1, &f));
  CHECK(f == NULL);
  EXPECT_STATUS(NULLP, btv_filter_error(NULL, &max_abs, &rms, &peak));
}

/* ---- BT Volumes: convolve, fit, value, info, culling ------------------------------ */

static btv_volume *sphere_volume(size_t n) {
  float *buf = malloc(n * n * n * sizeof *buf);
  double c = 0.5 * (double)(n - 1);
  size_t i, j, k;
  btv_volume *v = NULL;
  for (k = 0; k < n; k++)
    for (j = 0; j < n; j++)
      for (i = 0; i < n; i++) {
        double x = (double)i - c, y = (double)j - c, z = (double)k - c;
        buf[i + n * (j + n * k)] = (float)sqrt(x * x + y * y + z * z);
      }
  EXPECT_OK(btv_volume_new(BTV_DTYPE_F32, buf, n * n * n, n, n, n, NULL, NULL, &v));
  free(buf);
  return v;
}

static void test_bt(void) {
  btv_volume *vol = sphere_volume(12);
  btv_kernel_desc d = desc_of(BTV_KERNEL_TYPE_CATMULL_ROM);
  btv_filter *cr = NULL, *custom = NULL;
  btv_bt *bt = NULL, *lin = NULL;
  btv_convolve_options o;
  btv_bt_info info;
  uint32_t b, m;
  double p[3] = {5.5, 5.5, 9.0}, value = 0.0, grad[3] = {0, 0, 0}, isos[2] = {3.5, 1000.0};
  size_t count = 0, count2 = 0;

  EXPECT_OK(btv_filter_new(&d, &cr));
  EXPECT_OK(btv_filter_new_custom(tent2, NULL, 2, BTV_FIT_MODE_INTERPOLATE, 1, &custom));

  /* Convolution with default options, then every boundary, method and precision. */
  EXPECT_OK(btv_convolve(vol, cr, NULL, &bt));
  EXPECT_OK(btv_bt_value_gradient(bt, p, &value, grad));
  CHECK(fabs(value - 3.5) < 0.05);
  CHECK(grad[2] > 0.9 && grad[2] < 1.1 && fabs(grad[0]) < 0.05);
  EXPECT_OK(btv_bt_value(bt, p, &value));
  EXPECT_OK(btv_bt_value_gradient(bt, p, &value, NULL));
  btv_bt_free(bt);
  for (b = BTV_BOUNDARY_CLAMP; b <= BTV_BOUNDARY_MIRROR; b++)
    for (m = BTV_METHOD_LATTICE; m <= BTV_METHOD_REFERENCE; m++) {
      o.boundary = b;
      o.method = m;
      o.precision = (m == BTV_METHOD_SEPARABLE) ? BTV_PRECISION_F16 : BTV_PRECISION_F32;
      bt = NULL;
      EXPECT_OK(btv_convolve(vol, cr, &o, &bt));
      CHECK(bt != NULL);
      EXPECT_OK(btv_bt_get_info(bt, &info));
      CHECK(info.precision == o.precision);
      btv_bt_free(bt);
    }
  /* On demand: the same mesh and image as the whole lattice, bricks made only when
     asked for, a cache budget and its errors. */
  {
    btv_bt *whole = NULL, *lazy = NULL;
    btv_mesh *ma = NULL, *mb = NULL;
    btv_cache_stats st;
    btv_camera cam;
    btv_iso_level lvl = {3.5, {0.9f, 0.8f, 0.7f}, 1.0f};
    static uint8_t ia[4 * 40 * 30], ib[4 * 40 * 30];
    static double pa[3 * 20000], pb[3 * 20000];
    size_t nva = 0, nta = 0, nvb = 0, ntb = 0;
    double view[3] = {0.3, 0.5, -1.0}, up[3] = {0.0, 1.0, 0.0};
    o.boundary = BTV_BOUNDARY_CLAMP;
    o.precision = BTV_PRECISION_F32;
    o.method = BTV_METHOD_LATTICE;
    EXPECT_OK(btv_convolve(vol, cr, &o, &whole));
    o.method = BTV_METHOD_ON_DEMAND;
    EXPECT_OK(btv_convolve(vol, cr, &o, &lazy));
    EXPECT_OK(btv_bt_get_cache_stats(lazy, &st));
    CHECK(st.made == 0 && st.bricks >= 1 && st.budget > 0 && st.brick_cubes > 0);
    EXPECT_STATUS(INVAL, btv_bt_get_cache_stats(whole, &st));
    EXPECT_STATUS(INVAL, btv_bt_set_cache_budget(whole, 1u << 30));
    EXPECT_STATUS(NULLP, btv_bt_get_cache_stats(NULL, &st));
    EXPECT_STATUS(NULLP, btv_bt_get_cache_stats(lazy, NULL));
    EXPECT_STATUS(NULLP, btv_bt_set_cache_budget(NULL, 1u << 30));
    EXPECT_STATUS(BTV_STATUS_TOO_LARGE, btv_bt_set_cache_budget(lazy, 16));
    EXPECT_OK(btv_bt_set_cache_budget(lazy, (size_t)1 << 28));
    EXPECT_OK(btv_mesh_extract(whole, 3.5, 1, &ma));
    EXPECT_OK(btv_mesh_extract(lazy, 3.5, 1, &mb));
    EXPECT_OK(btv_mesh_counts(ma, &nva, &nta));
    EXPECT_OK(btv_mesh_counts(mb, &nvb, &ntb));
    CHECK(nva == nvb && nta == ntb && nta > 100 && 3 * nva <= 3 * 20000);
    EXPECT_OK(btv_mesh_copy(ma, pa, 3 * nva, NULL, 0, NULL, 0));
    EXPECT_OK(btv_mesh_copy(mb, pb, 3 * nvb, NULL, 0, NULL, 0));
    CHECK(memcmp(pa, pb, 3 * nva * sizeof(double)) == 0);
    EXPECT_OK(btv_camera_frame(whole, view, up, 1, 40, 30, &cam));
    EXPECT_OK(btv_render_cpu(whole, &cam, &lvl, 1, NULL, ia, sizeof ia, NULL, 0));
    EXPECT_OK(btv_render_cpu(lazy, &cam, &lvl, 1, NULL, ib, sizeof ib, NULL, 0));
    CHECK(memcmp(ia, ib, sizeof ia) == 0);
    EXPECT_OK(btv_bt_get_cache_stats(lazy, &st));
    CHECK(st.made > 0 && st.made <= st.bricks && st.cached_bytes <= st.budget);
    /* A volume given up: the same image; the handle freed and cleared; NULL
       arguments and bad options free nothing. */
    {
      btv_volume *given = sphere_volume(12);
      btv_bt *consumed = NULL;
      btv_convolve_options bad = o;
      bad.method = 99;
      EXPECT_STATUS(NULLP, btv_convolve_consume(NULL, cr, &o, &consumed));
      EXPECT_STATUS(NULLP, btv_convolve_consume(&given, NULL, &o, &consumed));
      EXPECT_STATUS(NULLP, btv_convolve_consume(&given, cr, &o, NULL));
      EXPECT_STATUS(INVAL, btv_convolve_consume(&given, cr, &bad, &consumed));
      CHECK(given != NULL && consumed == NULL);
      EXPECT_OK(btv_convolve_consume(&given, cr, &o, &consumed));
      CHECK(given == NULL && consumed != NULL);
      EXPECT_STATUS(NULLP, btv_convolve_consume(&given, cr, &o, &consumed));
      memset(ib, 0, sizeof ib);
      EXPECT_OK(btv_render_cpu(consumed, &cam, &lvl, 1, NULL, ib, sizeof ib, NULL, 0));
      CHECK(memcmp(ia, ib, sizeof ia) == 0);
      btv_bt_free(consumed);
    }
    btv_mesh_free(ma);
    btv_mesh_free(mb);
    btv_bt_free(whole);
    btv_bt_free(lazy);
  }
  o.boundary = BTV_BOUNDARY_CLAMP;
  o.method = BTV_METHOD_LATTICE;
  o.precision = BTV_PRECISION_F32;
  bt = NULL;
  EXPECT_OK(btv_convolve(vol, custom, &o, &bt));
  btv_bt_free(bt);

  /* Convolution errors. */
  bt = NULL;
  EXPECT_STATUS(NULLP, btv_convolve(NULL, cr, NULL, &bt));
  EXPECT_STATUS(NULLP, btv_convolve(vol, NULL, NULL, &bt));
  EXPECT_STATUS(NULLP, btv_convolve(vol, cr, NULL, NULL));
  o.boundary = 3;
  EXPECT_STATUS(INVAL, btv_convolve(vol, cr, &o, &bt));
  o.boundary = BTV_BOUNDARY_CLAMP;
  o.method = 4;
  EXPECT_STATUS(INVAL, btv_convolve(vol, cr, &o, &bt));
  o.method = BTV_METHOD_LATTICE;
  o.precision = 2;
  EXPECT_STATUS(INVAL, btv_convolve(vol, cr, &o, &bt));
  o.precision = BTV_PRECISION_F32;
  o.method = BTV_METHOD_SEPARABLE;
  EXPECT_STATUS(INVAL, btv_convolve(vol, custom, &o, &bt));
  {
    float flat[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    btv_volume *thin = NULL;
    EXPECT_OK(btv_volume_new(BTV_DTYPE_F32, flat, 8, 4, 2, 1, NULL, NULL, &thin));
    EXPECT_STATUS(INVAL, btv_convolve(thin, cr, NULL, &bt));
    btv_volume_free(thin);
  }
  CHECK(bt == NULL);

  /* Fit of a callback function on a world box: a linear field is reproduced. */
  EXPECT_OK(btv_fit_function(linear_fn, NULL, 4, 3, 3, SPACING, ORIGIN,
                             BTV_FIT_MODE_LEAST_SQUARES, 1, &lin));
  {
    double q[3] = {0.1, 2.3, 4.0};
    EXPECT_OK(btv_bt_value_gradient(lin, q, &value, grad));
    CHECK(fabs(value - linear_fn(NULL, q[0], q[1], q[2])) < 1e-4);
    CHECK(fabs(grad[0] - 2.0) < 1e-3 && fabs(grad[1] + 0.5) < 1e-3 && fabs(grad[2] - 0.25) < 1e-3);
  }
  EXPECT_OK(btv_bt_get_info(lin, &info));
  CHECK(info.cubes[0] == 4 && info.cubes[1] == 3 && info.cubes[2] == 3 && info.refinement == 1);
  CHECK(info.spacing[2] == 2.0 && info.origin[0] == -1.0);
  CHECK(fabs(info.bounds_max[0] - 1.0) < 1e-12 && fabs(info.bounds_max[2] - 6.5) < 1e-12);
  CHECK(info.ordinates == 13 * 10 * 10 && info.memory_bytes > 0);
  CHECK(info.value_min < info.value_max);
  btv_bt_free(lin);
  lin = NULL;
  EXPECT_OK(btv_fit_function(linear_fn, NULL, 2, 2, 2, NULL, NULL, BTV_FIT_MODE_INTERPOLATE, 2,
                             &lin));
  EXPECT_OK(btv_bt_get_info(lin, &info));
  CHECK(info.refinement == 2 && info.cubes[0] == 4);
  btv_bt_free(lin);
  lin = NULL;
  EXPECT_STATUS(NULLP, btv_fit_function(NULL, NULL, 2, 2, 2, NULL, NULL, 0, 1, &lin));
  EXPECT_STATUS(NULLP, btv_fit_function(linear_fn, NULL, 2, 2, 2, NULL, NULL, 0, 1, NULL));
  EXPECT_STATUS(INVAL, btv_fit_function(linear_fn, NULL, 0, 2, 2, NULL, NULL, 0, 1, &lin));
  EXPECT_STATUS(INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, NULL, NULL, 0, 17, &lin));
  EXPECT_STATUS(INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, NULL, NULL, 2, 1, &lin));
  EXPECT_STATUS(INVAL, btv_fit_function(nan_fn, NULL, 2, 2, 2, NULL, NULL, 0, 1, &lin));
  {
    double zero_spacing[3] = {1.0, 0.0, 1.0};
    EXPECT_STATUS(INVAL, btv_fit_function(linear_fn, NULL, 2, 2, 2, zero_spacing, NULL, 0, 1, &lin));
  }
  CHECK(lin == NULL);

  /* value / gradient / info / culling on the sphere field. */
  EXPECT_OK(btv_convolve(vol, cr, NULL, &bt));
  EXPECT_STATUS(NULLP, btv_bt_value(NULL, p, &value));
  EXPECT_STATUS(NULLP, btv_bt_value(bt, NULL, &value));
  EXPECT_STATUS(NULLP, btv_bt_value(bt, p, NULL));
  EXPECT_STATUS(NULLP, btv_bt_value_gradient(bt, p, NULL, grad));
  {
    double nanp[3] = {1.0, NAN, 1.0};
    EXPECT_STATUS(INVAL, btv_bt_value(bt, nanp, &value));
    EXPECT_STATUS(INVAL, btv_bt_value_gradient(bt, nanp, &value, grad));
  }
  EXPECT_STATUS(NULLP, btv_bt_get_info(NULL, &info));
  EXPECT_STATUS(NULLP, btv_bt_get_info(bt, NULL));

  EXPECT_OK(btv_bt_count_active_tets(bt, isos, 1, &count));
  CHECK(count > 0 && count < 6 * 11 * 11 * 11);
  EXPECT_OK(btv_bt_count_active_tets(bt, isos, 2, &count2));
  CHECK(count2 == count);
  EXPECT_OK(btv_bt_count_active_tets(bt, &isos[1], 1, &count2));
  CHECK(count2 == 0);
  EXPECT_OK(btv_bt_count_active_tets(bt, NULL, 0, &count2));
  CHECK(count2 == 0);
  EXPECT_STATUS(NULLP, btv_bt_count_active_tets(NULL, isos, 1, &count));
  EXPECT_STATUS(NULLP, btv_bt_count_active_tets(bt, NULL, 1, &count));
  EXPECT_STATUS(NULLP, btv_bt_count_active_tets(bt, isos, 1, NULL));
  {
    double nan_iso = NAN;
    EXPECT_STATUS(INVAL, btv_bt_count_active_tets(bt, &nan_iso, 1, &count));
  }

  btv_bt_free(bt);
  btv_filter_free(cr);
  btv_filter_free(custom);
  btv_volume_free(vol);
}

/* ---- camera and CPU rendering ----------------------------------------------------- */

enum { W = 64, H = 48 };

/* The hit scalar of btv_render_cpu_colored: the hit's z; counts calls and points. */
struct calls {
  size_t calls, points;
  int stop;
};
static int z_of_hit(const double *p, size_t n, double *v, void *user) {
  struct calls *c = (struct calls *)user;
  size_t i;
  for (i = 0; i < n; i++) v[i] = p[3 * i + 2];
  c->calls++;
  c->points += n;
  return c->stop;
}

static void test_render(void) {
  btv_volume *vol = sphere_volume(12);
  btv_kernel_desc d = desc_of(BTV_KERNEL_TYPE_CATMULL_ROM);
  btv_filter *f = NULL;
  btv_bt *bt = NULL;
  btv_camera cam, bad;
  btv_iso_level levels[5];
  btv_render_options ro;
  static uint8_t rgba[4 * W * H];
  static float depth[W * H];
  const double dir[3] = {-1.0, -0.5, -0.8}, up[3] = {0.0, 0.0, 1.0}, zero[3] = {0, 0, 0};
  const double along[3] = {0.0, 0.0, 2.0};
  size_t i, hits = 0, fg = 0;
  int k;

  EXPECT_OK(btv_filter_new(&d, &f));
  EXPECT_OK(btv_convolve(vol, f, NULL, &bt));
  for (k = 0; k < 5; k++) {
    levels[k].value = 2.0 + k;
    levels[k].color[0] = 0.9f;
    levels[k].color[1] = 0.6f;
    levels[k].color[2] = 0.2f;
    levels[k].opacity = 1.0f;
  }
  ro.background[0] = 0.0f;
  ro.background[1] = 0.0f;
  ro.background[2] = 0.0f;
  ro.background[3] = 1.0f;
  ro.supersample = 1;

  EXPECT_OK(btv_camera_frame(bt, dir, up, 1, W, H, &cam));
  CHECK(cam.projection == BTV_PROJECTION_PERSPECTIVE && cam.fov_y_degrees > 0.0);
  EXPECT_OK(btv_camera_frame(bt, dir, up, 0, W, H, &cam));
  CHECK(cam.projection == BTV_PROJECTION_ORTHOGRAPHIC && cam.ortho_height > 0.0);
  CHECK(cam.width == W && cam.height == H);
  CHECK(fabs(cam.target[0] - 5.5) < 1e-9);

  EXPECT_OK(btv_render_cpu(bt, &cam, &levels[3], 1, &ro, rgba, sizeof rgba, depth, W * H));
  for (i = 0; i < W * H; i++) {
    if (isfinite(depth[i])) hits++;
    if (rgba[4 * i] != 0) fg++;
  }
  CHECK(hits > W * H / 10 && hits < W * H);
  CHECK(fg == hits);
  CHECK(rgba[4 * (W * H / 2 + W / 2) + 3] == 255);
  /* Supersampling; default options, no depth, two translucent levels, no levels at all. */
  ro.supersample = 2;
  EXPECT_OK(btv_render_cpu(bt, &cam, &levels[3], 1, &ro, rgba, sizeof rgba, depth, W * H));
  ro.supersample = 1;
  levels[0].opacity = 0.4f;
  EXPECT_OK(btv_render_cpu(bt, &cam, levels, 2, NULL, rgba, sizeof rgba, NULL, 0));
  EXPECT_OK(btv_render_cpu(bt, &cam, NULL, 0, NULL, rgba, sizeof rgba, NULL, 0));
  CHECK(rgba[0] == 255 && rgba[4 * (W * H / 2 + W / 2)] == 255);
  levels[0].opacity = 1.0f;

  /* Coloured by a scalar at each hit: z below / above the sphere's centre (5.5). */
  {
    static uint8_t plain[4 * W * H];
    const float rgb[6] = {0.9f, 0.1f, 0.1f, 0.1f, 0.1f, 0.9f};
    const btv_color_map two = {rgb, 2, {4.5, 6.5}, {0.0f, 1.0f, 0.0f}};
    const btv_color_map one = {levels[3].color, 1, {0.0, 1.0}, {0.0f, 0.0f, 0.0f}};
    size_t red = 0, blue = 0, other = 0;
    struct calls c = {0, 0, 0};
    EXPECT_OK(btv_render_cpu_colored(bt, &cam, &levels[3], 1, &ro, &two, z_of_hit, &c, rgba,
                                     sizeof rgba, depth, W * H));
    for (i = 0; i < W * H; i++) {
      const uint8_t *p = rgba + 4 * i;
      if (!isfinite(depth[i])) continue;
      if (p[0] > 2 * p[2]) red++;
      else if (p[2] > 2 * p[0]) blue++;
      else other++;
    }
    CHECK(red > hits / 10 && blue > hits / 10 && other == 0);
    CHECK(c.points == hits && c.calls >= 1);
    /* A one-entry map in the level's colour is the plain render, byte for byte. */
    EXPECT_OK(btv_render_cpu(bt, &cam, &levels[3], 1, &ro, plain, sizeof plain, NULL, 0));
    EXPECT_OK(btv_render_cpu_colored(bt, &cam, &levels[3], 1, &ro, &one, z_of_hit, &c, rgba,
                                     sizeof rgba, NULL, 0));
    CHECK(memcmp(plain, rgba, sizeof rgba) == 0);
    EXPECT_STATUS(NULLP, btv_render_cpu_colored(bt, &cam, &levels[3], 1, &ro, NULL, z_of_hit, &c,
                                                rgba, sizeof rgba, NULL, 0));
    EXPECT_STATUS(NULLP, btv_render_cpu_colored(bt, &cam, &levels[3], 1, &ro, &two, NULL, &c, rgba,
                                                sizeof rgba, NULL, 0));
    c.stop = 1;
    EXPECT_STATUS(BTV_STATUS_CANCELLED,
                  btv_render_cpu_colored(bt, &cam, &levels[3], 1, &ro, &two, z_of_hit, &c, rgba,
                                         sizeof rgba, NULL, 0));
  }

  /* camera_frame errors. */
  EXPECT_STATUS(NULLP, btv_camera_frame(NULL, dir, up, 0, W, H, &cam));
  EXPECT_STATUS(NULLP, btv_camera_frame(bt, NULL, up, 0, W, H, &cam));
  EXPECT_STATUS(NULLP, btv_camera_frame(bt, dir, NULL, 0, W, H, &cam));
  EXPECT_STATUS(NULLP, btv_camera_frame(bt, dir, up, 0, W, H, NULL));
  EXPECT_STATUS(INVAL, btv_camera_frame(bt, dir, up, 0, 0, H, &bad));
  EXPECT_STATUS(INVAL, btv_camera_frame(bt, dir, up, 0, W, 40000, &bad));
  EXPECT_STATUS(INVAL, btv_camera_frame(bt, zero, up, 0, W, H, &bad));
  EXPECT_STATUS(INVAL, btv_camera_frame(bt, dir, zero, 0, W, H, &bad));
  EXPECT_STATUS(INVAL, btv_camera_frame(bt, along, up, 0, W, H, &bad));
  {
    double nand[3] = {NAN, 0.0, 1.0};
    EXPECT_STATUS(INVAL, btv_camera_frame(bt, nand, up, 0, W, H, &bad));
  }

  /* render_cpu errors. */
  EXPECT_STATUS(NULLP, btv_render_cpu(NULL, &cam, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  EXPECT_STATUS(NULLP, btv_render_cpu(bt, NULL, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  EXPECT_STATUS(NULLP, btv_render_cpu(bt, &cam, NULL, 1, NULL, rgba, sizeof rgba, NULL, 0));
  EXPECT_STATUS(NULLP, btv_render_cpu(bt, &cam, levels, 1, NULL, NULL, sizeof rgba, NULL, 0));
  EXPECT_STATUS(SMALL, btv_render_cpu(bt, &cam, levels, 1, NULL, rgba, sizeof rgba - 1, NULL, 0));
  EXPECT_STATUS(SMALL, btv_render_cpu(bt, &cam, levels, 1, NULL, rgba, sizeof rgba, depth,
                                      W * H - 1));
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 5, NULL, rgba, sizeof rgba, NULL, 0));
  levels[0].value = NAN;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  levels[0].value = 3.0;
  levels[0].color[1] = 1.5f;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  levels[0].color[1] = 0.5f;
  levels[0].opacity = -0.1f;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  levels[0].opacity = 1.0f;
  ro.supersample = 0;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, &ro, rgba, sizeof rgba, NULL, 0));
  ro.supersample = 9;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, &ro, rgba, sizeof rgba, NULL, 0));
  ro.supersample = 1;
  ro.background[2] = 2.0f;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &cam, levels, 1, &ro, rgba, sizeof rgba, NULL, 0));
  ro.background[2] = 0.0f;
  bad = cam;
  bad.projection = 2;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  bad = cam;
  bad.width = 0;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  bad = cam;
  bad.eye[0] = bad.target[0];
  bad.eye[1] = bad.target[1];
  bad.eye[2] = bad.target[2];
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  bad = cam;
  bad.up[0] = NAN;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  bad = cam;
  bad.ortho_height = 0.0;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));
  bad = cam;
  bad.projection = BTV_PROJECTION_PERSPECTIVE;
  bad.fov_y_degrees = 180.0;
  EXPECT_STATUS(INVAL, btv_render_cpu(bt, &bad, levels, 1, NULL, rgba, sizeof rgba, NULL, 0));

  btv_bt_free(bt);
  btv_filter_free(f);
  btv_volume_free(vol);
}

/* ---- meshes ----------------------------------------------------------------------- */

static void test_mesh(void) {
  btv_volume *vol = sphere_volume(12);
  btv_kernel_desc d = desc_of(BTV_KERNEL_TYPE_CATMULL_ROM);
  btv_filter *f = NULL;
  btv_bt *bt = NULL;
  btv_mesh *mesh = NULL, *empty = NULL;
  size_t nv = 0, nt = 0, i, bad_index = 0, off_surface = 0, bad_normal = 0;
  double *pos, *nor, *spos, *snor, iso = 3.5, worst = 0.0;
  uint32_t *tri;
  enum { NS = 200 };

  EXPECT_OK(btv_filter_new(&d, &f));
  EXPECT_OK(btv_convolve(vol, f, NULL, &bt));
  EXPECT_OK(btv_mesh_extract(bt, iso, 0, &mesh));
  EXPECT_OK(btv_mesh_counts(mesh, &nv, &nt));
  CHECK(nv > 100 && nt > 100);
  EXPECT_OK(btv_mesh_counts(mesh, NULL, NULL));
  pos = malloc(3 * nv * sizeof *pos);
  nor = malloc(3 * nv * sizeof *nor);
  tri = malloc(3 * nt * sizeof *tri);
  EXPECT_OK(btv_mesh_copy(mesh, pos, 3 * nv, nor, 3 * nv, tri, 3 * nt));
  EXPECT_OK(btv_mesh_copy(mesh, pos, 3 * nv, NULL, 0, NULL, 0));
  for (i = 0; i < 3 * nt; i++)
    if (tri[i] >= nv) bad_index++;
  for (i = 0; i < nv; i++) {
    double value = 0.0, len;
    EXPECT_OK(btv_bt_value(bt, &pos[3 * i], &value));
    if (fabs(value - iso) > 1e-4) off_surface++;
    if (fabs(value - iso) > worst) worst = fabs(value - iso);
    len = sqrt(nor[3 * i] * nor[3 * i] + nor[3 * i + 1] * nor[3 * i + 1] +
               nor[3 * i + 2] * nor[3 * i + 2]);
    if (fabs(len - 1.0) > 1e-6) bad_normal++;
  }
  CHECK(bad_index == 0);
  CHECK(off_surface == 0);
  CHECK(bad_normal == 0);
  if (off_surface) fprintf(stderr, "  worst |f - iso| at a mesh vertex: %g\n", worst);

  EXPECT_STATUS(NULLP, btv_mesh_copy(NULL, pos, 3 * nv, NULL, 0, NULL, 0));
  EXPECT_STATUS(NULLP, btv_mesh_copy(mesh, NULL, 3 * nv, NULL, 0, NULL, 0));
  EXPECT_STATUS(SMALL, btv_mesh_copy(mesh, pos, 3 * nv - 1, NULL, 0, NULL, 0));
  EXPECT_STATUS(SMALL, btv_mesh_copy(mesh, pos, 3 * nv, nor, 3 * nv - 1, NULL, 0));
  EXPECT_STATUS(SMALL, btv_mesh_copy(mesh, pos, 3 * nv, NULL, 0, tri, 3 * nt - 1));
  EXPECT_STATUS(NULLP, btv_mesh_counts(NULL, &nv, &nt));

  /* Samples on the exact surface. */
  spos = malloc(3 * NS * sizeof *spos);
  snor = malloc(3 * NS * sizeof *snor);
  EXPECT_OK(btv_mesh_sample(bt, mesh, iso, NS, 7, spos, 3 * NS, snor, 3 * NS));
  EXPECT_OK(btv_mesh_sample(bt, mesh, iso, NS, 7, spos, 3 * NS, NULL, 0));
  off_surface = 0;
  for (i = 0; i < NS; i++) {
    double value = 0.0;
    EXPECT_OK(btv_bt_value(bt, &spos[3 * i], &value));
    if (fabs(value - iso) > 1e-4) off_surface++;
  }
  CHECK(off_surface == 0);
  /* The exact Catmull-Rom reconstruction's own surface, seeded from the same mesh: on
     its level to 1e-9, and near the BT surface (the BT is a fit of it). */
  {
    btv_reconstruction *rec = NULL;
    size_t on_level = 0, near_bt = 0;
    EXPECT_OK(btv_reconstruction_new(vol, f, BTV_BOUNDARY_CLAMP, &rec));
    EXPECT_OK(btv_mesh_sample_surface(bt, mesh, iso, rec, NS, 7, spos, 3 * NS, snor, 3 * NS));
    for (i = 0; i < NS; i++) {
      double r = 0.0, g[3], b = 0.0;
      EXPECT_OK(btv_reconstruction_value_gradient(rec, &spos[3 * i], &r, g));
      EXPECT_OK(btv_bt_value(bt, &spos[3 * i], &b));
      if (fabs(r - iso) < 1e-9 * sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])) on_level++;
      if (fabs(b - iso) < 0.05) near_bt++;
    }
    CHECK(on_level == NS);
    CHECK(near_bt == NS);
    /* The same call with a NULL reconstruction is btv_mesh_sample. */
    EXPECT_OK(btv_mesh_sample_surface(bt, mesh, iso, NULL, NS, 7, spos, 3 * NS, NULL, 0));
    for (i = 0; i < NS; i++) {
      double value = 0.0;
      EXPECT_OK(btv_bt_value(bt, &spos[3 * i], &value));
      CHECK(fabs(value - iso) < 1e-6);
    }
    btv_reconstruction_free(rec);
  }
  EXPECT_STATUS(NULLP, btv_mesh_sample(NULL, mesh, iso, NS, 7, spos, 3 * NS, NULL, 0));
  EXPECT_STATUS(NULLP, btv_mesh_sample(bt, NULL, iso, NS, 7, spos, 3 * NS, NULL, 0));
  EXPECT_STATUS(NULLP, btv_mesh_sample(bt, mesh, iso, NS, 7, NULL, 3 * NS, NULL, 0));
  EXPECT_STATUS(INVAL, btv_mesh_sample(bt, mesh, iso, 0, 7, spos, 3 * NS, NULL, 0));
  EXPECT_STATUS(SMALL, btv_mesh_sample(bt, mesh, iso, NS, 7, spos, 3 * NS - 1, NULL, 0));
  EXPECT_STATUS(SMALL, btv_mesh_sample(bt, mesh, iso, NS, 7, spos, 3 * NS, snor, 3));

  /* An iso outside the range gives an empty mesh, which cannot be sampled. */
  EXPECT_OK(btv_mesh_extract(bt, 1000.0, 2, &empty));
  EXPECT_OK(btv_mesh_counts(empty, &nv, &nt));
  CHECK(nv == 0 && nt == 0);
  EXPECT_STATUS(INVAL, btv_mesh_sample(bt, empty, 1000.0, NS, 7, spos, 3 * NS, NULL, 0));
  btv_mesh_free(empty);
  empty = NULL;

  /* Boxes of cubes: two halves along x hold all the triangles between them. */
  {
    btv_bt_info info;
    btv_mesh *half = NULL;
    size_t lo[3] = {0, 0, 0}, hi[3], mid, hv = 0, ht = 0, total = 0, whole_v = 0, whole_t = 0;
    EXPECT_OK(btv_bt_get_info(bt, &info));
    memcpy(hi, info.cubes, sizeof hi);
    EXPECT_OK(btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &whole_v, &whole_t));
    btv_mesh_free(half);
    half = NULL;
    mid = info.cubes[0] / 2;
    hi[0] = mid;
    EXPECT_OK(btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &hv, &ht));
    total += ht;
    CHECK(ht > 0 && ht < whole_t && hv < whole_v);
    btv_mesh_free(half);
    half = NULL;
    lo[0] = mid;
    hi[0] = info.cubes[0];
    EXPECT_OK(btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &hv, &ht));
    total += ht;
    CHECK(total == whole_t);
    btv_mesh_free(half);
    half = NULL;
    lo[0] = hi[0] = mid; /* an empty box */
    EXPECT_OK(btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &hv, &ht));
    CHECK(hv == 0 && ht == 0);
    btv_mesh_free(half);
    half = NULL;
    lo[0] = 0;
    hi[0] = info.cubes[0] + 1;
    EXPECT_STATUS(INVAL, btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    lo[0] = 3;
    hi[0] = 2;
    EXPECT_STATUS(INVAL, btv_mesh_extract_box(bt, iso, 2, lo, hi, &half));
    lo[0] = 0;
    hi[0] = info.cubes[0];
    EXPECT_STATUS(INVAL, btv_mesh_extract_box(bt, NAN, 2, lo, hi, &half));
    EXPECT_STATUS(INVAL, btv_mesh_extract_box(bt, iso, 9, lo, hi, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_box(NULL, iso, 2, lo, hi, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_box(bt, iso, 2, NULL, hi, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_box(bt, iso, 2, lo, NULL, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_box(bt, iso, 2, lo, hi, NULL));
    CHECK(half == NULL);
  }

  /* Error-driven meshes: the default (subdivisions 0) is btv_mesh_extract_tolerance at
     the default tolerance; a finer tolerance gives more triangles, every vertex on the
     surface; boxes add up; bad tolerances are refused. */
  {
    btv_defaults d;
    btv_bt_info info;
    btv_mesh *a = NULL, *b = NULL, *fine = NULL, *half = NULL;
    size_t av = 0, at = 0, bv = 0, bt_ = 0, fv = 0, ft = 0, hv = 0, ht = 0, total = 0, i;
    size_t lo[3] = {0, 0, 0}, hi[3];
    EXPECT_OK(btv_get_defaults(&d));
    EXPECT_OK(btv_bt_get_info(bt, &info));
    EXPECT_OK(btv_mesh_extract(bt, iso, 0, &a));
    EXPECT_OK(btv_mesh_extract_tolerance(bt, iso, d.mesh_tolerance, NULL, NULL, &b));
    EXPECT_OK(btv_mesh_counts(a, &av, &at));
    EXPECT_OK(btv_mesh_counts(b, &bv, &bt_));
    CHECK(at > 0 && at == bt_ && av == bv);
    EXPECT_OK(btv_mesh_extract_tolerance(bt, iso, d.mesh_tolerance / 4.0, NULL, NULL, &fine));
    EXPECT_OK(btv_mesh_counts(fine, &fv, &ft));
    CHECK(ft > at);
    {
      double *pos = (double *)malloc(3 * fv * sizeof(double));
      EXPECT_OK(btv_mesh_copy(fine, pos, 3 * fv, NULL, 0, NULL, 0));
      for (i = 0; i < fv; i += 7) {
        double value = 0.0;
        EXPECT_OK(btv_bt_value(bt, &pos[3 * i], &value));
        CHECK(fabs(value - iso) < 1e-6);
      }
      free(pos);
    }
    memcpy(hi, info.cubes, sizeof hi);
    hi[1] = info.cubes[1] / 2;
    EXPECT_OK(btv_mesh_extract_tolerance(bt, iso, d.mesh_tolerance, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &hv, &ht));
    total += ht;
    btv_mesh_free(half);
    half = NULL;
    lo[1] = hi[1];
    hi[1] = info.cubes[1];
    EXPECT_OK(btv_mesh_extract_tolerance(bt, iso, d.mesh_tolerance, lo, hi, &half));
    EXPECT_OK(btv_mesh_counts(half, &hv, &ht));
    total += ht;
    CHECK(total == at);
    btv_mesh_free(half);
    half = NULL;
    EXPECT_STATUS(INVAL, btv_mesh_extract_tolerance(bt, iso, 0.0, NULL, NULL, &half));
    EXPECT_STATUS(INVAL, btv_mesh_extract_tolerance(bt, iso, -1.0, NULL, NULL, &half));
    EXPECT_STATUS(INVAL, btv_mesh_extract_tolerance(bt, iso, NAN, NULL, NULL, &half));
    EXPECT_STATUS(INVAL, btv_mesh_extract_tolerance(bt, iso, INFINITY, NULL, NULL, &half));
    EXPECT_STATUS(INVAL, btv_mesh_extract_tolerance(bt, NAN, 0.1, NULL, NULL, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_tolerance(bt, iso, 0.1, lo, NULL, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_tolerance(bt, iso, 0.1, NULL, hi, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_tolerance(NULL, iso, 0.1, NULL, NULL, &half));
    EXPECT_STATUS(NULLP, btv_mesh_extract_tolerance(bt, iso, 0.1, NULL, NULL, NULL));
    CHECK(half == NULL);
    btv_mesh_free(a);
    btv_mesh_free(b);
    btv_mesh_free(fine);
  }

  EXPECT_STATUS(NULLP, btv_mesh_extract(NULL, iso, 0, &empty));
  EXPECT_STATUS(NULLP, btv_mesh_extract(bt, iso, 0, NULL));
  EXPECT_STATUS(INVAL, btv_mesh_extract(bt, NAN, 0, &empty));
  EXPECT_STATUS(INVAL, btv_mesh_extract(bt, iso, 9, &empty));
  CHECK(empty == NULL);

  free(pos);
  free(nor);
  free(tri);
  free(spos);
  free(snor);
  btv_mesh_free(mesh);
  btv_bt_free(bt);
  btv_filter_free(f);
  btv_volume_free(vol);
}

/* ---- misc ------------------------------------------------------------------------- */

static void test_misc(void) {
  const char *v = btv_version();
  CHECK(v != NULL && strlen(v) >= 5 && strchr(v, '.') != NULL);
  CHECK(strcmp(btv_status_name(BTV_STATUS_OK), "BTV_STATUS_OK") == 0);
  CHECK(strcmp(btv_status_name(BTV_STATUS_NULL_POINTER), "BTV_STATUS_NULL_POINTER") == 0);
  CHECK(strcmp(btv_status_name(BTV_STATUS_INTERNAL), "BTV_STATUS_INTERNAL") == 0);
  /* Statuses have fixed values. */
  CHECK(BTV_STATUS_OK == 0 && BTV_STATUS_BUFFER_TOO_SMALL == 4 && BTV_STATUS_INTERNAL == 10);
  /* btvol's defaults: the prefiltered B-spline, interpolating, refinement 1, clamp. */
  {
    btv_defaults d;
    memset(&d, 0xff, sizeof d);
    EXPECT_OK(btv_get_defaults(&d));
    CHECK(d.kernel.kind == BTV_KERNEL_TYPE_PREFILTERED_BSPLINE && d.kernel.fit == BTV_FIT_MODE_INTERPOLATE);
    CHECK(d.kernel.refinement == 1 && d.boundary == BTV_BOUNDARY_CLAMP && d.mesh_subdivisions == 0);
    CHECK(d.mesh_tolerance > 0.0 && d.mesh_tolerance < 0.5);
    CHECK(d.kernel.sigma > 0 && d.kernel.radius >= 1 && fabs(d.kernel.b - 1.0 / 3.0) < 1e-12);
    CHECK(d.surface_color[0] > d.background[0] && d.background[2] < 0.5f);
    EXPECT_STATUS(NULLP, btv_get_defaults(NULL));
  }
  /* free(NULL) is a no-op for every handle. */
  btv_volume_free(NULL);
  btv_filter_free(NULL);
  btv_bt_free(NULL);
  btv_mesh_free(NULL);
  /* The message is per failed call, cleared by the next success. */
  EXPECT_STATUS(NULLP, btv_volume_info(NULL, NULL, NULL));
  CHECK(strstr(btv_last_error_message(), "volume") != NULL);
  {
    btv_volume *vol = NULL;
    EXPECT_OK(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 4, &vol));
    CHECK(btv_last_error_message()[0] == '\0');
    btv_volume_free(vol);
  }
}

int main(void) {
  printf("btvol %s C API test\n", btv_version());
  test_misc();
  test_volumes();
  test_filters();
  test_bt();
  test_render();
  test_mesh();
  printf("%d checks, %d failed\n", g_checks, g_failures);
  return g_failures == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
