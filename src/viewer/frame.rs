//! The `frame` line the viewer prints after each new image.

use super::{ColorKind, RenderPath, BACKGROUND};
use crate::render::{Camera, IsoLevel, NamedColorMap, Projection};

/// One image shown by the viewer, with what is needed to reproduce it.
#[derive(Clone, Debug)]
pub struct FrameInfo {
    /// Frame counter (1 = the first image).
    pub frame: u64,
    /// Full resolution, or the coarse image drawn while moving.
    pub full: bool,
    /// Which renderer.
    pub path: RenderPath,
    /// Where the image sits in the window: x, y, width, height in physical pixels
    /// (width and height are those of the full-resolution camera).
    pub rect: [u32; 4],
    /// The camera at full resolution.
    pub camera: Camera,
    /// The iso levels.
    pub levels: Vec<IsoLevel>,
    /// Milliseconds the render took.
    pub render_ms: f64,
    /// Milliseconds from the input that asked for this image to its presentation (0 when none).
    pub latency_ms: f64,
    /// Tetrahedra drawn (GPU) or active (CPU).
    pub tets: usize,
    /// Tetrahedra in the volume.
    pub total_tets: usize,
    /// How the image is coloured: kind, map and the map's value range (None: by the
    /// levels' colours). With a colouring, the levels are drawn white first.
    pub color: Option<(ColorKind, NamedColorMap, [f64; 2])>,
    /// Where the scalar bar and the orientation axes are drawn over the view, in window
    /// pixels as `rect` (None: not drawn).
    pub overlays: [Option<[u32; 4]>; 2],
}

impl FrameInfo {
    /// Fraction of tetrahedra culled.
    #[must_use]
    pub fn culled(&self) -> f64 {
        1.0 - self.tets as f64 / self.total_tets.max(1) as f64
    }

    /// The `frame` line printed on stdout: `key=value` fields separated by spaces, numbers
    /// in Rust's shortest round-trip form, vectors comma-separated, levels
    /// `value/r/g/b/opacity` separated by `;`, projection `orthographic:HEIGHT` or
    /// `perspective:FOV_Y_DEGREES`. Parsed back by [`FrameInfo::parse_camera`] and
    /// [`FrameInfo::parse_levels`].
    #[must_use]
    pub fn line(&self) -> String {
        let v = |a: [f64; 3]| format!("{},{},{}", a[0], a[1], a[2]);
        let c = &self.camera;
        let proj = match c.projection {
            Projection::Orthographic { height } => format!("orthographic:{height}"),
            Projection::Perspective { fov_y_degrees } => format!("perspective:{fov_y_degrees}"),
        };
        let levels: Vec<String> = self
            .levels
            .iter()
            .map(|l| {
                format!(
                    "{}/{}/{}/{}/{}",
                    l.value, l.color[0], l.color[1], l.color[2], l.opacity
                )
            })
            .collect();
        let b = BACKGROUND;
        let mut extra = String::new();
        if let Some((kind, map, r)) = self.color {
            extra += &format!(
                " color_by={} colormap={} color_range={},{}",
                kind.name(),
                map.name(),
                r[0],
                r[1]
            );
        }
        for (name, r) in ["bar", "axes"].iter().zip(self.overlays) {
            if let Some(r) = r {
                extra += &format!(" {name}={},{},{},{}", r[0], r[1], r[2], r[3]);
            }
        }
        format!(
            "frame={} res={} path={} rect={},{},{},{} size={}x{} eye={} target={} up={} \
             projection={proj} levels={} background={},{},{},{} render_ms={:.2} latency_ms={:.2} \
             tets={} total_tets={} culled={:.4}{extra}",
            self.frame,
            if self.full { "full" } else { "coarse" },
            self.path.name(),
            self.rect[0],
            self.rect[1],
            self.rect[2],
            self.rect[3],
            c.width,
            c.height,
            v(c.eye),
            v(c.target),
            v(c.up),
            levels.join(";"),
            b[0],
            b[1],
            b[2],
            b[3],
            self.render_ms,
            self.latency_ms,
            self.tets,
            self.total_tets,
            self.culled()
        )
    }

    /// The value of `key` in a `frame` line.
    #[must_use]
    pub fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
        line.split(' ')
            .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
    }

    /// A comma-separated field of a `frame` line as `N` numbers (`rect`, `bar`,
    /// `axes`, `color_range`).
    #[must_use]
    pub fn parse_numbers<T: std::str::FromStr, const N: usize>(
        line: &str,
        key: &str,
    ) -> Option<[T; N]> {
        let v: Vec<T> = Self::field(line, key)?
            .split(',')
            .map(|s| s.parse().ok())
            .collect::<Option<_>>()?;
        v.try_into().ok()
    }

    /// The full-resolution camera of a `frame` line.
    #[must_use]
    pub fn parse_camera(line: &str) -> Option<Camera> {
        let vec3 = |k: &str| -> Option<[f64; 3]> {
            let p: Vec<f64> = Self::field(line, k)?
                .split(',')
                .map(|s| s.parse().ok())
                .collect::<Option<_>>()?;
            p.try_into().ok()
        };
        let (w, h) = Self::field(line, "size")?.split_once('x')?;
        let (kind, val) = Self::field(line, "projection")?.split_once(':')?;
        let val: f64 = val.parse().ok()?;
        let projection = match kind {
            "orthographic" => Projection::Orthographic { height: val },
            "perspective" => Projection::Perspective { fov_y_degrees: val },
            _ => return None,
        };
        Some(Camera {
            eye: vec3("eye")?,
            target: vec3("target")?,
            up: vec3("up")?,
            projection,
            width: w.parse().ok()?,
            height: h.parse().ok()?,
        })
    }

    /// The iso levels of a `frame` line.
    #[must_use]
    pub fn parse_levels(line: &str) -> Option<Vec<IsoLevel>> {
        Self::field(line, "levels")?
            .split(';')
            .filter(|s| !s.is_empty())
            .map(|l| {
                let p: Vec<f64> = l
                    .split('/')
                    .map(|s| s.parse().ok())
                    .collect::<Option<_>>()?;
                (p.len() == 5).then(|| IsoLevel {
                    value: p[0],
                    color: [p[1] as f32, p[2] as f32, p[3] as f32],
                    opacity: p[4] as f32,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viewer::{first_levels, ViewState};

    #[test]
    fn frame_lines_round_trip() {
        let bt = crate::fit::fit(
            &|p| p[0] + p[1] * p[2],
            &crate::fit::Grid {
                transform: crate::WorldTransform::default(),
                voxels: [4, 4, 4],
            },
            &crate::fit::FitOptions::default(),
        )
        .unwrap();
        for persp in [false, true] {
            let view = ViewState::new(&bt, [321, 123], persp);
            let mut levels = first_levels(1.25);
            levels.push(IsoLevel {
                value: -0.1,
                color: [0.1, 0.2, 0.3],
                opacity: 0.4,
            });
            let info = FrameInfo {
                frame: 3,
                full: true,
                path: RenderPath::Cpu,
                rect: [1, 2, 321, 123],
                camera: view.camera.orbit(0.3, -0.2),
                levels: levels.clone(),
                render_ms: 1.0,
                latency_ms: 2.0,
                tets: 10,
                total_tets: 100,
                color: Some((ColorKind::Depth, NamedColorMap::CoolWarm, [0.5, 2.25])),
                overlays: [Some([5, 6, 7, 8]), None],
            };
            let line = info.line();
            assert_eq!(FrameInfo::parse_camera(&line), Some(info.camera));
            assert_eq!(FrameInfo::parse_levels(&line), Some(levels));
            assert_eq!(FrameInfo::field(&line, "culled"), Some("0.9000"));
            assert_eq!(FrameInfo::field(&line, "rect"), Some("1,2,321,123"));
            assert_eq!(FrameInfo::field(&line, "color_by"), Some("depth"));
            assert_eq!(FrameInfo::field(&line, "colormap"), Some("cool-warm"));
            assert_eq!(
                FrameInfo::parse_numbers(&line, "color_range"),
                Some([0.5, 2.25])
            );
            assert_eq!(
                FrameInfo::parse_numbers(&line, "bar"),
                Some([5u32, 6, 7, 8])
            );
            assert_eq!(FrameInfo::field(&line, "axes"), None);
        }
    }
}
