/* A program built outside btvol's tree against an installed btvol (find_package(btvol)
 * or pkg-config): it loads the library it was linked with, checks that library's
 * version against the one it expects (argv[1]), meshes the embedded bucky volume with
 * btvol's defaults and checks that the mesh's vertices lie on the BT isosurface. */
#include <btvol.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(const char *what, btv_status s) {
  fprintf(stderr, "consumer: %s: %s: %s\n", what, btv_status_name(s), btv_last_error_message());
  return 1;
}

int main(int argc, char **argv) {
  const double iso = 50.0;
  btv_defaults d;
  btv_volume *vol = NULL;
  btv_filter *filter = NULL;
  btv_bt *bt = NULL;
  btv_mesh *mesh = NULL;
  btv_convolve_options opts;
  size_t nv = 0, nt = 0, i, checked = 0;
  double *pos, worst = 0.0;
  btv_status s;

  if (argc > 1 && strcmp(argv[1], btv_version()) != 0) {
    fprintf(stderr, "consumer: linked btvol %s, expected %s\n", btv_version(), argv[1]);
    return 1;
  }
  if ((s = btv_get_defaults(&d)) != BTV_STATUS_OK) return fail("btv_get_defaults", s);
  if ((s = btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, 24, &vol)) != BTV_STATUS_OK)
    return fail("btv_volume_new_synthetic", s);
  if ((s = btv_filter_new(&d.kernel, &filter)) != BTV_STATUS_OK) return fail("btv_filter_new", s);
  opts.boundary = d.boundary;
  opts.method = BTV_METHOD_ON_DEMAND;
  opts.precision = BTV_PRECISION_F32;
  if ((s = btv_convolve(vol, filter, &opts, &bt)) != BTV_STATUS_OK) return fail("btv_convolve", s);
  if ((s = btv_mesh_extract(bt, iso, 0, &mesh)) != BTV_STATUS_OK) return fail("btv_mesh_extract", s);
  if ((s = btv_mesh_counts(mesh, &nv, &nt)) != BTV_STATUS_OK) return fail("btv_mesh_counts", s);
  if (nt < 1000) {
    fprintf(stderr, "consumer: only %zu triangles at iso %g\n", nt, iso);
    return 1;
  }
  pos = malloc(3 * nv * sizeof *pos);
  if (!pos) return 1;
  if ((s = btv_mesh_copy(mesh, pos, 3 * nv, NULL, 0, NULL, 0)) != BTV_STATUS_OK)
    return fail("btv_mesh_copy", s);
  for (i = 0; i < nv; i += 1 + nv / 500, checked++) {
    double v = 0.0;
    if ((s = btv_bt_value(bt, pos + 3 * i, &v)) != BTV_STATUS_OK) return fail("btv_bt_value", s);
    if (fabs(v - iso) > worst) worst = fabs(v - iso);
  }
  free(pos);
  btv_mesh_free(mesh);
  btv_bt_free(bt);
  btv_filter_free(filter);
  btv_volume_free(vol);
  printf("consumer (C): btvol %s, %zu triangles, %zu vertices checked, worst |f - iso| %.3g\n",
         btv_version(), nt, checked, worst);
  return worst < 1e-3 ? 0 : 1;
}
