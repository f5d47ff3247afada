//! The viewer's camera control, independent of any window: orbit, pan and zoom in
//! pixels of the view, reset, orthographic / perspective toggle, resizing.

use crate::btvolume::BtVolume;
use crate::render::camera::{add, dot, normalize, scale, sub};
use crate::render::{Camera, Projection};

/// Radians of orbit per pixel of drag (0.5 degree).
pub const ORBIT_PER_PIXEL: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// Zoom factor per scroll line (see [`ViewState::zoom_lines`]).
pub const ZOOM_PER_LINE: f64 = 1.1;

/// Resolution divisor of the coarse images drawn while the view moves.
pub const COARSE: u32 = 4;

/// Field of view of the perspective camera, degrees (that of [`Camera::framing`]).
pub const FOV: f64 = 30.0;

/// The initial view direction and up vector (those of the C++ demo).
pub const VIEW_DIR: [f64; 3] = [-1.0, -1.0, -1.0];
/// See [`VIEW_DIR`].
pub const VIEW_UP: [f64; 3] = [0.0, 0.0, 1.0];

/// The same camera at `1/s` of the resolution (at least 1 pixel per edge): the same rays
/// through the same image rectangle.
#[must_use]
pub fn scaled(c: &Camera, s: u32) -> Camera {
    Camera {
        width: (c.width / s).max(1),
        height: (c.height / s).max(1),
        ..*c
    }
}

/// The camera and what it needs to reset itself.
#[derive(Clone, Debug)]
pub struct ViewState {
    /// The current camera at full resolution.
    pub camera: Camera,
    bounds: ([f64; 3], [f64; 3]),
}

impl ViewState {
    /// The initial view of `bt` for a view of `size` pixels.
    #[must_use]
    pub fn new(bt: &BtVolume, size: [u32; 2], perspective: bool) -> Self {
        let bounds = bt.world_bounds();
        Self {
            camera: initial(bounds, size, perspective),
            bounds,
        }
    }

    /// Radius of the bounding sphere of the volume.
    fn radius(&self) -> f64 {
        let (lo, hi) = self.bounds;
        0.5 * dot(sub(hi, lo), sub(hi, lo)).sqrt()
    }

    /// True for a perspective camera.
    #[must_use]
    pub fn is_perspective(&self) -> bool {
        matches!(self.camera.projection, Projection::Perspective { .. })
    }

    /// Back to the initial view, keeping the projection kind and the size.
    pub fn reset(&mut self) {
        let size = [self.camera.width, self.camera.height];
        self.camera = initial(self.bounds, size, self.is_perspective());
    }

    /// Sets the view size in pixels (the world height of the view is kept).
    pub fn resize(&mut self, size: [u32; 2]) {
        self.camera.width = size[0].max(1);
        self.camera.height = size[1].max(1);
    }

    /// Orbits about the target for a drag of `(dx, dy)` pixels: the surface follows the
    /// pointer (dragging right turns its front to the right).
    pub fn orbit_pixels(&mut self, dx: f64, dy: f64) {
        self.camera = self
            .camera
            .orbit(-dx * ORBIT_PER_PIXEL, -dy * ORBIT_PER_PIXEL);
    }

    /// World units per pixel at the target.
    fn world_per_pixel(&self) -> f64 {
        let c = &self.camera;
        let h = match c.projection {
            Projection::Orthographic { height } => height,
            Projection::Perspective { fov_y_degrees } => {
                let d = dot(sub(c.target, c.eye), sub(c.target, c.eye)).sqrt();
                2.0 * d * (0.5 * fov_y_degrees.to_radians()).tan()
            }
        };
        h / c.height.max(1) as f64
    }

    /// Pans for a drag of `(dx, dy)` pixels: the surface follows the pointer.
    pub fn pan_pixels(&mut self, dx: f64, dy: f64) {
        let (r, u, _) = self.camera.basis();
        let s = self.world_per_pixel();
        let d = add(scale(r, -dx * s), scale(u, dy * s));
        self.camera.eye = add(self.camera.eye, d);
        self.camera.target = add(self.camera.target, d);
    }

    /// Zooms in by [`ZOOM_PER_LINE`] per line (`lines > 0`: wheel up, closer).
    pub fn zoom_lines(&mut self, lines: f64) {
        let f = ZOOM_PER_LINE.powf(-lines);
        let min_d = 1e-3 * self.radius();
        let c = &mut self.camera;
        match &mut c.projection {
            Projection::Orthographic { height } => *height *= f,
            Projection::Perspective { .. } => {
                let off = sub(c.eye, c.target);
                let d = dot(off, off).sqrt();
                let nd = (d * f).max(min_d);
                c.eye = add(c.target, scale(off, nd / d));
            }
        }
    }

    /// Switches between orthographic and perspective, keeping the size of what is at
    /// the target on screen.
    pub fn toggle_projection(&mut self) {
        let radius = self.radius();
        let c = &mut self.camera;
        let off = sub(c.eye, c.target);
        let d = dot(off, off).sqrt();
        let dir = normalize(off);
        let half = (0.5 * FOV.to_radians()).tan();
        match c.projection {
            Projection::Orthographic { height } => {
                let nd = 0.5 * height / half;
                c.projection = Projection::Perspective { fov_y_degrees: FOV };
                c.eye = add(c.target, scale(dir, nd));
            }
            Projection::Perspective { fov_y_degrees } => {
                let height = 2.0 * d * (0.5 * fov_y_degrees.to_radians()).tan();
                c.projection = Projection::Orthographic { height };
                // Orthographic rays start at the eye plane: keep it outside the volume.
                c.eye = add(c.target, scale(dir, d.max(3.0 * radius)));
            }
        }
    }
}

fn initial(bounds: ([f64; 3], [f64; 3]), size: [u32; 2], perspective: bool) -> Camera {
    let (lo, hi) = bounds;
    Camera::framing(
        lo,
        hi,
        VIEW_DIR,
        VIEW_UP,
        perspective,
        size[0].max(1),
        size[1].max(1),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{fit, FitOptions, Grid};
    use crate::WorldTransform;

    fn bt() -> BtVolume {
        fit(
            &|p| p[0],
            &Grid {
                transform: WorldTransform::default(),
                voxels: [4, 4, 4],
            },
            &FitOptions::default(),
        )
        .unwrap()
    }

    /// Where a world point lands in the image, in pixels (orthographic).
    fn project(c: &Camera, p: [f64; 3]) -> [f64; 2] {
        let (r, u, _) = c.basis();
        let Projection::Orthographic { height } = c.projection else {
            panic!("orthographic only")
        };
        let s = c.height as f64 / height;
        let d = sub(p, c.eye);
        [
            0.5 * c.width as f64 + dot(d, r) * s,
            0.5 * c.height as f64 - dot(d, u) * s,
        ]
    }

    #[test]
    fn drags_move_the_surface_with_the_pointer() {
        let mut v = ViewState::new(&bt(), [200, 100], false);
        let c0 = v.camera;
        let front = sub(c0.target, scale(c0.basis().2, 1.0));
        let p0 = project(&v.camera, front);
        v.pan_pixels(10.0, -5.0);
        let p1 = project(&v.camera, front);
        assert!((p1[0] - p0[0] - 10.0).abs() < 1e-9 && (p1[1] - p0[1] + 5.0).abs() < 1e-9);
        v.pan_pixels(-10.0, 5.0);
        // A point in front of the target moves right when dragging right.
        v.orbit_pixels(10.0, 0.0);
        let p2 = project(&v.camera, front);
        assert!(p2[0] > p0[0] + 1.0, "{p0:?} {p2:?}");
        v.orbit_pixels(-10.0, 0.0);
        v.orbit_pixels(0.0, 10.0);
        let p3 = project(&v.camera, front);
        assert!(p3[1] > p0[1] + 1.0, "{p0:?} {p3:?}");
        v.reset();
        assert_eq!(v.camera, c0);
    }

    #[test]
    fn zoom_and_projection_toggle_keep_the_scale() {
        let mut v = ViewState::new(&bt(), [200, 100], false);
        let Projection::Orthographic { height: h0 } = v.camera.projection else {
            panic!()
        };
        v.zoom_lines(1.0);
        let Projection::Orthographic { height: h1 } = v.camera.projection else {
            panic!()
        };
        assert!((h0 / h1 - ZOOM_PER_LINE).abs() < 1e-12);
        let wpp = v.world_per_pixel();
        v.toggle_projection();
        assert!(v.is_perspective());
        assert!((v.world_per_pixel() - wpp).abs() < 1e-9 * wpp);
        v.zoom_lines(-2.0);
        let wpp = v.world_per_pixel();
        v.toggle_projection();
        assert!(!v.is_perspective());
        assert!((v.world_per_pixel() - wpp).abs() < 1e-9 * wpp);
        assert!(v.camera.validate().is_ok());
    }
}
