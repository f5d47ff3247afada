//! Unser's cubic B-spline prefilter: the coefficients whose B-spline interpolates the
//! samples.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::progress::{Progress, Stage};
use crate::volume::{Boundary, SampledVolume};

/// Unser's cubic B-spline prefilter, exact for the boundary rule: solves
/// `(c[n-1] + 4 c[n] + c[n+1]) / 6 = v[n]` along each axis, with `c[-1]` and `c[N]`
/// given by the same rule, so the B-spline through the coefficients interpolates the
/// samples. In place on one f32 copy (each line solved in f64), in parallel: rows along
/// x (8 rows of a plane swept together) and then y, plane by plane, and along z a
/// plane-by-plane sweep over column blocks.
///
/// Errors: `TooLarge` when the copy cannot be allocated.
pub fn prefilter_bspline(volume: &SampledVolume, boundary: Boundary) -> Result<SampledVolume> {
    prefilter_in(volume, boundary, Progress::none().stage())
}

/// [`prefilter_bspline`] reporting to `stage` (and stopping when it is cancelled).
pub(super) fn prefilter_in(
    volume: &SampledVolume,
    boundary: Boundary,
    stage: Stage,
) -> Result<SampledVolume> {
    Ok(volume.with_data(prefilter_padded(volume.clone(), boundary, 0, stage)?))
}

/// [`prefilter_bspline`] into a copy padded by `pad` per side with the boundary rule
/// (what [`SampledVolume::padded`] of the prefiltered volume gives, bit for bit,
/// without the unpadded copy), reporting to `stage`: in the samples' own buffer when
/// nothing else shares them ([`SampledVolume::into_padded_after`]).
pub(crate) fn prefilter_padded(
    volume: SampledVolume,
    boundary: Boundary,
    pad: usize,
    stage: Stage,
) -> Result<ndarray::Array3<f32>> {
    let n = volume.dims();
    volume.into_padded_after(pad, boundary, |v, len| {
        prefilter_inside(v, len, n, pad, boundary, stage)
    })
}

/// The prefilter in place on the inside (`n` samples per axis, from `pad` on) of `v`,
/// padded samples of lengths `len`, x fastest.
fn prefilter_inside(
    v: &mut [f32],
    len: [usize; 3],
    n: [usize; 3],
    pad: usize,
    boundary: Boundary,
    stage: Stage,
) -> Result<()> {
    let [nx, ny, nz] = n;
    {
        let plane = len[0] * len[1];
        let inside = |i: usize, n: usize| (pad..pad + n).contains(&i);
        // x, then y, plane by plane: the inside of each inside row, 8 rows at a time
        // swept together (interleaved, so the recurrences of 8 lines run side by side);
        // then the plane's ny rows of nx swept together along y.
        const ROWS: usize = 8;
        let (sx, sy) = (Sweep::new(nx, boundary), Sweep::new(ny, boundary));
        v.par_chunks_mut(plane)
            .enumerate()
            .filter(|(z, _)| inside(*z, nz))
            .try_for_each_init(Vec::new, |buf, (_, pl)| {
                stage.check()?;
                let mut rows: Vec<&mut [f32]> = pl
                    .chunks_mut(len[0])
                    .skip(pad)
                    .take(ny)
                    .map(|r| &mut r[pad..pad + nx])
                    .collect();
                for group in rows.chunks_mut(ROWS) {
                    let w = group.len();
                    buf.clear();
                    buf.resize(nx * w, 0.0);
                    for (j, r) in group.iter().enumerate() {
                        for (x, &v) in r.iter().enumerate() {
                            buf[x * w + j] = v as f64;
                        }
                    }
                    sx.solve_rows(buf, w);
                    for (j, r) in group.iter_mut().enumerate() {
                        for (x, o) in r.iter_mut().enumerate() {
                            *o = buf[x * w + j] as f32;
                        }
                    }
                }
                buf.clear();
                rows.iter()
                    .for_each(|r| buf.extend(r.iter().map(|&x| x as f64)));
                sy.solve_rows(buf, nx);
                for (r, src) in rows.iter_mut().zip(buf.chunks(nx)) {
                    r.iter_mut().zip(src).for_each(|(o, &x)| *o = x as f32);
                }
                Ok::<_, Error>(())
            })?;
        stage.report(2.0 / 3.0)?;
        // z: blocks of columns (parts of inside rows), each swept through all planes.
        let sz = Sweep::new(nz, boundary);
        const BLOCK: usize = 1024;
        let per_row = nx.div_ceil(BLOCK);
        let mut blocks: Vec<Vec<&mut [f32]>> =
            (0..ny * per_row).map(|_| Vec::with_capacity(nz)).collect();
        for pl in v.chunks_mut(plane).skip(pad).take(nz) {
            for (y, row) in pl.chunks_mut(len[0]).skip(pad).take(ny).enumerate() {
                for (b, part) in row[pad..pad + nx].chunks_mut(BLOCK).enumerate() {
                    blocks[y * per_row + b].push(part);
                }
            }
        }
        blocks.into_par_iter().try_for_each(|mut planes| {
            stage.check()?;
            let w = planes[0].len();
            let mut buf: Vec<f64> = Vec::with_capacity(w * nz);
            for p in &planes {
                buf.extend(p.iter().map(|&x| x as f64));
            }
            sz.solve_rows(&mut buf, w);
            for (p, src) in planes.iter_mut().zip(buf.chunks(w)) {
                p.iter_mut().zip(src).for_each(|(o, &x)| *o = x as f32);
            }
            Ok::<_, Error>(())
        })?;
        stage.report(1.0)
    }
}

struct Sweep {
    /// Sub-diagonal multipliers `m[i] = a[i] / b[i - 1]`.
    m: Vec<f64>,
    /// Diagonal after the forward sweep.
    b: Vec<f64>,
    /// Super-diagonal.
    e: Vec<f64>,
    /// Length-1 lines with the zero rule scale by 1.5.
    single: f64,
}

impl Sweep {
    fn new(n: usize, boundary: Boundary) -> Self {
        let single = if boundary == Boundary::Zero { 1.5 } else { 1.0 };
        let (s, d) = (1.0 / 6.0, 4.0 / 6.0);
        // Row i: a[i] c[i-1] + b[i] c[i] + e[i] c[i+1] = v[i].
        let mut a = vec![s; n];
        let mut b = vec![d; n];
        let mut e = vec![s; n];
        if n >= 2 {
            match boundary {
                Boundary::Clamp => {
                    b[0] += s;
                    b[n - 1] += s;
                }
                Boundary::Mirror => {
                    e[0] += s;
                    a[n - 1] += s;
                }
                Boundary::Zero => {}
            }
            a[0] = 0.0;
            e[n - 1] = 0.0;
        }
        let mut m = vec![0.0; n];
        for i in 1..n {
            m[i] = a[i] / b[i - 1];
            b[i] -= m[i] * e[i - 1];
        }
        Self { m, b, e, single }
    }

    /// Solves `w` interleaved lines at once: `v` holds `n` rows of `w` values, line `j`
    /// being column `j`.
    fn solve_rows(&self, v: &mut [f64], w: usize) {
        let n = self.m.len();
        if n == 1 {
            v.iter_mut().for_each(|x| *x *= self.single);
            return;
        }
        for i in 1..n {
            let (done, rest) = v.split_at_mut(i * w);
            let prev = &done[(i - 1) * w..];
            let m = self.m[i];
            for (x, &p) in rest[..w].iter_mut().zip(prev) {
                *x -= m * p;
            }
        }
        let last = self.b[n - 1];
        v[(n - 1) * w..].iter_mut().for_each(|x| *x /= last);
        for i in (0..n - 1).rev() {
            let (head, next) = v.split_at_mut((i + 1) * w);
            let (e, b) = (self.e[i], self.b[i]);
            for (x, &nv) in head[i * w..].iter_mut().zip(&next[..w]) {
                *x = (*x - e * nv) / b;
            }
        }
    }
}
