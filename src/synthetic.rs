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

/// A C60 electron-density-like volume of `n^3` samples (values 0..~255): a Gaussian
/// blob per atom and a fainter one per bond, the molecule filling ~80% of the box.
pub fn bucky(n: usize) -> Result<SampledVolume> {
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
    let scale = (C60_RADIUS + 1.2) / (0.9 * half); // molecule units per voxel
                                                   // Each blob is a product of 1D Gaussians; per axis and blob, its factor at every
                                                   // sample coordinate. A blob whose y and z factors are below 1e-12 of its peak adds
                                                   // nothing visible to a row and is skipped, so a 512^3 volume takes seconds.
    let blobs: Vec<([f64; 3], f64, f64)> = atoms
        .iter()
        .map(|&c| (c, 0.45 * 0.45, 200.0))
        .chain(bonds.iter().map(|&c| (c, 0.35 * 0.35, 60.0)))
        .collect();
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
        row.iter_mut().for_each(|v| *v = v.min(255.0));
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
