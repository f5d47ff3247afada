// Analytic test fields on [-1, 1]^3 whose isosurface is known exactly, and the distance
// of a point to that surface: a sphere and a torus (distance fields, exact distance)
// and Marschner-Lobb (distance by Newton projection onto the level set).
#ifndef BTVOL_DEMO_FIELDS_H
#define BTVOL_DEMO_FIELDS_H

#include <array>
#include <cmath>
#include <string>

namespace fields {

using Vec3 = std::array<double, 3>;

struct Field {
  std::string name;
  double iso;
  virtual ~Field() = default;
  /// Field value at a world point.
  virtual double value(const Vec3& p) const = 0;
  /// Distance from `p` to the isosurface `value == iso`.
  virtual double distance(const Vec3& p) const = 0;
};

/// |p|: the sphere of radius `r`.
struct Sphere : Field {
  double r;
  explicit Sphere(double radius = 0.6) : r(radius) {
    name = "sphere";
    iso = radius;
  }
  double value(const Vec3& p) const override { return std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]); }
  double distance(const Vec3& p) const override { return std::fabs(value(p) - r); }
};

/// Distance to the circle of radius `big` in the xy plane: the torus of tube radius `small`.
struct Torus : Field {
  double big, small;
  Torus(double major = 0.55, double minor = 0.25) : big(major), small(minor) {
    name = "torus";
    iso = minor;
  }
  double value(const Vec3& p) const override {
    const double q = std::sqrt(p[0] * p[0] + p[1] * p[1]) - big;
    return std::sqrt(q * q + p[2] * p[2]);
  }
  double distance(const Vec3& p) const override { return std::fabs(value(p) - small); }
};

/// Marschner-Lobb (fM = 6, alpha = 0.25), iso 0.5.
struct MarschnerLobb : Field {
  double fm = 6.0, alpha = 0.25;
  MarschnerLobb() {
    name = "marschner-lobb";
    iso = 0.5;
  }
  double value(const Vec3& p) const override {
    const double pi = M_PI;
    const double r = std::sqrt(p[0] * p[0] + p[1] * p[1]);
    const double rho = std::cos(2 * pi * fm * std::cos(pi * r / 2));
    return (1 - std::sin(pi * p[2] / 2) + alpha * (1 + rho)) / (2 * (1 + alpha));
  }
  Vec3 gradient(const Vec3& p) const {
    const double pi = M_PI;
    const double r = std::sqrt(p[0] * p[0] + p[1] * p[1]);
    const double k = 1.0 / (2 * (1 + alpha));
    // d rho / d r
    const double drho =
        std::sin(2 * pi * fm * std::cos(pi * r / 2)) * 2 * pi * fm * (pi / 2) * std::sin(pi * r / 2);
    const double gx = r > 0 ? k * alpha * drho * p[0] / r : 0.0;
    const double gy = r > 0 ? k * alpha * drho * p[1] / r : 0.0;
    const double gz = -k * (pi / 2) * std::cos(pi * p[2] / 2);
    return {gx, gy, gz};
  }
  /// Newton steps along the analytic gradient onto the level set (each at most 0.01
  /// long, so a step cannot jump to another sheet); the distance moved.
  double distance(const Vec3& p0) const override {
    Vec3 p = p0;
    for (int it = 0; it < 200; it++) {
      const double d = value(p) - iso;
      if (std::fabs(d) < 1e-13) break;
      const Vec3 g = gradient(p);
      const double gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
      if (gg == 0) break;
      double t = d / gg;
      const double len = std::fabs(t) * std::sqrt(gg);
      if (len > 0.01) t *= 0.01 / len;
      for (int a = 0; a < 3; a++) p[a] -= t * g[a];
    }
    return std::sqrt((p[0] - p0[0]) * (p[0] - p0[0]) + (p[1] - p0[1]) * (p[1] - p0[1]) +
                     (p[2] - p0[2]) * (p[2] - p0[2]));
  }
};

}  // namespace fields

#endif  // BTVOL_DEMO_FIELDS_H
