//! Helpers shared by the integration tests.
#![allow(dead_code)]

use btvol::fit::{fit, FitOptions, Grid};
use btvol::render::{IsoLevel, Ray};
use btvol::{Boundary, BtVolume, Kernel, SampledVolume, WorldTransform};

/// Centre of the test spheres (off the lattice on purpose).
pub const CENTER: [f64; 3] = [10.3, 9.7, 10.1];

/// |p - CENTER|^2, whose level r^2 is the sphere of radius r.
pub fn sphere_field(p: [f64; 3]) -> f64 {
    (0..3).map(|k| (p[k] - CENTER[k]).powi(2)).sum()
}

/// `sphere_field` fitted by least squares on a 20^3 box: exact, since it is quadratic.
pub fn sphere_bt() -> BtVolume {
    let grid = Grid {
        transform: WorldTransform::default(),
        voxels: [20, 20, 20],
    };
    fit(&sphere_field, &grid, &FitOptions::default()).unwrap()
}

/// Distances along `ray` to the sphere of radius `r` around CENTER (entry, exit).
pub fn sphere_hit(ray: &Ray, r: f64) -> Option<(f64, f64)> {
    let oc: [f64; 3] = std::array::from_fn(|k| ray.origin[k] - CENTER[k]);
    let b: f64 = (0..3).map(|k| oc[k] * ray.dir[k]).sum();
    let c: f64 = (0..3).map(|k| oc[k] * oc[k]).sum::<f64>() - r * r;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some((-b - s, -b + s))
}

/// Nested spheres of radii 7, 5, 3 of `sphere_bt`: translucent red and green, opaque blue.
pub fn nested_sphere_levels() -> Vec<IsoLevel> {
    vec![
        IsoLevel {
            value: 49.0,
            color: [0.9, 0.2, 0.2],
            opacity: 0.3,
        },
        IsoLevel {
            value: 25.0,
            color: [0.2, 0.9, 0.2],
            opacity: 0.5,
        },
        IsoLevel {
            value: 9.0,
            color: [0.2, 0.3, 0.9],
            opacity: 1.0,
        },
    ]
}

/// SplitMix64: a small deterministic generator for test data.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }
}

/// A volume of uniform random samples in [-1, 1].
pub fn random_volume(dims: [usize; 3], seed: u64) -> SampledVolume {
    let mut rng = Rng(seed);
    let v: Vec<f64> = (0..dims[0] * dims[1] * dims[2])
        .map(|_| rng.range(-1.0, 1.0))
        .collect();
    SampledVolume::from_slice(&v, dims, WorldTransform::default()).unwrap()
}

/// The Marschner-Lobb test function on [-1, 1]^3.
pub fn marschner_lobb(p: [f64; 3], fm: f64, alpha: f64) -> f64 {
    use std::f64::consts::PI;
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let rho_r = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * p[2] / 2.0).sin() + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
}

/// Marschner-Lobb sampled on n^3 points spanning [-1, 1]^3 (voxel units, unit spacing).
pub fn marschner_lobb_volume(n: usize) -> SampledVolume {
    let s = 2.0 / (n - 1) as f64;
    SampledVolume::from_fn([n, n, n], WorldTransform::default(), |v| {
        marschner_lobb([v[0] * s - 1.0, v[1] * s - 1.0, v[2] * s - 1.0], 6.0, 0.25)
    })
    .unwrap()
}

/// The exact reconstruction `sum_n v[n] h(x - n)` at voxel point `x`.
pub fn exact_reconstruction(vol: &SampledVolume, k: &Kernel, x: [f64; 3], b: Boundary) -> f64 {
    let r = k.radius() as isize;
    let base = [
        x[0].floor() as isize,
        x[1].floor() as isize,
        x[2].floor() as isize,
    ];
    let mut acc = 0.0;
    for nz in base[2] - r..=base[2] + r + 1 {
        for ny in base[1] - r..=base[1] + r + 1 {
            for nx in base[0] - r..=base[0] + r + 1 {
                let w = k.eval([x[0] - nx as f64, x[1] - ny as f64, x[2] - nz as f64]);
                if w != 0.0 {
                    acc += w * vol.sample(nx, ny, nz, b) as f64;
                }
            }
        }
    }
    acc
}

/// Rayon pools of 1, 2 and 3 threads, for results that must not depend on the count.
pub fn pools() -> Vec<rayon::ThreadPool> {
    [1, 2, 3]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect()
}
