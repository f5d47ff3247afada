//! The sampled input volume: a regular grid of scalar samples on an ndarray, with its
//! world transform and the boundary rule used outside it.
//!
//! Sample `(i, j, k)` sits at voxel coordinate `(i, j, k)`; arrays are indexed
//! `[[k, j, i]]` (z, y, x), so x is fastest in memory, as in VTK and raw files.

use ndarray::{Array3, ArrayView3};
use std::sync::Arc;

use crate::btvolume::WorldTransform;
use crate::error::{
    check_memory, checked_product, invalid, try_with_capacity, try_zeroed, Result,
    MAX_LATTICE_VALUES,
};

/// Scalar types a sampled volume can be built from.
pub trait Sample: Copy + Send + Sync {
    /// The sample as f64.
    fn to_f64(self) -> f64;
}

macro_rules! impl_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    )*};
}
impl_sample!(u8, u16, i16, u32, i32, f32, f64);

/// How samples outside the volume are defined during convolution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Boundary {
    /// Repeat the nearest edge sample (the default).
    #[default]
    Clamp,
    /// Zero outside the volume.
    Zero,
    /// Reflect about the edge sample: `v[-1] = v[1]`.
    Mirror,
}

impl Boundary {
    /// Maps index `i` (may be outside `0..n`) to an in-range index, or None for zero.
    #[inline]
    #[must_use]
    pub fn resolve(self, i: isize, n: usize) -> Option<usize> {
        let n = n as isize;
        if (0..n).contains(&i) {
            return Some(i as usize);
        }
        match self {
            Boundary::Clamp => Some(i.clamp(0, n - 1) as usize),
            Boundary::Zero => None,
            Boundary::Mirror => {
                if n == 1 {
                    return Some(0);
                }
                let period = 2 * (n - 1);
                let mut j = i.rem_euclid(period);
                if j >= n {
                    j = period - j;
                }
                Some(j as usize)
            }
        }
    }
}

/// A regular grid of scalar samples (stored as f32) with its world transform.
#[derive(Clone, Debug)]
pub struct SampledVolume {
    /// Shared, never changed in place: a reconstruction made from the volume reads the
    /// same samples without a copy.
    data: Arc<Array3<f32>>,
    transform: WorldTransform,
}

impl SampledVolume {
    /// Builds from an array indexed `[[z, y, x]]` of any [`Sample`] type. Fails on an
    /// empty array, non-finite samples or a bad transform.
    pub fn from_array<T: Sample>(data: ArrayView3<T>, transform: WorldTransform) -> Result<Self> {
        transform.validate()?;
        let (nz, ny, nx) = data.dim();
        if nx == 0 || ny == 0 || nz == 0 {
            return Err(invalid(format!(
                "volume dims {nx}x{ny}x{nz} must all be >= 1"
            )));
        }
        let n = checked_product(&[nx, ny, nz], MAX_LATTICE_VALUES, "volume")?;
        check_memory(n.saturating_mul(4), "the volume")?;
        let mut bad = None;
        let mut out = try_with_capacity(n, "the volume")?;
        out.extend(data.iter().map(|&v| {
            let x = v.to_f64();
            if !x.is_finite() && bad.is_none() {
                bad = Some(x);
            }
            x as f32
        }));
        if let Some(x) = bad {
            return Err(invalid(format!("volume holds a non-finite sample ({x})")));
        }
        if out.iter().any(|v| !v.is_finite()) {
            return Err(invalid("volume holds a sample beyond the f32 range"));
        }
        let data = Array3::from_shape_vec((nz, ny, nx), out).map_err(|e| invalid(e.to_string()))?;
        Ok(Self {
            data: Arc::new(data),
            transform,
        })
    }

    /// Takes an f32 array indexed `[[z, y, x]]` as it is (no copy). Fails like
    /// [`Self::from_array`].
    pub fn from_f32_array(data: Array3<f32>, transform: WorldTransform) -> Result<Self> {
        transform.validate()?;
        let (nz, ny, nx) = data.dim();
        if nx == 0 || ny == 0 || nz == 0 {
            return Err(invalid(format!(
                "volume dims {nx}x{ny}x{nz} must all be >= 1"
            )));
        }
        checked_product(&[nx, ny, nz], MAX_LATTICE_VALUES, "volume")?;
        // The first one (in parallel over blocks when the samples are contiguous).
        let non_finite = |c: &[f32]| c.iter().copied().find(|v| !v.is_finite());
        let bad = match data.as_slice() {
            Some(s) => {
                use rayon::prelude::*;
                s.par_chunks(1 << 16).find_map_first(non_finite)
            }
            None => data.iter().copied().find(|v| !v.is_finite()),
        };
        if let Some(x) = bad {
            return Err(invalid(format!("volume holds a non-finite sample ({x})")));
        }
        let data = if data.is_standard_layout() {
            data
        } else {
            data.as_standard_layout().into_owned()
        };
        Ok(Self {
            data: Arc::new(data),
            transform,
        })
    }

    /// Builds from a flat x-fastest buffer of `dims = [nx, ny, nz]` samples.
    pub fn from_slice<T: Sample>(
        values: &[T],
        dims: [usize; 3],
        transform: WorldTransform,
    ) -> Result<Self> {
        let n = checked_product(&dims, MAX_LATTICE_VALUES, "volume")?;
        if values.len() != n {
            return Err(invalid(format!(
                "volume of {dims:?} needs {n} samples, got {}",
                values.len()
            )));
        }
        let view = ArrayView3::from_shape((dims[2], dims[1], dims[0]), values)
            .map_err(|e| invalid(e.to_string()))?;
        Self::from_array(view, transform)
    }

    /// Samples `f(x, y, z)` (voxel coordinates) on a grid of `dims = [nx, ny, nz]`, rows
    /// in parallel.
    pub fn from_fn(
        dims: [usize; 3],
        transform: WorldTransform,
        f: impl Fn([f64; 3]) -> f64 + Sync,
    ) -> Result<Self> {
        Self::from_rows(dims, transform, |y, z, row| {
            for (x, o) in row.iter_mut().enumerate() {
                *o = f([x as f64, y as f64, z as f64]);
            }
        })
    }

    /// Samples a grid of `dims = [nx, ny, nz]` row by row: `row(y, z, out)` fills the
    /// `nx` values of row `(y, z)`. Rows are made in parallel; fails on non-finite
    /// values like [`Self::from_array`].
    pub fn from_rows(
        dims: [usize; 3],
        transform: WorldTransform,
        row: impl Fn(usize, usize, &mut [f64]) + Sync,
    ) -> Result<Self> {
        use rayon::prelude::*;
        transform.validate()?;
        let n = checked_product(&dims, MAX_LATTICE_VALUES, "volume")?;
        if n == 0 {
            return Err(invalid(format!("volume dims {dims:?} must all be >= 1")));
        }
        check_memory(n.saturating_mul(4), "the volume")?;
        let mut data = try_zeroed(n, "the volume")?;
        let finite = data
            .par_chunks_mut(dims[0])
            .enumerate()
            .map_init(Vec::new, |buf, (r, out)| {
                buf.clear();
                buf.resize(dims[0], 0.0);
                row(r % dims[1], r / dims[1], buf);
                let mut ok = true;
                for (o, &v) in out.iter_mut().zip(buf.iter()) {
                    *o = v as f32;
                    ok &= o.is_finite();
                }
                ok
            })
            .reduce(|| true, |a, b| a && b);
        if !finite {
            return Err(invalid("volume holds a non-finite sample"));
        }
        let data = Array3::from_shape_vec((dims[2], dims[1], dims[0]), data)
            .map_err(|e| invalid(e.to_string()))?;
        Ok(Self {
            data: Arc::new(data),
            transform,
        })
    }

    /// Samples per axis `[nx, ny, nz]`.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        let (nz, ny, nx) = self.data.dim();
        [nx, ny, nz]
    }

    /// The samples, indexed `[[z, y, x]]`.
    #[must_use]
    pub fn data(&self) -> &Array3<f32> {
        &self.data
    }

    /// The samples, shared (no copy).
    pub(crate) fn shared_data(&self) -> Arc<Array3<f32>> {
        Arc::clone(&self.data)
    }

    /// Voxel-to-world transform.
    #[must_use]
    pub fn transform(&self) -> WorldTransform {
        self.transform
    }

    /// Replaces the voxel-to-world transform (checked as by [`WorldTransform::validate`]).
    pub fn set_transform(&mut self, t: WorldTransform) -> Result<()> {
        t.validate()?;
        self.transform = t;
        Ok(())
    }

    /// Sample at `(x, y, z)`, with the boundary rule outside the grid.
    #[inline]
    #[must_use]
    pub fn sample(&self, x: isize, y: isize, z: isize, b: Boundary) -> f32 {
        let [nx, ny, nz] = self.dims();
        match (b.resolve(x, nx), b.resolve(y, ny), b.resolve(z, nz)) {
            (Some(i), Some(j), Some(k)) => self.data[[k, j, i]],
            _ => 0.0,
        }
    }

    /// Smallest and largest sample.
    #[must_use]
    pub fn range(&self) -> [f32; 2] {
        self.data
            .iter()
            .fold([f32::INFINITY, f32::NEG_INFINITY], |r, &v| {
                [r[0].min(v), r[1].max(v)]
            })
    }

    /// A copy of the samples padded by `pad` on every side with the boundary rule;
    /// `TooLarge` when it cannot be allocated.
    pub fn padded(&self, pad: usize, b: Boundary) -> crate::Result<Array3<f32>> {
        self.padded_after(pad, b, |_, _| Ok(()))
    }

    /// [`Self::padded`], with `prepare` run on the copy (x fastest, padded lengths
    /// (x, y, z)) before the padding is filled: it may change the samples inside, and
    /// the padding then follows the boundary rule from what it left there.
    pub(crate) fn padded_after(
        &self,
        pad: usize,
        b: Boundary,
        prepare: impl FnOnce(&mut [f32], [usize; 3]) -> crate::Result<()>,
    ) -> crate::Result<Array3<f32>> {
        use rayon::prelude::*;
        let [nx, ny, nz] = self.dims();
        let len = [nx + 2 * pad, ny + 2 * pad, nz + 2 * pad];
        let src = self.data.as_slice().unwrap_or_default();
        let mut out = try_zeroed(len[0] * len[1] * len[2], "the padded samples")?;
        let inside = |i: usize, n: usize| (pad..pad + n).contains(&i);
        out.par_chunks_mut(len[0]).enumerate().for_each(|(r, row)| {
            let (y, z) = (r % len[1], r / len[1]);
            if inside(y, ny) && inside(z, nz) {
                row[pad..pad + nx].copy_from_slice(&src[((z - pad) * ny + y - pad) * nx..][..nx]);
            }
        });
        fill_padding(out, [nx, ny, nz], pad, b, prepare)
    }

    /// [`Self::padded_after`], consuming the volume: when nothing else shares its
    /// samples, the padded copy is made in their own buffer (grown, and the rows moved
    /// up), so the samples are never held twice; else as [`Self::padded_after`].
    pub(crate) fn into_padded_after(
        self,
        pad: usize,
        b: Boundary,
        prepare: impl FnOnce(&mut [f32], [usize; 3]) -> crate::Result<()>,
    ) -> crate::Result<Array3<f32>> {
        let [nx, ny, nz] = self.dims();
        let transform = self.transform;
        let data = match Arc::try_unwrap(self.data) {
            Ok(a) if a.is_standard_layout() => a,
            Ok(a) => return Self::from_f32_array(a, transform)?.padded_after(pad, b, prepare),
            Err(shared) => {
                let v = Self {
                    data: shared,
                    transform,
                };
                return v.padded_after(pad, b, prepare);
            }
        };
        let len = [nx + 2 * pad, ny + 2 * pad, nz + 2 * pad];
        let total = len[0] * len[1] * len[2];
        let (mut v, offset) = data.into_raw_vec_and_offset();
        debug_assert_eq!(offset.unwrap_or(0), 0);
        v.try_reserve_exact(total - v.len()).map_err(|_| {
            crate::Error::TooLarge(format!(
                "the padded samples: could not allocate {} bytes",
                total.saturating_mul(4)
            ))
        })?;
        v.resize(total, 0.0);
        // Row r of the samples moves to a higher index than any row before it, so the
        // rows move last first without overwriting one not yet moved.
        for r in (0..ny * nz).rev() {
            let (y, z) = (r % ny, r / ny);
            let to = ((z + pad) * len[1] + y + pad) * len[0] + pad;
            v.copy_within(r * nx..(r + 1) * nx, to);
        }
        fill_padding(v, [nx, ny, nz], pad, b, prepare)
    }

    /// Replaces the samples by `f(samples)`; used by prefilters.
    pub(crate) fn with_data(&self, data: Array3<f32>) -> Self {
        Self {
            data: Arc::new(data),
            transform: self.transform,
        }
    }
}

/// The padded samples `out` (x fastest, `n + 2 pad` per axis, the samples `n` inside):
/// `prepare` run on them, then the padding filled by the rule `b` from the inside (x in
/// the inside rows, then the outside rows of the inside planes, then the outside
/// planes; zero where the rule reads nothing), whatever `out` held there.
fn fill_padding(
    mut out: Vec<f32>,
    n: [usize; 3],
    pad: usize,
    b: Boundary,
    prepare: impl FnOnce(&mut [f32], [usize; 3]) -> crate::Result<()>,
) -> crate::Result<Array3<f32>> {
    use rayon::prelude::*;
    let [nx, ny, nz] = n;
    let p = pad as isize;
    let len = [nx + 2 * pad, ny + 2 * pad, nz + 2 * pad];
    let plane = len[0] * len[1];
    let inside = |i: usize, n: usize| (pad..pad + n).contains(&i);
    prepare(&mut out, len)?;
    out.par_chunks_mut(plane)
        .enumerate()
        .filter(|(z, _)| inside(*z, nz))
        .for_each(|(_, pl)| {
            for row in pl.chunks_mut(len[0]).skip(pad).take(ny) {
                for x in (0..pad).chain(pad + nx..len[0]) {
                    row[x] = b.resolve(x as isize - p, nx).map_or(0.0, |i| row[pad + i]);
                }
            }
            for y in (0..pad).chain(pad + ny..len[1]) {
                match b.resolve(y as isize - p, ny) {
                    Some(sy) => {
                        let from = (pad + sy) * len[0];
                        pl.copy_within(from..from + len[0], y * len[0]);
                    }
                    None => pl[y * len[0]..(y + 1) * len[0]].fill(0.0),
                }
            }
        });
    for z in (0..pad).chain(pad + nz..len[2]) {
        match b.resolve(z as isize - p, nz) {
            Some(sz) => {
                let from = (pad + sz) * plane;
                out.copy_within(from..from + plane, z * plane);
            }
            None => out[z * plane..(z + 1) * plane].fill(0.0),
        }
    }
    Array3::from_shape_vec((len[2], len[1], len[0]), out)
        .map_err(|e| crate::Error::TooLarge(format!("the padded samples: {e}")))
}
