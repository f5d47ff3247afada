//! Cubic Bezier tetrahedra: evaluation, gradient, iso shift and restriction to a line
//! segment, all on the 20 coefficients of one tetrahedron in [`MULTI_INDICES`] order.

use crate::lattice::{KUHN_PERMS, MULTI_INDICES};

/// The 20 coefficients of one cubic Bezier tetrahedron.
pub type Coeffs = [f64; 20];

/// The 10 quadratic multi-indices, and for each the index of `beta + e_a` among the
/// cubic ones.
const QUAD_UP: [[usize; 4]; 10] = build_quad_up();
/// For each of the 4 linear multi-indices `e_g`, the index of `e_g + e_a` among the
/// quadratic ones.
const LIN_UP: [[usize; 4]; 4] = build_lin_up();

const QUAD_INDICES: [[u8; 4]; 10] = build_quad_indices();

const fn build_quad_indices() -> [[u8; 4]; 10] {
    let mut out = [[0u8; 4]; 10];
    let mut n = 0;
    let mut i = 2i32;
    while i >= 0 {
        let mut j = 2 - i;
        while j >= 0 {
            let mut k = 2 - i - j;
            while k >= 0 {
                out[n] = [i as u8, j as u8, k as u8, (2 - i - j - k) as u8];
                n += 1;
                k -= 1;
            }
            j -= 1;
        }
        i -= 1;
    }
    out
}

const fn find3(m: [u8; 4]) -> usize {
    let mut a = 0;
    while a < 20 {
        let x = MULTI_INDICES[a];
        if x[0] == m[0] && x[1] == m[1] && x[2] == m[2] && x[3] == m[3] {
            return a;
        }
        a += 1;
    }
    panic!("not a cubic multi-index");
}

const fn find2(m: [u8; 4]) -> usize {
    let mut a = 0;
    while a < 10 {
        let x = QUAD_INDICES[a];
        if x[0] == m[0] && x[1] == m[1] && x[2] == m[2] && x[3] == m[3] {
            return a;
        }
        a += 1;
    }
    panic!("not a quadratic multi-index");
}

const fn build_quad_up() -> [[usize; 4]; 10] {
    let mut out = [[0usize; 4]; 10];
    let mut b = 0;
    while b < 10 {
        let mut a = 0;
        while a < 4 {
            let mut m = QUAD_INDICES[b];
            m[a] += 1;
            out[b][a] = find3(m);
            a += 1;
        }
        b += 1;
    }
    out
}

const fn build_lin_up() -> [[usize; 4]; 4] {
    let mut out = [[0usize; 4]; 4];
    let mut g = 0;
    while g < 4 {
        let mut a = 0;
        while a < 4 {
            let mut m = [0u8; 4];
            m[g] += 1;
            m[a] += 1;
            out[g][a] = find2(m);
            a += 1;
        }
        g += 1;
    }
    out
}

/// One de Casteljau step from degree 3 to degree 2 at barycentric point `p`.
#[inline]
fn reduce3(b: &Coeffs, p: [f64; 4]) -> [f64; 10] {
    let mut out = [0.0; 10];
    for (o, up) in out.iter_mut().zip(QUAD_UP.iter()) {
        *o = p[0] * b[up[0]] + p[1] * b[up[1]] + p[2] * b[up[2]] + p[3] * b[up[3]];
    }
    out
}

/// One de Casteljau step from degree 2 to degree 1 at barycentric point `p`.
#[inline]
fn reduce2(b: &[f64; 10], p: [f64; 4]) -> [f64; 4] {
    let mut out = [0.0; 4];
    for (o, up) in out.iter_mut().zip(LIN_UP.iter()) {
        *o = p[0] * b[up[0]] + p[1] * b[up[1]] + p[2] * b[up[2]] + p[3] * b[up[3]];
    }
    out
}

#[inline]
fn dot4(a: [f64; 4], b: [f64; 4]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

/// Value of the Bezier tetrahedron at barycentric point `l`.
#[inline]
#[must_use]
pub fn eval(b: &Coeffs, l: [f64; 4]) -> f64 {
    dot4(reduce2(&reduce3(b, l), l), l)
}

/// Value and the 4 partial derivatives with respect to the barycentric coordinates.
#[inline]
#[must_use]
pub fn eval_with_bary_gradient(b: &Coeffs, l: [f64; 4]) -> (f64, [f64; 4]) {
    let lin = reduce2(&reduce3(b, l), l);
    (
        dot4(lin, l),
        [3.0 * lin[0], 3.0 * lin[1], 3.0 * lin[2], 3.0 * lin[3]],
    )
}

/// Value and gradient (in cube units) of the Bezier tetrahedron `h` at barycentric
/// point `l`.
#[inline]
#[must_use]
pub fn eval_with_gradient(b: &Coeffs, h: usize, l: [f64; 4]) -> (f64, [f64; 3]) {
    let (v, d) = eval_with_bary_gradient(b, l);
    let s = KUHN_PERMS[h];
    let mut g = [0.0; 3];
    g[s[0]] = d[1] - d[0];
    g[s[1]] = d[2] - d[1];
    g[s[2]] = d[3] - d[2];
    (v, g)
}

/// The blossom (polar form) of the cubic at three barycentric points.
#[inline]
#[must_use]
pub fn blossom(b: &Coeffs, p: [f64; 4], q: [f64; 4], r: [f64; 4]) -> f64 {
    dot4(reduce2(&reduce3(b, p), q), r)
}

/// The 4 Bernstein coefficients, on `t in [0, 1]`, of the cubic `t -> F(a + t (b - a))`
/// for the segment between barycentric points `a` and `b` of the same tetrahedron.
#[inline]
#[must_use]
pub fn restrict_to_segment(coeffs: &Coeffs, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let qa = reduce3(coeffs, a);
    let qb = reduce3(coeffs, b);
    let laa = reduce2(&qa, a);
    let lab = reduce2(&qa, b);
    let lbb = reduce2(&qb, b);
    [dot4(laa, a), dot4(laa, b), dot4(lab, b), dot4(lbb, b)]
}

#[inline(always)]
fn refs<const N: usize>(v: &[[f64; N]; 4]) -> [&[f64; N]; 4] {
    [&v[0], &v[1], &v[2], &v[3]]
}

/// `p0 c0 + p1 c1 + p2 c2 + p3 c3` lane by lane, summed left to right as in `reduce3`.
#[inline(always)]
fn lanes_dot<const N: usize>(p: &[[f64; N]; 4], c: [&[f64; N]; 4]) -> [f64; N] {
    let mut r = [0.0; N];
    for l in 0..N {
        r[l] = p[0][l] * c[0][l] + p[1][l] * c[1][l] + p[2][l] * c[2][l] + p[3][l] * c[3][l];
    }
    r
}

/// [`restrict_to_segment`] for `N` segments at once, one per lane: `coeffs[i][l]`,
/// `a[k][l]` and `b[k][l]` are coefficient `i` and barycentric coordinate `k` of lane
/// `l`'s tetrahedron and segment ends; the result's `[j][l]` is Bernstein coefficient
/// `j` of lane `l`'s cubic. Each lane is computed with exactly the operations of
/// [`restrict_to_segment`], in the same order, so it gives the same bits; the lanes
/// map onto vector registers.
#[inline(always)]
#[must_use]
pub fn restrict_to_segments<const N: usize>(
    coeffs: &[[f64; N]; 20],
    a: &[[f64; N]; 4],
    b: &[[f64; N]; 4],
) -> [[f64; N]; 4] {
    let mut qa = [[0.0; N]; 10];
    let mut qb = [[0.0; N]; 10];
    for o in 0..10 {
        let u = QUAD_UP[o];
        let c = [&coeffs[u[0]], &coeffs[u[1]], &coeffs[u[2]], &coeffs[u[3]]];
        qa[o] = lanes_dot(a, c);
        qb[o] = lanes_dot(b, c);
    }
    let mut laa = [[0.0; N]; 4];
    let mut lab = [[0.0; N]; 4];
    let mut lbb = [[0.0; N]; 4];
    for g in 0..4 {
        let u = LIN_UP[g];
        let q = [&qa[u[0]], &qa[u[1]], &qa[u[2]], &qa[u[3]]];
        laa[g] = lanes_dot(a, q);
        lab[g] = lanes_dot(b, q);
        lbb[g] = lanes_dot(b, [&qb[u[0]], &qb[u[1]], &qb[u[2]], &qb[u[3]]]);
    }
    // dot4(x, p) = x0 p0 + x1 p1 + x2 p2 + x3 p3: the same products as lanes_dot(p, x).
    [
        lanes_dot(a, refs(&laa)),
        lanes_dot(b, refs(&laa)),
        lanes_dot(b, refs(&lab)),
        lanes_dot(b, refs(&lbb)),
    ]
}

/// The coefficients of `F - iso`: Bernstein polynomials sum to one, so an iso level
/// shifts every coefficient by the same amount (the paper's equations 8-10).
#[inline]
#[must_use]
pub fn shift(b: &Coeffs, iso: f64) -> Coeffs {
    let mut out = *b;
    for v in &mut out {
        *v -= iso;
    }
    out
}

/// Minimum and maximum coefficient: by the convex hull property they bound the
/// tetrahedron's values.
#[inline]
#[must_use]
pub fn hull_range(b: &[f64]) -> (f64, f64) {
    b.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

/// Multinomial weight `3! / (i! j! k! l!)` of a cubic multi-index.
#[must_use]
pub fn multinomial(m: [u8; 4]) -> f64 {
    let fact = [1.0, 1.0, 2.0, 6.0];
    6.0 / (fact[m[0] as usize] * fact[m[1] as usize] * fact[m[2] as usize] * fact[m[3] as usize])
}

/// The 20 cubic Bernstein basis values at barycentric point `l`.
#[must_use]
pub fn basis(l: [f64; 4]) -> [f64; 20] {
    let mut out = [0.0; 20];
    for (o, m) in out.iter_mut().zip(MULTI_INDICES.iter()) {
        *o = multinomial(*m)
            * l[0].powi(m[0] as i32)
            * l[1].powi(m[1] as i32)
            * l[2].powi(m[2] as i32)
            * l[3].powi(m[3] as i32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_restriction_is_bit_identical() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let mut cs = [[0.0; 20]; 2];
            let mut pts = [[[0.0; 4]; 2]; 2];
            for l in 0..2 {
                for c in &mut cs[l] {
                    *c = rnd() * 2e3 - 1e3;
                }
                for p in &mut pts[l] {
                    for x in p.iter_mut() {
                        *x = rnd();
                    }
                    let s: f64 = p.iter().sum();
                    p.iter_mut().for_each(|x| *x /= s);
                }
            }
            let mut lc = [[0.0; 2]; 20];
            let (mut la, mut lb) = ([[0.0; 2]; 4], [[0.0; 2]; 4]);
            for l in 0..2 {
                for i in 0..20 {
                    lc[i][l] = cs[l][i];
                }
                for k in 0..4 {
                    la[k][l] = pts[l][0][k];
                    lb[k][l] = pts[l][1][k];
                }
            }
            let r = restrict_to_segments(&lc, &la, &lb);
            for l in 0..2 {
                let want = restrict_to_segment(&cs[l], pts[l][0], pts[l][1]);
                for j in 0..4 {
                    assert_eq!(r[j][l].to_bits(), want[j].to_bits());
                }
            }
        }
    }
}
