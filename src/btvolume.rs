//! BT Volume storage: the ordinate lattice (f32 or f16), the world transform, and the
//! per-cube and per-macrocell ranges used for culling and empty-space skipping.

use std::sync::Arc;

use half::f16;
use rayon::prelude::*;

use crate::bezier::{self, Coeffs};
use crate::error::{check_memory, invalid, try_filled, try_with_capacity, Error, Result};
use crate::lattice::LatticeDims;
use crate::ondemand::{Brick, CacheStats, OnDemand};
use crate::progress::Stage;
use crate::reconstruction::{Normals, Reconstruction};
pub use crate::transform::{WorldTransform, MAX_COORD, MIN_SPACING};

/// Storage precision of the ordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit IEEE floats.
    #[default]
    F32,
    /// 16-bit IEEE floats (half the memory; ~3 decimal digits).
    F16,
}

/// The ordinate lattice in its storage precision.
#[derive(Clone, Debug, PartialEq)]
pub enum Ordinates {
    /// 32-bit ordinates.
    F32(Vec<f32>),
    /// 16-bit ordinates.
    F16(Vec<f16>),
}

impl Ordinates {
    /// Ordinate `i` as f64.
    #[inline]
    #[must_use]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Ordinates::F32(v) => v[i] as f64,
            Ordinates::F16(v) => v[i].to_f64(),
        }
    }

    /// The ordinates `base + offsets[k]` as f64 (one match on the precision for all).
    #[inline]
    #[must_use]
    pub fn gather<const N: usize>(&self, base: usize, offsets: &[usize; N]) -> [f64; N] {
        match self {
            Ordinates::F32(v) => std::array::from_fn(|k| v[base + offsets[k]] as f64),
            Ordinates::F16(v) => std::array::from_fn(|k| v[base + offsets[k]].to_f64()),
        }
    }

    /// Number of ordinates.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Ordinates::F32(v) => v.len(),
            Ordinates::F16(v) => v.len(),
        }
    }

    /// True when empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Storage precision.
    #[must_use]
    pub fn precision(&self) -> Precision {
        match self {
            Ordinates::F32(_) => Precision::F32,
            Ordinates::F16(_) => Precision::F16,
        }
    }

    /// All ordinates as f32.
    #[must_use]
    pub fn to_f32(&self) -> Vec<f32> {
        match self {
            Ordinates::F32(v) => v.clone(),
            Ordinates::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
        }
    }

    /// `len` zero ordinates of precision `p`.
    pub(crate) fn zeros(p: Precision, len: usize) -> Self {
        match p {
            Precision::F32 => Ordinates::F32(vec![0.0; len]),
            Precision::F16 => Ordinates::F16(vec![f16::ZERO; len]),
        }
    }

    /// Stores `v` (rounded to the precision) as ordinate `i`.
    #[inline]
    pub(crate) fn set(&mut self, i: usize, v: f32) {
        match self {
            Ordinates::F32(o) => o[i] = v,
            Ordinates::F16(o) => o[i] = f16::from_f32(v),
        }
    }

    /// Appends `values` (rounded to the precision).
    #[inline]
    pub(crate) fn extend(&mut self, values: impl Iterator<Item = f32>) {
        match self {
            Ordinates::F32(o) => o.extend(values),
            Ordinates::F16(o) => o.extend(values.map(f16::from_f32)),
        }
    }

    /// Room for `more` ordinates, exactly.
    pub(crate) fn reserve(&mut self, more: usize) {
        match self {
            Ordinates::F32(o) => o.reserve_exact(more),
            Ordinates::F16(o) => o.reserve_exact(more),
        }
    }

    /// Bytes used by the ordinates.
    #[must_use]
    pub fn bytes(&self) -> usize {
        match self {
            Ordinates::F32(v) => v.len() * 4,
            Ordinates::F16(v) => v.len() * 2,
        }
    }
}

/// Default macrocell edge, in cubes.
pub const DEFAULT_MACROCELL: usize = 8;

/// A C0 cubic BT Volume: 6 Bezier tetrahedra per cube, stored as the scalar lattice
/// of their shared ordinates.
///
/// Coordinates: *voxel* units run over `[0, cubes / refinement]` per axis; a cube is
/// `1 / refinement` voxels wide; the world transform maps voxel units to world units.
#[derive(Clone, Debug)]
pub struct BtVolume {
    dims: LatticeDims,
    refinement: usize,
    transform: WorldTransform,
    storage: Store,
    /// Lattice storage: the macrocells; on demand: the bricks and their bounds.
    macrocell: usize,
    macro_dims: [usize; 3],
    /// Lattice storage only (on demand the brick bounds, held by the store, serve).
    macro_range: Vec<[f32; 2]>,
    value_range: [f32; 2],
    /// None: every level is kept (boxed: most volumes are not culled).
    kept: Option<Box<KeptLevels>>,
    reconstruction: Option<Arc<Reconstruction>>,
}

/// Where a BT Volume's ordinates are (shared by clones: neither is changed once made).
#[derive(Clone, Debug)]
enum Store {
    /// The whole lattice and the exact range of every cube.
    Lattice {
        ordinates: Arc<Ordinates>,
        cube_range: Arc<Vec<[f32; 2]>>,
    },
    /// Made brick by brick from the samples, where a level can be (shared by clones).
    OnDemand(Arc<OnDemand>),
}

/// The ordinates and cube ranges a consumer reads for some iso levels: the whole
/// lattice, or the bricks of an on-demand volume that can hold those levels (made by
/// [`BtVolume::active`]). The one access path to a cube's ordinates, whatever the
/// storage: the mesher, the sampler and the queries read through it (the tracer makes
/// an on-demand volume's bricks as rays reach them, `render::trace::LazyBricks`).
pub(crate) enum ActiveCubes<'a> {
    /// Lattice storage.
    Lattice {
        ordinates: &'a Ordinates,
        cube_range: &'a [[f32; 2]],
    },
    /// On-demand storage: the bricks made for the levels (None: its bound holds none).
    Bricks {
        od: &'a OnDemand,
        bricks: Vec<Option<Arc<Brick>>>,
    },
}

impl ActiveCubes<'_> {
    /// Min/max of cube `c` (index `ci`): exact where the cube can hold a level of this
    /// view; elsewhere a bound that holds none of them.
    #[inline]
    pub(crate) fn cube_range(&self, c: [usize; 3], ci: usize) -> [f32; 2] {
        match self {
            ActiveCubes::Lattice { cube_range, .. } => cube_range[ci],
            ActiveCubes::Bricks { od, bricks } => {
                let (bi, l) = od.brick_of(c);
                match bricks.get(bi).and_then(Option::as_ref) {
                    Some(b) => b.cube_range[l[0] + od.size() * (l[1] + od.size() * l[2])],
                    None => od.bounds()[bi],
                }
            }
        }
    }

    /// The one access path to a cube's ordinates: `read(ordinates, the index of the
    /// cube's corner in them, the lattice they lie in)` for cube `c` of the whole
    /// lattice or of its brick (whose point strides give the offsets of the cube's
    /// coefficients). A cube this view does not hold, a query away from its levels, is
    /// taken from, or made into, the cache.
    #[inline]
    fn read_cube<R>(
        &self,
        dims: &LatticeDims,
        c: [usize; 3],
        read: impl FnOnce(&Ordinates, usize, &LatticeDims) -> R,
    ) -> R {
        match self {
            ActiveCubes::Lattice { ordinates, .. } => read(ordinates, dims.cube_base(c), dims),
            ActiveCubes::Bricks { od, bricks } => {
                let (bi, p) = od.brick_of(c);
                let s = od.size();
                let l = p[0] + s * (p[1] + s * p[2]);
                let held;
                let b = match bricks.get(bi).and_then(Option::as_ref) {
                    Some(b) if b.kept(l) => b,
                    _ => {
                        held = od.brick(bi, crate::ondemand::Want::Cube(l));
                        &held
                    }
                };
                let (base, d) = b.cube(l, p, s);
                read(&b.ordinates, base, &d)
            }
        }
    }

    /// The 20 coefficients of tetrahedron `h` in cube `c`.
    #[inline]
    pub(crate) fn tet_coefficients(&self, dims: &LatticeDims, c: [usize; 3], h: usize) -> Coeffs {
        self.read_cube(dims, c, |ord, base, d| {
            ord.gather(base, &d.tet_linear_offsets(h))
        })
    }

    /// The cubes whose range holds one of `isos`, by index (x fastest), ascending.
    #[cfg(feature = "gpu")]
    pub(crate) fn cubes_holding(&self, dims: &LatticeDims, isos: &[f64]) -> Vec<usize> {
        match self {
            ActiveCubes::Lattice { cube_range, .. } => {
                let bits = level_bits(cube_range, isos);
                let mut out = Vec::new();
                for (wi, &w) in bits.iter().enumerate() {
                    let mut w = w;
                    while w != 0 {
                        out.push(64 * wi + w.trailing_zeros() as usize);
                        w &= w - 1;
                    }
                }
                out
            }
            ActiveCubes::Bricks { od, bricks } => {
                let (s, g, c) = (od.size(), od.grid(), dims.cubes);
                let mut out: Vec<usize> = bricks
                    .par_iter()
                    .enumerate()
                    .filter_map(|(bi, b)| b.as_ref().map(|b| (bi, b)))
                    .flat_map_iter(|(bi, b)| {
                        let o = [bi % g[0], bi / g[0] % g[1], bi / (g[0] * g[1])].map(|v| s * v);
                        (0..s * s * s).filter_map(move |l| {
                            let p = [o[0] + l % s, o[1] + l / s % s, o[2] + l / (s * s)];
                            let inside = p.iter().zip(&c).all(|(a, b)| a < b);
                            (inside && crate::ondemand::range_has_level(b.cube_range[l], isos))
                                .then(|| p[0] + c[0] * (p[1] + c[1] * p[2]))
                        })
                    })
                    .collect();
                out.par_sort_unstable();
                out
            }
        }
    }

    /// Cube `c`'s 4^3 ordinates (x fastest) in their storage precision, as u32 words:
    /// 64 f32 bit patterns, or 32 pairs of f16 (the lower half first). `out` has 64 or
    /// 32 words.
    #[cfg(feature = "gpu")]
    pub(crate) fn cube_block(&self, dims: &LatticeDims, c: [usize; 3], out: &mut [u32]) {
        self.read_cube(dims, c, |ord, base, d| {
            let at = |k: usize| base + d.index([k & 3, k >> 2 & 3, k >> 4]);
            match ord {
                Ordinates::F32(v) => {
                    debug_assert_eq!(out.len(), 64);
                    for (k, w) in out.iter_mut().enumerate() {
                        *w = v[at(k)].to_bits();
                    }
                }
                Ordinates::F16(v) => {
                    debug_assert_eq!(out.len(), 32);
                    for (k, w) in out.iter_mut().enumerate() {
                        *w = v[at(2 * k)].to_bits() as u32
                            | (v[at(2 * k + 1)].to_bits() as u32) << 16;
                    }
                }
            }
        });
    }

    /// The field's values at the 8 corners of cube `c` (its corner ordinates; corner
    /// `i` at offset bit 0 = x, bit 1 = y, bit 2 = z).
    pub(crate) fn corner_values(&self, dims: &LatticeDims, c: [usize; 3]) -> [f64; 8] {
        self.read_cube(dims, c, |ord, base, d| {
            let offsets =
                std::array::from_fn(|i| d.index([3 * (i & 1), 3 * (i >> 1 & 1), 3 * (i >> 2 & 1)]));
            ord.gather(base, &offsets)
        })
    }
}

/// One bit per cube of `cube_range` (x fastest, 64 cubes per parallel job), set where
/// the cube's range holds one of `isos`.
pub(crate) fn level_bits(cube_range: &[[f32; 2]], isos: &[f64]) -> Vec<u64> {
    let has = |r: [f32; 2]| isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64);
    let mut bits = vec![0u64; cube_range.len().div_ceil(64)];
    bits.par_iter_mut()
        .zip(cube_range.par_chunks(64))
        .for_each(|(w, chunk)| {
            for (i, &r) in chunk.iter().enumerate() {
                *w |= (has(r) as u64) << i;
            }
        });
    bits
}

/// The iso levels whose surfaces a BT Volume holds exactly. A volume made in memory
/// holds them all; one loaded from a culled `.btv` only those its culling kept: levels
/// inside the cull window, and (lossy flat culling) not inside the range of a cube that
/// was stored as its mean.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KeptLevels {
    /// Window culling: only levels in `[lo, hi]` are kept.
    pub window: Option<[f64; 2]>,
    /// Flat culling: the merged value ranges of the cubes stored as their mean, sorted
    /// and disjoint; a level inside one may have lost or changed its surface.
    pub flat: Vec<[f32; 2]>,
}

impl KeptLevels {
    /// Merges cube ranges into sorted, disjoint intervals.
    #[must_use]
    pub fn merge_flat(mut ranges: Vec<[f32; 2]>) -> Vec<[f32; 2]> {
        ranges.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut out: Vec<[f32; 2]> = Vec::new();
        for r in ranges {
            match out.last_mut() {
                Some(last) if r[0] <= last[1] => last[1] = last[1].max(r[1]),
                _ => out.push(r),
            }
        }
        out
    }

    /// Fails with [`Error::InvalidArgument`] naming the kept range when `iso` is not kept.
    pub fn check(&self, iso: f64) -> Result<()> {
        if let Some([lo, hi]) = self.window {
            if !(lo..=hi).contains(&iso) {
                return Err(invalid(format!(
                    "iso {iso} is outside [{lo}, {hi}], the only levels this culled BT \
                     Volume keeps (it was saved with a cull window); choose an iso in \
                     [{lo}, {hi}] or make the BT Volume again from its volume"
                )));
            }
        }
        let i = self.flat.partition_point(|r| (r[1] as f64) < iso);
        if let Some(r) = self.flat.get(i).filter(|r| r[0] as f64 <= iso) {
            return Err(invalid(format!(
                "iso {iso} lies in [{}, {}], a range of cubes this BT Volume stores only as \
                 their mean (lossy flat culling), so its surface there is lost; choose an \
                 iso outside it or make the BT Volume again without flat culling",
                r[0], r[1]
            )));
        }
        Ok(())
    }
}

impl BtVolume {
    /// Builds a BT Volume from its lattice of ordinates (x fastest, `3 cubes + 1` per
    /// axis). Fails on empty or oversized grids, a wrong length, non-finite ordinates
    /// or a bad transform.
    pub fn from_lattice(
        cubes: [usize; 3],
        refinement: usize,
        ordinates: Vec<f32>,
        transform: WorldTransform,
        precision: Precision,
    ) -> Result<Self> {
        Self::from_lattice_ranged(cubes, refinement, ordinates, None, transform, precision)
    }

    /// [`Self::from_lattice`] of a lattice the convolution made, with its cube ranges
    /// (its ordinates checked finite as they were made).
    pub(crate) fn from_filled(
        cubes: [usize; 3],
        refinement: usize,
        filled: crate::convolve::FilledLattice,
        transform: WorldTransform,
        precision: Precision,
    ) -> Result<Self> {
        let crate::convolve::FilledLattice {
            ordinates,
            cube_ranges,
        } = filled;
        Self::from_lattice_ranged(
            cubes,
            refinement,
            ordinates,
            Some(cube_ranges),
            transform,
            precision,
        )
    }

    /// [`Self::from_lattice`], with the cube ranges of finite `ordinates` where known.
    fn from_lattice_ranged(
        cubes: [usize; 3],
        refinement: usize,
        ordinates: Vec<f32>,
        cube_ranges: Option<Vec<[f32; 2]>>,
        transform: WorldTransform,
        precision: Precision,
    ) -> Result<Self> {
        if !(1..=16).contains(&refinement) {
            return Err(invalid(format!(
                "refinement {refinement} must be in 1..=16"
            )));
        }
        transform.validate()?;
        let (dims, n) = LatticeDims::checked(cubes, "lattice")?;
        if ordinates.len() != n {
            return Err(invalid(format!(
                "lattice of {:?} needs {n} ordinates, got {}",
                dims.points(),
                ordinates.len()
            )));
        }
        // In parallel, then the first bad one (only when there is one).
        let finite = |c: &[f32]| c.iter().all(|v| v.is_finite());
        if cube_ranges.is_none() && !ordinates.par_chunks(1 << 16).all(finite) {
            let i = ordinates.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(invalid(format!("ordinate {i} is not finite")));
        }
        let (ordinates, cube_ranges) = match precision {
            Precision::F32 => (Ordinates::F32(ordinates), cube_ranges),
            Precision::F16 => {
                let max = ordinates.iter().fold(0f32, |m, v| m.max(v.abs()));
                if max > f16::MAX.to_f32() {
                    return Err(Error::Unsupported(format!(
                        "ordinates up to {max} do not fit f16 (max {}); use f32",
                        f16::MAX
                    )));
                }
                let mut h = try_with_capacity(n, "the f16 ordinates")?;
                h.extend(ordinates.iter().map(|&v| f16::from_f32(v)));
                // Rounding moves the ranges.
                (Ordinates::F16(h), None)
            }
        };
        let cube_range = match cube_ranges {
            Some(r) => r,
            None => compute_cube_ranges(&dims, &ordinates)?,
        };
        Self::with_ranges(
            dims,
            refinement,
            transform,
            ordinates,
            cube_range,
            DEFAULT_MACROCELL,
        )
    }

    /// Builds from already-validated ordinates and computes the ranges.
    pub(crate) fn from_ordinates(
        dims: LatticeDims,
        refinement: usize,
        transform: WorldTransform,
        ordinates: Ordinates,
        macrocell: usize,
    ) -> Result<Self> {
        let cube_range = compute_cube_ranges(&dims, &ordinates)?;
        Self::with_ranges(
            dims, refinement, transform, ordinates, cube_range, macrocell,
        )
    }

    /// [`Self::from_ordinates`] with the cube ranges of `ordinates`.
    fn with_ranges(
        dims: LatticeDims,
        refinement: usize,
        transform: WorldTransform,
        ordinates: Ordinates,
        cube_range: Vec<[f32; 2]>,
        macrocell: usize,
    ) -> Result<Self> {
        let macro_dims = [
            dims.cubes[0].div_ceil(macrocell),
            dims.cubes[1].div_ceil(macrocell),
            dims.cubes[2].div_ceil(macrocell),
        ];
        let macro_range = compute_macro_ranges(&dims, &cube_range, macrocell, macro_dims);
        let value_range = union_of(&macro_range);
        Ok(Self {
            dims,
            refinement,
            transform,
            storage: Store::Lattice {
                ordinates: Arc::new(ordinates),
                cube_range: Arc::new(cube_range),
            },
            macrocell,
            macro_dims,
            macro_range,
            value_range,
            kept: None,
            reconstruction: None,
        })
    }

    /// An on-demand BT Volume over `od`'s grid: its bricks are its macrocells, their
    /// bounds the macrocell ranges and the value range.
    pub(crate) fn from_on_demand(
        dims: LatticeDims,
        refinement: usize,
        transform: WorldTransform,
        od: OnDemand,
    ) -> Result<Self> {
        transform.validate()?;
        let value_range = union_of(od.bounds());
        Ok(Self {
            dims,
            refinement,
            transform,
            macrocell: od.size(),
            macro_dims: od.grid(),
            macro_range: Vec::new(),
            value_range,
            storage: Store::OnDemand(Arc::new(od)),
            kept: None,
            reconstruction: None,
        })
    }

    /// The ordinates and cube ranges for the levels `isos`: on demand, the bricks that
    /// can hold one of them are made first (in parallel, through the cache). Fails when
    /// they do not fit the cache budget.
    pub(crate) fn active(&self, isos: &[f64]) -> Result<ActiveCubes<'_>> {
        self.active_in(isos, crate::Progress::none().stage())
    }

    /// [`Self::active`] reporting the bricks made into `stage`.
    pub(crate) fn active_in(&self, isos: &[f64], stage: Stage) -> Result<ActiveCubes<'_>> {
        self.view(|od| od.bricks_for(isos, stage))
    }

    /// The view of this volume with the bricks `bricks` gives (lattice storage: the
    /// lattice).
    fn view(
        &self,
        bricks: impl FnOnce(&OnDemand) -> Result<Vec<Option<Arc<Brick>>>>,
    ) -> Result<ActiveCubes<'_>> {
        Ok(match &self.storage {
            Store::Lattice {
                ordinates,
                cube_range,
            } => ActiveCubes::Lattice {
                ordinates,
                cube_range,
            },
            Store::OnDemand(od) => ActiveCubes::Bricks {
                od,
                bricks: bricks(od)?,
            },
        })
    }

    /// Calls `f` with the ordinate at every cube corner of the corner planes `zs`
    /// (lattice planes `3 z`), x fastest: the field's values there. On demand they are
    /// made without bricks (the same sums, so the same values), the planes together.
    pub(crate) fn corner_values(&self, zs: std::ops::Range<usize>, f: &mut impl FnMut(f32)) {
        let c = self.dims.cubes;
        let p = self.dims.points();
        match &self.storage {
            Store::Lattice { ordinates, .. } => {
                for z in zs {
                    for y in 0..=c[1] {
                        let row = p[0] * (3 * y + p[1] * 3 * z);
                        for x in 0..=c[0] {
                            f(ordinates.get(row + 3 * x) as f32);
                        }
                    }
                }
            }
            Store::OnDemand(od) => {
                let mut planes = vec![0f32; (c[0] + 1) * (c[1] + 1) * zs.len()];
                od.plan().corner_planes(zs, &mut planes);
                let stored = |v: f32| match od.precision() {
                    Precision::F32 => v,
                    Precision::F16 => f16::from_f32(v).to_f32(),
                };
                planes.iter().for_each(|&v| f(stored(v)));
            }
        }
    }

    /// The brick store of an on-demand volume.
    pub(crate) fn on_demand(&self) -> Option<&OnDemand> {
        match &self.storage {
            Store::OnDemand(od) => Some(od),
            Store::Lattice { .. } => None,
        }
    }

    /// True when the ordinates are made on demand (not stored as a whole lattice).
    #[must_use]
    pub fn is_on_demand(&self) -> bool {
        matches!(self.storage, Store::OnDemand(_))
    }

    /// What an on-demand volume's brick cache holds (None for lattice storage).
    #[must_use]
    pub fn cache_stats(&self) -> Option<CacheStats> {
        match &self.storage {
            Store::OnDemand(od) => Some(od.stats()),
            Store::Lattice { .. } => None,
        }
    }

    /// Sets an on-demand volume's brick cache budget in bytes (bricks in use are kept);
    /// fails when it cannot hold one brick, or on lattice storage.
    pub fn set_cache_budget(&self, bytes: usize) -> Result<()> {
        match &self.storage {
            Store::OnDemand(od) => od.set_budget(bytes),
            Store::Lattice { .. } => Err(invalid(
                "this BT Volume stores its whole lattice: it has no brick cache",
            )),
        }
    }

    /// This volume with its whole lattice made (a copy sharing the reconstruction);
    /// lattice storage gives a clone. For what needs every ordinate: `.btv` files, the
    /// GPU renderer.
    pub fn to_lattice(&self) -> Result<Self> {
        let od = match &self.storage {
            Store::Lattice { .. } => return Ok(self.clone()),
            Store::OnDemand(od) => od,
        };
        let (dims, n) = LatticeDims::checked(self.dims.cubes, "lattice")?;
        let per = match od.precision() {
            Precision::F32 => 4,
            Precision::F16 => 2,
        };
        // The ordinates (f32, then stored at `per` bytes) and, for separable sums, the
        // values before the stencil and the y pass (a third of the lattice).
        check_memory(
            n.saturating_mul(per + 10)
                .saturating_add(dims.cube_count() * 8),
            "the whole lattice",
        )?;
        let vals = od
            .plan()
            .fill_lattice(&dims, crate::Progress::none().stage())?;
        let mut out = Self::from_filled(
            self.dims.cubes,
            self.refinement,
            vals,
            self.transform,
            od.precision(),
        )?;
        out.kept = self.kept.clone();
        out.reconstruction = self.reconstruction.clone();
        Ok(out)
    }

    /// The reconstruction its shading normals come from, when known (set by `convolve`
    /// for separable kernels): the kernel's own ([`crate::ShadingFilter::Kernel`]) or
    /// the smooth shading kernel's on the raw samples ([`crate::ShadingFilter::Smooth`],
    /// the default). For the kernel's own field whatever the shading, see
    /// [`Reconstruction::of_kernel`].
    #[must_use]
    pub fn reconstruction(&self) -> Option<&Reconstruction> {
        self.reconstruction.as_deref()
    }

    /// Attaches (or, with None, drops) the reconstruction of its shading normals. Its
    /// samples must be those this volume was convolved from, on the same voxel grid.
    pub fn set_reconstruction(&mut self, r: Option<Arc<Reconstruction>>) {
        self.reconstruction = r;
    }

    /// The shading gradient (world units) at a surface point `world` whose BT field
    /// gradient is `bt_gradient`: the reconstruction's gradient for
    /// [`Normals::Reconstruction`] where this volume has one, else `bt_gradient`.
    #[inline]
    #[must_use]
    pub fn shading_gradient(
        &self,
        world: [f64; 3],
        bt_gradient: [f64; 3],
        normals: Normals,
    ) -> [f64; 3] {
        match (normals, &self.reconstruction) {
            (Normals::Reconstruction, Some(r)) => {
                let (_, g) = r.value_gradient_voxel(self.transform.to_voxel(world));
                self.transform.gradient_to_world(g)
            }
            _ => bt_gradient,
        }
    }

    /// The iso levels whose surfaces this volume holds exactly.
    #[must_use]
    pub fn kept_levels(&self) -> &KeptLevels {
        static ALL: KeptLevels = KeptLevels {
            window: None,
            flat: Vec::new(),
        };
        self.kept.as_deref().unwrap_or(&ALL)
    }

    /// Records which levels a culled file kept (set by the `.btv` loader).
    pub(crate) fn set_kept_levels(&mut self, kept: KeptLevels) {
        self.kept = Some(Box::new(kept));
    }

    /// Fails, naming the kept range, when one of `isos` is not held exactly (a level
    /// culled away when this volume was saved). Renderers and meshers call it first.
    pub fn check_isos(&self, isos: impl IntoIterator<Item = f64>) -> Result<()> {
        isos.into_iter()
            .try_for_each(|t| self.kept_levels().check(t))
    }

    /// Grid size.
    #[must_use]
    pub fn dims(&self) -> LatticeDims {
        self.dims
    }

    /// Cubes per voxel edge.
    #[must_use]
    pub fn refinement(&self) -> usize {
        self.refinement
    }

    /// Voxel-to-world transform.
    #[must_use]
    pub fn transform(&self) -> WorldTransform {
        self.transform
    }

    /// Replaces the voxel-to-world transform.
    pub fn set_transform(&mut self, t: WorldTransform) -> Result<()> {
        t.validate()?;
        self.transform = t;
        Ok(())
    }

    /// The ordinate lattice (None for an on-demand volume: see [`Self::to_lattice`]).
    #[must_use]
    pub fn ordinates(&self) -> Option<&Ordinates> {
        match &self.storage {
            Store::Lattice { ordinates, .. } => Some(ordinates),
            Store::OnDemand(_) => None,
        }
    }

    /// Storage precision of the ordinates.
    #[must_use]
    pub fn precision(&self) -> Precision {
        match &self.storage {
            Store::Lattice { ordinates, .. } => ordinates.precision(),
            Store::OnDemand(od) => od.precision(),
        }
    }

    /// Extent in voxel units: `cubes / refinement` per axis.
    #[must_use]
    pub fn extent_voxels(&self) -> [f64; 3] {
        let r = self.refinement as f64;
        [
            self.dims.cubes[0] as f64 / r,
            self.dims.cubes[1] as f64 / r,
            self.dims.cubes[2] as f64 / r,
        ]
    }

    /// World-space bounding box (min corner, max corner).
    #[must_use]
    pub fn world_bounds(&self) -> ([f64; 3], [f64; 3]) {
        self.transform.world_box([0.0; 3], self.extent_voxels())
    }

    /// Smallest and largest ordinate: bounds every value of the field (on demand: a
    /// bound from the samples, which may be wider).
    #[must_use]
    pub fn value_range(&self) -> [f32; 2] {
        self.value_range
    }

    /// Min/max ordinate of each cube (x fastest): bounds the field in that cube. None
    /// for an on-demand volume, whose cube ranges are made with its bricks.
    #[must_use]
    pub fn cube_ranges(&self) -> Option<&[[f32; 2]]> {
        match &self.storage {
            Store::Lattice { cube_range, .. } => Some(cube_range),
            Store::OnDemand(_) => None,
        }
    }

    /// Macrocell edge in cubes.
    #[must_use]
    pub fn macrocell_size(&self) -> usize {
        self.macrocell
    }

    /// Number of macrocells per axis.
    #[must_use]
    pub fn macro_dims(&self) -> [usize; 3] {
        self.macro_dims
    }

    /// Min/max of each macrocell (x fastest; on demand: the brick bounds).
    #[must_use]
    pub fn macro_ranges(&self) -> &[[f32; 2]] {
        match &self.storage {
            Store::Lattice { .. } => &self.macro_range,
            Store::OnDemand(od) => od.bounds(),
        }
    }

    /// Bytes used by ordinates and range tables (on demand: the stored samples, the
    /// bounds and the bricks cached now).
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        let tables = self.macro_ranges().len() * 8;
        match &self.storage {
            Store::Lattice {
                ordinates,
                cube_range,
            } => ordinates.bytes() + cube_range.len() * 8 + tables,
            Store::OnDemand(od) => {
                let s = od.stats();
                s.sample_bytes + s.cached_bytes + tables
            }
        }
    }

    /// Bytes per voxel of the *input* grid (one voxel = `refinement^3` cubes).
    #[must_use]
    pub fn bytes_per_voxel(&self) -> f64 {
        let r3 = (self.refinement * self.refinement * self.refinement) as f64;
        self.memory_bytes() as f64 / (self.dims.cube_count() as f64 / r3)
    }

    /// The 20 coefficients of tetrahedron `h` in cube `c` (on demand: from the brick
    /// cache, made if missing).
    #[inline]
    #[must_use]
    pub fn tet_coefficients(&self, c: [usize; 3], h: usize) -> Coeffs {
        match self.view(|_| Ok(Vec::new())) {
            Ok(view) => view.tet_coefficients(&self.dims, c, h),
            Err(_) => unreachable!("a view without bricks cannot fail"),
        }
    }

    /// Converts a point in voxel units to (cube, tet, fractional coordinates).
    #[inline]
    #[must_use]
    pub fn locate_voxel(&self, v: [f64; 3]) -> ([usize; 3], usize, [f64; 3]) {
        let r = self.refinement as f64;
        self.dims.locate([v[0] * r, v[1] * r, v[2] * r])
    }

    /// Field value at a point in voxel units (clamped into the grid).
    #[must_use]
    pub fn value_voxel(&self, v: [f64; 3]) -> f64 {
        let (c, h, f) = self.locate_voxel(v);
        bezier::eval(
            &self.tet_coefficients(c, h),
            crate::lattice::barycentric(f, h),
        )
    }

    /// Field value and gradient (per voxel unit) at a point in voxel units.
    #[must_use]
    pub fn value_gradient_voxel(&self, v: [f64; 3]) -> (f64, [f64; 3]) {
        let (c, h, f) = self.locate_voxel(v);
        let (val, g) = bezier::eval_with_gradient(
            &self.tet_coefficients(c, h),
            h,
            crate::lattice::barycentric(f, h),
        );
        let r = self.refinement as f64;
        (val, [g[0] * r, g[1] * r, g[2] * r])
    }

    /// Field value at a world point (clamped into the volume).
    #[must_use]
    pub fn value(&self, world: [f64; 3]) -> f64 {
        self.value_voxel(self.transform.to_voxel(world))
    }

    /// Field value and world-space gradient at a world point.
    #[must_use]
    pub fn value_gradient(&self, world: [f64; 3]) -> (f64, [f64; 3]) {
        let (v, g) = self.value_gradient_voxel(self.transform.to_voxel(world));
        (v, self.transform.gradient_to_world(g))
    }

    /// Field value at a world point, read through `view`.
    pub(crate) fn value_in(&self, view: &ActiveCubes<'_>, world: [f64; 3]) -> f64 {
        let (c, h, f) = self.locate_voxel(self.transform.to_voxel(world));
        bezier::eval(
            &view.tet_coefficients(&self.dims, c, h),
            crate::lattice::barycentric(f, h),
        )
    }

    /// [`Self::value_gradient`] reading through `view` (made by [`Self::active`]).
    pub(crate) fn value_gradient_in(
        &self,
        view: &ActiveCubes<'_>,
        world: [f64; 3],
    ) -> (f64, [f64; 3]) {
        let (c, h, f) = self.locate_voxel(self.transform.to_voxel(world));
        let (val, g) = bezier::eval_with_gradient(
            &view.tet_coefficients(&self.dims, c, h),
            h,
            crate::lattice::barycentric(f, h),
        );
        let r = self.refinement as f64;
        (val, self.transform.gradient_to_world(g.map(|v| v * r)))
    }

    /// A copy in another precision.
    pub fn with_precision(&self, p: Precision) -> Result<Self> {
        let ordinates = match &self.storage {
            Store::Lattice { ordinates, .. } if p != ordinates.precision() => &**ordinates,
            Store::Lattice { .. } => return Ok(self.clone()),
            Store::OnDemand(_) => return self.to_lattice()?.with_precision(p),
        };
        let mut out = Self::from_lattice(
            self.dims.cubes,
            self.refinement,
            ordinates.to_f32(),
            self.transform,
            p,
        )?;
        out.kept = self.kept.clone();
        out.reconstruction = self.reconstruction.clone();
        Ok(out)
    }

    /// Number of tetrahedra whose coefficient range contains at least one iso level.
    pub fn count_active_tets(&self, isos: &[f64]) -> Result<usize> {
        let view = self.active(isos)?;
        let c = self.dims.cubes;
        Ok((0..c[2])
            .into_par_iter()
            .map(|z| {
                let mut n = 0;
                for y in 0..c[1] {
                    for x in 0..c[0] {
                        let ci = x + c[0] * (y + c[1] * z);
                        let r = view.cube_range([x, y, z], ci);
                        if !isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64) {
                            continue;
                        }
                        for h in 0..6 {
                            let coeffs = view.tet_coefficients(&self.dims, [x, y, z], h);
                            let (lo, hi) = bezier::hull_range(&coeffs);
                            if isos.iter().any(|&t| lo <= t && t <= hi) {
                                n += 1;
                            }
                        }
                    }
                }
                n
            })
            .sum())
    }

    /// World-space box (min corner, max corner) of the cubes whose range contains at
    /// least one iso level: bounds every surface of those levels. None when no cube does.
    /// On demand, only the bricks that could widen the box are made.
    pub fn active_bounds(&self, isos: &[f64]) -> Result<Option<([f64; 3], [f64; 3])>> {
        let to_world = |lo: [usize; 3], hi: [usize; 3]| {
            let r = self.refinement as f64;
            self.transform
                .world_box(lo.map(|v| v as f64 / r), hi.map(|v| v as f64 / r))
        };
        if let Store::OnDemand(od) = &self.storage {
            return Ok(od.active_box(isos)?.map(|(lo, hi)| to_world(lo, hi)));
        }
        let c = self.dims.cubes;
        let bits = level_bits(self.cube_ranges().unwrap_or_default(), isos);
        let mut lo = [usize::MAX; 3];
        let mut hi = [0usize; 3];
        for (wi, &w) in bits.iter().enumerate().filter(|(_, w)| **w != 0) {
            let mut w = w;
            while w != 0 {
                let i = 64 * wi + w.trailing_zeros() as usize;
                w &= w - 1;
                let p = [i % c[0], (i / c[0]) % c[1], i / (c[0] * c[1])];
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k] + 1);
                }
            }
        }
        Ok((lo[0] != usize::MAX).then(|| to_world(lo, hi)))
    }
}

fn compute_cube_ranges(dims: &LatticeDims, ord: &Ordinates) -> Result<Vec<[f32; 2]>> {
    match ord {
        Ordinates::F32(v) => cube_ranges_of(dims, v),
        Ordinates::F16(v) => cube_ranges_of(dims, v),
    }
}

/// An ordinate as f32 (f32 itself, or f16 widened).
pub(crate) trait AsF32: Copy + Sync {
    fn as_f32(self) -> f32;
}

impl AsF32 for f32 {
    #[inline(always)]
    fn as_f32(self) -> f32 {
        self
    }
}

impl AsF32 for f16 {
    #[inline(always)]
    fn as_f32(self) -> f32 {
        self.to_f32()
    }
}

/// Min/max over each cube's 4x4x4 lattice block, a plane of cubes at a time: every
/// lattice row of the plane's 4 lattice planes is read once, in order, its windows of 4
/// points (each cube's x extent) folded into the ranges of the cube rows it borders.
fn cube_ranges_of<T: AsF32>(dims: &LatticeDims, v: &[T]) -> Result<Vec<[f32; 2]>> {
    let c = dims.cubes;
    let p = dims.points();
    let mut out = try_filled(
        dims.cube_count(),
        [f32::INFINITY, f32::NEG_INFINITY],
        "the cube ranges",
    )?;
    out.par_chunks_mut(c[0] * c[1])
        .enumerate()
        .for_each(|(z, plane)| {
            let mut window = vec![[0f32; 2]; c[0]];
            for lz in 3 * z..3 * z + 4 {
                for ly in 0..p[1] {
                    let row = &v[p[0] * (ly + p[1] * lz)..][..p[0]];
                    for (w, pts) in window.iter_mut().zip(row.windows(4).step_by(3)) {
                        let x: [f32; 4] = std::array::from_fn(|k| pts[k].as_f32());
                        let m = |a: f32, b: f32| if a < b { a } else { b };
                        let mx = |a: f32, b: f32| if a > b { a } else { b };
                        *w = [
                            m(m(x[0], x[1]), m(x[2], x[3])),
                            mx(mx(x[0], x[1]), mx(x[2], x[3])),
                        ];
                    }
                    // Lattice row ly borders cube row ly / 3, and the one below where
                    // it is their shared face.
                    let below = (ly % 3 == 0 && ly >= 3).then(|| ly / 3 - 1);
                    for y in [(ly / 3 < c[1]).then_some(ly / 3), below]
                        .into_iter()
                        .flatten()
                    {
                        for (r, w) in plane[c[0] * y..][..c[0]].iter_mut().zip(&window) {
                            r[0] = if w[0] < r[0] { w[0] } else { r[0] };
                            r[1] = if w[1] > r[1] { w[1] } else { r[1] };
                        }
                    }
                }
            }
        });
    Ok(out)
}

/// Min/max of the 4x4x4 lattice block of cube `c` in the lattice `v` of `p` points per
/// axis (x fastest): 16 rows of 4. Ordinates are finite: plain comparisons, no NaN
/// rules.
#[inline]
pub(crate) fn cube_block_range<T: AsF32>(v: &[T], c: [usize; 3], p: [usize; 3]) -> [f32; 2] {
    let (mut lo, mut hi) = ([f32::INFINITY; 4], [f32::NEG_INFINITY; 4]);
    for dz in 0..4 {
        for dy in 0..4 {
            let at = 3 * c[0] + p[0] * ((3 * c[1] + dy) + p[1] * (3 * c[2] + dz));
            let row: &[T; 4] = v[at..at + 4].try_into().expect("4 points");
            for k in 0..4 {
                let x = row[k].as_f32();
                lo[k] = if x < lo[k] { x } else { lo[k] };
                hi[k] = if x > hi[k] { x } else { hi[k] };
            }
        }
    }
    let m = |a: f32, b: f32| if a < b { a } else { b };
    let mx = |a: f32, b: f32| if a > b { a } else { b };
    [
        m(m(lo[0], lo[1]), m(lo[2], lo[3])),
        mx(mx(hi[0], hi[1]), mx(hi[2], hi[3])),
    ]
}

/// The smallest interval holding every range of `ranges`.
fn union_of(ranges: &[[f32; 2]]) -> [f32; 2] {
    ranges
        .iter()
        .fold([f32::INFINITY, f32::NEG_INFINITY], |r, c| {
            [r[0].min(c[0]), r[1].max(c[1])]
        })
}

fn compute_macro_ranges(
    dims: &LatticeDims,
    cube_range: &[[f32; 2]],
    m: usize,
    md: [usize; 3],
) -> Vec<[f32; 2]> {
    let c = dims.cubes;
    let mut out = vec![[f32::INFINITY, f32::NEG_INFINITY]; md[0] * md[1] * md[2]];
    // A row of cubes at a time: its runs of `m` fold into one row of macrocells.
    for (i, row) in cube_range.chunks_exact(c[0]).enumerate() {
        let (y, z) = (i % c[1], i / c[1]);
        let cells = &mut out[md[0] * (y / m + md[1] * (z / m))..][..md[0]];
        for (o, run) in cells.iter_mut().zip(row.chunks(m)) {
            for r in run {
                o[0] = o[0].min(r[0]);
                o[1] = o[1].max(r[1]);
            }
        }
    }
    out
}
