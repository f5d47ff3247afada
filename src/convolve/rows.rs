//! The row sums every [`super::LatticePlan`] is made of, vectorised (AVX-512 and AVX2
//! picked at run time, no fused multiply-add, so that every target and every box gives
//! the same bits): [`correlate_rows`] for the phase taps, [`combine_rows`] for the
//! separable passes, [`combine_rows3`] for the stencil, [`XPhases`] for the x pass,
//! [`cube_windows`] for the cube ranges; and the per-thread [`Scratch`] buffers the
//! blocks are summed in.

use super::plan::TapRow;

thread_local! {
    /// Per thread, buffers of earlier blocks, kept for the next ones (a block's
    /// temporaries are megabytes: fresh ones would cost a page fault per 4 KB).
    static SCRATCH: std::cell::RefCell<Vec<Vec<f32>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// `len` values of a buffer of this thread's scratch ([`scratch`]), as a slice.
#[derive(Default)]
pub(super) struct Scratch {
    buf: Vec<f32>,
    len: usize,
}

impl std::ops::Deref for Scratch {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.buf[..self.len]
    }
}

impl std::ops::DerefMut for Scratch {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.buf[..self.len]
    }
}

/// `len` values from this thread's scratch. Its contents are left from earlier blocks
/// (zeros where it is new): callers write every value they later read. Buffers keep
/// their whole length, so that one used for fewer values and then for more is not
/// filled again.
pub(super) fn scratch(len: usize) -> Scratch {
    let buf = SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        // The smallest that holds `len`; else a new one (growing an old one would copy
        // what it holds) in place of the largest.
        let fit = (0..s.len())
            .filter(|&i| s[i].len() >= len)
            .min_by_key(|&i| s[i].len());
        match fit {
            Some(i) => s.swap_remove(i),
            None => {
                if let Some(i) = (0..s.len()).max_by_key(|&i| s[i].len()) {
                    s.swap_remove(i);
                }
                vec![0.0; len]
            }
        }
    });
    Scratch { buf, len }
}

/// Gives a buffer back to this thread's scratch.
pub(super) fn recycle(v: Scratch) {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        if s.len() < 6 {
            s.push(v.buf);
        }
    });
}

/// The non-zero taps of one phase's 1D weights, in order.
#[inline]
pub(super) fn tap_terms(w: &[f32]) -> impl Iterator<Item = (usize, f32)> + '_ {
    w.iter()
        .enumerate()
        .filter(|(_, &v)| v != 0.0)
        .map(|(t, &v)| (t, v))
}

/// The x pass of [`super::LatticePlan`]'s values over one row: per 1D phase `p` of the
/// points `m = lo + step i`, the points of that phase read consecutive samples, so
/// their values are one correlation of the row with `w[p]` (every tap, zeros too, added
/// in order from zero: `sum_t w[p][t] * src[q + t]`), vectorised by [`combine_rows`];
/// each goes to its place in the row grouped by lattice phase `m % 3`.
pub(super) struct XPhases {
    runs: Vec<XRun>,
}

/// The points of one 1D phase in a row of [`XPhases`].
pub(super) struct XRun {
    phase: usize,
    /// The padded sample the first point's taps start at.
    q: usize,
    /// The first point's place in the row, the points, and the step between places.
    at: usize,
    count: usize,
    stride: usize,
}

impl XPhases {
    pub(super) fn new(lo: usize, n: usize, step: usize, ph: usize) -> Self {
        debug_assert!(lo.is_multiple_of(3) && (step == 1 || step == 3));
        // The place of point i in the row grouped by m % 3.
        let counts: [usize; 3] =
            std::array::from_fn(|g| (0..n).filter(|&i| (lo + step * i) % 3 == g).count());
        let place = |i: usize| {
            let g = (lo + step * i) % 3;
            counts[..g].iter().sum::<usize>() + if step.is_multiple_of(3) { i } else { i / 3 }
        };
        let runs = (0..ph)
            .filter_map(|p| {
                let first = (0..n.min(ph)).find(|&i| (lo + step * i) % ph == p)?;
                // Points of one phase are ph / gcd(step, ph) apart: one sample apart.
                let gap = (1..=ph)
                    .find(|&k| (step * k).is_multiple_of(ph))
                    .unwrap_or(ph);
                let count = (n - first).div_ceil(gap);
                let stride = if count > 1 {
                    place(first + gap) - place(first)
                } else {
                    1
                };
                Some(XRun {
                    phase: p,
                    q: (lo + step * first) / ph,
                    at: place(first),
                    count,
                    stride,
                })
            })
            .collect();
        Self { runs }
    }

    /// The x values of one row of padded samples `src` into `out`.
    pub(super) fn fill<'a>(
        &self,
        w: &[Vec<f32>],
        src: &'a [f32],
        out: &mut [f32],
        tmp: &mut Vec<f32>,
        taps: &mut Vec<(&'a [f32], f32)>,
    ) {
        for &XRun {
            phase,
            q,
            at,
            count,
            stride,
        } in &self.runs
        {
            taps.clear();
            taps.extend(
                w[phase]
                    .iter()
                    .enumerate()
                    .map(|(t, &v)| (&src[q + t..], v)),
            );
            if stride == 1 {
                combine_rows(&mut out[at..at + count], taps);
            } else {
                tmp.resize(count, 0.0);
                combine_rows(tmp, taps);
                for (k, &v) in tmp.iter().enumerate() {
                    out[at + k * stride] = v;
                }
            }
        }
    }
}

/// For every `q` in `q0..q1`, `sum over rows (tz, ty, k0, w) of sum_k w[k] *
/// src(tz, ty, k0)[q + k]`, into `out[(q - q0) * stride]`. Blocks of 16 outputs stay in
/// registers across all rows and taps (a short last block too, reading past its end
/// where the source row allows, and storing only its outputs); compiled for AVX-512 and
/// AVX2 with a runtime choice. No fused multiply-add, and every output adds the rows
/// and taps one at a time in the same order wherever it falls, so every target gives
/// bit-identical results and a piece of a volume (with ghost samples) convolves
/// bit-identically to the whole, wherever the piece starts.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(super) fn correlate_rows<'s>(
    q0: usize,
    q1: usize,
    rows: &[TapRow],
    src: &dyn Fn(usize, usize, usize) -> &'s [f32],
    out: &mut [f32],
    stride: usize,
) {
    const B: usize = 16;
    let mut q = q0;
    while q < q1 {
        let n = (q1 - q).min(B);
        let mut loc = [0f32; B];
        for (tz, ty, k0, w) in rows {
            let row = &src(*tz, *ty, *k0)[q..];
            if row.len() >= B + w.len() - 1 {
                let row = &row[..B + w.len() - 1];
                for (k, &wk) in w.iter().enumerate() {
                    let s = &row[k..k + B];
                    for j in 0..B {
                        loc[j] += wk * s[j];
                    }
                }
            } else {
                for (k, &wk) in w.iter().enumerate() {
                    for j in 0..n {
                        loc[j] += wk * row[j + k];
                    }
                }
            }
        }
        for (o, &v) in out[(q - q0) * stride..]
            .iter_mut()
            .step_by(stride)
            .zip(&loc[..n])
        {
            *o = v;
        }
        q += n;
    }
}

/// Outputs per block of the row sums, kept in registers.
const B: usize = 16;

/// The block of `B` sums `sum over (src, w) in rows of w * src[at + j]` (every row
/// holds them), the rows added one at a time in order from zero.
#[inline(always)]
fn block(rows: &[(&[f32], f32)], at: usize) -> [f32; B] {
    let mut loc = [0f32; B];
    for &(src, w) in rows {
        let s: &[f32; B] = src[at..at + B].try_into().expect("B values");
        for j in 0..B {
            loc[j] += w * s[j];
        }
    }
    loc
}

/// [`block`] of the `count <= B` sums from `at`: a whole block where every row
/// reaches `B` values past `at`, else one sum at a time (the same bits).
#[inline(always)]
fn short_block(rows: &[(&[f32], f32)], at: usize, count: usize) -> [f32; B] {
    if rows.iter().all(|(src, _)| src.len() >= at + B) {
        return block(rows, at);
    }
    let mut loc = [0f32; B];
    for (j, v) in loc.iter_mut().enumerate().take(count) {
        for &(src, w) in rows {
            *v += w * src[at + j];
        }
    }
    loc
}

/// `out[i] = sum over (src, w) in rows of w * src[i]`, the rows added one at a time in
/// order (as `out[i] += w * src[i]` row after row from zero would), in blocks of 16
/// outputs kept in registers; vectorised like [`correlate_rows`]. A short last block is
/// a whole block too where every `src` reaches 16 values past its start (only its
/// outputs stored), so callers pass sources to the end of their arrays.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(super) fn combine_rows(out: &mut [f32], rows: &[(&[f32], f32)]) {
    // Whole blocks stored as arrays (a store whose length the compiler cannot see
    // became a memcpy call per block).
    let full = out.len() / B * B;
    for (k, o) in out[..full].chunks_exact_mut(B).enumerate() {
        let o: &mut [f32; B] = o.try_into().expect("B values");
        *o = block(rows, k * B);
    }
    if full < out.len() {
        let rest = out.len() - full;
        out[full..].copy_from_slice(&short_block(rows, full, rest)[..rest]);
    }
}

/// [`block`] of the sums `sum over (offset, w) in terms of w * values[start + offset +
/// at + j]`, of which the first `count` are wanted: a whole block where every term
/// reaches `B` values, else one sum at a time (the same bits).
#[inline(always)]
fn block_at(
    values: &[f32],
    start: usize,
    terms: &[(isize, f32)],
    at: usize,
    count: usize,
) -> [f32; B] {
    let from = |off: isize| start.wrapping_add_signed(off) + at;
    let mut loc = [0f32; B];
    if terms.iter().all(|&(off, _)| from(off) + B <= values.len()) {
        for &(off, w) in terms {
            let s: &[f32; B] = values[from(off)..][..B].try_into().expect("B values");
            for j in 0..B {
                loc[j] += w * s[j];
            }
        }
    } else {
        for (j, v) in loc.iter_mut().enumerate().take(count) {
            for &(off, w) in terms {
                *v += w * values[from(off) + j];
            }
        }
    }
    loc
}

/// Three combinations of `values` interleaved: `out[3 i + p] = sum over (offset, w) in
/// rows[p].1 of w * values[rows[p].0 + offset + i]`, each term added in order from zero
/// (as [`combine_rows`] does), 16 of each phase at a time, interleaved in registers.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(super) fn combine_rows3(out: &mut [f32], values: &[f32], rows: [(usize, &[(isize, f32)]); 3]) {
    let full = out.len() / (3 * B) * (3 * B);
    let [(s0, t0), (s1, t1), (s2, t2)] = rows;
    for (k, o) in out[..full].chunks_exact_mut(3 * B).enumerate() {
        let o: &mut [f32; 3 * B] = o.try_into().expect("3 B values");
        let at = k * B;
        let (a, b, c) = (
            block_at(values, s0, t0, at, B),
            block_at(values, s1, t1, at, B),
            block_at(values, s2, t2, at, B),
        );
        for j in 0..B {
            o[3 * j] = a[j];
            o[3 * j + 1] = b[j];
            o[3 * j + 2] = c[j];
        }
    }
    let rest = out.len() - full;
    for (p, (start, terms)) in rows.into_iter().enumerate() {
        let count = rest.saturating_sub(p).div_ceil(3);
        if count > 0 {
            let loc = block_at(values, start, terms, full / 3, count);
            for (o, &v) in out[full + p..].iter_mut().step_by(3).zip(&loc[..count]) {
                *o = v;
            }
        }
    }
}

/// Per cube along a lattice row (its points `3 x ..= 3 x + 3`), the least and greatest
/// of its 4 points into `out`, one per cube; whether every point is finite.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(super) fn cube_windows(row: &[f32], out: &mut [[f32; 2]]) -> bool {
    // `v * 0` is NaN exactly where `v` is not finite, and NaN stays in a sum.
    let mut nan = [0f32; B];
    let mut blocks = row.chunks_exact(B);
    for b in &mut blocks {
        for j in 0..B {
            nan[j] += b[j] * 0.0;
        }
    }
    for (j, &v) in blocks.remainder().iter().enumerate() {
        nan[j] += v * 0.0;
    }
    let m = |a: f32, b: f32| if a < b { a } else { b };
    let mx = |a: f32, b: f32| if a > b { a } else { b };
    for (w, p) in out.iter_mut().zip(row.windows(4).step_by(3)) {
        *w = [
            m(m(p[0], p[1]), m(p[2], p[3])),
            mx(mx(p[0], p[1]), mx(p[2], p[3])),
        ];
    }
    nan.iter().all(|v| !v.is_nan())
}

/// Widens each range of `ranges` to hold the matching one of `by`.
pub(super) fn fold_ranges(ranges: &mut [[f32; 2]], by: &[[f32; 2]]) {
    for (r, w) in ranges.iter_mut().zip(by) {
        r[0] = if w[0] < r[0] { w[0] } else { r[0] };
        r[1] = if w[1] > r[1] { w[1] } else { r[1] };
    }
}
