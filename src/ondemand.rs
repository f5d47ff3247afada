//! On-demand BT Volumes: the (prefiltered, padded) samples and the filter are the
//! stored data; the ordinate lattice is made brick by brick, only for the bricks whose
//! bound can hold a requested iso level, and kept in a cache under a memory budget.
//!
//! A brick is a cube of `size^3` BT cubes. Its ordinates are summed in a `(3 size +
//! 1)^3` lattice (the shared faces are made in both neighbours, bit-identically:
//! [`LatticePlan`] sums every ordinate in the same order wherever it is made). Bounds
//! come from the samples alone: the min/max of the samples the ordinates read, pushed
//! through each phase's positive and negative weight sums, widened by the worst f32
//! rounding of the sums (and of f16 storage). Inside a brick only the cubes whose own
//! bound can hold a requested level are made, and of those only the cubes whose exact
//! range holds one are kept (as compact 4^3 blocks, or the brick's lattice when that is
//! smaller); a later request for other levels makes the cubes it needs, and a query
//! elsewhere the cubes around the one it reads. A cube whose range misses every level cannot hold
//! a surface, so skipping it changes nothing: the cubes a consumer visits, and their
//! ordinates, are those of the materialised lattice.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use half::f16;
use rayon::prelude::*;

use crate::btvolume::{cube_block_range, Ordinates, Precision};
use crate::convolve::{window_bound, LatticePlan, PhaseBound};
use crate::error::{Error, Result};
use crate::lattice::LatticeDims;
use crate::progress::Stage;

/// Default brick edge in BT cubes.
pub const DEFAULT_BRICK_CUBES: usize = 8;

/// Most lattice points an on-demand BT Volume may span (2^40, e.g. 1024^3 samples at
/// refinement 3): its brick table, cube walks and bounds stay sized by the grid.
pub const MAX_POINTS: usize = 1 << 40;

/// A brick's `slot` for a cube whose ordinates it does not keep.
const NOT_KEPT: u32 = u32::MAX;

/// One brick: the ordinates of the cubes it keeps, and each cube's range.
///
/// Two layouts behind one accessor ([`Brick::cube`]): *compact*, the 4^3 ordinates of
/// each kept cube in a block of its own (a brick keeps only the cubes whose exact range
/// holds a requested level, usually a small share of those its bounds made); or
/// *dense*, the brick's whole `(3 size + 1)^3` lattice, when it keeps so many cubes
/// that the lattice is smaller. Either way a cube's ordinates are the same values.
#[derive(Debug)]
pub(crate) struct Brick {
    /// Compact: 64 per kept cube (its block, x fastest); dense: the brick's lattice, x
    /// fastest (those of cubes not made are 0).
    pub(crate) ordinates: Ordinates,
    /// `ordinates` is the brick's lattice.
    dense: bool,
    /// Per cube: its block's index (compact; dense: 0), or [`NOT_KEPT`].
    slot: Vec<u32>,
    /// `size^3` cube ranges, x fastest: exact for made cubes; for the others their
    /// bound from the samples (cubes outside the grid: empty).
    pub(crate) cube_range: Vec<[f32; 2]>,
    /// Per cube: its ordinates were made, so its range is exact (cubes outside the grid
    /// count as made).
    made: Vec<bool>,
}

/// The brick-lattice indices (a brick of `s^3` cubes, x fastest) of cube `l`'s 64
/// points, in the order of its compact block (x fastest).
fn cube_points(l: usize, s: usize) -> impl Iterator<Item = usize> {
    let n = 3 * s + 1;
    let base = 3 * (l % s) + n * (3 * ((l / s) % s) + n * 3 * (l / (s * s)));
    (0..64).map(move |k| base + (k & 3) + n * ((k >> 2 & 3) + n * (k >> 4)))
}

thread_local! {
    /// Per thread, a brick lattice that bricks are filled in before they are stored.
    static SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The lattice of a compact cube block (4^3 points).
const BLOCK: LatticeDims = LatticeDims { cubes: [1; 3] };

impl Brick {
    /// True when every cube that `want` may visit is kept.
    fn serves(&self, want: Want<'_>) -> bool {
        match want {
            Want::Cube(l) => self.kept(l),
            Want::Levels(isos) => (0..self.slot.len())
                .all(|l| self.kept(l) || !range_has_level(self.cube_range[l], isos)),
        }
    }

    /// Number of cubes inside the grid whose ordinates were made.
    fn cubes_made(&self) -> usize {
        self.made
            .iter()
            .zip(&self.cube_range)
            .filter(|(&m, r)| m && r[0] <= r[1])
            .count()
    }

    /// Number of cubes whose ordinates are kept.
    fn cubes_kept(&self) -> usize {
        (0..self.slot.len()).filter(|&l| self.kept(l)).count()
    }

    /// True when local cube `l` (index in the brick) has its ordinates here.
    #[inline]
    pub(crate) fn kept(&self, l: usize) -> bool {
        self.slot[l] != NOT_KEPT
    }

    /// Where kept cube `l` (at `p` in the brick, of `s^3` cubes) is: the index of its
    /// corner in `ordinates`, and the lattice it lies in (the brick's, or its own
    /// block), whose point strides give the offsets of its coefficients.
    #[inline(always)]
    pub(crate) fn cube(&self, l: usize, p: [usize; 3], s: usize) -> (usize, LatticeDims) {
        if self.dense {
            let d = LatticeDims { cubes: [s; 3] };
            (d.cube_base(p), d)
        } else {
            (64 * self.slot[l] as usize, BLOCK)
        }
    }

    /// True when the ordinates are the brick's lattice (else compact blocks).
    #[inline(always)]
    pub(crate) fn is_dense(&self) -> bool {
        self.dense
    }

    /// Bytes this brick holds.
    fn bytes(&self) -> usize {
        self.ordinates.bytes() + self.slot.len() * 13 + std::mem::size_of::<Self>()
    }
}

/// Which cubes of a brick a request needs kept.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Want<'a> {
    /// One cube, by its index in the brick (a query away from the levels in view):
    /// made with its neighbours.
    Cube(usize),
    /// The cubes whose range (or bound) holds one of these levels.
    Levels(&'a [f64]),
}

/// True when one of `isos` lies in `r`.
#[inline]
pub(crate) fn range_has_level(r: [f32; 2], isos: &[f64]) -> bool {
    isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64)
}

/// What an on-demand volume's cache holds, for reports and tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheStats {
    /// Brick edge in BT cubes.
    pub brick_cubes: usize,
    /// Number of bricks of the grid.
    pub bricks: usize,
    /// Bricks made or extended since the volume was made (a brick evicted and made
    /// again, or extended for another level, counts again; one extended by the cube a
    /// query away from the levels reads does not).
    pub made: usize,
    /// Bricks held now.
    pub cached: usize,
    /// Cubes of the held bricks whose ordinates were made (a brick makes only the
    /// cubes whose bound can hold a requested level).
    pub cubes_made: usize,
    /// Cubes of the held bricks whose ordinates are kept (those whose exact range holds
    /// a requested level, or a query's cube).
    pub cubes_kept: usize,
    /// Bytes the held bricks use.
    pub cached_bytes: usize,
    /// The most bytes one brick may hold (every cube kept); budgets are checked
    /// against this many per brick a request may need.
    pub brick_bytes: usize,
    /// The cache budget in bytes.
    pub budget: usize,
    /// Bytes of the stored samples (padded, prefiltered where the kernel needs it).
    pub sample_bytes: usize,
}

struct Entry {
    brick: Arc<Brick>,
    used: u64,
}

#[derive(Default)]
struct Cache {
    map: HashMap<usize, Entry>,
    bytes: usize,
    clock: u64,
}

/// The samples, the filter's phase sub-kernels, the brick bounds and the cache.
pub(crate) struct OnDemand {
    plan: LatticePlan,
    dims: LatticeDims,
    size: usize,
    /// `log2(size)` when `size` is a power of two (cube to brick by shifts).
    shift: Option<u32>,
    grid: [usize; 3],
    bounds: Vec<[f32; 2]>,
    /// The extremes of the phases' weight sums, for bounds.
    weights: WeightExtremes,
    precision: Precision,
    budget: AtomicUsize,
    made: AtomicUsize,
    cache: Mutex<Cache>,
}

impl std::fmt::Debug for OnDemand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnDemand")
            .field("cubes", &self.dims.cubes)
            .field("brick", &self.size)
            .finish_non_exhaustive()
    }
}

/// Over the phases of a filter: the least and greatest sum of weights, the greatest
/// sum of their magnitudes, and the greatest relative rounding of a computed ordinate
/// ([`PhaseBound`]). An ordinate of any phase from samples in `[lo, hi]` lies within
/// [`window_bound`] of them, widened by `err m`, `m` the samples' largest magnitude.
#[derive(Clone, Copy, Debug)]
struct WeightExtremes {
    sum: [f64; 2],
    abs: f64,
    err: f64,
}

impl WeightExtremes {
    fn of(phases: &[PhaseBound]) -> Self {
        let mut w = Self {
            sum: [f64::INFINITY, f64::NEG_INFINITY],
            abs: 0.0,
            err: 0.0,
        };
        for p in phases {
            w.sum = [w.sum[0].min(p.pos + p.neg), w.sum[1].max(p.pos + p.neg)];
            w.abs = w.abs.max(p.pos - p.neg);
            w.err = w.err.max(p.rounding);
        }
        w
    }
}

/// `x` rounded down to an f32.
fn down(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        f.next_down()
    } else {
        f
    }
}

/// `x` rounded up to an f32.
fn up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

/// The least and greatest coordinate along `axis` of the cubes `new` (indices in a
/// brick of `s^3`, x fastest); None when there are none.
fn new_extent(new: &[usize], s: usize, axis: usize) -> Option<[usize; 2]> {
    let stride = s.pow(axis as u32);
    new.iter()
        .map(|&l| (l / stride) % s)
        .fold(None, |e, c| match e {
            None => Some([c, c]),
            Some([lo, hi]) => Some([lo.min(c), hi.max(c)]),
        })
}

/// Min and max of `pad` (x fastest, lengths `len`) over every box `wins[0][i] x
/// wins[1][j] x wins[2][k]` (inclusive sample ranges per axis, none empty),
/// x fastest: running passes along z (whole rows at once), then y (whole rows), then
/// x (the short windows of each row), so the first two are plain element-wise passes
/// over contiguous rows. Samples are finite: plain comparisons.
fn box_minmax(pad: &[f32], len: [usize; 3], wins: [&[[usize; 2]]; 3]) -> Vec<[f32; 2]> {
    /// `lo[i] = min(lo[i], v[i])`.
    fn min_into(lo: &mut [f32], v: &[f32]) {
        lo.iter_mut()
            .zip(v)
            .for_each(|(l, &x)| *l = if x < *l { x } else { *l });
    }
    /// `hi[i] = max(hi[i], v[i])`.
    fn max_into(hi: &mut [f32], v: &[f32]) {
        hi.iter_mut()
            .zip(v)
            .for_each(|(h, &x)| *h = if x > *h { x } else { *h });
    }
    let n = wins.map(<[_]>::len);
    let base: [usize; 3] = std::array::from_fn(|a| wins[a].iter().map(|w| w[0]).min().unwrap_or(0));
    let span: [usize; 3] =
        std::array::from_fn(|a| wins[a].iter().map(|w| w[1] + 1).max().unwrap_or(0) - base[a]);
    let w0 = span[0];
    let row = |z: usize, y: usize| &pad[(z * len[1] + y) * len[0] + base[0]..][..w0];
    // z: (window z, y, x).
    let area = span[1] * w0;
    let mut zlo = vec![f32::INFINITY; n[2] * area];
    let mut zhi = vec![f32::NEG_INFINITY; n[2] * area];
    for (wz, w) in wins[2].iter().enumerate() {
        for z in w[0]..=w[1] {
            for y in 0..span[1] {
                let at = wz * area + y * w0;
                min_into(&mut zlo[at..at + w0], row(z, base[1] + y));
                max_into(&mut zhi[at..at + w0], row(z, base[1] + y));
            }
        }
    }
    // y: (window z, window y, x).
    let mut ylo = vec![f32::INFINITY; n[2] * n[1] * w0];
    let mut yhi = vec![f32::NEG_INFINITY; n[2] * n[1] * w0];
    for wz in 0..n[2] {
        for (wy, w) in wins[1].iter().enumerate() {
            let at = (wz * n[1] + wy) * w0;
            for y in w[0] - base[1]..=w[1] - base[1] {
                let src = wz * area + y * w0;
                min_into(&mut ylo[at..at + w0], &zlo[src..src + w0]);
                max_into(&mut yhi[at..at + w0], &zhi[src..src + w0]);
            }
        }
    }
    // x: (window z, window y, window x).
    let mut out = Vec::with_capacity(n[2] * n[1] * n[0]);
    for r in 0..n[2] * n[1] {
        let (lo, hi) = (&ylo[r * w0..], &yhi[r * w0..]);
        for w in wins[0] {
            let at = w[0] - base[0]..=w[1] - base[0];
            let l = lo[at.clone()]
                .iter()
                .fold(f32::INFINITY, |m, &v| if v < m { v } else { m });
            let h = hi[at]
                .iter()
                .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
            out.push([l, h]);
        }
    }
    out
}

impl OnDemand {
    /// Bounds every brick of `dims` (bricks of `size` cubes) from the samples of
    /// `plan`. Fails when `size` is 0 or the budget cannot hold one brick.
    pub(crate) fn new(
        plan: LatticePlan,
        dims: LatticeDims,
        size: usize,
        precision: Precision,
        budget: usize,
    ) -> Result<Self> {
        if size == 0 || size > 256 {
            return Err(crate::error::invalid(format!(
                "brick size {size} must be in 1..=256 cubes"
            )));
        }
        if plan.cube_rings().is_none() {
            return Err(crate::error::invalid(
                "an on-demand BT Volume needs the plan of a filter (its cube bounds)",
            ));
        }
        let grid = dims.cubes.map(|c| c.div_ceil(size));
        let nb = grid.iter().fold(1usize, |n, &g| n.saturating_mul(g));
        // The bounds and a frame's brick slots (with margin).
        crate::error::check_memory(nb.saturating_mul(40), "the brick table")?;
        let mut od = Self {
            weights: WeightExtremes::of(plan.phase_bounds()),
            plan,
            dims,
            size,
            shift: size.is_power_of_two().then(|| size.trailing_zeros()),
            grid,
            bounds: Vec::new(),
            precision,
            budget: AtomicUsize::new(0),
            made: AtomicUsize::new(0),
            cache: Mutex::new(Cache::default()),
        };
        // Per axis, the padded samples each brick's cubes read; min/max over those
        // boxes a slab of bricks at a time.
        let win: [Vec<[usize; 2]>; 3] = std::array::from_fn(|a| {
            (0..grid[a])
                .map(|b| {
                    let c0 = b * size;
                    od.sample_window(a, c0, (c0 + size).min(dims.cubes[a]) - 1)
                })
                .collect()
        });
        let (pad, len) = od.plan.padded();
        let slabs: Vec<Vec<[f32; 2]>> = win[2]
            .par_iter()
            .map(|wz| {
                box_minmax(pad, len, [&win[0], &win[1], std::slice::from_ref(wz)])
                    .iter()
                    .map(|r| od.bound(r[0], r[1]))
                    .collect()
            })
            .collect();
        let bounds: Vec<[f32; 2]> = slabs.concat();
        if precision == Precision::F16 {
            let max = bounds
                .iter()
                .fold(0f32, |m, b| m.max(b[0].abs()).max(b[1].abs()));
            if max > f16::MAX.to_f32() {
                return Err(Error::Unsupported(format!(
                    "ordinates may reach {max}, beyond f16 (max {}); use f32",
                    f16::MAX
                )));
            }
        }
        od.bounds = bounds;
        od.set_budget(budget)?;
        Ok(od)
    }

    /// The padded samples along `axis` (first and last) that the ordinates of cubes
    /// `c0 ..= c1` (lattice coordinates `3 c0 ..= 3 c1 + 3`) read.
    #[inline]
    fn sample_window(&self, axis: usize, c0: usize, c1: usize) -> [usize; 2] {
        self.plan.sample_window(axis, 3 * c0, 3 * c1 + 3)
    }

    /// What an ordinate can reach from samples in `[lo, hi]`: through the extremes of
    /// the phases' weight sums, widened as [`Self::widen`] does.
    #[inline]
    fn bound(&self, lo: f32, hi: f32) -> [f32; 2] {
        let w = &self.weights;
        let (lo, hi) = (lo as f64, hi as f64);
        self.widen(window_bound(w.sum, w.abs, lo, hi), lo.abs().max(hi.abs()))
    }

    /// The exact bound `[a, c]` of ordinates from samples of magnitude at most `m`,
    /// widened by the worst rounding of an n-term f32 sum (and of the f16 store), as
    /// f32.
    #[inline]
    fn widen(&self, [a, c]: [f64; 2], m: f64) -> [f32; 2] {
        let err = self.weights.err * m;
        let (a, c) = (a - err, c + err);
        let f16_margin = match self.precision {
            Precision::F32 => 0.0,
            Precision::F16 => 1.0 / 1024.0,
        };
        let s = f16_margin * a.abs().max(c.abs()) + f16_margin * 1e-4;
        [down(a - s), up(c + s)]
    }

    /// First cube and number of cubes per axis of brick `bi`.
    fn brick_box(&self, bi: usize) -> ([usize; 3], [usize; 3]) {
        let (g, s) = (self.grid, self.size);
        let b = [bi % g[0], (bi / g[0]) % g[1], bi / (g[0] * g[1])];
        let c0: [usize; 3] = std::array::from_fn(|a| b[a] * s);
        let nc = std::array::from_fn(|a| (c0[a] + s).min(self.dims.cubes[a]) - c0[a]);
        (c0, nc)
    }

    /// The samples and sub-kernels the bricks are made from.
    pub(crate) fn plan(&self) -> &LatticePlan {
        &self.plan
    }

    /// Bricks per axis.
    pub(crate) fn grid(&self) -> [usize; 3] {
        self.grid
    }

    /// Brick edge in cubes.
    pub(crate) fn size(&self) -> usize {
        self.size
    }

    /// The bound of every brick (x fastest).
    pub(crate) fn bounds(&self) -> &[[f32; 2]] {
        &self.bounds
    }

    /// Storage precision of the bricks.
    pub(crate) fn precision(&self) -> Precision {
        self.precision
    }

    /// The most bytes one brick may hold (dense, every cube kept).
    pub(crate) fn brick_bytes(&self) -> usize {
        let n = 3 * self.size + 1;
        let per = match self.precision {
            Precision::F32 => 4,
            Precision::F16 => 2,
        };
        n * n * n * per + self.size.pow(3) * 13 + std::mem::size_of::<Brick>()
    }

    /// Sets the cache budget; fails when it cannot hold one brick.
    pub(crate) fn set_budget(&self, bytes: usize) -> Result<()> {
        if bytes < self.brick_bytes() {
            return Err(Error::TooLarge(format!(
                "a cache budget of {bytes} bytes cannot hold one brick of {} cubes ({} bytes); \
                 raise the budget",
                self.size,
                self.brick_bytes()
            )));
        }
        self.budget.store(bytes, Ordering::Relaxed);
        let mut cache = self.lock();
        self.evict(&mut cache, &[]);
        Ok(())
    }

    /// What the cache holds.
    pub(crate) fn stats(&self) -> CacheStats {
        let cache = self.lock();
        CacheStats {
            brick_cubes: self.size,
            bricks: self.bounds.len(),
            made: self.made.load(Ordering::Relaxed),
            cached: cache.map.len(),
            cubes_made: cache.map.values().map(|e| e.brick.cubes_made()).sum(),
            cubes_kept: cache.map.values().map(|e| e.brick.cubes_kept()).sum(),
            cached_bytes: cache.bytes,
            brick_bytes: self.brick_bytes(),
            budget: self.budget.load(Ordering::Relaxed),
            sample_bytes: self.plan.padded().0.len() * 4,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Cache> {
        // A panic while the lock was held cannot leave the map inconsistent (every
        // change is one insert or remove), so a poisoned lock is still usable.
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Brick of cube `c`, and `c`'s index inside it.
    #[inline]
    pub(crate) fn brick_of(&self, c: [usize; 3]) -> (usize, [usize; 3]) {
        let b = match self.shift {
            Some(k) => c.map(|v| v >> k),
            None => c.map(|v| v / self.size),
        };
        let s = self.size;
        (
            b[0] + self.grid[0] * (b[1] + self.grid[1] * b[2]),
            [c[0] - b[0] * s, c[1] - b[1] * s, c[2] - b[2] * s],
        )
    }

    /// The bound of every cube of the brick at `c0` (`nc` cubes per axis) from the
    /// samples its ordinates read (cubes outside the grid: empty): by the min and max of
    /// the nested boxes of [`LatticePlan::cube_rings`].
    fn cube_bounds(&self, c0: [usize; 3], nc: [usize; 3]) -> Vec<[f32; 2]> {
        let s = self.size;
        let win: [Vec<[usize; 2]>; 3] = std::array::from_fn(|a| {
            (0..nc[a])
                .map(|i| self.sample_window(a, c0[a] + i, c0[a] + i))
                .collect()
        });
        let (pad, len) = self.plan.padded();
        let minmax = |w: &[Vec<[usize; 2]>; 3]| box_minmax(pad, len, [&w[0], &w[1], &w[2]]);
        let rings = self.plan.cube_rings().expect("checked in new");
        // Per box, the min and max of each cube's samples there.
        let boxes: Vec<Vec<[f32; 2]>> = (0..rings.boxes())
            .map(|b| {
                minmax(&std::array::from_fn(|a| {
                    win[a]
                        .iter()
                        .enumerate()
                        .map(|(i, &w)| rings.box_window(c0[a] + i, b, w))
                        .collect()
                }))
            })
            .collect();
        let window = boxes.last().expect("a box");
        let mut range = vec![[0f32; 2]; boxes.len()];
        let bounds = (0..window.len()).map(|i| {
            let p = [i % nc[0], (i / nc[0]) % nc[1], i / (nc[0] * nc[1])];
            range.iter_mut().zip(&boxes).for_each(|(r, b)| *r = b[i]);
            let m = window[i][0].abs().max(window[i][1].abs()) as f64;
            let c = std::array::from_fn(|a| c0[a] + p[a]);
            self.widen(rings.bound(c, &range), m)
        });
        let mut out = vec![[f32::INFINITY, f32::NEG_INFINITY]; s * s * s];
        for (i, r) in bounds.enumerate() {
            let (x, y, z) = (i % nc[0], (i / nc[0]) % nc[1], i / (nc[0] * nc[1]));
            out[x + s * (y + s * z)] = r;
        }
        out
    }

    /// Brick `bi` with every cube `want` needs kept: `old` (a brick made for other
    /// levels) extended, or a new one. No cache.
    fn make(&self, bi: usize, want: Want<'_>, old: Option<&Brick>) -> Brick {
        let s = self.size;
        let (c0, nc) = self.brick_box(bi);
        let n = 3 * s + 1;
        let (mut cube_range, mut made) = match old {
            Some(b) => (b.cube_range.clone(), b.made.clone()),
            None => {
                let range = self.cube_bounds(c0, nc);
                let made = range.iter().map(|r| r[0] > r[1]).collect();
                (range, made)
            }
        };
        // Cubes to make: those needed and not kept (a cube made for other levels and
        // not kept is made again). A query makes its cube's neighbourhood, which the
        // queries after it are likely to read, and once a brick's queries have filled
        // an eighth of it, the rest: so queries all over a brick fill it in a few steps.
        let not_kept = |l: usize| !old.is_some_and(|b| b.kept(l));
        let in_grid = |l: usize| cube_range[l][0] <= cube_range[l][1];
        let new: Vec<usize> = match want {
            Want::Levels(isos) => (0..s * s * s)
                .filter(|&l| not_kept(l) && range_has_level(cube_range[l], isos))
                .collect(),
            Want::Cube(_) if old.is_some_and(|b| 8 * b.cubes_kept() >= s * s * s) => (0..s * s * s)
                .filter(|&l| not_kept(l) && in_grid(l))
                .collect(),
            Want::Cube(c) => {
                let p = [c % s, (c / s) % s, c / (s * s)];
                let near = |a: usize, v: usize| p[a].abs_diff(v) <= 1;
                (0..s * s * s)
                    .filter(|&l| near(0, l % s) && near(1, (l / s) % s) && near(2, l / (s * s)))
                    .filter(|&l| not_kept(l) && in_grid(l))
                    .collect()
            }
        };
        SCRATCH.with_borrow_mut(|lat| {
            lat.resize(n * n * n, 0.0);
            self.fill(&new, c0, nc, lat);
            if self.precision == Precision::F16 {
                // As stored (rounding twice is rounding once).
                for &l in &new {
                    cube_points(l, s).for_each(|i| lat[i] = f16::from_f32(lat[i]).to_f32());
                }
            }
            // The exact range of every new cube; those that hold a wanted level (or, for
            // a query, all of them) are kept.
            let mut keep = Vec::with_capacity(new.len());
            for &l in &new {
                let p = [l % s, (l / s) % s, l / (s * s)];
                cube_range[l] = cube_block_range(lat, p, [n; 3]);
                made[l] = true;
                let wanted = match want {
                    Want::Cube(_) => true,
                    Want::Levels(isos) => range_has_level(cube_range[l], isos),
                };
                if wanted {
                    keep.push(l);
                }
            }
            let kept_before = old.map_or(0, Brick::cubes_kept);
            let (ordinates, slot, dense) = if old.is_some_and(|b| b.dense)
                || 64 * (kept_before + keep.len()) > n * n * n
            {
                // Dense: the old brick's lattice (or a new one with the old blocks put
                // in), with every new cube's block written in.
                let mut slot = old.map_or_else(|| vec![NOT_KEPT; s * s * s], |b| b.slot.clone());
                let mut ord = match old {
                    Some(b) if b.dense => b.ordinates.clone(),
                    _ => {
                        let mut ord = Ordinates::zeros(self.precision, n * n * n);
                        if let Some(b) = old {
                            for l in (0..s * s * s).filter(|&l| b.kept(l)) {
                                let at = 64 * b.slot[l] as usize;
                                for (k, i) in cube_points(l, s).enumerate() {
                                    ord.set(i, b.ordinates.get(at + k) as f32);
                                }
                                slot[l] = 0;
                            }
                        }
                        ord
                    }
                };
                for &l in &new {
                    cube_points(l, s).for_each(|i| ord.set(i, lat[i]));
                    slot[l] = 0;
                }
                (ord, slot, true)
            } else {
                // Compact: the old blocks, then the new kept ones.
                let (mut ord, mut slot) = match old {
                    Some(b) => (b.ordinates.clone(), b.slot.clone()),
                    None => (
                        Ordinates::zeros(self.precision, 0),
                        vec![NOT_KEPT; s * s * s],
                    ),
                };
                ord.reserve(64 * keep.len());
                for &l in &keep {
                    slot[l] = (ord.len() / 64) as u32;
                    ord.extend(cube_points(l, s).map(|i| lat[i]));
                }
                (ord, slot, false)
            };
            // A cube added for a query is not a brick made.
            if old.is_none() || matches!(want, Want::Levels(_)) {
                self.made.fetch_add(1, Ordering::Relaxed);
            }
            Brick {
                ordinates,
                dense,
                slot,
                cube_range,
                made,
            }
        })
    }

    /// Fills, in `lat` (the brick's `(3 size + 1)^3` lattice, x fastest), the
    /// ordinates of the cubes `new` (indices in the brick at cube `c0`, `nc` cubes per
    /// axis), and for plans that fill spans the cubes between them along x too (with
    /// their own ordinates); the rest of `lat` is left as it was.
    fn fill(&self, new: &[usize], c0: [usize; 3], nc: [usize; 3], lat: &mut [f32]) {
        let s = self.size;
        let n = 3 * s + 1;
        // Per cube row (y, z): the new cubes along x as bits; then each lattice row
        // (ly, lz) of the new cubes is filled as runs of cubes along x.
        let words = s.div_ceil(64);
        let mut bits = vec![0u64; s * s * words];
        for &l in new {
            let x = l % s;
            bits[(l / s) * words + x / 64] |= 1 << (x % 64);
        }
        // A lattice coordinate's cubes along one axis: the one it lies in, and the one
        // below when it is on their shared face.
        let span = |lv: usize, ncv: usize| {
            let hi = (lv / 3).min(ncv - 1);
            let lo = if lv.is_multiple_of(3) {
                (lv / 3).saturating_sub(1)
            } else {
                hi
            };
            lo..=hi
        };
        // The box of the new cubes: what a separable plan makes the values of.
        let Some(extent) = (0..3)
            .map(|a| new_extent(new, s, a))
            .collect::<Option<Vec<[usize; 2]>>>()
        else {
            return;
        };
        let g0 = c0.map(|c| 3 * c);
        let block = self.plan.block(
            std::array::from_fn(|a| g0[a] + 3 * extent[a][0]),
            std::array::from_fn(|a| g0[a] + 3 * extent[a][1] + 3),
        );
        let mut mask = vec![0u64; words];
        for lz in 0..=3 * nc[2] {
            for ly in 0..=3 * nc[1] {
                mask.iter_mut().for_each(|m| *m = 0);
                for cz in span(lz, nc[2]) {
                    for cy in span(ly, nc[1]) {
                        let b = &bits[(cy + s * cz) * words..][..words];
                        mask.iter_mut().zip(b).for_each(|(m, &b)| *m |= b);
                    }
                }
                if mask.iter().all(|&m| m == 0) {
                    continue;
                }
                let at = n * (ly + n * lz);
                let has = |x: usize| mask[x / 64] >> (x % 64) & 1 == 1;
                let mut fill = |x0: usize, x1: usize| {
                    // The cubes x0..x1: lattice points 3 x0 ..= 3 x1.
                    let (m0, m1) = (3 * x0, 3 * x1 + 1);
                    let g = [g0[0] + m0, g0[1] + ly, g0[2] + lz];
                    self.plan.fill_row(&block, g, &mut lat[at + m0..at + m1]);
                };
                if self.plan.fills_spans() {
                    // One span from the first new cube to the last.
                    let first = (0..nc[0]).find(|&x| has(x));
                    let last = (0..nc[0]).rev().find(|&x| has(x));
                    if let (Some(x0), Some(x1)) = (first, last) {
                        fill(x0, x1 + 1);
                    }
                    continue;
                }
                let mut x = 0;
                while x < nc[0] {
                    if !has(x) {
                        x += 1;
                        continue;
                    }
                    let x0 = x;
                    while x < nc[0] && has(x) {
                        x += 1;
                    }
                    fill(x0, x);
                }
            }
        }
    }

    /// Brick `bi` with every cube `want` needs, from the cache or made (and cached).
    pub(crate) fn brick(&self, bi: usize, want: Want<'_>) -> Arc<Brick> {
        let old = {
            let mut cache = self.lock();
            cache.clock += 1;
            let clock = cache.clock;
            match cache.map.get_mut(&bi) {
                Some(e) => {
                    e.used = clock;
                    if e.brick.serves(want) {
                        return e.brick.clone();
                    }
                    Some(e.brick.clone())
                }
                None => None,
            }
        };
        let brick = Arc::new(self.make(bi, want, old.as_deref()));
        drop(old);
        let mut cache = self.lock();
        let kept = self.insert(&mut cache, bi, brick, want);
        self.evict(&mut cache, &[bi]);
        kept
    }

    /// Inserts `brick` as brick `bi` unless another thread put one that serves `want`
    /// first; returns the one kept.
    fn insert(
        &self,
        cache: &mut Cache,
        bi: usize,
        brick: Arc<Brick>,
        want: Want<'_>,
    ) -> Arc<Brick> {
        cache.clock += 1;
        let used = cache.clock;
        if let Some(e) = cache.map.get_mut(&bi) {
            e.used = used;
            if e.brick.serves(want) {
                return e.brick.clone();
            }
            let was = e.brick.bytes();
            e.brick = brick.clone();
            cache.bytes = cache.bytes - was + brick.bytes();
            return brick;
        }
        cache.bytes += brick.bytes();
        cache.map.insert(
            bi,
            Entry {
                brick: brick.clone(),
                used,
            },
        );
        brick
    }

    /// Drops the least recently used bricks that nothing else holds until the cache is
    /// within its budget (bricks in use stay, so it may stay over).
    fn evict(&self, cache: &mut Cache, keep: &[usize]) {
        let budget = self.budget.load(Ordering::Relaxed);
        if cache.bytes <= budget {
            return;
        }
        let mut free: Vec<(u64, usize)> = cache
            .map
            .iter()
            .filter(|(k, e)| Arc::strong_count(&e.brick) == 1 && !keep.contains(k))
            .map(|(&k, e)| (e.used, k))
            .collect();
        free.sort_unstable();
        for (_, k) in free {
            if cache.bytes <= budget {
                break;
            }
            if let Some(e) = cache.map.remove(&k) {
                cache.bytes -= e.brick.bytes();
            }
        }
    }

    /// The bricks whose bound holds one of `isos`; fails when they might not fit the
    /// cache budget or the memory limit (counting each at its most, every cube kept).
    pub(crate) fn check_budget(&self, isos: &[f64]) -> Result<Vec<usize>> {
        let need: Vec<usize> = (0..self.bounds.len())
            .filter(|&i| range_has_level(self.bounds[i], isos))
            .collect();
        let bytes = need.len().saturating_mul(self.brick_bytes());
        let budget = self.budget.load(Ordering::Relaxed);
        if bytes > budget {
            return Err(Error::TooLarge(format!(
                "the {} bricks that can hold iso {isos:?} may need up to {} MB, more than \
                 the cache budget of {} MB; raise the budget (CLI --cache-mb) or choose a \
                 level with less surface",
                need.len(),
                bytes >> 20,
                budget >> 20
            )));
        }
        crate::error::check_memory(bytes, "the bricks of these iso levels")?;
        Ok(need)
    }

    /// Every brick whose bound holds one of `isos`, made where missing (in parallel);
    /// the others None. Fails, before making anything, when those bricks do not fit
    /// the budget.
    pub(crate) fn bricks_for(&self, isos: &[f64], stage: Stage) -> Result<Vec<Option<Arc<Brick>>>> {
        let need = self.check_budget(isos)?;
        let mut out: Vec<Option<Arc<Brick>>> = vec![None; self.bounds.len()];
        let want = Want::Levels(isos);
        // Missing bricks, and cached ones made for other levels (to extend).
        let mut missing: Vec<(usize, Option<Arc<Brick>>)> = Vec::new();
        {
            let mut cache = self.lock();
            cache.clock += 1;
            let clock = cache.clock;
            for &i in &need {
                match cache.map.get_mut(&i) {
                    Some(e) => {
                        e.used = clock;
                        if e.brick.serves(want) {
                            out[i] = Some(e.brick.clone());
                        } else {
                            missing.push((i, Some(e.brick.clone())));
                        }
                    }
                    None => missing.push((i, None)),
                }
            }
        }
        // Cancelled part way, the bricks made so far are dropped, not cached.
        let done = stage.counter(missing.len());
        let made: Vec<(usize, Arc<Brick>)> = missing
            .into_par_iter()
            .map(|(i, old)| {
                done.check()?;
                let b = Arc::new(self.make(i, want, old.as_deref()));
                done.add(1)?;
                Ok((i, b))
            })
            .collect::<Result<_>>()?;
        let mut cache = self.lock();
        for (i, b) in made {
            out[i] = Some(self.insert(&mut cache, i, b, want));
        }
        self.evict(&mut cache, &need);
        Ok(out)
    }

    /// The box (first cube, last cube + 1 per axis) of the cubes whose exact range holds
    /// one of `isos`; None when none does. Makes only the bricks that could still widen
    /// the box found so far: the outermost first, a batch at a time in parallel.
    pub(crate) fn active_box(&self, isos: &[f64]) -> Result<Option<([usize; 3], [usize; 3])>> {
        let (g, s, cubes) = (self.grid, self.size, self.dims.cubes);
        let coords = |bi: usize| [bi % g[0], (bi / g[0]) % g[1], bi / (g[0] * g[1])];
        let shell = |bi: usize| {
            let b = coords(bi);
            (0..3).map(|k| b[k].min(g[k] - 1 - b[k])).min().unwrap_or(0)
        };
        let mut order = self.check_budget(isos)?;
        order.sort_by_key(|&bi| shell(bi));
        let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
        let batch = 2 * rayon::current_num_threads().max(1);
        let mut next = 0;
        while next < order.len() {
            let mut take = Vec::with_capacity(batch);
            while next < order.len() && take.len() < batch {
                let c0 = coords(order[next]).map(|b| b * s);
                if (0..3).any(|k| c0[k] < lo[k] || (c0[k] + s).min(cubes[k]) > hi[k]) {
                    take.push(order[next]);
                }
                next += 1;
            }
            let boxes: Vec<([usize; 3], [usize; 3])> = take
                .par_iter()
                .map(|&bi| {
                    let b = self.brick(bi, Want::Levels(isos));
                    let c0 = coords(bi).map(|v| v * s);
                    let (mut a, mut z) = ([usize::MAX; 3], [0usize; 3]);
                    for (l, r) in b.cube_range.iter().enumerate() {
                        if range_has_level(*r, isos) {
                            let p = [l % s, (l / s) % s, l / (s * s)];
                            for k in 0..3 {
                                a[k] = a[k].min(c0[k] + p[k]);
                                z[k] = z[k].max(c0[k] + p[k] + 1);
                            }
                        }
                    }
                    (a, z)
                })
                .collect();
            for (a, z) in boxes {
                for k in 0..3 {
                    lo[k] = lo[k].min(a[k]);
                    hi[k] = hi[k].max(z[k]);
                }
            }
        }
        Ok((lo[0] != usize::MAX).then_some((lo, hi)))
    }
}
