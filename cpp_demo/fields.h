// Analytic test fields on [-1, 1]^3 whose isosurface is known exactly: value and
// gradient everywhere, and for the sphere and the torus the distance to the surface in
// closed form (what distance.h is tested against).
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
  /// Gradient at a world point.
  virtual Vec3 gradient(const Vec3& p) const = 0;
  /// The distance from `p` to the isosurface `value == iso` in closed form, or -1 where
  /// the field has none (distance.h measures it then).
  virtual double closedFormDistance(const Vec3&) const { return -1.0; }
};

/// |p|: the sphere of radius `r`.
struct Sphere : Field {
  double r;
  explicit Sphere(double radius = 0.6) : r(radius) {
    name = "sphere";
    iso = radius;
  }
  double value(const Vec3& p) const override { return std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]); }
  Vec3 gradient(const Vec3& p) const override {
    const double n = value(p);
    if (n == 0) return {0, 0, 0};
    return {p[0] / n, p[1] / n, p[2] / n};
  }
  double closedFormDistance(const Vec3& p) const override { return std::fabs(value(p) - r); }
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
  Vec3 gradient(const Vec3& p) const override {
    const double rho = std::sqrt(p[0] * p[0] + p[1] * p[1]);
    const double v = value(p);
    if (rho == 0 || v == 0) return {0, 0, 0};
    const double q = rho - big;
    return {q * p[0] / (rho * v), q * p[1] / (rho * v), p[2] / v};
  }
  double closedFormDistance(const Vec3& p) const override { return std::fabs(value(p) - small); }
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
  Vec3 gradient(const Vec3& p) const override {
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
};

}  // namespace fields

#endif  // BTVOL_DEMO_FIELDS_H
