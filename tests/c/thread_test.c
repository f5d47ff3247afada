/* One BT Volume used from several threads at once through the C API (pthreads): CPU
 * renders, meshes and point queries running concurrently must give exactly the
 * results of the same calls made one after another, error messages stay per thread,
 * and one GPU renderer shared by the threads (calls serialised inside) gives its
 * serial image. Built with -std=c99 -Wall -Wextra -Werror -pedantic; also under
 * ASan/UBSan (ctest -L sanitize). BTVOL_TEST_NO_GPU=1 leaves the GPU out. */

#define _POSIX_C_SOURCE 200809L

#include "btvol.h"

#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { THREADS = 4, ROUNDS = 3, W = 48, H = 40, N = 12 };

static btv_bt *g_bt;
static btv_gpu_renderer *g_gpu;
static btv_camera g_cams[2];
static btv_iso_level g_levels[2];
static uint8_t g_ref_rgba[2][4 * W * H];
static float g_ref_depth[2][W * H];
static uint8_t g_ref_gpu[4 * W * H];
static size_t g_ref_npos;
static double *g_ref_pos;
static double g_ref_values[64];
static int g_failures = 0;
static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;

static void failure(int thread, const char *what) {
  pthread_mutex_lock(&g_lock);
  fprintf(stderr, "thread %d: %s\n", thread, what);
  g_failures++;
  pthread_mutex_unlock(&g_lock);
}

static void must(btv_status s, const char *what) {
  if (s != BTV_STATUS_OK) {
    fprintf(stderr, "%s failed: %s: %s\n", what, btv_status_name((int)s),
            btv_last_error_message());
    exit(2);
  }
}

static void point(int i, double p[3]) {
  p[0] = 0.37 * i;
  p[1] = 0.21 * (i % 11);
  p[2] = 0.5 + 0.13 * (i % 7);
}

/* The mesh positions of `bt` at the first level, in a new array (its length in *n). */
static double *mesh_positions(size_t *n) {
  btv_mesh *m = NULL;
  size_t nv = 0;
  double *pos;
  if (btv_mesh_extract(g_bt, g_levels[0].value, 2, &m) != BTV_STATUS_OK) return NULL;
  btv_mesh_counts(m, &nv, NULL);
  pos = malloc(3 * nv * sizeof *pos + 1);
  if (pos && btv_mesh_copy(m, pos, 3 * nv, NULL, 0, NULL, 0) != BTV_STATUS_OK) {
    free(pos);
    pos = NULL;
  }
  btv_mesh_free(m);
  *n = 3 * nv;
  return pos;
}

static void *worker(void *arg) {
  int id = (int)(intptr_t)arg, r, i;
  uint8_t *rgba = malloc(4 * W * H);
  float *depth = malloc(sizeof(float) * W * H);
  char msg[256];
  if (!rgba || !depth) {
    failure(id, "out of memory");
    return NULL;
  }
  for (r = 0; r < ROUNDS; r++) {
    int k = (id + r) % 2;
    size_t n = 0;
    double *pos;
    /* CPU render of the shared BT Volume. */
    if (btv_render_cpu(g_bt, &g_cams[k], g_levels, 2, NULL, rgba, 4 * W * H, depth, W * H) !=
        BTV_STATUS_OK)
      failure(id, btv_last_error_message());
    else if (memcmp(rgba, g_ref_rgba[k], 4 * W * H) != 0 ||
             memcmp(depth, g_ref_depth[k], sizeof(float) * W * H) != 0)
      failure(id, "a concurrent CPU render differs from the serial one");
    /* An error on this thread keeps its own message while the others succeed. */
    if (btv_mesh_extract(g_bt, NAN, 0, NULL) != BTV_STATUS_NULL_POINTER)
      failure(id, "expected NULL_POINTER");
    snprintf(msg, sizeof msg, "%s", btv_last_error_message());
    if (strstr(msg, "NULL") == NULL) failure(id, "error message lost or overwritten");
    /* Mesh and point queries. */
    pos = mesh_positions(&n);
    if (!pos || n != g_ref_npos || memcmp(pos, g_ref_pos, n * sizeof *pos) != 0)
      failure(id, "a concurrent mesh differs from the serial one");
    free(pos);
    for (i = 0; i < N; i++) {
      double p[3], v = 0;
      point(i + id, p);
      if (btv_bt_value(g_bt, p, &v) != BTV_STATUS_OK || v != g_ref_values[i + id])
        failure(id, "a concurrent value differs");
    }
    /* The shared GPU renderer: calls are serialised inside. */
    if (g_gpu) {
      if (btv_gpu_render(g_gpu, &g_cams[0], g_levels, 2, NULL, rgba, 4 * W * H, NULL, 0) !=
          BTV_STATUS_OK)
        failure(id, btv_last_error_message());
      else if (memcmp(rgba, g_ref_gpu, 4 * W * H) != 0)
        failure(id, "a concurrent GPU render differs from the serial one");
    }
  }
  free(rgba);
  free(depth);
  return NULL;
}

int main(void) {
  btv_volume *vol = NULL;
  btv_filter *filter = NULL;
  btv_gpu_context *ctx = NULL;
  btv_kernel_desc k = {BTV_KERNEL_TYPE_CATMULL_ROM, 0, 0, 1.0, 2, BTV_FIT_MODE_INTERPOLATE, 1};
  const double v0[3] = {-1, -0.4, -0.6}, v1[3] = {0.3, 1, -0.2}, up[3] = {0, 0, 1};
  pthread_t th[THREADS];
  int i;
  must(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 20, &vol), "synthetic volume");
  must(btv_filter_new(&k, &filter), "filter");
  must(btv_convolve(vol, filter, NULL, &g_bt), "convolve");
  must(btv_camera_frame(g_bt, v0, up, 0, W, H, &g_cams[0]), "camera 0");
  must(btv_camera_frame(g_bt, v1, up, 1, W, H, &g_cams[1]), "camera 1");
  g_levels[0].value = 60.0;
  g_levels[0].color[0] = 1.0f;
  g_levels[0].color[1] = 0.8f;
  g_levels[0].color[2] = 0.2f;
  g_levels[0].opacity = 0.5f;
  g_levels[1] = g_levels[0];
  g_levels[1].value = 120.0;
  g_levels[1].opacity = 1.0f;
  /* Serial references. */
  for (i = 0; i < 2; i++)
    must(btv_render_cpu(g_bt, &g_cams[i], g_levels, 2, NULL, g_ref_rgba[i], 4 * W * H,
                        g_ref_depth[i], W * H),
         "serial render");
  g_ref_pos = mesh_positions(&g_ref_npos);
  if (!g_ref_pos || g_ref_npos == 0) {
    fprintf(stderr, "serial mesh failed\n");
    return 2;
  }
  for (i = 0; i < N + THREADS; i++) {
    double p[3];
    point(i, p);
    must(btv_bt_value(g_bt, p, &g_ref_values[i]), "serial value");
  }
  if (!getenv("BTVOL_TEST_NO_GPU") && btv_gpu_context_new(&ctx) == BTV_STATUS_OK &&
      btv_gpu_renderer_new(ctx, g_bt, &g_gpu) == BTV_STATUS_OK) {
    must(btv_gpu_render(g_gpu, &g_cams[0], g_levels, 2, NULL, g_ref_gpu, 4 * W * H, NULL, 0),
         "serial GPU render");
  } else {
    g_gpu = NULL;
    printf("threads: no GPU (%s): GPU renderer not shared\n",
           getenv("BTVOL_TEST_NO_GPU") ? "BTVOL_TEST_NO_GPU is set" : btv_last_error_message());
  }
  for (i = 0; i < THREADS; i++)
    if (pthread_create(&th[i], NULL, worker, (void *)(intptr_t)i) != 0) {
      fprintf(stderr, "pthread_create failed\n");
      return 2;
    }
  for (i = 0; i < THREADS; i++) pthread_join(th[i], NULL);
  printf("threads: %d threads x %d rounds (CPU render, mesh, %d values%s): %d failures\n",
         THREADS, ROUNDS, N, g_gpu ? ", GPU render" : "", g_failures);
  btv_gpu_renderer_free(g_gpu);
  btv_gpu_context_free(ctx);
  free(g_ref_pos);
  btv_bt_free(g_bt);
  btv_filter_free(filter);
  btv_volume_free(vol);
  return g_failures == 0 ? 0 : 1;
}
