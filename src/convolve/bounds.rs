//! What bounds the ordinates a plan makes, from the samples alone: per phase, the
//! sums of the filter's positive and negative weights and the rounding of the computed
//! sum ([`PhaseBound`]); per cube, the same sums split over nested boxes of samples
//! around it ([`CubeRings`]), so that the near samples, which carry most of the weight,
//! bound it by their own (narrower) range.

use super::plan::TapRow;
use crate::fit::phase_stencils;

/// What bounds an ordinate of one phase: the sums of the filter's positive and
/// negative weights, and the relative rounding of the computed sum (times the largest
/// sample magnitude, the most it can differ from the exact one).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PhaseBound {
    pub(crate) pos: f64,
    pub(crate) neg: f64,
    pub(crate) rounding: f64,
}

/// The bound of a phase summed by its taps: its weights' positive and negative sums,
/// and the rounding of an n-term f32 sum, `(n + 4) eps (pos - neg)`.
pub(super) fn taps_bound(rows: &[TapRow]) -> PhaseBound {
    let (mut pos, mut neg, mut n) = (0.0, 0.0, 0);
    for (_, _, _, w) in rows {
        for &v in w {
            if v > 0.0 {
                pos += v as f64;
            } else {
                neg += v as f64;
            }
        }
        n += w.len();
    }
    let rounding = (n as f64 + 4.0) * f32::EPSILON as f64 * (pos - neg);
    PhaseBound { pos, neg, rounding }
}

/// The bounds of a separable plan's phases: the weight sums of the filter's phases
/// (`taps`, when there is a filter; else of the products of the 1D weights pushed
/// through the stencil, bounded by their absolute sums), with the rounding of the
/// three passes (`taps + 1` terms each, at most `A^3` times the largest sample, `A`
/// the largest absolute sum of a phase's 1D weights) and of the stencil (up to 10
/// terms of absolute sum `S`), doubled for the f32 roundings of the weights
/// themselves.
pub(super) fn separable_bounds(w: &[Vec<f32>], taps: Option<&[PhaseBound]>) -> Vec<PhaseBound> {
    let a = w
        .iter()
        .map(|p| p.iter().map(|&v| (v as f64).abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let t = w.first().map_or(0, Vec::len) as f64;
    let ph = w.len();
    let s = phase_stencils()
        .iter()
        .map(|st| st.iter().map(|&(_, v)| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let eps = f32::EPSILON as f64;
    let rounding = 2.0 * eps * ((3.0 * (t + 1.0) + 11.0) * s * a * a * a);
    (0..ph * ph * ph)
        .map(|p| match taps {
            Some(b) => PhaseBound {
                rounding: b[p].rounding + rounding,
                ..b[p]
            },
            // Without the filter: every weight within [-S A^3, S A^3].
            None => PhaseBound {
                pos: s * a * a * a,
                neg: -s * a * a * a,
                rounding,
            },
        })
        .collect()
}

/// How the weights of a cube's ordinates fall on nested boxes of padded samples around
/// it, for bounds per cube: box 0 is the 2^3 samples of the voxel holding the cube, box
/// `b` that grown by `b` samples on every side, the last the cube's whole sample window.
///
/// Centred on `c`, the middle of box 0's range (half-width `h`), an ordinate is `W c +
/// sum_i w_i (s_i - c)`, `W` the sum of its weights. With `d_b = c - min_b` and `u_b =
/// max_b - c` over box `b` (growing with `b`), and `P_b`, `N_b` the sums of its positive
/// weights and of the magnitudes of its negative ones outside the boxes before `b`,
/// summing by parts bounds the second term by `(P_0 + N_0) h + sum_{b>0} P_b (d_b -
/// d_{b-1}) + N_b (u_b - u_{b-1})` (and its mirror image): the near samples' range
/// counts with all the weight, and each wider box only with the weight beyond the one
/// inside it. Over a cube's points this takes the extremes of `W` (for most filters 1
/// at every point) and the largest of the others: a few multiply-adds per cube.
#[derive(Debug)]
pub(crate) struct CubeRings {
    /// Cubes per sample along an axis.
    refinement: usize,
    /// The filter radius in samples: the padded index of sample `s` is `s + radius`.
    radius: usize,
    /// Boxes per cube.
    boxes: usize,
    /// Per class of cube (its index modulo the refinement per axis, x fastest).
    classes: Vec<ClassWeights>,
}

/// Over the 64 points of a class of cubes ([`CubeRings`]): the least and greatest `W`,
/// the greatest `P_0 + N_0`, and per box `b > 0` the greatest `P_b` and `N_b`.
#[derive(Debug)]
struct ClassWeights {
    sum: [f64; 2],
    abs: f64,
    outer: Vec<[f64; 2]>,
}

/// The least and greatest of `W c` over `W` in `sum`.
fn scaled(sum: [f64; 2], c: f64) -> [f64; 2] {
    let (a, b) = (sum[0] * c, sum[1] * c);
    [a.min(b), a.max(b)]
}

/// What an ordinate can reach from samples in `[lo, hi]`, its weights summing to
/// within `sum` with magnitudes summing to at most `abs` (exact, no rounding).
pub(crate) fn window_bound(sum: [f64; 2], abs: f64, lo: f64, hi: f64) -> [f64; 2] {
    let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    let w = scaled(sum, c);
    [w[0] - abs * h, w[1] + abs * h]
}

impl CubeRings {
    /// The rings of a phase-tap filter (`rows` per phase `px + ph (py + ph pz)`, `ph =
    /// 3 refinement`, radius `radius`); a tap of row `(tz, ty, k0, w)` of the phase of
    /// a point at `m = ph q + p` reads padded samples `q + k0 + j`, `q + 2 radius - ty`,
    /// `q + 2 radius - tz`.
    pub(super) fn of(rows: &[Vec<TapRow>], ph: usize, radius: usize) -> Self {
        let r = ph / 3;
        // Along an axis, the ring of a sample at `d` from the cube's voxel's first one.
        let ring = |d: i64| -> usize {
            if d < 0 {
                (-d) as usize
            } else {
                (d - 1).max(0) as usize
            }
        };
        let big_r = radius as i64;
        // Per class and point, the sums of positive weights and of negative weights'
        // magnitudes per ring.
        let rings: Vec<Vec<Vec<[f64; 2]>>> = (0..r * r * r)
            .map(|class| {
                let kappa = [class % r, (class / r) % r, class / (r * r)];
                (0..64)
                    .map(|k| {
                        let k = [k % 4, (k / 4) % 4, k / 16];
                        let u: [usize; 3] = std::array::from_fn(|a| 3 * kappa[a] + k[a]);
                        let dq = u.map(|v| (v / ph) as i64);
                        let p = u.map(|v| v % ph);
                        let mut sums: Vec<[f64; 2]> = Vec::new();
                        for (tz, ty, k0, w) in &rows[p[0] + ph * (p[1] + ph * p[2])] {
                            let ryz = ring(dq[1] + big_r - *ty as i64)
                                .max(ring(dq[2] + big_r - *tz as i64));
                            for (j, &v) in w.iter().enumerate().filter(|(_, &v)| v != 0.0) {
                                let b = ring(dq[0] + (k0 + j) as i64 - big_r).max(ryz);
                                if sums.len() <= b {
                                    sums.resize(b + 1, [0.0; 2]);
                                }
                                sums[b][usize::from(v < 0.0)] += (v as f64).abs();
                            }
                        }
                        sums
                    })
                    .collect()
            })
            .collect();
        let boxes = rings
            .iter()
            .flatten()
            .map(Vec::len)
            .max()
            .unwrap_or(0)
            .max(1);
        let classes = rings
            .into_iter()
            .map(|points| {
                let mut c = ClassWeights {
                    sum: [f64::INFINITY, f64::NEG_INFINITY],
                    abs: 0.0,
                    outer: vec![[0.0; 2]; boxes - 1],
                };
                for mut sums in points {
                    sums.resize(boxes, [0.0; 2]);
                    // From the outermost ring in: the sums outside the boxes before b.
                    let mut beyond = [0.0; 2];
                    for b in (0..boxes).rev() {
                        beyond = [beyond[0] + sums[b][0], beyond[1] + sums[b][1]];
                        if b > 0 {
                            let o = &mut c.outer[b - 1];
                            *o = [o[0].max(beyond[0]), o[1].max(beyond[1])];
                        }
                    }
                    let w = beyond[0] - beyond[1];
                    c.sum = [c.sum[0].min(w), c.sum[1].max(w)];
                    c.abs = c.abs.max(beyond[0] + beyond[1]);
                }
                c
            })
            .collect();
        Self {
            refinement: r,
            radius,
            boxes,
            classes,
        }
    }

    /// Boxes per cube.
    pub(crate) fn boxes(&self) -> usize {
        self.boxes
    }

    /// The padded samples along an axis of box `b` of the cube at index `c` there,
    /// within its sample `window` (the last box: the window).
    pub(crate) fn box_window(&self, c: usize, b: usize, window: [usize; 2]) -> [usize; 2] {
        let first = c / self.refinement + self.radius;
        let lo = first.saturating_sub(b).max(window[0]);
        let hi = (first + 1 + b).min(window[1]);
        if b + 1 == self.boxes || lo > hi {
            window
        } else {
            [lo, hi]
        }
    }

    /// The exact bound `[lo, hi]` of the ordinates of the cube at `c` (its index per
    /// axis; only its class matters) from the min and max of its samples per box (no
    /// rounding).
    pub(crate) fn bound(&self, c: [usize; 3], range: &[[f32; 2]]) -> [f64; 2] {
        let r = self.refinement;
        let w = &self.classes[c[0] % r + r * (c[1] % r + r * (c[2] % r))];
        let [min, max] = range[0].map(f64::from);
        let [mut lo, mut hi] = window_bound(w.sum, w.abs, min, max);
        // Each wider box by what it adds to the range (made monotone: a box is nested
        // in the next, but a sample bound stays valid when lowered).
        let (mut min, mut max) = (min, max);
        for (&[pos, neg], r) in w.outer.iter().zip(&range[1..]) {
            let (m, x) = (min.min(r[0] as f64), max.max(r[1] as f64));
            let (down, up) = (min - m, x - max);
            lo -= pos * down + neg * up;
            hi += pos * up + neg * down;
            (min, max) = (m, x);
        }
        [lo, hi]
    }
}
