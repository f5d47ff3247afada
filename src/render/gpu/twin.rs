//! CPU twins of WGSL functions that the CPU renderer does not share: the GPU's cubic
//! root finder (monotonic pieces split at the critical points, f32), line by line like
//! `cubic_roots` in shaders/common.wgsl, so its behaviour can be tested without a GPU.

/// Value of the Bernstein cubic at `t` (f32, like `cubic_eval`).
#[must_use]
pub fn cubic_eval(c: [f32; 4], t: f32) -> f32 {
    let u = 1.0 - t;
    let b01 = u * c[0] + t * c[1];
    let b12 = u * c[1] + t * c[2];
    let b23 = u * c[2] + t * c[3];
    u * (u * b01 + t * b12) + t * (u * b12 + t * b23)
}

fn cubic_derivative(c: [f32; 4], t: f32) -> f32 {
    let u = 1.0 - t;
    3.0 * (u * u * (c[1] - c[0]) + 2.0 * u * t * (c[2] - c[1]) + t * t * (c[3] - c[2]))
}

fn bracketed_root(c: [f32; 4], lo_in: f32, hi_in: f32) -> f32 {
    let (mut lo, mut hi) = (lo_in, hi_in);
    let rising = cubic_eval(c, hi) > 0.0;
    let mut t = 0.5 * (lo + hi);
    for _ in 0..40 {
        let f = cubic_eval(c, t);
        if f == 0.0 {
            return t;
        }
        if (f > 0.0) == rising {
            hi = t;
        } else {
            lo = t;
        }
        let d = cubic_derivative(c, t);
        let mut next = t - f / d;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - t).abs() <= 1e-7 * t.abs().max(1.0) || hi - lo <= 1e-7 {
            return next;
        }
        t = next;
    }
    t
}

/// Roots in `[0, 1]`, ascending, as the GPU finds them.
#[must_use]
pub fn cubic_roots(c: [f32; 4]) -> Vec<f32> {
    let mut out = Vec::new();
    let lo_c = c.iter().fold(f32::INFINITY, |m, &v| m.min(v));
    let hi_c = c.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
    if lo_c > 0.0 || hi_c < 0.0 {
        return out;
    }
    let tol = 1e-6 * lo_c.abs().max(hi_c.abs());
    let (q0, q1, q2) = (c[1] - c[0], c[2] - c[1], c[3] - c[2]);
    let (a, b, cc) = (q0 - 2.0 * q1 + q2, 2.0 * (q1 - q0), q0);
    let mut cuts = vec![0.0f32];
    if a.abs() > 1e-12 * (b.abs() + cc.abs()) {
        let disc = b * b - 4.0 * a * cc;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            let (r0, r1) = ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a));
            let (lo, hi) = (r0.min(r1), r0.max(r1));
            if lo > 0.0 && lo < 1.0 {
                cuts.push(lo);
            }
            if hi > 0.0 && hi < 1.0 && hi > *cuts.last().unwrap_or(&0.0) {
                cuts.push(hi);
            }
        }
    } else if b != 0.0 {
        let r = -cc / b;
        if r > 0.0 && r < 1.0 {
            cuts.push(r);
        }
    }
    let nc = cuts.len();
    cuts.push(1.0);
    let (mut t0, mut f0) = (0.0f32, c[0]);
    if f0 == 0.0 {
        out.push(0.0);
    }
    for (i, &t1) in cuts.iter().enumerate().skip(1) {
        let f1 = cubic_eval(c, t1);
        if (f0 < 0.0 && f1 > 0.0) || (f0 > 0.0 && f1 < 0.0) {
            if out.len() < 3 {
                out.push(bracketed_root(c, t0, t1));
            }
        } else if (f1 == 0.0 || (i < nc && f1.abs() <= tol))
            && out.len() < 3
            && out.last().is_none_or(|&l| t1 > l + 1e-6)
        {
            out.push(t1);
        }
        t0 = t1;
        f0 = f1;
    }
    out
}
