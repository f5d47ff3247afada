//! On-demand BT Volumes: the (prefiltered, padded) samples and the filter are the
//! stored data; the ordinate lattice is made brick by brick, only for the bricks whose
//! bound can hold a requested iso level, and kept in a cache under a memory budget.
//!
//! A brick is a cube of `size^3` BT cubes with its own `(3 size + 1)^3` lattice (the
//! shared faces are made in both neighbours, bit-identically: [`LatticePlan`] sums every
//! ordinate in the same order wherever it is made). A brick's bound comes from the
//! samples alone: the min/max of the samples its ordinates read, pushed through each
//! phase's positive and negative weight sums, widened by the worst f32 rounding of the
//! sums (and of f16 storage). A brick whose bound misses every level has no cube whose
//! exact range holds one, so skipping it changes nothing: the cubes a consumer visits,
//! and their ordinates, are those of the materialised lattice.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use half::f16;
use rayon::prelude::*;

use crate::btvolume::{Ordinates, Precision};
use crate::convolve::LatticePlan;
use crate::error::{Error, Result};
use crate::lattice::LatticeDims;
use crate::progress::Stage;

/// Default brick edge in BT cubes.
pub const DEFAULT_BRICK_CUBES: usize = 16;

/// Most lattice points an on-demand BT Volume may span (2^40, e.g. 1024^3 samples at
/// refinement 3): its brick table, cube walks and bounds stay sized by the grid.
pub const MAX_POINTS: usize = 1 << 40;

/// One brick's ordinates and the exact min/max of each of its cubes.
#[derive(Debug)]
pub(crate) struct Brick {
    /// `(3 size + 1)^3` ordinates, x fastest (only the part inside the grid is made).
    pub(crate) ordinates: Ordinates,
    /// `size^3` cube ranges, x fastest (cubes outside the grid: empty).
    pub(crate) cube_range: Vec<[f32; 2]>,
}

/// What an on-demand volume's cache holds, for reports and tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheStats {
    /// Brick edge in BT cubes.
    pub brick_cubes: usize,
    /// Number of bricks of the grid.
    pub bricks: usize,
    /// Bricks made since the volume was made (a brick evicted and made again counts
    /// twice).
    pub made: usize,
    /// Bricks held now.
    pub cached: usize,
    /// Bytes the held bricks use.
    pub cached_bytes: usize,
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
    grid: [usize; 3],
    bounds: Vec<[f32; 2]>,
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
        let grid = dims.cubes.map(|c| c.div_ceil(size));
        let nb = grid.iter().fold(1usize, |n, &g| n.saturating_mul(g));
        // The bounds and a frame's brick slots (with margin).
        crate::error::check_memory(nb.saturating_mul(40), "the brick table")?;
        let sums = plan.weight_sums();
        let (pad, len) = plan.padded();
        let (ph, r2) = (plan.phases(), 2 * plan.radius());
        let f16_margin = match precision {
            Precision::F32 => 0.0,
            Precision::F16 => 1.0 / 1024.0,
        };
        let bounds: Vec<[f32; 2]> = (0..nb)
            .into_par_iter()
            .map(|bi| {
                let b = [
                    bi % grid[0],
                    (bi / grid[0]) % grid[1],
                    bi / (grid[0] * grid[1]),
                ];
                // Padded samples read by the lattice points 3 c0 ..= 3 c1.
                let q: [[usize; 2]; 3] = std::array::from_fn(|a| {
                    let c0 = b[a] * size;
                    let c1 = (c0 + size).min(dims.cubes[a]);
                    [3 * c0 / ph, 3 * c1 / ph + r2]
                });
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for z in q[2][0]..=q[2][1] {
                    for y in q[1][0]..=q[1][1] {
                        let row = &pad[(z * len[1] + y) * len[0]..][q[0][0]..=q[0][1]];
                        for &v in row {
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                }
                let (lo, hi) = (lo as f64, hi as f64);
                let m = lo.abs().max(hi.abs());
                let (mut blo, mut bhi) = (f64::INFINITY, f64::NEG_INFINITY);
                for &(pos, neg, n) in &sums {
                    // Worst rounding of an n-term f32 sum, and of the f16 store.
                    let err = (n as f64 + 4.0) * f32::EPSILON as f64 * (pos - neg) * m;
                    let a = pos * lo + neg * hi - err;
                    let c = pos * hi + neg * lo + err;
                    let s = f16_margin * a.abs().max(c.abs()) + f16_margin * 1e-4;
                    blo = blo.min(a - s);
                    bhi = bhi.max(c + s);
                }
                [down(blo), up(bhi)]
            })
            .collect();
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
        let od = Self {
            plan,
            dims,
            size,
            grid,
            bounds,
            precision,
            budget: AtomicUsize::new(0),
            made: AtomicUsize::new(0),
            cache: Mutex::new(Cache::default()),
        };
        od.set_budget(budget)?;
        Ok(od)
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

    /// Bytes one brick holds.
    pub(crate) fn brick_bytes(&self) -> usize {
        let n = 3 * self.size + 1;
        let per = match self.precision {
            Precision::F32 => 4,
            Precision::F16 => 2,
        };
        n * n * n * per + self.size.pow(3) * 8 + std::mem::size_of::<Brick>()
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
            cached_bytes: cache.bytes,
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
        let s = self.size;
        let b = [c[0] / s, c[1] / s, c[2] / s];
        (
            b[0] + self.grid[0] * (b[1] + self.grid[1] * b[2]),
            [c[0] - b[0] * s, c[1] - b[1] * s, c[2] - b[2] * s],
        )
    }

    /// Makes brick `bi` (no cache).
    fn make(&self, bi: usize) -> Brick {
        let (g, s) = (self.grid, self.size);
        let b = [bi % g[0], (bi / g[0]) % g[1], bi / (g[0] * g[1])];
        let c0: [usize; 3] = std::array::from_fn(|a| b[a] * s);
        let nc: [usize; 3] = std::array::from_fn(|a| (c0[a] + s).min(self.dims.cubes[a]) - c0[a]);
        let n = 3 * s + 1;
        let mut vals = vec![0f32; n * n * n];
        self.plan.fill_box(
            c0.map(|c| 3 * c),
            std::array::from_fn(|a| 3 * (c0[a] + nc[a]) + 1),
            &mut vals,
            [n, n * n],
        );
        let ordinates = match self.precision {
            Precision::F32 => Ordinates::F32(vals),
            Precision::F16 => Ordinates::F16(vals.iter().map(|&v| f16::from_f32(v)).collect()),
        };
        let mut cube_range = vec![[f32::INFINITY, f32::NEG_INFINITY]; s * s * s];
        for z in 0..nc[2] {
            for y in 0..nc[1] {
                for x in 0..nc[0] {
                    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                    for dz in 0..4 {
                        for dy in 0..4 {
                            let row = 3 * x + n * ((3 * y + dy) + n * (3 * z + dz));
                            for dx in 0..4 {
                                let v = ordinates.get(row + dx) as f32;
                                lo = lo.min(v);
                                hi = hi.max(v);
                            }
                        }
                    }
                    cube_range[x + s * (y + s * z)] = [lo, hi];
                }
            }
        }
        self.made.fetch_add(1, Ordering::Relaxed);
        Brick {
            ordinates,
            cube_range,
        }
    }

    /// Brick `bi`, from the cache or made (and cached).
    pub(crate) fn brick(&self, bi: usize) -> Arc<Brick> {
        {
            let mut cache = self.lock();
            cache.clock += 1;
            let clock = cache.clock;
            if let Some(e) = cache.map.get_mut(&bi) {
                e.used = clock;
                return e.brick.clone();
            }
        }
        let brick = Arc::new(self.make(bi));
        let mut cache = self.lock();
        let kept = self.insert(&mut cache, bi, brick);
        self.evict(&mut cache, &[bi]);
        kept
    }

    /// Inserts `brick` as brick `bi` unless another thread did first; returns the one
    /// kept.
    fn insert(&self, cache: &mut Cache, bi: usize, brick: Arc<Brick>) -> Arc<Brick> {
        cache.clock += 1;
        let used = cache.clock;
        if let Some(e) = cache.map.get_mut(&bi) {
            e.used = used;
            return e.brick.clone();
        }
        cache.bytes += self.brick_bytes();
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
            cache.map.remove(&k);
            cache.bytes -= self.brick_bytes();
        }
    }

    /// The bricks whose bound holds one of `isos`; fails when they would not fit the
    /// cache budget or the memory limit.
    pub(crate) fn check_budget(&self, isos: &[f64]) -> Result<Vec<usize>> {
        let need: Vec<usize> = (0..self.bounds.len())
            .filter(|&i| {
                let r = self.bounds[i];
                isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64)
            })
            .collect();
        let bytes = need.len().saturating_mul(self.brick_bytes());
        let budget = self.budget.load(Ordering::Relaxed);
        if bytes > budget {
            return Err(Error::TooLarge(format!(
                "the {} bricks that can hold iso {isos:?} need {} MB, more than the cache \
                 budget of {} MB; raise the budget (CLI --cache-mb) or choose a level with \
                 less surface",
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
        let mut missing = Vec::new();
        {
            let mut cache = self.lock();
            cache.clock += 1;
            let clock = cache.clock;
            for &i in &need {
                match cache.map.get_mut(&i) {
                    Some(e) => {
                        e.used = clock;
                        out[i] = Some(e.brick.clone());
                    }
                    None => missing.push(i),
                }
            }
        }
        // Cancelled part way, the bricks made so far are dropped, not cached.
        let done = stage.counter(missing.len());
        let made: Vec<(usize, Arc<Brick>)> = missing
            .par_iter()
            .map(|&i| {
                done.check()?;
                let b = Arc::new(self.make(i));
                done.add(1)?;
                Ok((i, b))
            })
            .collect::<Result<_>>()?;
        let mut cache = self.lock();
        for (i, b) in made {
            out[i] = Some(self.insert(&mut cache, i, b));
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
                    let b = self.brick(bi);
                    let c0 = coords(bi).map(|v| v * s);
                    let (mut a, mut z) = ([usize::MAX; 3], [0usize; 3]);
                    for (l, r) in b.cube_range.iter().enumerate() {
                        if isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64) {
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
