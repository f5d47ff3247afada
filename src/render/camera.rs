//! Cameras: orthographic (the paper) and perspective, look-at, image size.

use crate::error::{invalid, Result};

/// A ray in world space with a unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: [f64; 3],
    /// Unit direction.
    pub dir: [f64; 3],
}

impl Ray {
    /// Point at distance `t` along the ray.
    #[inline]
    #[must_use]
    pub fn at(&self, t: f64) -> [f64; 3] {
        [
            self.origin[0] + t * self.dir[0],
            self.origin[1] + t * self.dir[1],
            self.origin[2] + t * self.dir[2],
        ]
    }
}

/// How the camera projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays; `height` is the world height of the view.
    Orthographic {
        /// World height of the image.
        height: f64,
    },
    /// Rays from the eye; `fov_y_degrees` is the vertical field of view.
    Perspective {
        /// Vertical field of view in degrees (0, 180).
        fov_y_degrees: f64,
    },
}

/// Largest image edge in pixels.
pub const MAX_IMAGE_EDGE: u32 = 32768;

/// A look-at camera with its image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (for orthographic: a point on the image plane's centre line).
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Approximate up direction.
    pub up: [f64; 3],
    /// Projection.
    pub projection: Projection,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub(crate) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        a
    }
}

/// The rays of one camera with its view basis precomputed (see [`Camera::rays`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayGenerator {
    eye: [f64; 3],
    r: [f64; 3],
    u: [f64; 3],
    f: [f64; 3],
    width: f64,
    height: f64,
    aspect: f64,
    /// Half the image height: world units (orthographic) or `tan(fov / 2)`.
    scale: f64,
    orthographic: bool,
}

impl RayGenerator {
    /// The ray through image point `(x, y)` in pixels, as [`Camera::ray`].
    #[inline]
    #[must_use]
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        let nx = 2.0 * x / self.width - 1.0;
        let ny = 1.0 - 2.0 * y / self.height;
        let (r, u, s) = (self.r, self.u, self.scale);
        if self.orthographic {
            Ray {
                origin: add(
                    self.eye,
                    add(scale(r, nx * s * self.aspect), scale(u, ny * s)),
                ),
                dir: self.f,
            }
        } else {
            Ray {
                origin: self.eye,
                dir: normalize(add(
                    self.f,
                    add(scale(r, nx * s * self.aspect), scale(u, ny * s)),
                )),
            }
        }
    }
}

impl Camera {
    /// Checks sizes, finiteness, a non-degenerate view and projection parameters.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0
            || self.height == 0
            || self.width > MAX_IMAGE_EDGE
            || self.height > MAX_IMAGE_EDGE
        {
            return Err(invalid(format!(
                "image size {}x{} must be within 1..={MAX_IMAGE_EDGE}",
                self.width, self.height
            )));
        }
        let all = self.eye.iter().chain(&self.target).chain(&self.up);
        if all.clone().any(|v| !v.is_finite()) {
            return Err(invalid("camera eye, target and up must be finite"));
        }
        let f = sub(self.target, self.eye);
        if dot(f, f) == 0.0 {
            return Err(invalid("camera eye and target coincide"));
        }
        if !dot(f, f).is_finite() || !dot(self.up, self.up).is_finite() {
            return Err(invalid(
                "camera eye and target too far apart (or up too long): the view overflows",
            ));
        }
        let r = cross(normalize(f), normalize(self.up));
        if dot(r, r) < 1e-12 {
            return Err(invalid(
                "camera up is parallel to the view direction (or zero)",
            ));
        }
        match self.projection {
            Projection::Orthographic { height } if !(height.is_finite() && height > 0.0) => {
                Err(invalid(format!(
                    "orthographic height {height} must be finite and > 0"
                )))
            }
            Projection::Perspective { fov_y_degrees: f }
                if !(f.is_finite() && f > 0.0 && f < 180.0) =>
            {
                Err(invalid(format!(
                    "field of view {f} must be in (0, 180) degrees"
                )))
            }
            _ => Ok(()),
        }
    }

    /// Orthonormal basis (right, up, forward).
    #[must_use]
    pub fn basis(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let f = normalize(sub(self.target, self.eye));
        let r = normalize(cross(f, self.up));
        let u = cross(r, f);
        (r, u, f)
    }

    /// The ray through image point `(x, y)` in pixels; `(0, 0)` is the top-left corner
    /// of the image, pixel centres sit at half-integers. Depth along orthographic rays
    /// is measured from the plane through the eye.
    #[must_use]
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        self.rays().ray(x, y)
    }

    /// A generator of this camera's rays that computes the view basis once: its rays
    /// are exactly those of [`Camera::ray`].
    #[must_use]
    pub fn rays(&self) -> RayGenerator {
        let (r, u, f) = self.basis();
        let (w, h) = (self.width as f64, self.height as f64);
        let scale = match self.projection {
            Projection::Orthographic { height } => 0.5 * height,
            Projection::Perspective { fov_y_degrees } => (0.5 * fov_y_degrees.to_radians()).tan(),
        };
        RayGenerator {
            eye: self.eye,
            r,
            u,
            f,
            width: w,
            height: h,
            aspect: w / h,
            scale,
            orthographic: matches!(self.projection, Projection::Orthographic { .. }),
        }
    }

    /// Magnifies the view `factor` times (> 0) about the target: an orthographic
    /// camera's height shrinks, a perspective eye moves closer.
    pub fn zoom(&mut self, factor: f64) {
        match &mut self.projection {
            Projection::Orthographic { height } => *height /= factor,
            Projection::Perspective { .. } => {
                for k in 0..3 {
                    self.eye[k] = self.target[k] + (self.eye[k] - self.target[k]) / factor;
                }
            }
        }
    }

    /// A camera looking along `view_dir` that frames the box `(lo, hi)` with a small margin.
    #[must_use]
    pub fn framing(
        lo: [f64; 3],
        hi: [f64; 3],
        view_dir: [f64; 3],
        up: [f64; 3],
        perspective: bool,
        width: u32,
        height: u32,
    ) -> Camera {
        let center = scale(add(lo, hi), 0.5);
        let radius = 0.5 * dot(sub(hi, lo), sub(hi, lo)).sqrt();
        let dir = normalize(view_dir);
        let aspect = (width as f64 / height.max(1) as f64).min(1.0);
        let (projection, dist) = if perspective {
            let fov: f64 = 30.0;
            let half = (0.5 * fov.to_radians()).tan() * aspect;
            (
                Projection::Perspective { fov_y_degrees: fov },
                1.05 * radius / half.atan().sin(),
            )
        } else {
            (
                Projection::Orthographic {
                    height: 2.1 * radius / aspect,
                },
                3.0 * radius,
            )
        };
        Camera {
            eye: sub(center, scale(dir, dist)),
            target: center,
            up,
            projection,
            width,
            height,
        }
    }

    /// The same camera turned about its target: `yaw` about the up axis, then `pitch`
    /// about the right axis (radians).
    #[must_use]
    pub fn orbit(&self, yaw: f64, pitch: f64) -> Camera {
        let (r, u, _) = self.basis();
        let rot = |v: [f64; 3], axis: [f64; 3], a: f64| {
            let (s, c) = a.sin_cos();
            add(
                add(scale(v, c), scale(cross(axis, v), s)),
                scale(axis, dot(axis, v) * (1.0 - c)),
            )
        };
        let off = sub(self.eye, self.target);
        let off = rot(rot(off, u, yaw), r, pitch);
        let up = rot(u, r, pitch);
        Camera {
            eye: add(self.target, off),
            up,
            ..*self
        }
    }
}
