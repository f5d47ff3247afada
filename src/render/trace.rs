//! Ray traversal of a BT Volume: macrocell DDA with min/max skipping, then cubes, then
//! the <= 4 Kuhn tetrahedron segments of a cube; on each segment the exact cubic along
//! the ray, shifted by each iso level, and its roots.
//!
//! Watertight by construction: the value at a segment's end is carried over as the
//! next segment's start value, so both tetrahedra at a shared face decide with the same
//! number and a surface crossing the face is found in exactly one of them. The carry is
//! reset only where a cube whose range excludes every level is skipped.
//!
//! Every cell boundary distance is computed afresh from its plane (`(plane - o) / d`,
//! as a product with the reciprocal), never accumulated, and a walk started mid-ray
//! agrees with those distances about which cell it is in, so the segments, and hence
//! the hits, do not depend on how empty space was skipped: [`trace`] tests the volume's
//! macrocell and cube ranges against the levels as it goes, while [`PreparedTrace`]
//! does those tests once for a frame (one bit per cell, with a macrocell size chosen
//! for the levels at hand) and gives exactly the same hits.

use half::f16;

use crate::bezier::{self, Coeffs};
use crate::btvolume::{ActiveCubes, BtVolume, Ordinates, Precision};
use crate::error::Result;
use crate::lattice::{barycentric, kuhn_tet, LatticeDims};
use crate::ondemand::{range_has_level, Brick, OnDemand, Want};
use crate::render::camera::Ray;
use crate::roots;
use std::sync::{Arc, OnceLock};

/// One ray-isosurface intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray (world units).
    pub t: f64,
    /// Index of the iso level hit.
    pub level: usize,
    /// World position.
    pub position: [f64; 3],
    /// World-space gradient of the field at the hit (points to increasing values).
    pub gradient: [f64; 3],
}

/// How far a trace goes, for benchmarks that split its cost: the macrocell walk alone,
/// also the cube walks in active macrocells (without solving their cubes), or all of
/// it. Only [`TraceDepth::Full`] finds hits.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TraceDepth {
    Blocks,
    Cubes,
    #[default]
    Full,
}

/// Tallies of a trace's work ([`PreparedTrace::trace_counted`]), for benchmarks that
/// show where its time goes.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraceCounts {
    /// Rays traced.
    pub rays: usize,
    /// Rays that enter the grid box.
    pub rays_in: usize,
    /// Macrocells walked through.
    pub blocks: usize,
    /// Active macrocells whose cubes are walked.
    pub block_entries: usize,
    /// Cubes walked through in them.
    pub cubes: usize,
    /// Cubes whose range holds a level, their segments solved.
    pub active_cubes: usize,
    /// Tetrahedron segments restricted to a cubic.
    pub segments: usize,
    /// Cubics handed to the root finder (not ruled out by their coefficients).
    pub root_calls: usize,
}

impl TraceCounts {
    /// Adds `o`'s tallies.
    pub fn add(&mut self, o: &TraceCounts) {
        self.rays += o.rays;
        self.rays_in += o.rays_in;
        self.blocks += o.blocks;
        self.block_entries += o.block_entries;
        self.cubes += o.cubes;
        self.active_cubes += o.active_cubes;
        self.segments += o.segments;
        self.root_calls += o.root_calls;
    }
}

/// What watches a trace, for benchmarks: nothing (`()`, compiled away: the renderers'
/// traces), a [`TraceDepth`] that stops it early, or [`TraceCounts`] that tally it.
trait Probe {
    /// How far the trace goes.
    #[inline(always)]
    fn depth(&self) -> TraceDepth {
        TraceDepth::Full
    }
    /// Tallies a step of the trace.
    #[inline(always)]
    fn count(&mut self, _: impl FnOnce(&mut TraceCounts)) {}
}

impl Probe for () {}

impl Probe for TraceDepth {
    #[inline(always)]
    fn depth(&self) -> TraceDepth {
        *self
    }
}

impl Probe for TraceCounts {
    #[inline(always)]
    fn count(&mut self, f: impl FnOnce(&mut TraceCounts)) {
        f(self)
    }
}

/// Ray state in cube units, with the reciprocals the traversal needs.
struct CubeRay {
    o: [f64; 3],
    d: [f64; 3],
    /// `1 / d` per axis (unused where `d` is zero).
    inv_d: [f64; 3],
    /// For the Kuhn cuts `f_i = f_j` of the axis pairs (0,1), (0,2), (1,2): `o_i - o_j`
    /// and `1 / (d_i - d_j)` (zero where the ray is parallel to the cut planes).
    o_ij: [f64; 3],
    inv_d_ij: [f64; 3],
}

/// Axis pairs of the Kuhn cut planes.
const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

impl CubeRay {
    #[inline(always)]
    fn new(o: [f64; 3], d: [f64; 3]) -> CubeRay {
        let dd = [d[0] - d[1], d[0] - d[2], d[1] - d[2]];
        // All six reciprocals at once (vector divisions where the target has them).
        let num = [d[0], d[1], d[2], dd[0], dd[1], dd[2], 1.0, 1.0];
        let mut inv = [0.0; 8];
        for (r, x) in inv.iter_mut().zip(num) {
            *r = 1.0 / x;
        }
        let nz = |p: usize| if dd[p] != 0.0 { inv[3 + p] } else { 0.0 };
        CubeRay {
            o,
            d,
            inv_d: [inv[0], inv[1], inv[2]],
            o_ij: [o[0] - o[1], o[0] - o[2], o[1] - o[2]],
            inv_d_ij: [nz(0), nz(1), nz(2)],
        }
    }

    #[inline]
    fn at(&self, t: f64) -> [f64; 3] {
        [
            self.o[0] + t * self.d[0],
            self.o[1] + t * self.d[1],
            self.o[2] + t * self.d[2],
        ]
    }
}

/// `floor(x)` as an integer (saturating; NaN gives 0), without a libm call.
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    i.saturating_sub(((i as f64) > x) as i64)
}

/// A 3D digital differential analyser over cells of size `cell` in `[lo, hi)`.
struct Walk {
    cell: [i64; 3],
    step: [i64; 3],
    t_next: [f64; 3],
    /// The plane (in cube units, an integer) each axis leaves the cell through, and
    /// its step: the exit distances are computed afresh from them, so they do not
    /// depend on where the walk started (a macrocell boundary is reached at exactly the
    /// distance its cubes' walk computes).
    plane: [f64; 3],
    dplane: [f64; 3],
    o: [f64; 3],
    inv_d: [f64; 3],
    lo: [i64; 3],
    hi: [i64; 3],
}

impl Walk {
    #[inline(always)]
    fn new(ray: &CubeRay, t: f64, cell: f64, lo: [i64; 3], hi: [i64; 3]) -> Walk {
        // Dividing by a power of two is exactly multiplying by its reciprocal.
        let pow2 = (cell as usize).is_power_of_two() && cell == (cell as usize) as f64;
        let inv_cell = 1.0 / cell;
        let p = ray.at(t);
        let mut w = Walk {
            cell: [0; 3],
            step: [0; 3],
            t_next: [f64::INFINITY; 3],
            plane: [0.0; 3],
            dplane: [0.0; 3],
            o: ray.o,
            inv_d: ray.inv_d,
            lo,
            hi,
        };
        for a in 0..3 {
            let q = if pow2 { p[a] * inv_cell } else { p[a] / cell };
            let mut c = floor_i64(q).clamp(lo[a], hi[a] - 1);
            let d = ray.d[a];
            if d != 0.0 {
                let s: i64 = if d > 0.0 { 1 } else { -1 };
                // The planes through which the ray enters and leaves cell `c`.
                let entry = |c: i64| (c + (s < 0) as i64) as f64 * cell;
                let exit = |c: i64| (c + (s > 0) as i64) as f64 * cell;
                let t_at = |plane: f64| (plane - ray.o[a]) * ray.inv_d[a];
                // Agree with the exit distances about where the ray is at `t` (the floor
                // of a rounded point can be one cell off next to a plane), so that a walk
                // started here visits the cells, with the same extents, of one that got
                // here cell by cell.
                let inside = |c: i64| c >= lo[a] && c < hi[a];
                if t_at(entry(c)) > t && inside(c - s) {
                    c -= s;
                } else if t_at(exit(c)) < t && inside(c + s) {
                    c += s;
                }
                w.step[a] = s;
                w.plane[a] = exit(c);
                w.dplane[a] = s as f64 * cell;
                w.t_next[a] = t_at(w.plane[a]);
            }
            w.cell[a] = c;
        }
        w
    }

    /// Exit distance of the current cell.
    #[inline(always)]
    fn exit(&self) -> f64 {
        let [t0, t1, t2] = self.t_next;
        fmin(fmin(t0, t1), t2)
    }

    /// Moves to the next cell, through the face reached first (the lowest axis on
    /// ties); false when leaving the bounds. Written with selects rather than an axis
    /// index so that the walk's state stays in registers.
    #[inline(always)]
    fn advance(&mut self) -> bool {
        let [t0, t1, t2] = self.t_next;
        let x = t0 <= t1 && t0 <= t2;
        let y = !x && t1 <= t2;
        let z = !x && !y;
        let mut inside = true;
        for (a, go) in [x, y, z].into_iter().enumerate() {
            if go {
                self.cell[a] += self.step[a];
                self.plane[a] += self.dplane[a];
                self.t_next[a] = (self.plane[a] - self.o[a]) * self.inv_d[a];
                inside = self.cell[a] >= self.lo[a] && self.cell[a] < self.hi[a];
            }
        }
        inside
    }
}

/// `a.min(b)` for numbers that are never NaN (plain compare, no NaN handling).
#[inline(always)]
fn fmin(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// `a.max(b)` for numbers that are never NaN.
#[inline(always)]
fn fmax(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// True when the Bernstein cubic whose smallest and largest coefficients are `lo` and
/// `hi` is so far from zero that the root finder returns nothing: all coefficients of
/// one sign and the smallest above the finder's tangency tolerance (`1e-12` of the
/// largest), which by the convex hull property bounds the cubic away from zero on the
/// whole segment.
#[inline(always)]
fn surely_no_root(lo: f64, hi: f64) -> bool {
    lo > 2e-12 * hi || hi < 2e-12 * lo
}

/// Which macrocells (blocks of `block_size()^3` cubes, `block_dims()` of them) and
/// which cubes can hold a level: exactly those whose range does (a block's range is
/// the union of its cubes').
trait Cull {
    fn block_size(&self) -> usize;
    fn block_dims(&self) -> [usize; 3];
    fn block_active(&self, bi: usize) -> bool;
    fn cube_active(&self, c: [usize; 3], ci: usize) -> bool;
}

/// Tests the ranges on the fly; the blocks are the volume's macrocells (on demand: its
/// bricks, whose bounds hold their cubes' ranges).
struct RangeCull<'a> {
    bt: &'a BtVolume,
    view: &'a ActiveCubes<'a>,
    isos: &'a [f64],
}

impl Cull for RangeCull<'_> {
    #[inline(always)]
    fn block_size(&self) -> usize {
        self.bt.macrocell_size()
    }
    #[inline(always)]
    fn block_dims(&self) -> [usize; 3] {
        self.bt.macro_dims()
    }
    #[inline(always)]
    fn block_active(&self, bi: usize) -> bool {
        range_has_level(self.bt.macro_ranges()[bi], self.isos)
    }
    #[inline(always)]
    fn cube_active(&self, c: [usize; 3], ci: usize) -> bool {
        range_has_level(self.view.cube_range(c, ci), self.isos)
    }
}

/// The same answers, precomputed: one bit per cube and per block, with a block size
/// chosen for the levels at hand (the walk's results do not depend on it).
struct BitCull {
    block: usize,
    block_dims: [usize; 3],
    block_bits: Vec<u64>,
    cube_bits: Vec<u64>,
}

#[inline(always)]
fn bit(bits: &[u64], i: usize) -> bool {
    (bits[i >> 6] >> (i & 63)) & 1 != 0
}

/// The grid of blocks twice as wide as the cells of `active` (dims `dims`): a block is
/// active when one of its cells is.
fn coarsen(active: &[bool], dims: [usize; 3]) -> (Vec<bool>, [usize; 3]) {
    let bd = dims.map(|n| n.div_ceil(2));
    let mut out = vec![false; bd[0] * bd[1] * bd[2]];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                if active[x + dims[0] * (y + dims[1] * z)] {
                    out[x / 2 + bd[0] * (y / 2 + bd[1] * (z / 2))] = true;
                }
            }
        }
    }
    (out, bd)
}

/// Relative costs of the traversal, per cube of ray length, for choosing the block
/// size: a step from block to block, starting the cube walk in an active block, and a
/// step from cube to cube there.
const COST_BLOCK_STEP: f64 = 1.5;
const COST_BLOCK_ENTRY: f64 = 4.5;
const COST_CUBE_STEP: f64 = 1.0;

impl BitCull {
    /// With the block size (2, 4, 8 or 16 cubes) of the cheapest expected walk, or the
    /// one given.
    fn new(bt: &BtVolume, cube_range: &[[f32; 2]], isos: &[f64], force: Option<usize>) -> Self {
        let cubes = bt.dims().cubes;
        let cube_bits = crate::btvolume::level_bits(cube_range, isos);
        let n = cubes[0] * cubes[1] * cubes[2];
        let mut level: Vec<bool> = (0..n).map(|i| bit(&cube_bits, i)).collect();
        let mut dims = cubes;
        let mut best: Option<(f64, usize, Vec<bool>, [usize; 3])> = None;
        for k in 1..=4 {
            (level, dims) = coarsen(&level, dims);
            let size = 1usize << k;
            let frac = level.iter().filter(|&&a| a).count() as f64 / level.len() as f64;
            let cost = match force {
                Some(f) if f == size => f64::NEG_INFINITY,
                Some(_) => f64::INFINITY,
                None => {
                    (COST_BLOCK_STEP + frac * COST_BLOCK_ENTRY) / size as f64
                        + frac * COST_CUBE_STEP
                }
            };
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, size, level.clone(), dims));
            }
        }
        let (_, block, active, block_dims) = best.expect("at least one block size");
        let mut block_bits = vec![0u64; active.len().div_ceil(64)];
        for (i, _) in active.iter().enumerate().filter(|(_, &a)| a) {
            block_bits[i >> 6] |= 1 << (i & 63);
        }
        Self {
            block,
            block_dims,
            block_bits,
            cube_bits,
        }
    }
}

impl Cull for BitCull {
    #[inline(always)]
    fn block_size(&self) -> usize {
        self.block
    }
    #[inline(always)]
    fn block_dims(&self) -> [usize; 3] {
        self.block_dims
    }
    #[inline(always)]
    fn block_active(&self, bi: usize) -> bool {
        bit(&self.block_bits, bi)
    }
    #[inline(always)]
    fn cube_active(&self, _c: [usize; 3], ci: usize) -> bool {
        bit(&self.cube_bits, ci)
    }
}

/// Linear lattice offsets, from a cube's corner, of each Kuhn tetrahedron's 20
/// coefficients.
fn tet_offsets(dims: &LatticeDims) -> [[usize; 20]; 6] {
    std::array::from_fn(|h| dims.tet_linear_offsets(h))
}

/// Where the tracer reads a cube's ordinates.
trait Cubes: Sync {
    type T: Ordinate;
    /// The ordinates cube `c` reads from, the index of its corner among them, and the
    /// offsets of each tetrahedron's 20 coefficients from that corner.
    fn cube(&self, c: [usize; 3]) -> (&[Self::T], usize, &[[usize; 20]; 6]);
}

/// The whole lattice.
struct LatticeCubes<'a, T> {
    ord: &'a [T],
    dims: LatticeDims,
    offsets: [[usize; 20]; 6],
}

impl<T: Ordinate> Cubes for LatticeCubes<'_, T> {
    type T = T;
    #[inline(always)]
    fn cube(&self, c: [usize; 3]) -> (&[T], usize, &[[usize; 20]; 6]) {
        (self.ord, self.dims.cube_base(c), &self.offsets)
    }
}

/// An on-demand volume's bricks, each made (or taken from the cache) when a ray first
/// walks into it: a brick whose bound holds a level is a block of the walk, and its
/// exact cube ranges decide which of its cubes are solved, as in the whole lattice.
struct LazyBricks<'a, T> {
    od: &'a OnDemand,
    isos: &'a [f64],
    slots: Vec<OnceLock<Arc<Brick>>>,
    /// Offsets in a dense brick's lattice, and in a compact cube block.
    dense_offsets: [[usize; 20]; 6],
    block_offsets: [[usize; 20]; 6],
    _type: std::marker::PhantomData<T>,
}

impl<'a, T: Ordinate> LazyBricks<'a, T> {
    fn new(od: &'a OnDemand, isos: &'a [f64]) -> Self {
        Self {
            od,
            isos,
            slots: (0..od.bounds().len()).map(|_| OnceLock::new()).collect(),
            dense_offsets: tet_offsets(&LatticeDims {
                cubes: [od.size(); 3],
            }),
            block_offsets: tet_offsets(&LatticeDims { cubes: [1; 3] }),
            _type: std::marker::PhantomData,
        }
    }

    #[inline(always)]
    fn brick(&self, bi: usize) -> &Brick {
        self.slots[bi].get_or_init(|| self.od.brick(bi, Want::Levels(self.isos)))
    }
}

impl<T: Ordinate> Cull for LazyBricks<'_, T> {
    #[inline(always)]
    fn block_size(&self) -> usize {
        self.od.size()
    }
    #[inline(always)]
    fn block_dims(&self) -> [usize; 3] {
        self.od.grid()
    }
    #[inline(always)]
    fn block_active(&self, bi: usize) -> bool {
        range_has_level(self.od.bounds()[bi], self.isos)
    }
    #[inline(always)]
    fn cube_active(&self, c: [usize; 3], _ci: usize) -> bool {
        let (bi, l) = self.od.brick_of(c);
        let s = self.od.size();
        range_has_level(
            self.brick(bi).cube_range[l[0] + s * (l[1] + s * l[2])],
            self.isos,
        )
    }
}

impl<T: Ordinate> Cubes for LazyBricks<'_, T> {
    type T = T;
    #[inline(always)]
    fn cube(&self, c: [usize; 3]) -> (&[T], usize, &[[usize; 20]; 6]) {
        let (bi, p) = self.od.brick_of(c);
        let s = self.od.size();
        let b = self.brick(bi);
        let ord = T::slice(&b.ordinates).unwrap_or(&[]);
        let (base, _) = b.cube(p[0] + s * (p[1] + s * p[2]), p, s);
        let offsets = if b.is_dense() {
            &self.dense_offsets
        } else {
            &self.block_offsets
        };
        (ord, base, offsets)
    }
}

/// What a trace reads: the whole lattice with its precomputed cube bits, or the
/// bricks of an on-demand volume made as rays reach them.
enum Store<'a> {
    LatticeF32(LatticeCubes<'a, f32>, BitCull),
    LatticeF16(LatticeCubes<'a, f16>, BitCull),
    LazyF32(LazyBricks<'a, f32>),
    LazyF16(LazyBricks<'a, f16>),
}

impl<'a> Store<'a> {
    /// For `isos` (borrowed for as long as the store): on demand, fails when the bricks
    /// whose bounds hold a level would not fit the cache budget.
    fn new(bt: &'a BtVolume, isos: &'a [f64], block: Option<usize>) -> Result<Self> {
        let dims = bt.dims();
        if let Some(od) = bt.on_demand() {
            od.check_budget(isos)?;
            return Ok(match od.precision() {
                Precision::F32 => Store::LazyF32(LazyBricks::new(od, isos)),
                Precision::F16 => Store::LazyF16(LazyBricks::new(od, isos)),
            });
        }
        let (Some(ordinates), Some(ranges)) = (bt.ordinates(), bt.cube_ranges()) else {
            unreachable!("lattice storage has ordinates and cube ranges")
        };
        let cull = BitCull::new(bt, ranges, isos, block);
        let offsets = tet_offsets(&dims);
        Ok(match ordinates {
            Ordinates::F32(ord) => Store::LatticeF32(LatticeCubes { ord, dims, offsets }, cull),
            Ordinates::F16(ord) => Store::LatticeF16(LatticeCubes { ord, dims, offsets }, cull),
        })
    }
}

/// Walks the ray through the volume between distances `t_min` and `t_max`, calling
/// `on_hit` for every intersection with any of the iso levels, in order of distance.
/// `on_hit` returns false to stop. Returns the number of tetrahedron segments solved.
/// An on-demand volume makes the bricks the ray reaches; the call fails when the
/// bricks that can hold these levels would not fit its cache budget. For many rays,
/// [`PreparedTrace`] tests the ranges once.
pub fn trace(
    bt: &BtVolume,
    ray: &Ray,
    isos: &[f64],
    t_min: f64,
    t_max: f64,
    on_hit: impl FnMut(&Hit) -> bool,
) -> Result<usize> {
    if bt.is_on_demand() {
        let store = Store::new(bt, isos, None)?;
        return Ok(trace_with(
            bt,
            &store,
            ray,
            isos,
            t_min,
            t_max,
            &mut (),
            on_hit,
        ));
    }
    let view = bt.active(isos)?;
    let cull = RangeCull {
        bt,
        view: &view,
        isos,
    };
    let Some(ordinates) = bt.ordinates() else {
        unreachable!("lattice storage has ordinates")
    };
    let dims = bt.dims();
    let offsets = tet_offsets(&dims);
    Ok(match ordinates {
        Ordinates::F32(ord) => {
            let cubes = LatticeCubes { ord, dims, offsets };
            trace_typed(bt, &cubes, &cull, ray, isos, t_min, t_max, &mut (), on_hit)
        }
        Ordinates::F16(ord) => {
            let cubes = LatticeCubes { ord, dims, offsets };
            trace_typed(bt, &cubes, &cull, ray, isos, t_min, t_max, &mut (), on_hit)
        }
    })
}

/// A BT Volume and iso levels made ready for tracing many rays: the macrocell and cube
/// range tests are done once, so each ray only reads one bit per cell (on demand: the
/// bricks are made as rays reach them, and shared by all rays). Its traces are exactly
/// those of [`trace`] with the same levels.
pub struct PreparedTrace<'a> {
    bt: &'a BtVolume,
    isos: &'a [f64],
    store: Store<'a>,
}

impl<'a> PreparedTrace<'a> {
    /// The BT Volume traced.
    #[must_use]
    pub fn bt(&self) -> &'a BtVolume {
        self.bt
    }

    /// Tests every macrocell and cube against `isos` (on demand: fails when the bricks
    /// that can hold them would not fit the cache budget).
    pub fn new(bt: &'a BtVolume, isos: &'a [f64]) -> Result<Self> {
        Ok(Self {
            bt,
            isos,
            store: Store::new(bt, isos, None)?,
        })
    }

    /// The iso levels.
    #[must_use]
    pub fn isos(&self) -> &[f64] {
        self.isos
    }

    /// As [`trace`] with this volume and these levels.
    #[inline(always)]
    pub fn trace(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        on_hit: impl FnMut(&Hit) -> bool,
    ) -> usize {
        trace_with(
            self.bt,
            &self.store,
            ray,
            self.isos,
            t_min,
            t_max,
            &mut (),
            on_hit,
        )
    }

    /// [`Self::trace`] stopped at `depth`, for benchmarks that split its cost.
    #[doc(hidden)]
    pub fn trace_to_depth(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        mut depth: TraceDepth,
        on_hit: impl FnMut(&Hit) -> bool,
    ) -> usize {
        trace_with(
            self.bt,
            &self.store,
            ray,
            self.isos,
            t_min,
            t_max,
            &mut depth,
            on_hit,
        )
    }

    /// [`Self::trace`], adding what it did to `counts`.
    #[doc(hidden)]
    pub fn trace_counted(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        counts: &mut TraceCounts,
        on_hit: impl FnMut(&Hit) -> bool,
    ) -> usize {
        counts.rays += 1;
        trace_with(
            self.bt,
            &self.store,
            ray,
            self.isos,
            t_min,
            t_max,
            counts,
            on_hit,
        )
    }
}

/// An ordinate storage type.
trait Ordinate: Copy + Sync {
    fn to_f64(self) -> f64;
    /// The ordinates when stored in this type.
    fn slice(o: &Ordinates) -> Option<&[Self]>;
}

impl Ordinate for f32 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn slice(o: &Ordinates) -> Option<&[Self]> {
        match o {
            Ordinates::F32(v) => Some(v),
            Ordinates::F16(_) => None,
        }
    }
}

impl Ordinate for f16 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f16::to_f64(self)
    }
    fn slice(o: &Ordinates) -> Option<&[Self]> {
        match o {
            Ordinates::F16(v) => Some(v),
            Ordinates::F32(_) => None,
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn trace_with<K: Probe>(
    bt: &BtVolume,
    store: &Store<'_>,
    ray: &Ray,
    isos: &[f64],
    t_min: f64,
    t_max: f64,
    probe: &mut K,
    on_hit: impl FnMut(&Hit) -> bool,
) -> usize {
    match store {
        Store::LatticeF32(s, c) => trace_typed(bt, s, c, ray, isos, t_min, t_max, probe, on_hit),
        Store::LatticeF16(s, c) => trace_typed(bt, s, c, ray, isos, t_min, t_max, probe, on_hit),
        Store::LazyF32(s) => trace_typed(bt, s, s, ray, isos, t_min, t_max, probe, on_hit),
        Store::LazyF16(s) => trace_typed(bt, s, s, ray, isos, t_min, t_max, probe, on_hit),
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn trace_typed<S: Cubes, C: Cull, K: Probe>(
    bt: &BtVolume,
    store: &S,
    cull: &C,
    ray: &Ray,
    isos: &[f64],
    t_min: f64,
    t_max: f64,
    probe: &mut K,
    mut on_hit: impl FnMut(&Hit) -> bool,
) -> usize {
    let tr = bt.transform();
    let r = bt.refinement() as f64;
    let o = tr.to_voxel(ray.origin);
    let cr = CubeRay::new(
        [o[0] * r, o[1] * r, o[2] * r],
        tr.vector_to_voxel(ray.dir).map(|v| v * r),
    );
    let dims = bt.dims();
    let cubes = dims.cubes;
    // Clip to the grid box [0, cubes].
    let (mut t0, mut t1) = (t_min, t_max);
    for (a, &n) in cubes.iter().enumerate() {
        let hi = n as f64;
        if cr.d[a] == 0.0 {
            if cr.o[a] < 0.0 || cr.o[a] > hi {
                return 0;
            }
        } else {
            let (mut ta, mut tb) = ((0.0 - cr.o[a]) * cr.inv_d[a], (hi - cr.o[a]) * cr.inv_d[a]);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
    }
    if t0.is_nan() || t1.is_nan() || t0 >= t1 {
        return 0;
    }
    probe.count(|k| k.rays_in += 1);
    let mut tracer = Tracer {
        bt,
        store,
        cull,
        dims,
        ray: &cr,
        world: ray,
        isos,
        carry: None,
        segments: 0,
        stop: false,
        probe,
    };
    let m = cull.block_size() as i64;
    let md = cull.block_dims();
    let hi = [md[0] as i64, md[1] as i64, md[2] as i64];
    let mut mw = Walk::new(&cr, t0, m as f64, [0; 3], hi);
    let mut t = t0;
    loop {
        let te = fmin(mw.exit(), t1);
        let [x, y, z] = mw.cell;
        let mi = x as usize + md[0] * (y as usize + md[1] * z as usize);
        tracer.probe.count(|k| k.blocks += 1);
        if tracer.probe.depth() != TraceDepth::Blocks && cull.block_active(mi) && te > t {
            tracer.probe.count(|k| k.block_entries += 1);
            let lo = [x * m, y * m, z * m];
            let chi = [
                ((x + 1) * m).min(cubes[0] as i64),
                ((y + 1) * m).min(cubes[1] as i64),
                ((z + 1) * m).min(cubes[2] as i64),
            ];
            tracer.walk_cubes(t, te, lo, chi, &mut on_hit);
            if tracer.stop {
                break;
            }
        } else {
            tracer.carry = None;
        }
        if te >= t1 || !mw.advance() {
            break;
        }
        t = fmax(t, te);
    }
    tracer.segments
}

/// A segment's tetrahedron, barycentric ends and coefficients.
#[derive(Clone, Copy)]
struct Prepared {
    h: usize,
    la: [f64; 4],
    lb: [f64; 4],
    coeffs: Coeffs,
}

struct Tracer<'a, S, C, K> {
    bt: &'a BtVolume,
    store: &'a S,
    cull: &'a C,
    dims: LatticeDims,
    ray: &'a CubeRay,
    world: &'a Ray,
    isos: &'a [f64],
    /// Value at the end of the previous segment, when it ended where the next starts.
    carry: Option<f64>,
    segments: usize,
    stop: bool,
    probe: &'a mut K,
}

impl<S: Cubes, C: Cull, K: Probe> Tracer<'_, S, C, K> {
    #[inline(always)]
    fn walk_cubes(
        &mut self,
        ta: f64,
        tb: f64,
        lo: [i64; 3],
        hi: [i64; 3],
        on_hit: &mut impl FnMut(&Hit) -> bool,
    ) {
        let cubes = self.dims.cubes;
        let mut w = Walk::new(self.ray, ta, 1.0, lo, hi);
        let mut t = ta;
        loop {
            let te = fmin(w.exit(), tb);
            let c = [w.cell[0] as usize, w.cell[1] as usize, w.cell[2] as usize];
            let ci = c[0] + cubes[0] * (c[1] + cubes[1] * c[2]);
            self.probe.count(|k| k.cubes += 1);
            if te > t && self.cull.cube_active(c, ci) {
                self.probe.count(|k| k.active_cubes += 1);
                if self.probe.depth() != TraceDepth::Full {
                    self.carry = None;
                } else {
                    self.cube_segments(c, t, te, on_hit);
                }
                if self.stop {
                    return;
                }
            } else if te > t {
                self.carry = None;
            }
            if te >= tb || !w.advance() {
                return;
            }
            t = fmax(t, te);
        }
    }

    /// The Kuhn segments of cube `c` between `ta` and `tb`: split where the order of
    /// the fractional coordinates changes.
    #[inline(always)]
    fn cube_segments(
        &mut self,
        c: [usize; 3],
        ta: f64,
        tb: f64,
        on_hit: &mut impl FnMut(&Hit) -> bool,
    ) {
        let cf = [c[0] as f64, c[1] as f64, c[2] as f64];
        let (ord, base, off) = self.store.cube(c);
        let mut cuts = [tb; 4];
        let mut n = 0;
        for (p, (i, j)) in PAIRS.into_iter().enumerate() {
            let inv = self.ray.inv_d_ij[p];
            if inv != 0.0 {
                let t = ((cf[i] - cf[j]) - self.ray.o_ij[p]) * inv;
                if t > ta && t < tb {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
        // Sort the (at most 3, finite) cuts; the unused slots hold `tb`, which is larger
        // than every cut, so a fixed network over the first three is enough.
        let swap = |c: &mut [f64; 4], i: usize, j: usize| {
            if c[j] < c[i] {
                c.swap(i, j);
            }
        };
        swap(&mut cuts, 0, 1);
        swap(&mut cuts, 1, 2);
        swap(&mut cuts, 0, 1);
        let mut st = [ta; 4];
        let mut en = [tb; 4];
        let mut ns = 0;
        let mut start = ta;
        for &end in cuts.iter().take(n + 1) {
            if end > start {
                st[ns] = start;
                en[ns] = end;
                ns += 1;
            }
            start = end;
        }
        // Two segments at a time where there are two: their restrictions share vector
        // registers, lane by lane (same bits as one at a time).
        let mut i = 0;
        while i + 1 < ns {
            let p = [
                self.prepare(ord, base, off, cf, st[i], en[i]),
                self.prepare(ord, base, off, cf, st[i + 1], en[i + 1]),
            ];
            let mut coeffs = [[0.0; 2]; 20];
            let mut la = [[0.0; 2]; 4];
            let mut lb = [[0.0; 2]; 4];
            for l in 0..2 {
                for (c, &v) in coeffs.iter_mut().zip(&p[l].coeffs) {
                    c[l] = v;
                }
                for k in 0..4 {
                    la[k][l] = p[l].la[k];
                    lb[k][l] = p[l].lb[k];
                }
            }
            let cubics = bezier::restrict_to_segments(&coeffs, &la, &lb);
            for l in 0..2 {
                let cubic = [cubics[0][l], cubics[1][l], cubics[2][l], cubics[3][l]];
                self.solve(&p[l], cubic, st[i + l], en[i + l], on_hit);
                if self.stop {
                    return;
                }
            }
            i += 2;
        }
        if i < ns {
            let p = self.prepare(ord, base, off, cf, st[i], en[i]);
            let cubic = bezier::restrict_to_segment(&p.coeffs, p.la, p.lb);
            self.solve(&p, cubic, st[i], en[i], on_hit);
        }
    }

    #[inline(always)]
    fn local(&self, cf: [f64; 3], t: f64) -> [f64; 3] {
        let p = self.ray.at(t);
        [p[0] - cf[0], p[1] - cf[1], p[2] - cf[2]]
    }

    /// The tetrahedron of the segment `[ta, tb]` of the cube at index `base` of `ord`
    /// (corner `cf`, coefficient offsets `off`), the segment's barycentric ends and the
    /// coefficients.
    #[inline(always)]
    fn prepare(
        &mut self,
        ord: &[S::T],
        base: usize,
        off: &[[usize; 20]; 6],
        cf: [f64; 3],
        ta: f64,
        tb: f64,
    ) -> Prepared {
        self.segments += 1;
        self.probe.count(|k| k.segments += 1);
        let h = kuhn_tet(self.local(cf, 0.5 * (ta + tb)));
        let la = barycentric(self.local(cf, ta), h);
        let lb = barycentric(self.local(cf, tb), h);
        let ord = &ord[base..];
        let off = &off[h];
        let mut coeffs: Coeffs = [0.0; 20];
        for (c, &o) in coeffs.iter_mut().zip(off) {
            *c = ord[o].to_f64();
        }
        Prepared { h, la, lb, coeffs }
    }

    /// Roots of every level on the segment `[ta, tb]` whose cubic is `cubic` (before its
    /// start value is replaced by the carried one), reported in order of distance.
    #[inline(always)]
    fn solve(
        &mut self,
        p: &Prepared,
        mut cubic: [f64; 4],
        ta: f64,
        tb: f64,
        on_hit: &mut impl FnMut(&Hit) -> bool,
    ) {
        let (h, la, lb) = (p.h, p.la, p.lb);
        let skip_start = if let Some(v) = self.carry {
            cubic[0] = v;
            true
        } else {
            false
        };
        self.carry = Some(cubic[3]);
        // Roots of every level in this segment, in order of distance.
        let mut found: [(f64, usize); 12] = [(0.0, 0); 12];
        let mut nf = 0;
        // Subtracting a level is monotonic, rounding included, so the extreme
        // coefficients of `cubic - iso` are those of `cubic`, minus `iso`.
        let c_lo = fmin(fmin(cubic[0], cubic[1]), fmin(cubic[2], cubic[3]));
        let c_hi = fmax(fmax(cubic[0], cubic[1]), fmax(cubic[2], cubic[3]));
        for (k, &iso) in self.isos.iter().enumerate() {
            // The common case, decided without calling the root finder (same answer).
            if surely_no_root(c_lo - iso, c_hi - iso) {
                continue;
            }
            self.probe.count(|k| k.root_calls += 1);
            let b = [
                cubic[0] - iso,
                cubic[1] - iso,
                cubic[2] - iso,
                cubic[3] - iso,
            ];
            for &s in roots::roots_from(&b, skip_start).as_slice() {
                if nf < found.len() {
                    found[nf] = (s, k);
                    nf += 1;
                }
            }
        }
        if nf == 0 {
            return;
        }
        found[..nf].sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(s, level) in &found[..nf] {
            let hit = self.make_hit(&p.coeffs, h, la, lb, ta, tb, s, level);
            if !on_hit(&hit) {
                self.stop = true;
                return;
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn make_hit(
        &self,
        coeffs: &Coeffs,
        h: usize,
        la: [f64; 4],
        lb: [f64; 4],
        ta: f64,
        tb: f64,
        s: f64,
        level: usize,
    ) -> Hit {
        let mut l = [0.0; 4];
        for a in 0..4 {
            l[a] = la[a] + s * (lb[a] - la[a]);
        }
        let (_, g) = bezier::eval_with_gradient(coeffs, h, l);
        let tr = self.bt.transform();
        let r = self.bt.refinement() as f64;
        let t = ta + s * (tb - ta);
        Hit {
            t,
            level,
            position: self.world.at(t),
            gradient: tr.gradient_to_world(g.map(|v| v * r)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::Camera;
    use crate::{convolve, synthetic, BtFilter, ConvolveOptions, FilterOptions, Kernel};

    /// The hits do not depend on the block size the walk skips empty space with.
    #[test]
    fn block_size_does_not_change_hits() {
        let vol = synthetic::bucky(20).unwrap();
        let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
        let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
        let (lo, hi) = bt.world_bounds();
        let isos = [60.0, 120.0];
        let stores: Vec<Store> = [2, 4, 8, 16]
            .into_iter()
            .map(|b| Store::new(&bt, &isos, Some(b)).unwrap())
            .collect();
        let blocks: Vec<usize> = stores
            .iter()
            .map(|s| match s {
                Store::LatticeF32(_, c) | Store::LatticeF16(_, c) => c.block,
                _ => 0,
            })
            .collect();
        assert_eq!(blocks, [2, 4, 8, 16]);
        let mut total = 0;
        let views = [
            ([0.4, 0.5, -0.75], false),
            ([0.4, 0.5, -0.75], true),
            ([1.0, 1.0, 1.0], false),
            ([1.0, 1.0, 0.0], false),
            ([0.0, 0.0, 1.0], false),
        ];
        for (dir, persp) in views {
            let up = if dir[0] == 0.0 {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            let cam = Camera::framing(lo, hi, dir, up, persp, 40, 30);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                    let mut want = vec![];
                    trace(&bt, &ray, &isos, 0.0, f64::INFINITY, |h| {
                        want.push((h.t.to_bits(), h.level));
                        true
                    })
                    .unwrap();
                    total += want.len();
                    for (store, block) in stores.iter().zip(&blocks) {
                        let mut got = vec![];
                        let run = |h: &Hit| {
                            got.push((h.t.to_bits(), h.level));
                            true
                        };
                        trace_with(&bt, store, &ray, &isos, 0.0, f64::INFINITY, &mut (), run);
                        assert_eq!(got, want, "block {block}");
                    }
                }
            }
        }
        assert!(total > 500, "{total}");
    }

    /// The benchmark probes watch a trace without changing it: counted and full-depth
    /// traces give the plain trace's hits and segments, the tallies add up, and a trace
    /// stopped before the cubes are solved finds nothing.
    #[test]
    fn probes_do_not_change_the_trace() {
        type Hits = Vec<(u64, usize)>;
        let vol = synthetic::bucky(20).unwrap();
        let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
        let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
        let (lo, hi) = bt.world_bounds();
        let isos = [60.0, 120.0];
        let p = PreparedTrace::new(&bt, &isos).unwrap();
        let cam = Camera::framing(lo, hi, [0.4, 0.5, -0.75], [0.0, 0.0, 1.0], true, 40, 30);
        let mut k = TraceCounts::default();
        let (mut segments, mut hits) = (0, 0);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                let collect = |f: &mut dyn FnMut(&mut Hits) -> usize| {
                    let mut v = vec![];
                    let n = f(&mut v);
                    (n, v)
                };
                let inf = f64::INFINITY;
                let push = |v: &mut Hits, h: &Hit| {
                    v.push((h.t.to_bits(), h.level));
                    true
                };
                let plain = collect(&mut |v| p.trace(&ray, 0.0, inf, |h| push(v, h)));
                let counted =
                    collect(&mut |v| p.trace_counted(&ray, 0.0, inf, &mut k, |h| push(v, h)));
                let full = collect(&mut |v| {
                    p.trace_to_depth(&ray, 0.0, inf, TraceDepth::Full, |h| push(v, h))
                });
                assert_eq!(counted, plain);
                assert_eq!(full, plain);
                for depth in [TraceDepth::Blocks, TraceDepth::Cubes] {
                    let n = p.trace_to_depth(&ray, 0.0, inf, depth, |_| panic!("a hit"));
                    assert_eq!(n, 0, "{depth:?}");
                }
                segments += plain.0;
                hits += plain.1.len();
            }
        }
        assert!(hits > 100, "{hits}");
        assert_eq!(k.rays, 1200);
        assert_eq!(k.segments, segments);
        assert!(0 < k.rays_in && k.rays_in < k.rays, "{k:?}");
        assert!(
            k.block_entries <= k.blocks && k.active_cubes <= k.cubes,
            "{k:?}"
        );
        assert!(
            k.root_calls >= hits / 3 && k.root_calls <= 2 * k.segments,
            "{k:?}"
        );
    }
}
