//! Volumes with a direction matrix (rotated, and rotated with a reflection): the CPU
//! image is the axis-aligned volume's image seen by the camera carried into the grid
//! frame (mirrored left-right for a reflection); meshes, values, gradients and surface
//! samples come out in world space; `.btv` keeps the matrix and old (version 1) files
//! load axis-aligned.

mod common;

use btvol::io::btv::{decode, encode, BtvMeta, SaveOptions, FIXED_HEADER_BYTES};
use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::render::{render_cpu, Camera, Image, IsoLevel, RenderOptions};
use btvol::sampling::sample_surface;
use btvol::transform::rotation;
use btvol::*;

/// The bucky ball with anisotropic spacing, and the same samples rotated, and rotated
/// with index axis 1 mirrored.
fn volumes() -> (BtVolume, Vec<(&'static str, BtVolume)>) {
    let mut vol = synthetic::bucky(24).unwrap();
    let mut t = vol.transform();
    t.origin = [5.0, -3.0, 2.0];
    t.spacing = [1.0, 0.7, 1.3];
    vol.set_transform(t).unwrap();
    let f = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&vol, &f, &ConvolveOptions::default()).unwrap();
    let rot = rotation([1.0, 2.0, -0.5], 0.9);
    let mut mirror = rot;
    for row in &mut mirror {
        row[1] = -row[1];
    }
    let placed = [("rotated", rot), ("mirrored", mirror)].map(|(name, d)| {
        let mut v = vol.clone();
        v.set_transform(WorldTransform { direction: d, ..t })
            .unwrap();
        // Convolved with the direction (not set afterwards): what readers give.
        (name, convolve(&v, &f, &ConvolveOptions::default()).unwrap())
    });
    (bt, placed.into())
}

fn pixel_mismatch(a: &Image, b: &Image, flip: bool) -> f64 {
    let (w, h) = (a.width as usize, a.height as usize);
    let mut bad = 0;
    for y in 0..h {
        for x in 0..w {
            let i = 4 * (x + w * y);
            let xb = if flip { w - 1 - x } else { x };
            let j = 4 * (xb + w * y);
            if (0..4).any(|k| a.rgba[i + k].abs_diff(b.rgba[j + k]) > 2) {
                bad += 1;
            }
        }
    }
    bad as f64 / (w * h) as f64
}

#[test]
fn rotated_images_are_the_axis_aligned_images_seen_from_the_carried_camera() {
    let (bt, placed) = volumes();
    let levels = [
        IsoLevel {
            value: 40.0,
            color: [0.3, 0.6, 1.0],
            opacity: 0.4,
        },
        IsoLevel::opaque(120.0, [1.0, 0.8, 0.3]),
    ];
    let opts = RenderOptions::default();
    for (name, placed_bt) in &placed {
        let t = placed_bt.transform();
        for persp in [false, true] {
            let (lo, hi) = placed_bt.world_bounds();
            let cam = Camera::framing(lo, hi, [0.3, -0.45, -1.0], [0.0, 1.0, 0.0], persp, 160, 128);
            let img = render_cpu(placed_bt, &cam, &levels, &opts).unwrap();
            // The same view in the grid frame, where `bt` lies axis-aligned.
            let grid_cam = Camera {
                eye: t.to_grid_frame(cam.eye),
                target: t.to_grid_frame(cam.target),
                up: t.unrotate(cam.up),
                ..cam
            };
            let reference = render_cpu(&bt, &grid_cam, &levels, &opts).unwrap();
            let hits = img.depth.iter().filter(|d| d.is_finite()).count();
            assert!(hits > 800, "{name}: only {hits} pixels hit");
            let flip = t.is_mirrored();
            let off = pixel_mismatch(&img, &reference, flip);
            assert!(
                off < 0.003,
                "{name} persp={persp}: {:.3}% of pixels differ",
                off * 100.0
            );
            // Discrimination: without the mirror (or with one too many) it is far off.
            let wrong = pixel_mismatch(&img, &reference, !flip);
            assert!(
                wrong > 0.02,
                "{name}: the wrong handedness differs by only {wrong}"
            );
            eprintln!("{name} persp={persp}: {hits} hits, {off:.5} differ, {wrong:.4} mirrored");
        }
    }
}

#[test]
fn meshes_values_and_samples_come_out_in_world_space() {
    let (bt, placed) = volumes();
    let iso = 120.0;
    let m0 = extract_mesh(&bt, iso, &MeshOptions::default()).unwrap();
    assert!(m0.triangles.len() > 2000);
    let t0 = bt.transform();
    for (name, placed_bt) in &placed {
        let t = placed_bt.transform();
        let m = extract_mesh(placed_bt, iso, &MeshOptions::default()).unwrap();
        assert_eq!(m.positions.len(), m0.positions.len(), "{name}");
        assert_eq!(m.triangles.len(), m0.triangles.len(), "{name}");
        for (i, (p, p0)) in m.positions.iter().zip(&m0.positions).enumerate() {
            let want = t.to_world(t0.to_voxel(*p0));
            let d = (0..3).map(|k| (p[k] - want[k]).abs()).fold(0.0, f64::max);
            assert!(d < 1e-9, "{name}: vertex {i} at {p:?}, want {want:?}");
            // The same normal turned (the smooth shading filter's gradient jumps by
            // ~1e-3 where a rounding puts a vertex on the other side of a voxel face).
            let n_want = t.rotate(m0.normals[i]);
            let n = m.normals[i];
            let dn = (0..3).map(|k| (n[k] - n_want[k]).abs()).fold(0.0, f64::max);
            assert!(dn < 3e-3, "{name}: normal {i} {n:?}, want {n_want:?}");
        }
        // Triangles wind counter-clockwise around the field's gradient in world space
        // (towards higher values, as the normals point; the smooth shading normals
        // turn away from the faces on this small, tightly curved surface).
        let ccw = m
            .triangles
            .iter()
            .filter(|tri| {
                let [a, b, c] = tri.map(|i| m.positions[i as usize]);
                let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let f = [
                    e1[1] * e2[2] - e1[2] * e2[1],
                    e1[2] * e2[0] - e1[0] * e2[2],
                    e1[0] * e2[1] - e1[1] * e2[0],
                ];
                let centre: [f64; 3] = std::array::from_fn(|k| (a[k] + b[k] + c[k]) / 3.0);
                let n = placed_bt.value_gradient(centre).1;
                f[0] * n[0] + f[1] * n[1] + f[2] * n[2] > 0.0
            })
            .count();
        assert!(
            ccw * 100 >= m.triangles.len() * 99,
            "{name}: {ccw} of {} ccw",
            m.triangles.len()
        );
        // Values and gradients at world points.
        for v in [
            [3.0, 4.5, 7.25],
            [12.0, 11.0, 12.5],
            [11.0, 9.8, 2.7],
            [20.1, 3.3, 9.9],
        ] {
            let (f0, g0) = bt.value_gradient(t0.to_world(v));
            let (f, g) = placed_bt.value_gradient(t.to_world(v));
            assert!(
                (f - f0).abs() < 1e-9 * f0.abs().max(1.0),
                "{name}: {f} vs {f0}"
            );
            let gw = t.rotate(g0);
            let scale = 1.0 + gw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for k in 0..3 {
                assert!(
                    (g[k] - gw[k]).abs() < 1e-6 * scale,
                    "{name}: {g:?} vs {gw:?}"
                );
            }
        }
        // Surface samples lie on the world surface.
        let s = sample_surface(placed_bt, &m, iso, 200, 3).unwrap();
        for p in &s.positions {
            let f = placed_bt.value(*p);
            assert!((f - iso).abs() < 1e-6, "{name}: sample {p:?} has value {f}");
        }
        let (lo, hi) = placed_bt.world_bounds();
        for p in &m.positions {
            assert!((0..3).all(|k| lo[k] - 1e-9 <= p[k] && p[k] <= hi[k] + 1e-9));
        }
    }
}

#[test]
fn btv_files_keep_the_direction_and_version_1_files_load_axis_aligned() {
    let (_, placed) = volumes();
    let meta = BtvMeta::default();
    for (name, placed_bt) in &placed {
        let bytes = encode(placed_bt, &meta, &SaveOptions::default()).unwrap();
        let (back, _) = decode(&bytes).unwrap();
        assert_eq!(back.transform(), placed_bt.transform(), "{name}");
        // A corrupted (sheared) direction is refused.
        let mut bad = bytes.clone();
        let meta_len = u32::from_le_bytes(bad[52..56].try_into().unwrap()) as usize;
        let at = FIXED_HEADER_BYTES + meta_len - 72;
        bad[at..at + 8].copy_from_slice(&2.0f64.to_le_bytes());
        let hcrc = crc32fast::hash(&bad[..FIXED_HEADER_BYTES + meta_len]);
        let hend = FIXED_HEADER_BYTES + meta_len;
        bad[hend..hend + 4].copy_from_slice(&hcrc.to_le_bytes());
        let e = decode(&bad).unwrap_err();
        assert!(e.to_string().contains("orthonormal"), "{name}: {e}");
    }
    // Version 1: no direction matrix in the metadata block.
    let bt = &placed[0].1;
    let bytes = encode(bt, &meta, &SaveOptions::default()).unwrap();
    let meta_len = u32::from_le_bytes(bytes[52..56].try_into().unwrap()) as usize;
    let hend = FIXED_HEADER_BYTES + meta_len;
    let mut v1 = bytes[..hend - 72].to_vec();
    v1[8..12].copy_from_slice(&1u32.to_le_bytes());
    v1[52..56].copy_from_slice(&((meta_len - 72) as u32).to_le_bytes());
    let hcrc = crc32fast::hash(&v1);
    v1.extend_from_slice(&hcrc.to_le_bytes());
    v1.extend_from_slice(&bytes[hend + 4..]);
    let (old, _) = decode(&v1).unwrap();
    let t = old.transform();
    assert!(t.is_axis_aligned());
    assert_eq!(
        (t.origin, t.spacing),
        (bt.transform().origin, bt.transform().spacing)
    );
    // Version 3 is newer than this build.
    let mut v3 = bytes.clone();
    v3[8..12].copy_from_slice(&3u32.to_le_bytes());
    assert!(decode(&v3).unwrap_err().to_string().contains("newer"));
}

#[test]
fn writers_keep_the_direction_matrix() {
    let mut vol = synthetic::bucky(6).unwrap();
    let mut d = rotation([0.3, -1.0, 0.4], 1.1);
    for row in &mut d {
        row[0] = -row[0];
    }
    vol.set_transform(WorldTransform {
        origin: [1.5, -2.0, 3.25],
        spacing: [0.3, 1.1, 2.7],
        direction: d,
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    for name in ["v.nrrd", "v.nhdr", "v.mha", "v.mhd", "v.vti"] {
        let p = dir.path().join(name);
        io::write_volume(&p, &vol, &io::WriteOptions::default()).unwrap();
        let back = io::read_volume(&p, &io::ReadOptions::default()).unwrap();
        assert_eq!(back.data(), vol.data(), "{name}");
        let (a, b) = (back.transform(), vol.transform());
        assert_eq!(a.origin, b.origin, "{name}");
        for k in 0..3 {
            // NRRD and MetaImage store D * spacing: the length comes back to rounding.
            assert!((a.spacing[k] - b.spacing[k]).abs() < 1e-14, "{name}: {a:?}");
        }
        for r in 0..3 {
            for c in 0..3 {
                assert!(
                    (a.direction[r][c] - b.direction[r][c]).abs() < 1e-12,
                    "{name}: {a:?}"
                );
            }
        }
        assert!(a.is_mirrored(), "{name}");
    }
}
