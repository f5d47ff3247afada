//! [`LatticePlan`]: the convolution of one volume with one filter, ready to make any
//! box of output ordinates, by one of two sums:
//!
//! * **Separable** (separable kernels with an interpolating fit, the default): the
//!   field `v * h` at every lattice point by 1D passes along x, y and z, then the
//!   value-to-ordinate stencil. The filter's ordinates are that stencil applied to the
//!   kernel's values, so this is the same linear map as the phase sums below, in about
//!   a quarter of the multiply-adds.
//! * **Phase taps** (any other filter): integer shifts map the ordinate lattice to
//!   itself, so `F[m] = sum_n v[n] H[m - 3 r n]`; splitting `m = 3 r q + p` gives one
//!   3D convolution of `v` per phase `p` with the sub-kernel `H_p[t] = H[3 r t + p]`.
//!
//! Either way each ordinate is the same sum in the same order whichever box it is made
//! in, so the whole lattice ([`LatticePlan::fill_lattice`]) and the bricks an on-demand
//! BT Volume makes ([`crate::ondemand`]) agree bit for bit.

use rayon::prelude::*;

use super::bounds::{separable_bounds, taps_bound, CubeRings, PhaseBound};
use super::prefilter::prefilter_padded;
use super::rows::{
    combine_rows, combine_rows3, correlate_rows, cube_windows, fold_ranges, recycle, scratch,
    tap_terms, Scratch, XPhases,
};
use crate::btvolume::Ordinates;
use crate::error::{invalid, try_filled, try_zeroed, Result};
use crate::fit::{phase_stencils, FitMode};
use crate::kernel::{BtFilter, Kernel};
use crate::lattice::LatticeDims;
use crate::progress::Stage;
use crate::volume::{Boundary, SampledVolume};

/// One non-zero row of a phase sub-kernel: `(tz, ty, first tap, taps)`.
pub(super) type TapRow = (usize, usize, usize, Vec<f32>);

/// How a plan sums an ordinate.
enum Sums {
    /// Per phase `px + ph (py + ph pz)`, its sub-kernel rows (taps reversed so that
    /// `acc[q] += sum_k w[k] * row[q + k]`).
    Taps(Vec<Vec<TapRow>>),
    /// Per 1D phase `p`, the kernel's weights `w[p][t] = h1(p / ph - (t - R))` of the
    /// padded samples `q + t` (lattice point `m = ph q + p`); then the stencil.
    Separable(Vec<Vec<f32>>),
}

/// The lattice convolution of one volume with one filter: the padded (prefiltered)
/// samples and how an ordinate is summed from them.
pub(crate) struct LatticePlan {
    /// The samples padded by the filter radius, x fastest.
    pad: Vec<f32>,
    /// Padded lengths (x, y, z).
    pad_len: [usize; 3],
    sums: Sums,
    /// Per phase, what bounds its ordinates.
    bounds: Vec<PhaseBound>,
    /// Per cube, how its ordinates' weights fall around it (plans of a filter).
    rings: Option<CubeRings>,
    /// Phases per axis: `3 * refinement`.
    ph: usize,
    /// Filter radius in samples.
    radius: usize,
    /// Per axis and 1D phase `p`, the first and last padded sample (from `q`) that an
    /// ordinate at lattice coordinate `m = ph q + p` reads with a non-zero weight.
    reach: [Vec<[usize; 2]>; 3],
}

/// What a separable plan makes the ordinates of a box of lattice points from (empty
/// for phase-tap plans), for [`LatticePlan::fill_row`]: the field's values at its points.
pub(crate) struct OrdinateBlock {
    /// First lattice point (a multiple of 3 per axis).
    lo: [usize; 3],
    /// Points per axis.
    n: [usize; 3],
    /// The values, laid out as [`LatticePlan::values`] makes them.
    values: Scratch,
    /// Where each x phase group starts in a row of `values`.
    groups: [usize; 3],
    /// Per lattice phase `p` (`terms[starts[p]..starts[p + 1]]`), its stencil's terms:
    /// where in `values` the value a term reads is from the point's own value, and the
    /// term's weight.
    terms: Vec<(isize, f32)>,
    starts: [usize; 28],
}

/// A whole ordinate lattice ([`LatticePlan::fill_lattice`]), with what
/// [`crate::BtVolume`] keeps of it: each cube's least and greatest ordinate.
pub(crate) struct FilledLattice {
    /// The ordinates, x fastest.
    pub(crate) ordinates: Vec<f32>,
    /// Per cube (x fastest), the min and max of its 64 ordinates.
    pub(crate) cube_ranges: Vec<[f32; 2]>,
}

impl LatticePlan {
    /// Pads `volume` (already prefiltered where the kernel needs it) and splits the
    /// filter into its sums: in the samples' own buffer when nothing else shares them.
    pub(crate) fn new(
        volume: SampledVolume,
        filter: &BtFilter,
        boundary: Boundary,
    ) -> Result<Self> {
        Ok(Self::from_padded(
            volume.into_padded_after(filter.radius(), boundary, |_, _| Ok(()))?,
            filter,
        ))
    }

    /// [`Self::new`] of `volume` prefiltered ([`super::prefilter_bspline`]) in its
    /// padded copy: the same plan, without the unpadded prefiltered copy; consuming the
    /// volume, the padded coefficients are made in its own buffer when nothing else
    /// shares it.
    pub(crate) fn prefiltered(
        volume: SampledVolume,
        filter: &BtFilter,
        boundary: Boundary,
        stage: Stage,
    ) -> Result<Self> {
        Ok(Self::from_padded(
            prefilter_padded(volume, boundary, filter.radius(), stage)?,
            filter,
        ))
    }

    /// The separable plan of `kernel` at `refinement` whatever the filter's fit (the
    /// interpolating one): [`crate::ConvolveMethod::Separable`].
    pub(crate) fn separable(
        volume: &SampledVolume,
        kernel: &Kernel,
        refinement: usize,
        boundary: Boundary,
    ) -> Result<Self> {
        let radius = kernel.radius();
        let ph = 3 * refinement;
        let w = phase_weights(kernel, ph);
        let bounds = separable_bounds(&w, None);
        let reach = separable_reach(&w, ph, radius);
        Ok(Self::with_sums(
            volume.padded(radius, boundary)?,
            Sums::Separable(w),
            bounds,
            [ph, radius],
            reach,
        ))
    }

    /// The plan of samples already padded by the filter radius.
    fn from_padded(pad: ndarray::Array3<f32>, filter: &BtFilter) -> Self {
        let big_r = filter.radius();
        let ph = 3 * filter.refinement();
        let tap_rows = phase_tap_rows(filter);
        let rings = CubeRings::of(&tap_rows, ph, big_r);
        let taps_bounds: Vec<PhaseBound> = tap_rows.iter().map(|rows| taps_bound(rows)).collect();
        let kernel = filter.kernel();
        let (sums, bounds, reach) =
            if filter.options().fit == FitMode::Interpolate && kernel.is_separable() {
                let w = phase_weights(kernel, ph);
                let bounds = separable_bounds(&w, Some(&taps_bounds));
                let reach = separable_reach(&w, ph, big_r);
                (Sums::Separable(w), bounds, reach)
            } else {
                let reach = taps_reach(&tap_rows, ph, big_r);
                (Sums::Taps(tap_rows), taps_bounds, reach)
            };
        Self {
            rings: Some(rings),
            ..Self::with_sums(pad, sums, bounds, [ph, big_r], reach)
        }
    }

    /// `[ph, radius]`: phases per axis and filter radius.
    fn with_sums(
        pad: ndarray::Array3<f32>,
        sums: Sums,
        bounds: Vec<PhaseBound>,
        [ph, radius]: [usize; 2],
        reach: [Vec<[usize; 2]>; 3],
    ) -> Self {
        let (pz, py, px) = pad.dim();
        Self {
            pad: pad.into_raw_vec_and_offset().0,
            pad_len: [px, py, pz],
            sums,
            bounds,
            rings: None,
            ph,
            radius,
            reach,
        }
    }

    /// The first and last padded sample along `axis` that the ordinates at lattice
    /// coordinates `m0 ..= m1` read with a non-zero weight: what bounds them.
    pub(crate) fn sample_window(&self, axis: usize, m0: usize, m1: usize) -> [usize; 2] {
        let ph = self.ph;
        (m0..=m1).fold([usize::MAX, 0], |w, m| {
            let r = self.reach[axis][m % ph];
            [w[0].min(m / ph + r[0]), w[1].max(m / ph + r[1])]
        })
    }

    /// The padded samples (x fastest) and their lengths (x, y, z).
    pub(crate) fn padded(&self) -> (&[f32], [usize; 3]) {
        (&self.pad, self.pad_len)
    }

    /// For each phase, what bounds its ordinates.
    pub(crate) fn phase_bounds(&self) -> &[PhaseBound] {
        &self.bounds
    }

    /// How a cube's ordinates' weights fall on the samples around it (plans of a
    /// filter; None for [`Self::separable`]).
    pub(crate) fn cube_rings(&self) -> Option<&CubeRings> {
        self.rings.as_ref()
    }

    /// The last lattice point per axis.
    fn last(&self) -> [usize; 3] {
        self.pad_len.map(|l| self.ph * (l - 2 * self.radius - 1))
    }

    /// What [`Self::fill_row`] needs to make the ordinates of the lattice points `lo
    /// ..= hi` (a box of whole cubes: each a multiple of 3): separable plans, the
    /// field's values at all of them.
    pub(crate) fn block(&self, lo: [usize; 3], hi: [usize; 3]) -> OrdinateBlock {
        match &self.sums {
            Sums::Taps(_) => OrdinateBlock {
                lo,
                n: [0; 3],
                values: Scratch::default(),
                groups: [0; 3],
                terms: Vec::new(),
                starts: [0; 28],
            },
            Sums::Separable(w) => {
                // Multiples of 3, so that a point's phase is that of its index here.
                debug_assert!(lo.iter().all(|v| v % 3 == 0));
                let n = std::array::from_fn(|a| hi[a] + 1 - lo[a]);
                let values = self.values(w, lo, n, [1; 3]);
                let groups = std::array::from_fn(|g| (0..g).map(|h| (n[0] + 2 - h) / 3).sum());
                let (terms, starts) = stencil_offsets(n, groups);
                OrdinateBlock {
                    lo,
                    n,
                    values,
                    groups,
                    terms,
                    starts,
                }
            }
        }
    }

    /// Whether a row is made faster whole than run by run ([`Self::fill_row`] of
    /// separable plans stencils the values of a block made at once; phase taps sum
    /// every point from the samples).
    pub(crate) fn fills_spans(&self) -> bool {
        matches!(self.sums, Sums::Separable(_))
    }

    /// The ordinates of the `out.len()` lattice points from `at` along x, all inside
    /// the box of `block` (separable plans: `at` a multiple of 3 from the block's
    /// start along x; phase-tap plans sum them here).
    pub(crate) fn fill_row(&self, block: &OrdinateBlock, at: [usize; 3], out: &mut [f32]) {
        match &self.sums {
            Sums::Taps(rows) => {
                let hi = [at[0] + out.len(), at[1] + 1, at[2] + 1];
                self.fill_taps(rows, at, hi, 1, out, [0, 0]);
            }
            Sums::Separable(_) => stencil_row(block, at, out),
        }
    }

    /// The ordinates at the cube corners of the corner planes `zs` (lattice planes
    /// `3 z`), x fastest: the field's values there (a vertex's ordinate is its value).
    pub(crate) fn corner_planes(&self, zs: std::ops::Range<usize>, out: &mut [f32]) {
        let last = self.last();
        let c = [last[0] / 3 + 1, last[1] / 3 + 1];
        match &self.sums {
            Sums::Taps(rows) => {
                for (i, row) in out.chunks_mut(c[0]).enumerate() {
                    let (y, z) = (i % c[1], zs.start + i / c[1]);
                    let (lo, hi) = ([0, 3 * y, 3 * z], [last[0] + 1, 3 * y + 1, 3 * z + 1]);
                    self.fill_taps(rows, lo, hi, 3, row, [0, 0]);
                }
            }
            Sums::Separable(w) => {
                let n = [c[0], c[1], zs.len()];
                let v = self.values(w, [0, 0, 3 * zs.start], n, [3, 3, 3]);
                out.copy_from_slice(&v[..out.len()]);
                recycle(v);
            }
        }
    }

    /// The whole lattice of `dims` and its cube ranges, in parallel: per task a slab
    /// of cube layers along z (16 for separable plans, one for phase taps), made in
    /// tiles of 16 cube rows along y (the whole x extent; separable plans' blocks,
    /// small); each row's cube windows are folded into the ranges while it is in cache.
    /// An error when an ordinate is not finite (sums past the f32 range).
    pub(crate) fn fill_lattice(&self, dims: &LatticeDims, stage: Stage) -> Result<FilledLattice> {
        const TILE: usize = 16;
        const EMPTY: [f32; 2] = [f32::INFINITY, f32::NEG_INFINITY];
        let slab = match self.sums {
            Sums::Taps(_) => 1,
            Sums::Separable(_) => TILE,
        };
        let (l, c) = (dims.points(), dims.cubes);
        let (plane, cplane) = (l[0] * l[1], c[0] * c[1]);
        let slabs = c[2].div_ceil(slab);
        let mut ordinates = try_zeroed(dims.len(), "the lattice ordinates")?;
        let mut cube_ranges = try_filled(dims.cube_count(), EMPTY, "the cube ranges")?;
        // Per slab, what its first plane adds to the ranges of the cubes below it; the
        // lattice's last plane is one more slab, of no cubes.
        let mut faces = try_filled((slabs + 1) * cplane, EMPTY, "the cube ranges")?;
        let (body, top) = ordinates.split_at_mut(3 * c[2] * plane);
        let tasks: Vec<_> = body
            .chunks_mut(3 * slab * plane)
            .chain([top])
            .zip(cube_ranges.chunks_mut(slab * cplane).chain([&mut [][..]]))
            .zip(faces.chunks_mut(cplane))
            .collect();
        let done = stage.counter(tasks.len());
        tasks
            .into_par_iter()
            .enumerate()
            .try_for_each(|(i, ((lattice, ranges), face))| {
                done.check()?;
                let z0 = (3 * slab * i).min(3 * c[2]);
                let hz = (z0 + 3 * slab).min(l[2] - 1);
                let mut windows = vec![EMPTY; c[0]];
                for y0 in (0..l[1]).step_by(3 * TILE) {
                    let hy = (y0 + 3 * TILE).min(l[1] - 1);
                    let block = self.block([0, y0, z0], [l[0] - 1, hy, hz]);
                    for k in 0..lattice.len() / plane {
                        for y in y0..(y0 + 3 * TILE).min(l[1]) {
                            let at = k * plane + y * l[0];
                            let row = &mut lattice[at..][..l[0]];
                            self.fill_row(&block, [0, y, z0 + k], row);
                            if !cube_windows(row, &mut windows) {
                                let x = row.iter().position(|v| !v.is_finite()).unwrap_or(0);
                                return Err(invalid(format!(
                                    "ordinate {} is not finite (the sums exceed f32)",
                                    z0 * plane + at + x
                                )));
                            }
                            // The cubes the row borders: those it lies in, and those
                            // below where it is their shared face (below the slab's
                            // first plane: the previous slab's, folded in after).
                            let cys = [
                                (y / 3 < c[1]).then_some(y / 3),
                                (y % 3 == 0 && y >= 3).then(|| y / 3 - 1),
                            ];
                            let fold = |plane: &mut [[f32; 2]]| {
                                for cy in cys.into_iter().flatten() {
                                    fold_ranges(&mut plane[cy * c[0]..][..c[0]], &windows);
                                }
                            };
                            if k / 3 < ranges.len() / cplane {
                                fold(&mut ranges[k / 3 * cplane..][..cplane]);
                            }
                            match k {
                                0 => fold(face),
                                _ if k % 3 == 0 => {
                                    fold(&mut ranges[(k / 3 - 1) * cplane..][..cplane])
                                }
                                _ => {}
                            }
                        }
                    }
                }
                done.add(1)
            })?;
        for i in 1..=slabs {
            let below = &mut cube_ranges[((slab * i).min(c[2]) - 1) * cplane..][..cplane];
            fold_ranges(below, &faces[i * cplane..][..cplane]);
        }
        Ok(FilledLattice {
            ordinates,
            cube_ranges,
        })
    }

    /// The ordinates of the lattice points `lo <= m < hi` (every `x_step`-th along x
    /// from `lo[0]`, point `i` of a row at `i / x_step`) by the phase taps into `out`,
    /// whose point `lo + (i, j, k)` is at `i + strides[0] j + strides[1] k`.
    fn fill_taps(
        &self,
        tap_rows: &[Vec<TapRow>],
        lo: [usize; 3],
        hi: [usize; 3],
        x_step: usize,
        out: &mut [f32],
        strides: [usize; 2],
    ) {
        let (ph, big_r) = (self.ph, self.radius);
        let [px_len, py_len, _] = self.pad_len;
        for mz in lo[2]..hi[2] {
            let (qz, pz) = (mz / ph, mz % ph);
            for my in lo[1]..hi[1] {
                let (qy, py) = (my / ph, my % ph);
                let row0 = (my - lo[1]) * strides[0] + (mz - lo[2]) * strides[1];
                for px in (0..ph).filter(|&p| p % x_step == lo[0] % x_step) {
                    // The q with lo[0] <= q ph + px < hi[0].
                    let q0 = lo[0].saturating_sub(px).div_ceil(ph);
                    let q1 = hi[0].saturating_sub(px).div_ceil(ph);
                    if q1 <= q0 {
                        continue;
                    }
                    let rows = &tap_rows[px + ph * (py + ph * pz)];
                    let src = |tz: usize, ty: usize, k0: usize| {
                        let (zrow, yrow) = (qz + 2 * big_r - tz, qy + 2 * big_r - ty);
                        &self.pad[(zrow * py_len + yrow) * px_len + k0..]
                    };
                    // Output q0 at `first`, the next ones `ph / x_step` apart (exact: ph
                    // is a multiple of 3 and the phases kept are those of lo[0]).
                    let first = row0 + (q0 * ph + px - lo[0]) / x_step;
                    correlate_rows(q0, q1, rows, &src, &mut out[first..], ph / x_step);
                }
            }
        }
    }

    /// The field's values at the lattice points `lo + step * i` (`n` per axis; `lo` a
    /// multiple of 3, `step` 1 or 3 along x), x fastest, each row grouped by the points'
    /// lattice phase along x (`m % 3`: the stencil's phase; points in order within a
    /// group, so with step 3 the row is in order), and 16 values of no meaning after
    /// them, a buffer of this thread's scratch: a pass along x over the samples they
    /// read, then along y, then z.
    fn values(&self, w: &[Vec<f32>], lo: [usize; 3], n: [usize; 3], step: [usize; 3]) -> Scratch {
        let (ph, taps) = (self.ph, 2 * self.radius + 1);
        let m = |a: usize, i: usize| lo[a] + step[a] * i;
        // The padded samples read per axis: first and count.
        let s0: [usize; 3] = std::array::from_fn(|a| lo[a] / ph);
        let sn: [usize; 3] = std::array::from_fn(|a| m(a, n[a] - 1) / ph + taps - s0[a]);
        let [lx, ly, _] = self.pad_len;
        // x: (sample z, sample y, point x).
        // Each array 16 values longer, so that a short row's last block is read whole.
        let len_a = sn[2] * sn[1] * n[0];
        let mut a = scratch(len_a + 16);
        let xs = XPhases::new(lo[0], n[0], step[0], ph);
        let mut tmp = Vec::new();
        let mut taps_of: Vec<(&[f32], f32)> = Vec::with_capacity(taps);
        for (r, out) in a[..len_a].chunks_exact_mut(n[0]).enumerate() {
            let (sy, sz) = (s0[1] + r % sn[1], s0[2] + r / sn[1]);
            let src = &self.pad[(sz * ly + sy) * lx..][..lx];
            xs.fill(w, src, out, &mut tmp, &mut taps_of);
        }
        // y: (sample z, point y, point x).
        let len_b = sn[2] * n[1] * n[0];
        let mut b = scratch(len_b + 16);
        let mut rows = Vec::with_capacity(taps);
        for (r, out) in b[..len_b].chunks_exact_mut(n[0]).enumerate() {
            let (j, sz) = (r % n[1], r / n[1]);
            let my = m(1, j);
            let q = my / ph - s0[1];
            rows.clear();
            rows.extend(
                tap_terms(&w[my % ph]).map(|(t, wt)| (&a[(sz * sn[1] + q + t) * n[0]..], wt)),
            );
            combine_rows(out, &rows);
        }
        // z: (point z, point y, point x).
        let plane = n[1] * n[0];
        let mut out = scratch(n[2] * plane + 16);
        for (k, oplane) in out[..n[2] * plane].chunks_exact_mut(plane).enumerate() {
            let mz = m(2, k);
            let q = mz / ph - s0[2];
            rows.clear();
            rows.extend(tap_terms(&w[mz % ph]).map(|(t, wt)| (&b[(q + t) * plane..], wt)));
            combine_rows(oplane, &rows);
        }
        drop(rows);
        recycle(a);
        recycle(b);
        out
    }
}

impl Drop for OrdinateBlock {
    fn drop(&mut self) {
        recycle(std::mem::take(&mut self.values));
    }
}

/// One term of a value-to-ordinate stencil: lattice offset and weight.
type Term = ([i32; 3], f32);

/// The stencil's terms per lattice phase `px + 3 py + 9 pz`, in f32.
fn stencils_f32() -> &'static [Vec<Term>; 27] {
    static S: std::sync::OnceLock<[Vec<Term>; 27]> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        std::array::from_fn(|i| {
            phase_stencils()[i]
                .iter()
                .map(|&(o, w)| (o, w as f32))
                .collect()
        })
    })
}

/// [`OrdinateBlock::terms`] and `starts` of a block of `n` points per axis whose value
/// rows' x phase groups start at `groups`. A point at `(x, y, z)` of phase `p` (each
/// coordinate's remainder by 3) is the value `n0 (y + n1 z) + groups[px] + x / 3`; its
/// term of offset `o` reads the point `(x, y, z) - p + a` of its cube, `a = p + o` in
/// `0..=3` per axis, whose value is a fixed distance from its own.
fn stencil_offsets(n: [usize; 3], groups: [usize; 3]) -> (Vec<(isize, f32)>, [usize; 28]) {
    let mut terms = Vec::with_capacity(27 * 10);
    let mut starts = [0; 28];
    for (phase, stencil) in stencils_f32().iter().enumerate() {
        let p = [phase % 3, (phase / 3) % 3, phase / 9].map(|v| v as isize);
        terms.extend(stencil.iter().map(|&(o, w)| {
            let a: [isize; 3] = std::array::from_fn(|k| p[k] + o[k] as isize);
            let rows = (a[1] - p[1]) + n[1] as isize * (a[2] - p[2]);
            let x =
                groups[(a[0] % 3) as usize] as isize + a[0] / 3 - groups[p[0] as usize] as isize;
            (n[0] as isize * rows + x, w)
        }));
        starts[phase + 1] = terms.len();
    }
    (terms, starts)
}

/// The ordinates of the `out.len()` lattice points from `at` along x (a multiple of 3
/// from the block's start) by the value-to-ordinate stencil of their phases, from the
/// values of `block`. A row's points of one x phase read, per term of their stencil,
/// consecutive values at one distance from their own, so the row is three combinations
/// of value rows, interleaved ([`combine_rows3`]). Every ordinate adds its stencil's
/// terms in the order of [`phase_stencils`], wherever the block lies, so blocks that
/// share a point give it the same ordinate.
fn stencil_row(block: &OrdinateBlock, at: [usize; 3], out: &mut [f32]) {
    let n = block.n;
    let [x0, y, z] = std::array::from_fn(|a| at[a] - block.lo[a]);
    debug_assert!(x0.is_multiple_of(3) && x0 + out.len() <= n[0]);
    let own = n[0] * (y + n[1] * z) + x0 / 3;
    let yz = 3 * (y % 3) + 9 * (z % 3);
    let phase = |px: usize| {
        let terms = &block.terms[block.starts[px + yz]..block.starts[px + yz + 1]];
        (own + block.groups[px], terms)
    };
    combine_rows3(out, &block.values, [phase(0), phase(1), phase(2)]);
}

/// [`LatticePlan::reach`] of a separable plan with 1D weights `w`: a value at lattice
/// coordinate `m` reads the samples `m / ph + t` with `w[m % ph][t] != 0`, and the
/// stencil of a point of 1D phase `p % 3` reads the values at `m + o` for the offsets
/// `o` of its terms along the axis (over the phases of the other axes).
fn separable_reach(w: &[Vec<f32>], ph: usize, radius: usize) -> [Vec<[usize; 2]>; 3] {
    let taps: Vec<Option<[usize; 2]>> = w
        .iter()
        .map(|wp| {
            Some([
                wp.iter().position(|&v| v != 0.0)?,
                wp.iter().rposition(|&v| v != 0.0)?,
            ])
        })
        .collect();
    std::array::from_fn(|a| {
        // The stencil's offsets along axis `a` per 1D phase (0..3).
        let mut offsets: [Vec<i32>; 3] = Default::default();
        for (i, terms) in stencils_f32().iter().enumerate() {
            let p = [i % 3, (i / 3) % 3, i / 9][a];
            offsets[p].extend(terms.iter().map(|(o, _)| o[a]));
        }
        (0..ph)
            .map(|p| {
                let r = offsets[p % 3]
                    .iter()
                    .filter_map(|&o| {
                        let m = (p as i32 + o) as usize;
                        taps[m % ph].map(|t| [m / ph + t[0], m / ph + t[1]])
                    })
                    .fold([usize::MAX, 0], |r, t| [r[0].min(t[0]), r[1].max(t[1])]);
                if r[0] > r[1] {
                    [0, 2 * radius]
                } else {
                    r
                }
            })
            .collect()
    })
}

/// [`LatticePlan::reach`] of a phase-tap plan: per axis and 1D phase, over the phases
/// of the other axes, the samples its rows read (row `(tz, ty, k0, w)` of phase
/// `(px, py, pz)` at `m = ph q + p` reads x samples `q + k0 ..` (`w.len()` of them), y
/// sample `q + 2 radius - ty`, z sample `q + 2 radius - tz`).
fn taps_reach(rows: &[Vec<TapRow>], ph: usize, radius: usize) -> [Vec<[usize; 2]>; 3] {
    let mut reach = [(); 3].map(|_| vec![[usize::MAX, 0]; ph]);
    for (i, phase_rows) in rows.iter().enumerate() {
        let p = [i % ph, (i / ph) % ph, i / (ph * ph)];
        for (tz, ty, k0, w) in phase_rows {
            let span = [
                [*k0, k0 + w.len() - 1],
                [2 * radius - ty, 2 * radius - ty],
                [2 * radius - tz, 2 * radius - tz],
            ];
            for a in 0..3 {
                let r = &mut reach[a][p[a]];
                *r = [r[0].min(span[a][0]), r[1].max(span[a][1])];
            }
        }
    }
    reach.map(|per| {
        per.into_iter()
            .map(|r| if r[0] > r[1] { [0, 2 * radius] } else { r })
            .collect()
    })
}

/// Per phase of `filter`, the non-zero rows of its sub-kernel.
fn phase_tap_rows(filter: &BtFilter) -> Vec<Vec<TapRow>> {
    let big_r = filter.radius();
    let ph = 3 * filter.refinement();
    let h = filter
        .bt()
        .ordinates()
        .map(Ordinates::to_f32)
        .unwrap_or_default();
    let hd = filter.bt().dims().points()[0];
    let taps = 2 * big_r + 1;
    (0..ph * ph * ph)
        .map(|phase| {
            let (px, py, pz) = (phase % ph, (phase / ph) % ph, phase / (ph * ph));
            let mut rows = Vec::new();
            for tz in (0..taps).take_while(|&t| ph * t + pz < hd) {
                for ty in (0..taps).take_while(|&t| ph * t + py < hd) {
                    let (hz, hy) = (ph * tz + pz, ph * ty + py);
                    let w: Vec<f32> = (0..taps)
                        .map(|k| {
                            let hx = ph * (taps - 1 - k) + px;
                            if hx < hd {
                                h[(hz * hd + hy) * hd + hx]
                            } else {
                                0.0
                            }
                        })
                        .collect();
                    // Only the span of non-zero taps (zero-boundary filters end in zeros).
                    if let Some(k0) = w.iter().position(|&v| v != 0.0) {
                        let k1 = w.iter().rposition(|&v| v != 0.0).unwrap_or(k0);
                        rows.push((tz, ty, k0, w[k0..=k1].to_vec()));
                    }
                }
            }
            rows
        })
        .collect()
}

/// 1D weights per phase: `w[p][j + R] = h1(p / P - j)` for `j in -R..=R`.
fn phase_weights(kernel: &Kernel, ph: usize) -> Vec<Vec<f32>> {
    let r = kernel.radius() as i64;
    (0..ph)
        .map(|p| {
            (-r..=r)
                .map(|j| {
                    kernel
                        .profile(p as f64 / ph as f64 - j as f64)
                        .unwrap_or(0.0) as f32
                })
                .collect()
        })
        .collect()
}
