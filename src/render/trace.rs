//! Ray traversal of a BT Volume: macrocell DDA with min/max skipping, then cubes, then
//! the <= 4 Kuhn tetrahedron segments of a cube; on each segment the exact cubic along
//! the ray, shifted by each iso level, and its roots.
//!
//! Watertight by construction: the value at a segment's end is carried over as the
//! next segment's start value, so both tetrahedra at a shared face decide with the same
//! number and a surface crossing the face is found in exactly one of them.

use crate::bezier::{self, Coeffs};
use crate::btvolume::{BtVolume, Ordinates};
use crate::lattice::{barycentric, kuhn_tet, TET_OFFSETS};
use crate::render::camera::Ray;
use crate::roots;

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

/// Ray state in cube units.
struct CubeRay {
    o: [f64; 3],
    d: [f64; 3],
}

impl CubeRay {
    #[inline]
    fn at(&self, t: f64) -> [f64; 3] {
        [
            self.o[0] + t * self.d[0],
            self.o[1] + t * self.d[1],
            self.o[2] + t * self.d[2],
        ]
    }
}

/// A 3D digital differential analyser over cells of size `cell` in `[lo, hi)`.
struct Walk {
    cell: [i64; 3],
    step: [i64; 3],
    t_next: [f64; 3],
    t_delta: [f64; 3],
    lo: [i64; 3],
    hi: [i64; 3],
}

impl Walk {
    fn new(ray: &CubeRay, t: f64, cell: f64, lo: [i64; 3], hi: [i64; 3]) -> Walk {
        let p = ray.at(t);
        let mut w = Walk {
            cell: [0; 3],
            step: [0; 3],
            t_next: [f64::INFINITY; 3],
            t_delta: [f64::INFINITY; 3],
            lo,
            hi,
        };
        for a in 0..3 {
            let c = ((p[a] / cell).floor() as i64).clamp(lo[a], hi[a] - 1);
            w.cell[a] = c;
            let d = ray.d[a];
            if d > 0.0 {
                w.step[a] = 1;
                w.t_next[a] = ((c + 1) as f64 * cell - ray.o[a]) / d;
                w.t_delta[a] = cell / d;
            } else if d < 0.0 {
                w.step[a] = -1;
                w.t_next[a] = (c as f64 * cell - ray.o[a]) / d;
                w.t_delta[a] = -cell / d;
            }
        }
        w
    }

    /// Exit distance of the current cell.
    #[inline]
    fn exit(&self) -> f64 {
        fmin(fmin(self.t_next[0], self.t_next[1]), self.t_next[2])
    }

    /// Moves to the next cell; false when leaving the bounds.
    #[inline]
    fn advance(&mut self) -> bool {
        let a = if self.t_next[0] <= self.t_next[1] && self.t_next[0] <= self.t_next[2] {
            0
        } else if self.t_next[1] <= self.t_next[2] {
            1
        } else {
            2
        };
        self.cell[a] += self.step[a];
        self.t_next[a] += self.t_delta[a];
        self.cell[a] >= self.lo[a] && self.cell[a] < self.hi[a]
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

/// True when the Bernstein cubic `b` is so far from zero that the root finder returns
/// nothing: all coefficients of one sign and the smallest above the finder's tangency
/// tolerance (`1e-12` of the largest), which by the convex hull property bounds the
/// cubic away from zero on the whole segment.
#[inline]
fn surely_no_root(b: &[f64; 4]) -> bool {
    let lo = fmin(fmin(b[0], b[1]), fmin(b[2], b[3]));
    let hi = fmax(fmax(b[0], b[1]), fmax(b[2], b[3]));
    lo > 2e-12 * hi || hi < 2e-12 * lo
}

#[inline]
fn range_has_level(r: [f32; 2], isos: &[f64]) -> bool {
    isos.iter().any(|&t| r[0] as f64 <= t && t <= r[1] as f64)
}

/// Walks the ray through the volume between distances `t_min` and `t_max`, calling
/// `on_hit` for every intersection with any of the iso levels, in order of distance.
/// `on_hit` returns false to stop. Returns the number of tetrahedron segments solved.
pub fn trace(
    bt: &BtVolume,
    ray: &Ray,
    isos: &[f64],
    t_min: f64,
    t_max: f64,
    mut on_hit: impl FnMut(&Hit) -> bool,
) -> usize {
    let tr = bt.transform();
    let r = bt.refinement() as f64;
    let o = tr.to_voxel(ray.origin);
    let cr = CubeRay {
        o: [o[0] * r, o[1] * r, o[2] * r],
        d: [
            ray.dir[0] / tr.spacing[0] * r,
            ray.dir[1] / tr.spacing[1] * r,
            ray.dir[2] / tr.spacing[2] * r,
        ],
    };
    let cubes = bt.dims().cubes;
    // Clip to the grid box [0, cubes].
    let (mut t0, mut t1) = (t_min, t_max);
    for (a, &n) in cubes.iter().enumerate() {
        let hi = n as f64;
        if cr.d[a] == 0.0 {
            if cr.o[a] < 0.0 || cr.o[a] > hi {
                return 0;
            }
        } else {
            let (mut ta, mut tb) = ((0.0 - cr.o[a]) / cr.d[a], (hi - cr.o[a]) / cr.d[a]);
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
    let mut tracer = Tracer {
        bt,
        ray: &cr,
        world: ray,
        isos,
        block: [0.0; 64],
        carry: None,
        segments: 0,
        stop: false,
    };
    let m = bt.macrocell_size() as i64;
    let md = bt.macro_dims();
    let mranges = bt.macro_ranges();
    let hi = [md[0] as i64, md[1] as i64, md[2] as i64];
    let mut mw = Walk::new(&cr, t0, m as f64, [0; 3], hi);
    let mut t = t0;
    loop {
        let te = fmin(mw.exit(), t1);
        let [x, y, z] = mw.cell;
        let mi = x as usize + md[0] * (y as usize + md[1] * z as usize);
        if range_has_level(mranges[mi], isos) && te > t {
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

/// Positions of the 20 coefficients of each Kuhn tetrahedron in a cube's 4x4x4 block of
/// ordinates (x fastest), in [`crate::lattice::MULTI_INDICES`] order.
const TET_BLOCK: [[u8; 20]; 6] = build_tet_block();

const fn build_tet_block() -> [[u8; 20]; 6] {
    let mut out = [[0u8; 20]; 6];
    let mut h = 0;
    while h < 6 {
        let mut a = 0;
        while a < 20 {
            let o = TET_OFFSETS[h][a];
            out[h][a] = o[0] + 4 * o[1] + 16 * o[2];
            a += 1;
        }
        h += 1;
    }
    out
}

/// Copies the 4x4x4 block of ordinates of the cube whose corner lattice point is `base`.
#[inline]
fn gather_block(ord: &Ordinates, base: usize, points: [usize; 3], out: &mut [f64; 64]) {
    match ord {
        Ordinates::F32(v) => gather_rows(v, base, points, out, |x| x as f64),
        Ordinates::F16(v) => gather_rows(v, base, points, out, |x| x.to_f64()),
    }
}

#[inline(always)]
fn gather_rows<T: Copy>(
    v: &[T],
    base: usize,
    points: [usize; 3],
    out: &mut [f64; 64],
    conv: impl Fn(T) -> f64,
) {
    for (r, dst) in out.chunks_exact_mut(4).enumerate() {
        let (dy, dz) = (r % 4, r / 4);
        let row = base + points[0] * (dy + points[1] * dz);
        let src = &v[row..row + 4];
        for (d, &x) in dst.iter_mut().zip(src) {
            *d = conv(x);
        }
    }
}

struct Tracer<'a> {
    bt: &'a BtVolume,
    ray: &'a CubeRay,
    world: &'a Ray,
    isos: &'a [f64],
    /// The ordinates of the current cube.
    block: [f64; 64],
    /// Value at the end of the previous segment, when it ended where the next starts.
    carry: Option<f64>,
    segments: usize,
    stop: bool,
}

impl Tracer<'_> {
    fn walk_cubes(
        &mut self,
        ta: f64,
        tb: f64,
        lo: [i64; 3],
        hi: [i64; 3],
        on_hit: &mut impl FnMut(&Hit) -> bool,
    ) {
        let dims = self.bt.dims();
        let cubes = dims.cubes;
        let points = dims.points();
        let ranges = self.bt.cube_ranges();
        let mut w = Walk::new(self.ray, ta, 1.0, lo, hi);
        let mut t = ta;
        loop {
            let te = fmin(w.exit(), tb);
            let c = [w.cell[0] as usize, w.cell[1] as usize, w.cell[2] as usize];
            let ci = c[0] + cubes[0] * (c[1] + cubes[1] * c[2]);
            if te > t && range_has_level(ranges[ci], self.isos) {
                gather_block(
                    self.bt.ordinates(),
                    dims.cube_base(c),
                    points,
                    &mut self.block,
                );
                self.cube_segments(c, t, te, on_hit);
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
    fn cube_segments(
        &mut self,
        c: [usize; 3],
        ta: f64,
        tb: f64,
        on_hit: &mut impl FnMut(&Hit) -> bool,
    ) {
        let cf = [c[0] as f64, c[1] as f64, c[2] as f64];
        let (o, d) = (self.ray.o, self.ray.d);
        let mut cuts = [tb; 4];
        let mut n = 0;
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let dd = d[i] - d[j];
            if dd != 0.0 {
                let t = ((cf[i] - cf[j]) - (o[i] - o[j])) / dd;
                if t > ta && t < tb {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
        cuts[..n].sort_by(|a, b| a.total_cmp(b));
        let mut start = ta;
        for &end in cuts.iter().take(n + 1) {
            if end > start {
                self.segment(cf, start, end, on_hit);
                if self.stop {
                    return;
                }
            }
            start = end;
        }
    }

    fn local(&self, cf: [f64; 3], t: f64) -> [f64; 3] {
        let p = self.ray.at(t);
        [p[0] - cf[0], p[1] - cf[1], p[2] - cf[2]]
    }

    fn segment(&mut self, cf: [f64; 3], ta: f64, tb: f64, on_hit: &mut impl FnMut(&Hit) -> bool) {
        self.segments += 1;
        let h = kuhn_tet(self.local(cf, 0.5 * (ta + tb)));
        let la = barycentric(self.local(cf, ta), h);
        let lb = barycentric(self.local(cf, tb), h);
        let coeffs: Coeffs = std::array::from_fn(|a| self.block[TET_BLOCK[h][a] as usize]);
        let mut cubic = bezier::restrict_to_segment(&coeffs, la, lb);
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
        for (k, &iso) in self.isos.iter().enumerate() {
            let b = [
                cubic[0] - iso,
                cubic[1] - iso,
                cubic[2] - iso,
                cubic[3] - iso,
            ];
            // The common case, decided without calling the root finder (same answer).
            if surely_no_root(&b) {
                continue;
            }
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
            let hit = self.make_hit(&coeffs, h, la, lb, ta, tb, s, level);
            if !on_hit(&hit) {
                self.stop = true;
                return;
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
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
        let l: [f64; 4] = std::array::from_fn(|a| la[a] + s * (lb[a] - la[a]));
        let (_, g) = bezier::eval_with_gradient(coeffs, h, l);
        let tr = self.bt.transform();
        let r = self.bt.refinement() as f64;
        let t = ta + s * (tb - ta);
        Hit {
            t,
            level,
            position: self.world.at(t),
            gradient: [
                g[0] * r / tr.spacing[0],
                g[1] * r / tr.spacing[1],
                g[2] * r / tr.spacing[2],
            ],
        }
    }
}
