//! Determinism: convolution, fitting, meshing and CPU rendering give bit-identical
//! results from run to run and for any rayon thread count (1, 2 and 3 threads, each
//! in its own pool, every result computed twice).

mod common;

use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::render::{Camera, IsoLevel, RenderOptions};
use btvol::*;
use common::pools;

/// Runs `f` twice in every pool and checks every result equals the first.
fn same_everywhere<T: PartialEq + Send>(what: &str, f: impl Fn() -> T + Sync) -> T {
    let pools = pools();
    let first = pools[0].install(&f);
    for (i, p) in pools.iter().enumerate() {
        for run in 0..2 {
            let r = p.install(&f);
            assert!(
                r == first,
                "{what}: {} thread(s), run {run} differs from the first result",
                i + 1
            );
        }
    }
    first
}

fn bits(bt: &BtVolume) -> Vec<u32> {
    bt.ordinates()
        .unwrap()
        .to_f32()
        .iter()
        .map(|v| v.to_bits())
        .collect()
}

fn volume() -> SampledVolume {
    btvol::synthetic::bucky(20).unwrap()
}

#[test]
fn convolution_is_bit_identical_for_any_thread_count() {
    let vol = volume();
    let cases = [
        (Kernel::CatmullRom, 1, ConvolveMethod::Lattice),
        (Kernel::CatmullRom, 2, ConvolveMethod::Separable),
        (Kernel::PrefilteredBSpline, 1, ConvolveMethod::Lattice),
        (
            Kernel::Gaussian {
                sigma: 0.8,
                radius: 3,
            },
            1,
            ConvolveMethod::Lattice,
        ),
    ];
    for (kernel, refinement, method) in cases {
        let name = format!("{} r{refinement} {method:?}", kernel.name());
        let filter = BtFilter::new(
            kernel,
            FilterOptions {
                fit: FitMode::Interpolate,
                refinement,
            },
        )
        .unwrap();
        let opts = ConvolveOptions {
            method,
            ..ConvolveOptions::default()
        };
        let b = same_everywhere(&name, || bits(&convolve(&vol, &filter, &opts).unwrap()));
        assert!(b.iter().any(|&v| v != 0), "{name}: all zero");
    }
}

#[test]
fn fits_are_bit_identical_for_any_thread_count() {
    let g = |p: [f64; 3]| (p[0] * 1.3).sin() * (p[1] * 0.7).cos() + 0.1 * p[2] * p[2];
    let grid = Grid {
        transform: WorldTransform {
            origin: [-1.0, 0.5, 0.0],
            spacing: [0.4, 0.5, 0.3],
            ..Default::default()
        },
        voxels: [7, 6, 5],
    };
    for (mode, refinement) in [(FitMode::LeastSquares, 1), (FitMode::LeastSquares, 2)] {
        let opts = FitOptions {
            mode,
            refinement,
            ..FitOptions::default()
        };
        same_everywhere(&format!("fit {mode:?} r{refinement}"), || {
            bits(&fit(&g, &grid, &opts).unwrap())
        });
    }
    // A filter is a least-squares fit of its kernel.
    same_everywhere("Catmull-Rom least-squares filter", || {
        let f = BtFilter::new(
            Kernel::CatmullRom,
            FilterOptions {
                fit: FitMode::LeastSquares,
                refinement: 1,
            },
        )
        .unwrap();
        bits(f.bt())
    });
}

#[test]
fn cpu_render_and_mesh_are_bit_identical_for_any_thread_count() {
    let vol = volume();
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let (lo, hi) = bt.world_bounds();
    let levels = [
        IsoLevel {
            value: 60.0,
            color: [1.0, 0.7, 0.2],
            opacity: 0.4,
        },
        IsoLevel::opaque(130.0, [0.3, 0.5, 1.0]),
    ];
    for (perspective, supersample) in [(false, 1), (true, 2)] {
        let camera = Camera::framing(
            lo,
            hi,
            [-1.0, -0.6, -0.8],
            [0.0, 0.0, 1.0],
            perspective,
            61,
            47,
        );
        let opts = RenderOptions {
            supersample,
            ..RenderOptions::default()
        };
        let (rgba, depth) = same_everywhere(&format!("render ss{supersample}"), || {
            let img = render_cpu(&bt, &camera, &levels, &opts).unwrap();
            let d: Vec<u32> = img.depth.iter().map(|v| v.to_bits()).collect();
            (img.rgba, d)
        });
        assert!(
            rgba.chunks(4).any(|p| p != rgba[..4].to_vec()),
            "blank image"
        );
        assert!(depth.iter().any(|&d| f32::from_bits(d).is_finite()));
        // Into caller buffers: the same bytes.
        let mut own = vec![0u8; rgba.len()];
        let mut own_d = vec![0f32; depth.len()];
        render::render_cpu_into(&bt, &camera, &levels, &opts, &mut own, Some(&mut own_d)).unwrap();
        assert_eq!(own, rgba);
        assert!(own_d.iter().zip(&depth).all(|(a, b)| a.to_bits() == *b));
    }
    same_everywhere("mesh", || {
        let m = extract_mesh(&bt, 90.0, &MeshOptions::default()).unwrap();
        let p: Vec<u64> = m
            .positions
            .as_flattened()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        (p, m.triangles.clone())
    });
}
