// How far a surface is from the true isosurface of an analytic field, measured as a
// referee would: the true closest-point distance (not a walk along the gradient), at
// points spread uniformly by area over the surface (not its vertices), so the figures
// do not depend on how finely a surface is meshed.
//
// SurfaceDistance: a dense set of points on the true surface (vtkFlyingEdges3D of the
// field sampled at a quarter of the data spacing, each vertex projected onto the level),
// held in a vtkStaticPointLocator. For a query point p, the nearest of them are refined
// into foot points (steps along the tangent plane, each projected back onto the level,
// taken only while the distance shrinks) and the smallest distance is kept.
#ifndef BTVOL_DEMO_DEVIATION_H
#define BTVOL_DEMO_DEVIATION_H

#include "fields.h"

#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkDoubleArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkIdList.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkStaticPointLocator.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <thread>
#include <vector>

namespace deviation {

using fields::Field;
using fields::Vec3;

inline double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double Dist(const Vec3& a, const Vec3& b) { return std::sqrt(Dot(Sub(a, b), Sub(a, b))); }

/// Projects `start` onto the level `f.iso`: Newton along the gradient, each step at most
/// `maxStep` long (so it cannot leap to another sheet), then bisection between the last
/// points seen on either side where Newton does not settle. A point is on the level
/// when its first-order distance |f - iso| / |grad f| is at most `tol`. False when the
/// level is not reached.
inline bool ProjectOntoLevel(const Field& f, const Vec3& start, double maxStep, double tol, Vec3* out) {
  Vec3 p = start, above{}, below{};
  bool haveAbove = false, haveBelow = false;
  for (int it = 0; it < 200; it++) {
    const double d = f.value(p) - f.iso;
    const Vec3 g = f.gradient(p);
    const double gg = Dot(g, g);
    if (std::fabs(d) <= tol * std::sqrt(gg)) {
      *out = p;
      return true;
    }
    if (d > 0) {
      above = p;
      haveAbove = true;
    } else {
      below = p;
      haveBelow = true;
    }
    if (haveAbove && haveBelow && it >= 20) break;
    if (gg == 0) break;
    double t = d / gg;
    const double len = std::fabs(t) * std::sqrt(gg);
    if (len > maxStep) t *= maxStep / len;
    for (int a = 0; a < 3; a++) p[a] -= t * g[a];
  }
  if (!haveAbove || !haveBelow) return false;
  for (int it = 0; it < 200; it++) {
    const Vec3 m{0.5 * (above[0] + below[0]), 0.5 * (above[1] + below[1]), 0.5 * (above[2] + below[2])};
    const double d = f.value(m) - f.iso;
    const Vec3 g = f.gradient(m);
    if (std::fabs(d) <= tol * std::sqrt(Dot(g, g)) || m == above || m == below) {
      *out = m;
      return std::fabs(d) <= tol * std::sqrt(Dot(g, g));
    }
    (d > 0 ? above : below) = m;
  }
  return false;
}

/// The true distance from points to the isosurface of an analytic field (see the top).
class SurfaceDistance {
 public:
  /// The surface inside the box [lo, hi] (padded by 8 steps, so that a foot point just
  /// outside the box is found too), with reference points `step` apart.
  SurfaceDistance(const Field& f, const Vec3& lo, const Vec3& hi, double step) : f_(f), step_(step) {
    int dims[3];
    Vec3 origin;
    const double pad = 8 * step;
    for (int a = 0; a < 3; a++) {
      origin[a] = lo[a] - pad;
      dims[a] = int(std::ceil((hi[a] - lo[a] + 2 * pad) / step)) + 1;
      if (dims[a] > 1024) throw std::runtime_error("SurfaceDistance: reference grid too large");
    }
    vtkNew<vtkDoubleArray> values;
    values->SetNumberOfTuples(vtkIdType(dims[0]) * dims[1] * dims[2]);
    double* v = values->GetPointer(0);
    for (int k = 0; k < dims[2]; k++)
      for (int j = 0; j < dims[1]; j++)
        for (int i = 0; i < dims[0]; i++)
          *v++ = f.value({origin[0] + step * i, origin[1] + step * j, origin[2] + step * k});
    vtkNew<vtkImageData> grid;
    grid->SetDimensions(dims);
    grid->SetSpacing(step, step, step);
    grid->SetOrigin(origin.data());
    grid->GetPointData()->SetScalars(values);
    Build(grid);
  }

  /// The same from the field already sampled on a fine grid (spacing `step` on every
  /// axis), for fields that are costly to sample point by point.
  SurfaceDistance(const Field& f, vtkImageData* fine, double step) : f_(f), step_(step) { Build(fine); }

  /// Reference points on the surface.
  vtkIdType ReferencePoints() const { return ref_->GetNumberOfPoints(); }

  /// The distance from `p` to the surface and, unless NULL, the closest point.
  double operator()(const Vec3& p, Vec3* closest = nullptr) const {
    vtkNew<vtkIdList> ids;
    locator_->FindClosestNPoints(kCandidates, p.data(), ids);
    std::vector<std::pair<double, Vec3>> starts;
    for (vtkIdType i = 0; i < ids->GetNumberOfIds(); i++) {
      Vec3 q;
      ref_->GetPoint(ids->GetId(i), q.data());
      starts.emplace_back(Dist(p, q), q);
    }
    std::sort(starts.begin(), starts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    double best = INFINITY;
    Vec3 bestPoint{};
    std::vector<Vec3> feet;
    for (const auto& [raw, q] : starts) {
      // Further than the nearest by two steps: another part of the surface than the
      // closest point. Within two steps of a foot point found: the same part.
      if (raw > starts[0].first + 2 * step_) break;
      if (std::any_of(feet.begin(), feet.end(), [&](const Vec3& x) { return Dist(x, q) < 2 * step_; })) continue;
      Vec3 x = q;
      const double d = Refine(p, &x);
      feet.push_back(x);
      if (d < best) {
        best = d;
        bestPoint = x;
      }
    }
    if (closest) *closest = bestPoint;
    return best;
  }

  /// The distances from many points, on every core.
  std::vector<double> Distances(const std::vector<Vec3>& pts) const {
    std::vector<double> out(pts.size());
    const size_t threads = std::max(1u, std::thread::hardware_concurrency());
    std::vector<std::thread> pool;
    for (size_t t = 0; t < threads; t++) {
      pool.emplace_back([&, t]() {
        for (size_t i = t; i < pts.size(); i += threads) out[i] = (*this)(pts[i]);
      });
    }
    for (auto& th : pool) th.join();
    return out;
  }

 private:
  static constexpr int kCandidates = 8;

  /// The reference points: vtkFlyingEdges3D of `grid`, each vertex projected onto the level.
  void Build(vtkImageData* grid) {
    tol_ = 1e-12 * step_;
    vtkNew<vtkFlyingEdges3D> fe;
    fe->SetInputData(grid);
    fe->SetValue(0, f_.iso);
    fe->ComputeNormalsOff();
    fe->ComputeScalarsOff();
    fe->Update();
    vtkPoints* raw = fe->GetOutput()->GetPoints();
    if (!raw || raw->GetNumberOfPoints() == 0) throw std::runtime_error("SurfaceDistance: the field has no surface");
    // Projected on every core (the field may be costly).
    std::vector<Vec3> in(size_t(raw->GetNumberOfPoints())), on(in.size());
    std::vector<char> ok(in.size());
    for (size_t i = 0; i < in.size(); i++) raw->GetPoint(vtkIdType(i), in[i].data());
    const size_t threads = std::max(1u, std::thread::hardware_concurrency());
    std::vector<std::thread> pool;
    for (size_t t = 0; t < threads; t++)
      pool.emplace_back([&, t]() {
        for (size_t i = t; i < in.size(); i += threads) ok[i] = ProjectOntoLevel(f_, in[i], step_, tol_, &on[i]);
      });
    for (auto& th : pool) th.join();
    vtkNew<vtkPoints> onLevel;
    onLevel->SetDataTypeToDouble();
    for (size_t i = 0; i < in.size(); i++)
      if (ok[i]) onLevel->InsertNextPoint(on[i].data());
    ref_ = vtkSmartPointer<vtkPolyData>::New();
    ref_->SetPoints(onLevel);
    locator_ = vtkSmartPointer<vtkStaticPointLocator>::New();
    locator_->SetDataSet(ref_);
    locator_->BuildLocator();
  }

  /// From `x` on the surface, the foot point of `p` nearby: steps along the tangent
  /// plane projected back onto the level, halved until the distance shrinks.
  double Refine(const Vec3& p, Vec3* x) const {
    double d = Dist(p, *x);
    for (int it = 0; it < 200; it++) {
      Vec3 n = f_.gradient(*x);
      const double nn = std::sqrt(Dot(n, n));
      if (nn == 0) break;
      for (double& c : n) c /= nn;
      const Vec3 px = Sub(p, *x);
      const double along = Dot(px, n);
      const Vec3 t{px[0] - along * n[0], px[1] - along * n[1], px[2] - along * n[2]};
      // A tangential residual e moves the distance by about e^2 / d: negligible here.
      if (std::sqrt(Dot(t, t)) <= 1e-9 * step_) break;
      bool moved = false;
      for (double alpha = 1; alpha > 1e-6; alpha *= 0.5) {
        Vec3 y;
        const Vec3 s{(*x)[0] + alpha * t[0], (*x)[1] + alpha * t[1], (*x)[2] + alpha * t[2]};
        if (ProjectOntoLevel(f_, s, step_, tol_, &y) && Dist(p, y) < d) {
          *x = y;
          d = Dist(p, y);
          moved = true;
          break;
        }
      }
      if (!moved) break;
    }
    return d;
  }

  const Field& f_;
  double step_, tol_;
  vtkSmartPointer<vtkPolyData> ref_;
  vtkSmartPointer<vtkStaticPointLocator> locator_;
};

/// Mean, RMS, 95th percentile and maximum of distances.
struct Stats {
  size_t points = 0;
  double mean = 0, rms = 0, p95 = 0, max = 0;
};

inline Stats Summarize(std::vector<double> d) {
  Stats s;
  s.points = d.size();
  if (d.empty()) return s;
  double sum = 0, sq = 0;
  for (double x : d) {
    sum += x;
    sq += x * x;
  }
  std::sort(d.begin(), d.end());
  s.mean = sum / double(d.size());
  s.rms = std::sqrt(sq / double(d.size()));
  s.p95 = d[std::min(d.size() - 1, size_t(std::ceil(0.95 * double(d.size()))) - 1)];
  s.max = d.back();
  return s;
}

/// `n` points uniform by area on the flat triangles of `pd` (deterministic for `seed`):
/// the surface of a marching cubes mesh is its triangles.
inline std::vector<Vec3> SampleTriangles(vtkPolyData* pd, size_t n, uint64_t seed) {
  std::vector<std::array<Vec3, 3>> tris;
  std::vector<double> cum;
  double total = 0;
  auto it = vtk::TakeSmartPointer(pd->GetPolys()->NewIterator());
  for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
    vtkIdType npts;
    const vtkIdType* ids;
    it->GetCurrentCell(npts, ids);
    if (npts != 3) continue;
    std::array<Vec3, 3> t;
    for (int k = 0; k < 3; k++) pd->GetPoint(ids[k], t[k].data());
    const Vec3 u = Sub(t[1], t[0]), v = Sub(t[2], t[0]);
    const Vec3 c{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    total += 0.5 * std::sqrt(Dot(c, c));
    tris.push_back(t);
    cum.push_back(total);
  }
  std::vector<Vec3> out;
  if (tris.empty()) return out;
  uint64_t state = seed ^ 0x9E3779B97F4A7C15ull;
  auto rnd = [&state]() {  // splitmix64 in [0, 1)
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return double((z ^ (z >> 31)) >> 11) / double(1ull << 53);
  };
  out.reserve(n);
  for (size_t i = 0; i < n; i++) {
    const double x = rnd() * total;
    size_t t = size_t(std::lower_bound(cum.begin(), cum.end(), x) - cum.begin());
    t = std::min(t, tris.size() - 1);
    const double su = std::sqrt(rnd()), v = rnd();
    const double wa = 1 - su, wb = su * (1 - v), wc = su * v;
    Vec3 p;
    for (int a = 0; a < 3; a++) p[a] = wa * tris[t][0][a] + wb * tris[t][1][a] + wc * tris[t][2][a];
    out.push_back(p);
  }
  return out;
}

}  // namespace deviation

#endif  // BTVOL_DEMO_DEVIATION_H
