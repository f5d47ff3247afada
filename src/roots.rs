//! Robust real roots of a cubic in Bernstein form on `[0, 1]`.
//!
//! Roots are isolated by subdivision with the variation-diminishing property (a
//! Bernstein polynomial has at most as many roots in `(0, 1)` as its coefficients have
//! sign changes), then each isolated simple root is refined by Newton's method
//! safeguarded by bisection. Clusters that survive subdivision down to `1e-15`
//! (double and triple roots, tangent grazes that touch zero) are reported once.

/// Bernstein coefficients of a cubic on `[0, 1]`.
pub type Cubic = [f64; 4];

/// Up to three roots in ascending order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Roots {
    len: usize,
    t: [f64; 3],
}

impl Roots {
    /// The roots, ascending.
    #[must_use]
    pub fn as_slice(&self) -> &[f64] {
        &self.t[..self.len]
    }

    /// Number of roots.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no root.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds a root; roots within `1e-9` of the previous one are the same root.
    fn push(&mut self, t: f64) {
        if self.len < 3 && (self.len == 0 || t > self.t[self.len - 1] + 1e-9) {
            self.t[self.len] = t;
            self.len += 1;
        }
    }
}

/// Value of the Bernstein cubic at `t`.
#[inline]
#[must_use]
pub fn eval(b: &Cubic, t: f64) -> f64 {
    let u = 1.0 - t;
    let b01 = u * b[0] + t * b[1];
    let b12 = u * b[1] + t * b[2];
    let b23 = u * b[2] + t * b[3];
    let b012 = u * b01 + t * b12;
    let b123 = u * b12 + t * b23;
    u * b012 + t * b123
}

/// Derivative of the Bernstein cubic at `t`.
#[inline]
#[must_use]
pub fn derivative(b: &Cubic, t: f64) -> f64 {
    let u = 1.0 - t;
    let d0 = b[1] - b[0];
    let d1 = b[2] - b[1];
    let d2 = b[3] - b[2];
    3.0 * (u * u * d0 + 2.0 * u * t * d1 + t * t * d2)
}

/// Splits at `t = 1/2` into the Bernstein coefficients of both halves.
#[inline]
fn split_half(b: &Cubic) -> (Cubic, Cubic) {
    let b01 = 0.5 * (b[0] + b[1]);
    let b12 = 0.5 * (b[1] + b[2]);
    let b23 = 0.5 * (b[2] + b[3]);
    let b012 = 0.5 * (b01 + b12);
    let b123 = 0.5 * (b12 + b23);
    let m = 0.5 * (b012 + b123);
    ([b[0], b01, b012, m], [m, b123, b23, b[3]])
}

/// Sign changes in the coefficient sequence, zeros skipped.
#[inline]
fn variations(b: &Cubic) -> u32 {
    let mut n = 0;
    let mut last = 0.0f64;
    for &v in b {
        if v != 0.0 {
            if last != 0.0 && (v > 0.0) != (last > 0.0) {
                n += 1;
            }
            last = v;
        }
    }
    n
}

/// Deepest subdivision: intervals of width `2^-50`.
const MAX_DEPTH: u32 = 50;

/// All roots in `[0, 1]`, ascending. Roots at the ends are found exactly when the end
/// coefficient is zero.
#[must_use]
pub fn roots(b: &Cubic) -> Roots {
    let mut out = Roots::default();
    find(b, false, false, &mut out);
    out
}

/// The smallest root in `[0, 1]`, or in `(0, 1]` when `skip_start` (used when the
/// segment start was already tested as the previous segment's end).
#[must_use]
pub fn first_root(b: &Cubic, skip_start: bool) -> Option<f64> {
    let mut out = Roots::default();
    find(b, skip_start, true, &mut out);
    out.as_slice().first().copied()
}

/// All roots in `(0, 1]` when `skip_start`, else in `[0, 1]`.
#[must_use]
pub fn roots_from(b: &Cubic, skip_start: bool) -> Roots {
    let mut out = Roots::default();
    find(b, skip_start, false, &mut out);
    out
}

/// All coefficients strictly of one sign: no crossing, at most a touch.
#[inline]
fn one_sign(b: &Cubic) -> bool {
    (b[0] > 0.0 && b[1] > 0.0 && b[2] > 0.0 && b[3] > 0.0)
        || (b[0] < 0.0 && b[1] < 0.0 && b[2] < 0.0 && b[3] < 0.0)
}

/// For a piece without sign changes: reports extrema where the cubic touches zero
/// (|p| <= tol). The curve stays within `max |second difference| / 3` of its control
/// polygon, which rules most pieces out without solving anything.
fn touches(b: &Cubic, lo: f64, hi: f64, tol: f64, out: &mut Roots) {
    let min = abs_min(b);
    // Callers pass pieces whose nonzero coefficients share one sign, so with no zero
    // coefficient the convex hull property bounds |p| below by `min` on all of [0, 1]
    // (de Casteljau in floating point loses at most a few ulps of it): no value can
    // be within `tol` of zero, whatever the extrema.
    if min * (1.0 - 1e-13) > tol {
        return;
    }
    let d2 = (b[2] - 2.0 * b[1] + b[0])
        .abs()
        .max((b[3] - 2.0 * b[2] + b[1]).abs());
    if min > d2 / 3.0 + tol {
        return;
    }
    for t in extrema(b) {
        if eval(b, t).abs() <= tol {
            out.push(lo + (hi - lo) * t);
        }
    }
}

/// The roots of `b` in [0, 1] (`skip_start`: not at 0), in order; with `first_only`
/// the search stops after the first.
fn find(b: &Cubic, skip_start: bool, first_only: bool, out: &mut Roots) {
    if one_sign(b) {
        touches(b, 0.0, 1.0, touch_tol(b), out);
        return;
    }
    if b.iter().all(|&v| v == 0.0) {
        // Identically zero: the whole segment lies on the surface; report its start.
        out.push(if skip_start { f64::MIN_POSITIVE } else { 0.0 });
        return;
    }
    if b[0] == 0.0 && !skip_start {
        out.push(0.0);
        if first_only {
            return;
        }
    }
    isolate(b, 0.0, 1.0, 0, touch_tol(b), out, first_only);
    if b[3] == 0.0 && (!first_only || out.is_empty()) {
        out.push(1.0);
    }
}

/// Roots strictly inside `(lo, hi)` of the piece `b` (its local coordinates span that
/// interval of the original parameter). `tol` is the magnitude below which the
/// polynomial counts as touching zero (tangent grazes, double roots).
#[allow(clippy::too_many_arguments)]
fn isolate(b: &Cubic, lo: f64, hi: f64, depth: u32, tol: f64, out: &mut Roots, first_only: bool) {
    if first_only && !out.is_empty() {
        return;
    }
    let v = variations(b);
    if v == 0 {
        touches(b, lo, hi, tol, out);
        return;
    } else if v == 1 && b[0] != 0.0 && b[3] != 0.0 && (b[0] > 0.0) != (b[3] > 0.0) {
        let s = refine(b);
        out.push(lo + (hi - lo) * s);
        return;
    } else if depth >= MAX_DEPTH {
        out.push(0.5 * (lo + hi));
        return;
    }
    let (l, r) = split_half(b);
    let mid = 0.5 * (lo + hi);
    isolate(&l, lo, mid, depth + 1, tol, out, first_only);
    if l[3] == 0.0 {
        out.push(mid);
    }
    isolate(&r, mid, hi, depth + 1, tol, out, first_only);
}

/// Parameters in `[0, 1]` where the derivative vanishes (at most two, ascending).
fn extrema(b: &Cubic) -> impl Iterator<Item = f64> {
    let (q0, q1, q2) = (b[1] - b[0], b[2] - b[1], b[3] - b[2]);
    let (a, bb, c) = (q0 - 2.0 * q1 + q2, 2.0 * (q1 - q0), q0);
    let mut ts = [f64::NAN; 2];
    if a.abs() <= 1e-300 {
        if bb != 0.0 {
            ts[0] = -c / bb;
        }
    } else {
        let disc = bb * bb - 4.0 * a * c;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            // Numerically stable pair.
            let q = -0.5 * (bb + bb.signum() * sq);
            let (r0, r1) = if q != 0.0 { (q / a, c / q) } else { (0.0, 0.0) };
            ts = [r0.min(r1), r0.max(r1)];
        }
    }
    ts.into_iter().filter(|t| (0.0..=1.0).contains(t))
}

/// Smallest `|b_i|`; NaN coefficients are ignored, as by a fold with `f64::min`.
#[inline]
fn abs_min(b: &Cubic) -> f64 {
    b.iter()
        .fold(f64::INFINITY, |m, x| if x.abs() < m { x.abs() } else { m })
}

/// Largest `|b_i|`; NaN coefficients are ignored, as by a fold with `f64::max`.
#[inline]
fn abs_max(b: &Cubic) -> f64 {
    b.iter()
        .fold(0.0f64, |m, x| if x.abs() > m { x.abs() } else { m })
}

/// Relative size below which a value counts as zero for tangency.
const TOUCH: f64 = 1e-12;

#[inline]
fn touch_tol(b: &Cubic) -> f64 {
    TOUCH * abs_max(b)
}

/// The single root in `(0, 1)` of a piece whose end values have opposite signs:
/// Newton steps kept inside a shrinking bracket, bisection when a step leaves it.
fn refine(b: &Cubic) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let rising = b[3] > 0.0;
    // Start from the root of the chord between the end coefficients.
    let mut t = b[0] / (b[0] - b[3]);
    for _ in 0..100 {
        let f = eval(b, t);
        if f == 0.0 {
            return t;
        }
        if (f > 0.0) == rising {
            hi = t;
        } else {
            lo = t;
        }
        let step = f / derivative(b, t);
        let mut next = t - step;
        // Converged: tested before the bracket, which `t` itself has just become one
        // end of (a vanishing step would otherwise be taken for one that leaves the
        // bracket, and bisected away from the root).
        if step.abs() <= 1e-15 {
            return next.clamp(lo, hi);
        }
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - t).abs() <= 1e-15 || hi - lo <= 1e-15 {
            return next;
        }
        t = next;
    }
    t
}
