//! Synthetic volumes that need no download: the C60 "bucky" density (the embedded
//! default of the demo, CLI and viewer), Marschner-Lobb, and analytic fields.

use crate::btvolume::WorldTransform;
use crate::error::Result;
use crate::volume::SampledVolume;

/// The golden ratio.
const PHI: f64 = 1.618_033_988_749_895;

/// The 60 atom positions of buckminsterfullerene (C60), edge length 2, centred at 0:
/// the cyclic permutations of `(0, ±1, ±3φ)`, `(±1, ±(2+φ), ±2φ)`, `(±φ, ±2, ±(2φ+1))`.
#[must_use]
pub fn c60_atoms() -> Vec<[f64; 3]> {
    let bases = [
        [0.0, 1.0, 3.0 * PHI],
        [1.0, 2.0 + PHI, 2.0 * PHI],
        [PHI, 2.0, 2.0 * PHI + 1.0],
    ];
    let mut out = Vec::with_capacity(60);
    for b in bases {
        for signs in 0..8u32 {
            let v: [f64; 3] =
                std::array::from_fn(|k| if signs & (1 << k) != 0 { -b[k] } else { b[k] });
            if (0..3).any(|k| b[k] == 0.0 && signs & (1 << k) != 0) {
                continue; // -0 duplicates +0
            }
            for r in 0..3 {
                out.push([v[r % 3], v[(r + 1) % 3], v[(r + 2) % 3]]);
            }
        }
    }
    out
}

/// Circumradius of [`c60_atoms`].
pub const C60_RADIUS: f64 = 4.956_037_874_883_693;

/// The iso value that shows the [`bucky`] molecule's atoms and bonds (100 shows the
/// atoms alone); the default of the CLI, the viewer and the demo on the embedded volume.
pub const BUCKY_ISO: f64 = 50.0;

/// The continuous field [`bucky`] samples: a Gaussian blob per atom and a fainter one
/// per bond, in the world of the `n^3` volume (voxel units, origin 0), capped at 255 as
/// the samples are. The truth its isosurfaces are measured against.
#[derive(Clone, Debug)]
pub struct BuckyField {
    /// Centre (molecule units), sigma^2 and peak of each blob.
    blobs: Vec<([f64; 3], f64, f64)>,
    /// The volume's centre (voxel units).
    half: f64,
    /// Molecule units per voxel.
    scale: f64,
}

/// The cap of the bucky density (the samples' range is 0..255).
const BUCKY_CAP: f64 = 255.0;

impl BuckyField {
    /// The field of `bucky(n)`.
    #[must_use]
    pub fn new(n: usize) -> Self {
        let atoms = c60_atoms();
        let mut bonds = Vec::new();
        for (i, a) in atoms.iter().enumerate() {
            for b in &atoms[i + 1..] {
                let d2: f64 = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum();
                if (d2 - 4.0).abs() < 1e-6 {
                    bonds.push(std::array::from_fn::<f64, 3, _>(|k| 0.5 * (a[k] + b[k])));
                }
            }
        }
        let half = (n as f64 - 1.0) / 2.0;
        Self {
            blobs: atoms
                .iter()
                .map(|&c| (c, 0.45 * 0.45, 200.0))
                .chain(bonds.iter().map(|&c| (c, 0.35 * 0.35, 60.0)))
                .collect(),
            half,
            scale: (C60_RADIUS + 1.2) / (0.9 * half),
        }
    }

    /// Value and gradient (per world unit) at the world point `p`; the gradient is 0
    /// where the cap holds.
    #[must_use]
    pub fn value_gradient(&self, p: [f64; 3]) -> (f64, [f64; 3]) {
        let m = p.map(|x| (x - self.half) * self.scale);
        let (mut v, mut g) = (0.0, [0.0; 3]);
        for (c, s2, w) in &self.blobs {
            let d: [f64; 3] = std::array::from_fn(|k| m[k] - c[k]);
            let e = w * (-(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / (2.0 * s2)).exp();
            v += e;
            for k in 0..3 {
                g[k] -= e * d[k] / s2 * self.scale;
            }
        }
        if v > BUCKY_CAP {
            (BUCKY_CAP, [0.0; 3])
        } else {
            (v, g)
        }
    }
}

/// A C60 electron-density-like volume of `n^3` samples (values 0..~255): a Gaussian
/// blob per atom and a fainter one per bond, the molecule filling ~80% of the box; the
/// samples of [`BuckyField`].
pub fn bucky(n: usize) -> Result<SampledVolume> {
    let BuckyField { blobs, half, scale } = BuckyField::new(n);
    // Each blob is a product of 1D Gaussians; per axis and blob, its factor at every
    // sample coordinate. A blob whose y and z factors are below 1e-12 of its peak adds
    // nothing visible to a row and is skipped, so a 512^3 volume takes seconds.
    let factors: Vec<[Vec<f64>; 3]> = blobs
        .iter()
        .map(|(c, s2, _)| {
            std::array::from_fn(|k| {
                (0..n)
                    .map(|i| {
                        let d = (i as f64 - half) * scale - c[k];
                        (-d * d / (2.0 * s2)).exp()
                    })
                    .collect()
            })
        })
        .collect();
    SampledVolume::from_rows([n, n, n], WorldTransform::default(), |y, z, row| {
        row.fill(0.0);
        for ((_, _, weight), f) in blobs.iter().zip(&factors) {
            let yz = weight * f[1][y] * f[2][z];
            if yz < 1e-12 {
                continue;
            }
            for (o, &fx) in row.iter_mut().zip(&f[0]) {
                *o += yz * fx;
            }
        }
        row.iter_mut().for_each(|v| *v = v.min(BUCKY_CAP));
    })
}

/// The Marschner-Lobb function on `[-1, 1]^3` (`fm = 6`, `alpha = 0.25` are the classic values).
#[must_use]
pub fn marschner_lobb(p: [f64; 3], fm: f64, alpha: f64) -> f64 {
    use std::f64::consts::PI;
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let rho_r = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * p[2] / 2.0).sin() + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
}

/// [`marschner_lobb`] and its gradient.
#[must_use]
pub fn marschner_lobb_value_gradient(p: [f64; 3], fm: f64, alpha: f64) -> (f64, [f64; 3]) {
    use std::f64::consts::PI;
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let k = 1.0 / (2.0 * (1.0 + alpha));
    // d rho / d r
    let phase = 2.0 * PI * fm * (PI * r / 2.0).cos();
    let drho = phase.sin() * 2.0 * PI * fm * (PI / 2.0) * (PI * r / 2.0).sin();
    let radial = |c: f64| {
        if r > 0.0 {
            k * alpha * drho * c / r
        } else {
            0.0
        }
    };
    let gz = -k * (PI / 2.0) * (PI * p[2] / 2.0).cos();
    (
        marschner_lobb(p, fm, alpha),
        [radial(p[0]), radial(p[1]), gz],
    )
}

/// Marschner-Lobb sampled on `n^3` points spanning `[-1, 1]^3` (unit voxel spacing).
/// The radial term depends on (x, y) only and the axial one on z only, so each is
/// computed once per plane or slice (512^3 in about a second).
pub fn marschner_lobb_volume(n: usize) -> Result<SampledVolume> {
    use std::f64::consts::PI;
    let (fm, alpha) = (6.0, 0.25);
    let s = 2.0 / (n.max(2) - 1) as f64;
    let c = |i: usize| i as f64 * s - 1.0;
    // alpha (1 + rho(r)) per (x, y); 1 - sin(pi z / 2) per z; the same operations as
    // [`marschner_lobb`], so the same values.
    let radial: Vec<f64> = (0..n * n)
        .map(|i| {
            let (x, y) = (c(i % n), c(i / n));
            let r = (x * x + y * y).sqrt();
            alpha * (1.0 + (2.0 * PI * fm * (PI * r / 2.0).cos()).cos())
        })
        .collect();
    let den = 2.0 * (1.0 + alpha);
    SampledVolume::from_rows([n, n, n], WorldTransform::default(), |y, z, row| {
        let axial = 1.0 - (PI * c(z) / 2.0).sin();
        for (o, &rad) in row.iter_mut().zip(&radial[y * n..(y + 1) * n]) {
            *o = (axial + rad) / den;
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bucky_volume_holds_its_field_and_the_gradient_is_its_derivative() {
        let n = 24;
        let v = bucky(n).unwrap();
        let f = BuckyField::new(n);
        for ((z, y, x), &got) in v.data().indexed_iter() {
            let want = f.value_gradient([x, y, z].map(|i| i as f64)).0;
            assert!(
                (f64::from(got) - want).abs() <= 1e-4 * want.max(1.0),
                "at {x} {y} {z}"
            );
        }
        for p in [[11.3, 12.1, 10.7], [5.5, 12.0, 12.2], [17.9, 3.3, 12.4]] {
            let (_, g) = f.value_gradient(p);
            for k in 0..3 {
                let h = 1e-5;
                let (mut a, mut b) = (p, p);
                a[k] += h;
                b[k] -= h;
                let fd = (f.value_gradient(a).0 - f.value_gradient(b).0) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "{p:?} axis {k}: {fd} vs {}",
                    g[k]
                );
            }
        }
        for p in [[0.3, -0.2, 0.5], [0.71, 0.1, -0.4]] {
            let (_, g) = marschner_lobb_value_gradient(p, 6.0, 0.25);
            for k in 0..3 {
                let h = 1e-6;
                let (mut a, mut b) = (p, p);
                a[k] += h;
                b[k] -= h;
                let fd = (marschner_lobb(a, 6.0, 0.25) - marschner_lobb(b, 6.0, 0.25)) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "ML {p:?} axis {k}"
                );
            }
        }
    }

    #[test]
    fn the_marschner_lobb_volume_holds_the_function_at_every_sample() {
        let n = 17;
        let v = marschner_lobb_volume(n).unwrap();
        let s = 2.0 / (n - 1) as f64;
        for ((z, y, x), &got) in v.data().indexed_iter() {
            let p = [x, y, z].map(|i| i as f64 * s - 1.0);
            assert_eq!(got, marschner_lobb(p, 6.0, 0.25) as f32, "at {x} {y} {z}");
        }
    }
}
