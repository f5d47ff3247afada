// Tests of deviation.h: the closest-point distance against closed-form distances
// (points on spheres and tori offset from the test surfaces, inside and outside, up to
// two voxels away), the sampler of flat triangles, and the summary statistics.
#include "deviation.h"

#include <cstdio>
#include <cstdlib>

namespace {

int failures = 0;

void Expect(bool ok, const char* what, double got, double want) {
  if (!ok) {
    std::printf("FAIL %s: got %.17g, want %.17g\n", what, got, want);
    failures++;
  }
}

uint64_t state = 12345;
double Uniform() {  // splitmix64 in [0, 1)
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return double((z ^ (z >> 31)) >> 11) / double(1ull << 53);
}

// Points at known distances from `f`'s surface: `at(u, v, t)` is the point at signed
// offset t from the surface point of parameters (u, v), whose distance is |t|.
template <class At>
void CheckClosedForm(const fields::Field& f, double h, At at) {
  const deviation::SurfaceDistance dist(f, {-1, -1, -1}, {1, 1, 1}, h / 4);
  std::printf("%s: %lld reference points\n", f.name.c_str(), static_cast<long long>(dist.ReferencePoints()));
  double worst = 0;
  std::vector<fields::Vec3> pts;
  std::vector<double> want;
  for (int i = 0; i < 4000; i++) {
    const double t = (4 * Uniform() - 2) * h;  // within two voxels, either side
    pts.push_back(at(Uniform(), Uniform(), t));
    want.push_back(std::fabs(t));
  }
  const std::vector<double> got = dist.Distances(pts);
  for (size_t i = 0; i < pts.size(); i++) {
    worst = std::max(worst, std::fabs(got[i] - want[i]));
    // The closed form of the field agrees with the construction of the point.
    Expect(std::fabs(f.closedFormDistance(pts[i]) - want[i]) < 1e-12, "closed form", f.closedFormDistance(pts[i]),
           want[i]);
  }
  std::printf("  worst |distance - closed form| = %.3e voxel over %zu points\n", worst / h, pts.size());
  Expect(worst <= 1e-6 * h, "closest-point distance within 1e-6 voxel", worst / h, 1e-6);
  // The closest point lies on the surface and at that distance.
  fields::Vec3 c;
  const double d = dist(pts[0], &c);
  Expect(std::fabs(f.value(c) - f.iso) < 1e-9 * h, "closest point on the surface", f.value(c), f.iso);
  Expect(std::fabs(deviation::Dist(pts[0], c) - d) < 1e-15, "closest point at the distance", deviation::Dist(pts[0], c),
         d);
}

}  // namespace

int main() {
  const double h = 2.0 / 40;  // the voxel of a 41^3 field
  const double pi = M_PI;
  fields::Sphere sphere;
  CheckClosedForm(sphere, h, [&](double u, double v, double t) {
    const double z = 2 * u - 1, phi = 2 * pi * v, s = std::sqrt(1 - z * z), r = sphere.r + t;
    return fields::Vec3{r * s * std::cos(phi), r * s * std::sin(phi), r * z};
  });
  // A smaller sphere (radius 4 voxels): offsets of two voxels are half the radius.
  fields::Sphere small(4 * h);
  CheckClosedForm(small, h, [&](double u, double v, double t) {
    const double z = 2 * u - 1, phi = 2 * pi * v, s = std::sqrt(1 - z * z), r = small.r + t;
    return fields::Vec3{r * s * std::cos(phi), r * s * std::sin(phi), r * z};
  });
  fields::Torus torus;
  CheckClosedForm(torus, h, [&](double u, double v, double t) {
    const double a = 2 * pi * u, b = 2 * pi * v, r = torus.small + t;
    const double rho = torus.big + r * std::cos(b);
    return fields::Vec3{rho * std::cos(a), rho * std::sin(a), r * std::sin(b)};
  });

  // Marschner-Lobb has no closed form: the distance is at most the distance to any
  // reference point, and no reference point (h/4 apart) is much nearer than it.
  fields::MarschnerLobb ml;
  const deviation::SurfaceDistance mld(ml, {-1, -1, -1}, {1, 1, 1}, h / 4);
  for (int i = 0; i < 200; i++) {
    const fields::Vec3 p{1.8 * Uniform() - 0.9, 1.8 * Uniform() - 0.9, 1.8 * Uniform() - 0.9};
    fields::Vec3 c;
    const double d = mld(p, &c);
    Expect(std::fabs(ml.value(c) - ml.iso) < 1e-9, "ML closest point on the surface", ml.value(c), ml.iso);
    if (d > h) continue;
    // Brute force over a fine set of surface points near p: none nearer than d.
    fields::Vec3 q;
    for (int k = 0; k < 2000; k++) {
      const fields::Vec3 s{p[0] + (2 * Uniform() - 1) * 2 * d, p[1] + (2 * Uniform() - 1) * 2 * d,
                           p[2] + (2 * Uniform() - 1) * 2 * d};
      if (deviation::ProjectOntoLevel(ml, s, h / 4, 1e-14, &q) && deviation::Dist(p, q) < d - 1e-9 * h)
        Expect(false, "ML: a surface point nearer than the distance", deviation::Dist(p, q), d);
    }
  }

  // Statistics and the flat-triangle sampler.
  const deviation::Stats s = deviation::Summarize({4, 1, 3, 2});
  Expect(s.mean == 2.5 && s.max == 4 && s.p95 == 4 && std::fabs(s.rms - std::sqrt(7.5)) < 1e-15, "summary", s.mean,
         2.5);
  vtkNew<vtkPoints> pts;
  pts->InsertNextPoint(0, 0, 0);
  pts->InsertNextPoint(1, 0, 0);
  pts->InsertNextPoint(0, 1, 0);
  pts->InsertNextPoint(3, 0, 0);  // a second triangle, 4x the area
  pts->InsertNextPoint(3, 2, 0);
  pts->InsertNextPoint(1, 2, 0);
  vtkNew<vtkCellArray> polys;
  const vtkIdType a[3] = {0, 1, 2}, b[3] = {3, 4, 5};
  polys->InsertNextCell(3, a);
  polys->InsertNextCell(3, b);
  vtkNew<vtkPolyData> pd;
  pd->SetPoints(pts);
  pd->SetPolys(polys);
  const auto samples = deviation::SampleTriangles(pd, 20000, 3);
  size_t inFirst = 0;
  for (const auto& p : samples) inFirst += p[0] + p[1] <= 1 + 1e-12 && p[0] < 1 + 1e-12 && p[1] < 1 + 1e-12;
  // 1/5 of the points in the first triangle: 4000, binomial sd 57.
  Expect(std::fabs(double(inFirst) - 4000) < 4 * 57, "samples by area", double(inFirst), 4000);

  std::printf("%s\n", failures ? "FAILED" : "ok");
  return failures ? 1 : 0;
}
