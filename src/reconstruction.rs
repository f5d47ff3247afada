//! The exact kernel reconstruction `f(x) = sum_n v[n] h(x - n)` of a sampled volume,
//! which a convolved BT Volume approximates: its value and gradient at any point.
//!
//! It gives the *shading normals* (see [`Normals`]). The BT field is only C0: its
//! gradient jumps across tetrahedron faces, and normals taken from it show the cube
//! grid as a fine striation. The kernels' own reconstructions are C1 or smoother
//! (Catmull-Rom, Mitchell-Netravali, B-splines, Gaussian, Lanczos), so their gradient
//! at the exact BT hit point gives continuous normals, as marching cubes' interpolated
//! central differences do, without moving the surface.

use std::sync::Arc;

use ndarray::Array3;

use crate::kernel::Kernel;
use crate::volume::{Boundary, SampledVolume};

/// Which gradient gives the shading normal of a surface point (renderers, meshes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Normals {
    /// The gradient of the kernel reconstruction the BT Volume was convolved from, where
    /// it knows it (a BT Volume made by `convolve` with a separable kernel); else the
    /// BT field's own gradient. Continuous across faces for C1 kernels.
    #[default]
    Reconstruction,
    /// The BT field's own gradient: exact for the BT surface, C0 seams across faces.
    Bt,
}

/// A separable kernel's 1D profile with its constants worked out once: value and
/// derivative at any point (the GPU renderer evaluates the same formulas).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Profile {
    /// `max(0, 1 - |x|)`.
    Tent,
    /// The Mitchell-Netravali cubic `(b, c)` (B-spline: (1, 0), Catmull-Rom: (0, 1/2)).
    Mitchell {
        /// B.
        b: f64,
        /// C.
        c: f64,
    },
    /// `(exp(-x^2 / (2 sigma^2)) - tail) / norm` inside `|x| < radius`.
    Gaussian {
        /// Standard deviation.
        sigma: f64,
        /// Support radius.
        radius: f64,
        /// The Gaussian at the radius (subtracted, so the kernel ends at zero).
        tail: f64,
        /// Sum over the integers (so the kernel sums to 1).
        norm: f64,
    },
    /// `sinc(x) sinc(x / a)` inside `|x| < a`.
    Lanczos {
        /// Lobes.
        a: f64,
    },
}

impl Profile {
    /// The profile of a separable kernel other than the box; None for the rest.
    #[must_use]
    pub fn of(kernel: &Kernel) -> Option<Self> {
        Some(match *kernel {
            Kernel::Tent => Profile::Tent,
            Kernel::CubicBSpline | Kernel::PrefilteredBSpline => {
                Profile::Mitchell { b: 1.0, c: 0.0 }
            }
            Kernel::CatmullRom => Profile::Mitchell { b: 0.0, c: 0.5 },
            Kernel::MitchellNetravali { b, c } => Profile::Mitchell { b, c },
            Kernel::Gaussian { sigma, radius } => {
                let (tail, norm) = crate::kernel::gaussian_tail_norm(sigma, radius);
                Profile::Gaussian {
                    sigma,
                    radius: radius as f64,
                    tail,
                    norm,
                }
            }
            Kernel::Lanczos { a } => Profile::Lanczos { a: a as f64 },
            Kernel::Box | Kernel::Custom { .. } => return None,
        })
    }

    /// Value and derivative at `x`.
    #[inline]
    #[must_use]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let (mut w, mut d) = ([0.0], [0.0]);
        self.eval_taps(x, 0, &mut w, &mut d);
        (w[0], d[0])
    }

    /// Values and derivatives at `x - i` for the taps `i = first, first + 1, ...` (as
    /// many as `w` and `d` hold): one axis of a reconstruction, each profile's
    /// constants worked out once (products with reciprocals, no division per tap).
    #[inline]
    pub fn eval_taps(&self, x: f64, first: i64, w: &mut [f64], d: &mut [f64]) {
        /// `f` (value and derivative at `|x - i|`) on every tap, the derivative's sign
        /// turned for `x - i < 0`.
        #[inline(always)]
        fn each(x: f64, first: i64, w: &mut [f64], d: &mut [f64], f: impl Fn(f64) -> (f64, f64)) {
            for (k, (w, d)) in w.iter_mut().zip(d.iter_mut()).enumerate() {
                let t = x - (first + k as i64) as f64;
                let (v, dv) = f(t.abs());
                *w = v;
                *d = if t < 0.0 { -dv } else { dv };
            }
        }
        const SIXTH: f64 = 1.0 / 6.0;
        match *self {
            Profile::Tent => each(x, first, w, d, |a| {
                if a < 1.0 {
                    (1.0 - a, -1.0)
                } else {
                    (0.0, 0.0)
                }
            }),
            Profile::Mitchell { b, c } => {
                // Inner and outer pieces' coefficients, divided by 6.
                let (p3, p2, p0) = (
                    (12.0 - 9.0 * b - 6.0 * c) * SIXTH,
                    (-18.0 + 12.0 * b + 6.0 * c) * SIXTH,
                    (6.0 - 2.0 * b) * SIXTH,
                );
                let (q3, q2, q1, q0) = (
                    (-b - 6.0 * c) * SIXTH,
                    (6.0 * b + 30.0 * c) * SIXTH,
                    (-12.0 * b - 48.0 * c) * SIXTH,
                    (8.0 * b + 24.0 * c) * SIXTH,
                );
                each(x, first, w, d, |a| {
                    if a < 1.0 {
                        ((p3 * a + p2) * a * a + p0, (3.0 * p3 * a + 2.0 * p2) * a)
                    } else if a < 2.0 {
                        (
                            ((q3 * a + q2) * a + q1) * a + q0,
                            (3.0 * q3 * a + 2.0 * q2) * a + q1,
                        )
                    } else {
                        (0.0, 0.0)
                    }
                })
            }
            Profile::Gaussian {
                sigma,
                radius,
                tail,
                norm,
            } => {
                let (half_inv_var, inv_var, inv_norm) =
                    (0.5 / (sigma * sigma), 1.0 / (sigma * sigma), 1.0 / norm);
                each(x, first, w, d, |a| {
                    if a < radius {
                        let g = (-a * a * half_inv_var).exp();
                        ((g - tail).max(0.0) * inv_norm, -a * inv_var * g * inv_norm)
                    } else {
                        (0.0, 0.0)
                    }
                })
            }
            Profile::Lanczos { a: n } => {
                let inv_n = 1.0 / n;
                each(x, first, w, d, |a| {
                    if a < n {
                        let (s1, d1) = sinc_and_derivative(a);
                        let (s2, d2) = sinc_and_derivative(a * inv_n);
                        (s1 * s2, d1 * s2 + s1 * d2 * inv_n)
                    } else {
                        (0.0, 0.0)
                    }
                })
            }
        }
    }
}

/// `sinc(x) = sin(pi x) / (pi x)` and its derivative.
fn sinc_and_derivative(x: f64) -> (f64, f64) {
    let pi = std::f64::consts::PI;
    if x.abs() < 1e-4 {
        let p2 = pi * pi;
        (1.0 - p2 * x * x / 6.0, -p2 * x / 3.0)
    } else {
        let px = pi * x;
        let s = px.sin() / px;
        (s, (px.cos() - s) / x)
    }
}

/// Bytes of f32 samples on a grid of `dims`.
fn samples_bytes(dims: [usize; 3]) -> usize {
    dims.iter().fold(4usize, |b, &n| b.saturating_mul(n))
}

/// The samples a reconstruction reads: the volume's own, shared with it, or a copy
/// in a narrower type that holds every sample exactly (integer samples, as read from
/// uint8 or int16 files), for a reconstruction that outlives its volume. Every sample
/// reads as the same f32 either way.
#[derive(Clone, Debug)]
enum Samples {
    F32(Arc<Array3<f32>>),
    U8(Arc<Vec<u8>>),
    I16(Arc<Vec<i16>>),
}

/// A sample type the tap sums read (as f64, exactly).
trait TapSample: Copy + Into<f64> + Sync {}
impl TapSample for f32 {}
impl TapSample for u8 {}
impl TapSample for i16 {}

impl Samples {
    /// Bytes they take.
    fn bytes(&self) -> usize {
        match self {
            Samples::F32(a) => a.len() * 4,
            Samples::U8(v) => v.len(),
            Samples::I16(v) => v.len() * 2,
        }
    }
}

/// Calls `$f(data)` with the samples `$s` as a slice of their own type.
macro_rules! with_samples {
    ($s:expr, |$data:ident| $f:expr) => {
        match $s {
            Samples::F32(a) => {
                let $data = a.as_slice().expect("standard layout");
                $f
            }
            Samples::U8(v) => {
                let $data = &v[..];
                $f
            }
            Samples::I16(v) => {
                let $data = &v[..];
                $f
            }
        }
    };
}

/// The samples (prefiltered for the prefiltered B-spline), read beyond the grid by the
/// boundary rule, and the separable kernel of a convolution.
#[derive(Clone, Debug)]
pub struct Reconstruction {
    /// The volume's own samples, shared with it (no copy), or an exact narrow copy.
    samples: Samples,
    boundary: Boundary,
    pad: usize,
    dims: [usize; 3],
    kernel: Kernel,
    profile: Profile,
}

impl Reconstruction {
    /// The reconstruction of `samples` (already prefiltered where the kernel needs it)
    /// with `kernel` under `boundary`, reading the volume's samples where they are; None
    /// for kernels that are not separable and for the box (piecewise constant: no
    /// gradient).
    pub fn new(
        samples: &SampledVolume,
        kernel: &Kernel,
        boundary: Boundary,
    ) -> crate::Result<Option<Self>> {
        // The box's reconstruction is piecewise constant: no gradient to shade with.
        let Some(profile) = Profile::of(kernel) else {
            return Ok(None);
        };
        Ok(Some(Self {
            samples: Samples::F32(samples.shared_data()),
            boundary,
            pad: kernel.radius(),
            dims: samples.dims(),
            kernel: kernel.clone(),
            profile,
        }))
    }

    /// The exact reconstruction of `volume` with `kernel` under `boundary`, the field a
    /// BT Volume convolved from it with that kernel approximates (whatever the fit and
    /// refinement): for the prefiltered B-spline, the B-spline of the prefiltered
    /// coefficients. None where [`Self::new`] gives none.
    pub fn of_kernel(
        volume: &SampledVolume,
        kernel: &Kernel,
        boundary: Boundary,
    ) -> crate::Result<Option<Self>> {
        // The prefiltered B-spline's coefficients (the other kernels read the volume).
        if matches!(kernel, Kernel::PrefilteredBSpline) {
            crate::error::check_memory(samples_bytes(volume.dims()), "the kernel reconstruction")?;
            let coeffs = crate::convolve::prefilter_bspline(volume, boundary)?;
            Self::new(&coeffs, kernel, boundary)
        } else {
            Self::new(volume, kernel, boundary)
        }
    }

    /// The kernel.
    #[must_use]
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// Lengths (x, y, z) of the samples padded by [`Self::pad`] per side: the grid the
    /// GPU renderer reads.
    #[must_use]
    pub fn padded_dims(&self) -> [usize; 3] {
        self.dims.map(|n| n + 2 * self.pad)
    }

    /// Planes `first..first + count` (z) of the samples padded by [`Self::pad`] per side
    /// with the boundary rule, x fastest: a copy of just those planes (`TooLarge` when it
    /// cannot be allocated).
    pub fn padded_planes(&self, first: usize, count: usize) -> crate::Result<Vec<f32>> {
        use rayon::prelude::*;
        let len = self.padded_dims();
        let p = self.pad as isize;
        let at = |a: usize| -> Vec<Option<usize>> {
            (0..len[a])
                .map(|i| self.boundary.resolve(i as isize - p, self.dims[a]))
                .collect()
        };
        let (xs, ys, zs) = (at(0), at(1), at(2));
        let n = len[0].saturating_mul(len[1]).saturating_mul(count);
        let mut out = crate::error::try_zeroed(n, "the padded sample planes")?;
        let [nx, ny, _] = self.dims;
        with_samples!(&self.samples, |data| {
            out.par_chunks_mut(len[0]).enumerate().for_each(|(r, row)| {
                let (y, z) = (r % len[1], first + r / len[1]);
                if let (Some(sy), Some(Some(sz))) = (ys[y], zs.get(z)) {
                    let src = &data[(sz * ny + sy) * nx..][..nx];
                    for (o, x) in row.iter_mut().zip(&xs) {
                        *o = x.map_or(0.0, |sx| f64::from(src[sx]) as f32);
                    }
                }
            })
        });
        Ok(out)
    }

    /// Padding per side: the kernel radius.
    #[must_use]
    pub fn pad(&self) -> usize {
        self.pad
    }

    /// The kernel's 1D profile.
    #[must_use]
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// Samples per axis (x, y, z), without the padding.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Bytes of the samples it reads (shared with the volume it was made from, unless
    /// [narrowed](Self::narrowed)).
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        self.samples.bytes()
    }

    /// This reconstruction reading its own copy of the samples in the narrowest type
    /// that holds every one exactly (uint8 or int16; the same values, so the same
    /// results), for one that outlives its volume; None when they are not all such
    /// integers, or already narrow. `TooLarge` when the copy cannot be allocated.
    pub(crate) fn narrowed(&self) -> crate::Result<Option<Self>> {
        use rayon::prelude::*;
        let Samples::F32(a) = &self.samples else {
            return Ok(None);
        };
        let v = a.as_slice().expect("standard layout");
        // Integers (not -0) and their range.
        let (lo, hi, ints) = v
            .par_chunks(1 << 16)
            .map(|c| {
                c.iter().fold(
                    (f32::INFINITY, f32::NEG_INFINITY, true),
                    |(lo, hi, ok), &x| {
                        let int = x == x.trunc() && !(x == 0.0 && x.is_sign_negative());
                        (lo.min(x), hi.max(x), ok && int)
                    },
                )
            })
            .reduce(
                || (f32::INFINITY, f32::NEG_INFINITY, true),
                |a, b| (a.0.min(b.0), a.1.max(b.1), a.2 && b.2),
            );
        if !ints {
            return Ok(None);
        }
        let what = "the shading normals' copy of the samples";
        let samples = if lo >= 0.0 && hi <= 255.0 {
            let mut out = crate::error::try_with_capacity(v.len(), what)?;
            out.par_extend(v.par_iter().map(|&x| x as u8));
            Samples::U8(Arc::new(out))
        } else if lo >= -32768.0 && hi <= 32767.0 {
            let mut out = crate::error::try_with_capacity(v.len(), what)?;
            out.par_extend(v.par_iter().map(|&x| x as i16));
            Samples::I16(Arc::new(out))
        } else {
            return Ok(None);
        };
        Ok(Some(Self {
            samples,
            ..self.clone()
        }))
    }

    /// Value and gradient (per voxel unit) at `v` in voxel units (sample `n` at `n`),
    /// clamped into the sampled box.
    #[must_use]
    pub fn value_gradient_voxel(&self, v: [f64; 3]) -> (f64, [f64; 3]) {
        // The common kernel widths with the tap count known to the compiler (the same
        // sums in the same order).
        const MAX_TAPS: usize = 2 * crate::kernel::MAX_RADIUS;
        match 2 * self.pad {
            2 => self.value_gradient_taps::<2>(2, v),
            4 => self.value_gradient_taps::<4>(4, v),
            6 => self.value_gradient_taps::<6>(6, v),
            8 => self.value_gradient_taps::<8>(8, v),
            taps => self.value_gradient_taps::<MAX_TAPS>(taps, v),
        }
    }

    /// [`Self::value_gradient_voxel`] with `taps` (`2 pad`, at most `T`) taps per axis
    /// (tables of `T` entries: no more to set up than the kernel reads).
    #[inline(always)]
    fn value_gradient_taps<const T: usize>(&self, taps: usize, v: [f64; 3]) -> (f64, [f64; 3]) {
        let r = self.pad as i64;
        // Per axis, the sample each tap reads (by the boundary rule beyond the grid;
        // a tap outside under `Zero` reads sample 0 with weight 0).
        let mut at = [[0usize; T]; 3];
        let mut w = [[0f64; T]; 3];
        let mut d = [[0f64; T]; 3];
        for a in 0..3 {
            let n = self.dims[a];
            let x = if v[a].is_nan() {
                0.0
            } else {
                v[a].clamp(0.0, (n - 1) as f64)
            };
            let i0 = x.floor() as i64 - r + 1;
            self.profile
                .eval_taps(x, i0, &mut w[a][..taps], &mut d[a][..taps]);
            for k in 0..taps {
                match self.boundary.resolve((i0 + k as i64) as isize, n) {
                    Some(s) => at[a][k] = s,
                    None => (w[a][k], d[a][k]) = (0.0, 0.0),
                }
            }
        }
        with_samples!(&self.samples, |data| tap_sums(
            data, self.dims, taps, &at, &w, &d
        ))
    }
}

/// The value and gradient sums of [`Reconstruction::value_gradient_voxel`] over the
/// samples `data` (x fastest, `dims`): per axis, tap `k` reads sample `at[a][k]` with
/// weight `w[a][k]` and derivative weight `d[a][k]`.
#[inline(always)]
fn tap_sums<S: TapSample, const T: usize>(
    data: &[S],
    dims: [usize; 3],
    taps: usize,
    at: &[[usize; T]; 3],
    w: &[[f64; T]; 3],
    d: &[[f64; T]; 3],
) -> (f64, [f64; 3]) {
    let [nx, ny, _] = dims;
    // Inside the grid along x (the common case) the taps read a run of samples.
    let x0 = at[0][0];
    let run = (0..taps).all(|k| at[0][k] == x0 + k);
    let (mut f, mut gx, mut gy, mut gz) = (0.0, 0.0, 0.0, 0.0);
    for kz in 0..taps {
        let (mut fz, mut gxz, mut gyz) = (0.0, 0.0, 0.0);
        for ky in 0..taps {
            let row = &data[(at[2][kz] * ny + at[1][ky]) * nx..][..nx];
            let (mut s, mut ds) = (0.0, 0.0);
            if run {
                for ((&v, &a), &b) in row[x0..x0 + taps].iter().zip(&w[0]).zip(&d[0]) {
                    let v: f64 = v.into();
                    s += v * a;
                    ds += v * b;
                }
            } else {
                for k in 0..taps {
                    let v: f64 = row[at[0][k]].into();
                    s += v * w[0][k];
                    ds += v * d[0][k];
                }
            }
            fz += s * w[1][ky];
            gxz += ds * w[1][ky];
            gyz += s * d[1][ky];
        }
        f += fz * w[2][kz];
        gx += gxz * w[2][kz];
        gy += gyz * w[2][kz];
        gz += fz * d[2][kz];
    }
    (f, [gx, gy, gz])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::btvolume::WorldTransform;

    fn kernels() -> Vec<Kernel> {
        vec![
            Kernel::Tent,
            Kernel::CubicBSpline,
            Kernel::CatmullRom,
            Kernel::MitchellNetravali {
                b: 1.0 / 3.0,
                c: 1.0 / 3.0,
            },
            Kernel::Gaussian {
                sigma: 0.8,
                radius: 3,
            },
            Kernel::Lanczos { a: 3 },
        ]
    }

    #[test]
    fn profiles_match_the_kernels_and_their_derivatives() {
        for k in kernels() {
            let p = Profile::of(&k).unwrap();
            for i in -400..=400 {
                let x = i as f64 / 100.0 + 0.003;
                let h = 1e-6;
                let (v, d) = p.eval(x);
                assert!(
                    (v - k.profile(x).unwrap()).abs() < 1e-12,
                    "{}: h({x})",
                    k.name()
                );
                let fd = (p.eval(x + h).0 - p.eval(x - h).0) / (2.0 * h);
                assert!(
                    (fd - d).abs() < 1e-5,
                    "{}: h'({x}) = {d}, fd {fd}",
                    k.name()
                );
            }
        }
        assert!(Profile::of(&Kernel::Box).is_none());
    }

    #[test]
    fn gradient_matches_finite_differences_and_interpolates() {
        let vol = SampledVolume::from_fn([7, 6, 5], WorldTransform::default(), |p| {
            (0.7 * p[0]).sin() + 0.3 * p[1] * p[2] - 0.1 * p[2] * p[2]
        })
        .unwrap();
        for k in kernels() {
            let rec = Reconstruction::new(&vol, &k, Boundary::Clamp)
                .unwrap()
                .unwrap();
            for &q in &[[2.3, 2.7, 1.4], [3.9, 1.1, 2.6], [1.5, 3.5, 2.5]] {
                let (_, g) = rec.value_gradient_voxel(q);
                for a in 0..3 {
                    let (mut lo, mut hi) = (q, q);
                    lo[a] -= 1e-5;
                    hi[a] += 1e-5;
                    let fd =
                        (rec.value_gradient_voxel(hi).0 - rec.value_gradient_voxel(lo).0) / 2e-5;
                    assert!(
                        (fd - g[a]).abs() < 1e-4,
                        "{} axis {a}: {} vs {fd}",
                        k.name(),
                        g[a]
                    );
                }
            }
        }
        // Interpolating kernels give the samples back at the samples.
        let rec = Reconstruction::new(&vol, &Kernel::CatmullRom, Boundary::Clamp)
            .unwrap()
            .unwrap();
        let (f, _) = rec.value_gradient_voxel([3.0, 2.0, 1.0]);
        assert!((f - vol.sample(3, 2, 1, Boundary::Clamp) as f64).abs() < 1e-5);
    }

    /// Beyond the grid, every boundary rule reads what the padded copy holds: values
    /// and gradients agree with the sum over `SampledVolume::sample`, and the GPU's
    /// padded planes are the padded copy's, bit for bit; the samples are not copied.
    #[test]
    fn boundary_rules_read_the_samples_in_place() {
        let vol = SampledVolume::from_fn([6, 5, 7], WorldTransform::default(), |p| {
            (0.9 * p[0]).cos() + 0.4 * p[1] * p[2] - 0.2 * p[2] + 1.5
        })
        .unwrap();
        let k = Kernel::Gaussian {
            sigma: 0.9,
            radius: 3,
        };
        let profile = Profile::of(&k).unwrap();
        for b in [Boundary::Clamp, Boundary::Zero, Boundary::Mirror] {
            let rec = Reconstruction::new(&vol, &k, b).unwrap().unwrap();
            let Samples::F32(shared) = &rec.samples else {
                panic!("a copy was made")
            };
            assert_eq!(shared.as_ptr(), vol.data().as_ptr(), "a copy was made");
            let padded = vol.padded(3, b).unwrap();
            let [px, py, pz] = rec.padded_dims();
            assert_eq!(padded.dim(), (pz, py, px));
            let all = padded.as_slice().unwrap();
            for (first, count) in [(0, pz), (2, 3), (pz - 1, 1)] {
                let planes = rec.padded_planes(first, count).unwrap();
                let want = &all[first * px * py..(first + count) * px * py];
                assert!(planes
                    .iter()
                    .zip(want)
                    .all(|(a, b)| a.to_bits() == b.to_bits()));
                assert_eq!(planes.len(), want.len());
            }
            for q in [
                [0.2, 0.1, 0.3],
                [5.0, 4.0, 6.0],
                [4.7, 0.0, 5.5],
                [2.5, 2.5, 3.5],
            ] {
                let (f, g) = rec.value_gradient_voxel(q);
                let (mut wf, mut wg) = (0.0, [0.0; 3]);
                for z in -4..11 {
                    for y in -4..9 {
                        for x in -4..10 {
                            let v = vol.sample(x, y, z, b) as f64;
                            let (ex, dx) = profile.eval(q[0] - x as f64);
                            let (ey, dy) = profile.eval(q[1] - y as f64);
                            let (ez, dz) = profile.eval(q[2] - z as f64);
                            wf += v * ex * ey * ez;
                            wg[0] += v * dx * ey * ez;
                            wg[1] += v * ex * dy * ez;
                            wg[2] += v * ex * ey * dz;
                        }
                    }
                }
                assert!((f - wf).abs() < 1e-9, "{b:?} {q:?}: {f} vs {wf}");
                for a in 0..3 {
                    assert!((g[a] - wg[a]).abs() < 1e-9, "{b:?} {q:?} axis {a}");
                }
            }
        }
    }

    #[test]
    fn custom_kernels_have_none() {
        let vol = SampledVolume::from_fn([3, 3, 3], WorldTransform::default(), |_| 1.0).unwrap();
        let k = Kernel::Custom {
            name: "c".into(),
            f: std::sync::Arc::new(|_| 1.0),
            radius: 1,
        };
        assert!(Reconstruction::new(&vol, &k, Boundary::Clamp)
            .unwrap()
            .is_none());
    }
}
