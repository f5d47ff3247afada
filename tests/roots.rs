//! Hard cases for the Bernstein cubic root finder.

use btvol::roots::{eval, first_root, roots, Cubic};

/// Bernstein coefficients of `k (t - r0)(t - r1)(t - r2)` (power -> Bernstein).
fn from_roots(r: [f64; 3], k: f64) -> Cubic {
    // p(t) = k (t^3 - s1 t^2 + s2 t - s3)
    let s1 = r[0] + r[1] + r[2];
    let s2 = r[0] * r[1] + r[0] * r[2] + r[1] * r[2];
    let s3 = r[0] * r[1] * r[2];
    let (a0, a1, a2, a3) = (-s3 * k, s2 * k, -s1 * k, k);
    [
        a0,
        a0 + a1 / 3.0,
        a0 + 2.0 * a1 / 3.0 + a2 / 3.0,
        a0 + a1 + a2 + a3,
    ]
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn three_simple_roots() {
    let b = from_roots([0.1, 0.45, 0.8], 1.0);
    assert!(
        close(roots(&b).as_slice(), &[0.1, 0.45, 0.8], 1e-12),
        "{:?}",
        roots(&b)
    );
    assert!((first_root(&b, false).unwrap() - 0.1).abs() < 1e-12);
}

#[test]
fn roots_outside_are_ignored() {
    let b = from_roots([-0.5, 0.3, 1.7], 2.0);
    assert!(close(roots(&b).as_slice(), &[0.3], 1e-12));
    let none = from_roots([-0.5, 1.2, 1.7], 1.0);
    assert!(roots(&none).is_empty());
}

#[test]
fn double_and_triple_roots() {
    let d = from_roots([0.4, 0.4, 0.9], 1.0);
    let r = roots(&d);
    assert!(
        r.len() == 2
            && (r.as_slice()[0] - 0.4).abs() < 1e-6
            && (r.as_slice()[1] - 0.9).abs() < 1e-12,
        "{r:?}"
    );
    let t = from_roots([0.6, 0.6, 0.6], 1.0);
    let r = roots(&t);
    assert!(
        !r.is_empty() && r.as_slice().iter().all(|x| (x - 0.6).abs() < 1e-4),
        "{r:?}"
    );
}

#[test]
fn tangent_grazes() {
    // Touches zero from above at 0.5: a double root, reported.
    let touch = from_roots([0.5, 0.5, 3.0], -1.0);
    let r = roots(&touch);
    assert!(
        r.len() == 1 && (r.as_slice()[0] - 0.5).abs() < 1e-6,
        "{r:?}"
    );
    // Misses zero by 1e-9: no root.
    let mut miss = touch;
    for c in &mut miss {
        *c += 1e-9;
    }
    assert!(roots(&miss).is_empty(), "{:?}", roots(&miss));
    // Dips below by 1e-9: two close roots, the first found.
    let mut dip = touch;
    for c in &mut dip {
        *c -= 1e-9;
    }
    let f = first_root(&dip, false).unwrap();
    assert!((f - 0.5).abs() < 1e-4 && eval(&dip, f).abs() < 1e-12);
}

#[test]
fn roots_at_segment_ends() {
    let b = from_roots([0.0, 0.5, 1.0], 1.0);
    assert_eq!(b[0], 0.0);
    let r = roots(&b);
    assert!(close(r.as_slice(), &[0.0, 0.5, 1.0], 1e-12), "{r:?}");
    // With the start skipped (already tested as the previous segment's end).
    assert!((first_root(&b, true).unwrap() - 0.5).abs() < 1e-12);
    let end_only = [1.0, 0.5, 0.2, 0.0];
    assert_eq!(roots(&end_only).as_slice(), &[1.0]);
    assert_eq!(first_root(&end_only, true), Some(1.0));
}

#[test]
fn near_zero_leading_terms() {
    // Nearly quadratic and nearly linear cubics.
    let quad = from_roots([0.25, 0.75, 1e9], -1e-9);
    assert!(
        close(roots(&quad).as_slice(), &[0.25, 0.75], 1e-9),
        "{:?}",
        roots(&quad)
    );
    let lin = [-1.0, -1.0 / 3.0 + 1e-17, 1.0 / 3.0, 1.0];
    let r = roots(&lin);
    assert!(
        r.len() == 1 && (r.as_slice()[0] - 0.5).abs() < 1e-12,
        "{r:?}"
    );
}

#[test]
fn tiny_segments_and_scales() {
    // The same cubic at very different magnitudes.
    for k in [1e-30, 1e-8, 1.0, 1e8, 1e30] {
        let b = from_roots([0.2, 0.21, 0.9], k);
        assert!(
            close(roots(&b).as_slice(), &[0.2, 0.21, 0.9], 1e-10),
            "k={k}: {:?}",
            roots(&b)
        );
    }
    // A root in a piece of a very short segment: roots at 1e-12 apart.
    let b = from_roots([0.5, 0.5 + 1e-12, 2.0], 1.0);
    assert!(!roots(&b).is_empty());
}

#[test]
fn constant_and_zero() {
    assert!(roots(&[1.0; 4]).is_empty());
    assert!(roots(&[-2.0; 4]).is_empty());
    assert_eq!(roots(&[0.0; 4]).as_slice(), &[0.0]);
}

#[test]
fn random_cubics_agree_with_dense_sampling() {
    let mut s = 12345u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..20000 {
        let b = [rnd(), rnd(), rnd(), rnd()];
        let r = roots(&b);
        for &t in r.as_slice() {
            assert!(eval(&b, t).abs() < 1e-9, "{b:?} {t}");
        }
        // Every sign change on a fine grid has a root in its interval.
        let n = 512;
        for i in 0..n {
            let (t0, t1) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            let (f0, f1) = (eval(&b, t0), eval(&b, t1));
            if f0 * f1 < 0.0 {
                assert!(
                    r.as_slice()
                        .iter()
                        .any(|&t| t >= t0 - 1e-12 && t <= t1 + 1e-12),
                    "{b:?} missing root in [{t0},{t1}]: {r:?}"
                );
            }
        }
    }
}
