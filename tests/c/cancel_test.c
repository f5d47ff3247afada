/* Progress and cancellation through the C API (pthreads): the callback of
 * btv_set_progress_callback runs on the calling thread with non-decreasing fractions
 * ending at 1.0; a callback that cancels at once gets BTV_STATUS_CANCELLED before any
 * work; another thread cancels a convolution and a mesh extraction part way (the call
 * returns CANCELLED soon after, makes no handle and leaks nothing: this program also
 * runs under ASan/LeakSanitizer, ctest -L sanitize); a thread without a callback is
 * not affected. Built with -std=c99 -Wall -Wextra -Werror -pedantic. */

#define _POSIX_C_SOURCE 200809L

#include "btvol.h"

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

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

static void must(btv_status s, const char *what) {
  if (s != BTV_STATUS_OK) {
    fprintf(stderr, "%s failed: %s: %s\n", what, btv_status_name((int)s),
            btv_last_error_message());
    exit(2);
  }
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* What a callback saw. */
typedef struct {
  pthread_t caller;
  int calls, wrong_thread, backwards;
  double last;
  /* Set by the canceller thread; the callback returns it. */
  int stop;
  /* Set by the callback once a fraction above 0 was seen. */
  int started;
  int cancel_at_once;
} watch;

/* Guards every watch between the threads. */
static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;

static void watch_init(watch *w) {
  w->caller = pthread_self();
  w->calls = w->wrong_thread = w->backwards = 0;
  w->last = 0.0;
  w->stop = 0;
  w->started = 0;
  w->cancel_at_once = 0;
}

static int report(double fraction, void *user) {
  watch *w = user;
  int stop;
  pthread_mutex_lock(&g_lock);
  w->calls++;
  if (!pthread_equal(pthread_self(), w->caller)) w->wrong_thread++;
  if (fraction < w->last) w->backwards++;
  w->last = fraction;
  if (fraction > 0.0) w->started = 1;
  stop = w->stop || w->cancel_at_once;
  pthread_mutex_unlock(&g_lock);
  return stop;
}

/* Waits until the call has reported progress, then asks it to stop. */
static void *canceller(void *arg) {
  watch *w = arg;
  const struct timespec pause = {0, 5000000};
  for (;;) {
    int started;
    pthread_mutex_lock(&g_lock);
    started = w->started;
    if (started) w->stop = 1;
    pthread_mutex_unlock(&g_lock);
    if (started) return NULL;
    nanosleep(&pause, NULL);
  }
}

static btv_filter *catmull_rom(void) {
  btv_kernel_desc d = {0};
  btv_filter *f = NULL;
  d.kind = BTV_KERNEL_TYPE_CATMULL_ROM;
  d.radius = 2;
  d.fit = BTV_FIT_MODE_INTERPOLATE;
  d.refinement = 1;
  must(btv_filter_new(&d, &f), "btv_filter_new");
  return f;
}

/* A convolution of the whole lattice of bucky 128^3: about a second here. */
static btv_status convolve_big(btv_volume *vol, btv_filter *f, btv_bt **out) {
  btv_convolve_options o = {0};
  o.method = BTV_METHOD_LATTICE;
  return btv_convolve(vol, f, &o, out);
}

/* A thread with no callback convolves as usual while the main thread cancels. */
static void *plain_worker(void *arg) {
  btv_volume *vol = NULL;
  btv_bt *bt = NULL;
  btv_filter *f = catmull_rom();
  must(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 24, &vol), "synthetic");
  *(int *)arg = convolve_big(vol, f, &bt) == BTV_STATUS_OK && bt != NULL;
  btv_bt_free(bt);
  btv_filter_free(f);
  btv_volume_free(vol);
  return NULL;
}

int main(void) {
  btv_volume *small = NULL, *big = NULL;
  btv_filter *f = catmull_rom();
  btv_bt *bt = NULL, *never = NULL;
  btv_mesh *mesh = NULL, *never_mesh = NULL;
  pthread_t t, plain;
  watch w;
  int plain_ok = 0;
  double t0, took;
  printf("btvol %s cancellation test\n", btv_version());
  CHECK(BTV_STATUS_CANCELLED == 11);
  must(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 32, &small), "synthetic");
  must(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 128, &big), "synthetic");

  /* Reports on the calling thread, non-decreasing, ending at 1.0. */
  watch_init(&w);
  must(btv_set_progress_callback(report, &w), "btv_set_progress_callback");
  CHECK(convolve_big(big, f, &bt) == BTV_STATUS_OK && bt != NULL);
  CHECK(w.calls >= 3 && w.wrong_thread == 0 && w.backwards == 0 && w.last == 1.0);
  btv_bt_free(bt);
  bt = NULL;

  /* Cancelled before any work: CANCELLED, no handle, a message. */
  watch_init(&w);
  w.cancel_at_once = 1;
  CHECK(convolve_big(small, f, &never) == BTV_STATUS_CANCELLED && never == NULL);
  CHECK(btv_last_error_message()[0] != '\0');
  CHECK(w.calls == 1 && w.last == 0.0);

  /* Cancelled by another thread part way through a convolution, while a thread
   * without a callback convolves undisturbed. */
  watch_init(&w);
  pthread_create(&plain, NULL, plain_worker, &plain_ok);
  pthread_create(&t, NULL, canceller, &w);
  t0 = now();
  CHECK(convolve_big(big, f, &never) == BTV_STATUS_CANCELLED && never == NULL);
  took = now() - t0;
  pthread_join(t, NULL);
  pthread_join(plain, NULL);
  CHECK(plain_ok);
  CHECK(w.started && w.wrong_thread == 0);
  CHECK(w.last > 0.0 && w.last < 1.0);
  printf("convolution cancelled at %.0f%% after %.3f s\n", 100.0 * w.last, took);

  /* Part way through a mesh extraction. */
  btv_set_progress_callback(NULL, NULL);
  must(convolve_big(big, f, &bt), "btv_convolve");
  watch_init(&w);
  btv_set_progress_callback(report, &w);
  pthread_create(&t, NULL, canceller, &w);
  CHECK(btv_mesh_extract(bt, 100.0, 6, &never_mesh) == BTV_STATUS_CANCELLED);
  CHECK(never_mesh == NULL);
  pthread_join(t, NULL);
  CHECK(w.last > 0.0 && w.last < 1.0);
  printf("mesh cancelled at %.0f%%\n", 100.0 * w.last);

  /* Without the callback the same calls succeed. */
  btv_set_progress_callback(NULL, NULL);
  CHECK(btv_mesh_extract(bt, 100.0, 1, &mesh) == BTV_STATUS_OK && mesh != NULL);

  btv_mesh_free(mesh);
  btv_bt_free(bt);
  btv_filter_free(f);
  btv_volume_free(big);
  btv_volume_free(small);
  printf("%d checks, %d failed\n", g_checks, g_failures);
  return g_failures == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
