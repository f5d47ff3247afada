//! `.btv` files of samples and their recipe: they load as on-demand BT Volumes whose
//! ordinates, images and meshes equal convolving the samples again (every kernel with
//! parameters, both fits, every boundary rule, refinement 2, a direction matrix), at
//! about 4 bytes per voxel; corrupt or hostile files are clear errors.

mod common;

use btvol::io::btv::{decode, FIXED_HEADER_BYTES};
use btvol::io::{encode_btv_samples, save_btv_samples, BtvMeta, Recipe};
use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
use btvol::*;

fn recipe(kernel: Kernel, fit: FitMode, refinement: usize, boundary: Boundary) -> Recipe {
    Recipe {
        kernel,
        filter: FilterOptions { fit, refinement },
        boundary,
        shading: defaults::SHADING,
        precision: Precision::F32,
    }
}

/// The BT Volume convolved directly, as the recipe says (on demand).
fn direct(vol: &SampledVolume, r: &Recipe) -> BtVolume {
    let f = BtFilter::new(r.kernel.clone(), r.filter).unwrap();
    let opts = ConvolveOptions {
        boundary: r.boundary,
        precision: r.precision,
        shading: r.shading,
        storage: Storage::on_demand(),
        ..ConvolveOptions::default()
    };
    convolve(vol, &f, &opts).unwrap()
}

fn volume() -> SampledVolume {
    let mut v = synthetic::bucky(14).unwrap();
    let mut t = v.transform();
    t.origin = [1.0, -2.0, 0.5];
    t.spacing = [1.0, 0.75, 1.25];
    let (s, c) = 0.4f64.sin_cos();
    t.direction = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    v.set_transform(t).unwrap();
    v
}

#[test]
fn samples_files_load_as_the_same_bt_volume() {
    let vol = volume();
    let meta = BtvMeta {
        source: "tests/btv_samples.rs".into(),
        ..BtvMeta::default()
    };
    let cases = [
        recipe(
            Kernel::CatmullRom,
            FitMode::LeastSquares,
            1,
            Boundary::Clamp,
        ),
        recipe(
            Kernel::PrefilteredBSpline,
            FitMode::Interpolate,
            1,
            Boundary::Mirror,
        ),
        recipe(
            Kernel::Gaussian {
                sigma: 0.8,
                radius: 2,
            },
            FitMode::Interpolate,
            1,
            Boundary::Zero,
        ),
        recipe(
            Kernel::MitchellNetravali { b: 0.4, c: 0.3 },
            FitMode::LeastSquares,
            2,
            Boundary::Clamp,
        ),
        recipe(
            Kernel::Lanczos { a: 2 },
            FitMode::Interpolate,
            1,
            Boundary::Clamp,
        ),
        recipe(Kernel::Tent, FitMode::Interpolate, 1, Boundary::Clamp),
    ];
    for r in &cases {
        let bytes = encode_btv_samples(&vol, r, &meta).unwrap();
        // Header, metadata and CRCs, then 4 bytes per sample.
        assert!(
            bytes.len() < 4 * vol.data().len() + 600,
            "{} bytes",
            bytes.len()
        );
        let (bt, back) = decode(&bytes).unwrap();
        assert_eq!(back.source, meta.source);
        assert!(bt.is_on_demand());
        assert_eq!(bt.transform(), vol.transform());
        let want = direct(&vol, r);
        assert_eq!(bt.dims(), want.dims());
        let (a, b) = (bt.to_lattice().unwrap(), want.to_lattice().unwrap());
        assert_eq!(
            a.ordinates().unwrap().to_f32(),
            b.ordinates().unwrap().to_f32(),
            "{:?}",
            r.kernel
        );
        // The same image, shading normals included (the samples are there).
        assert!(bt.reconstruction().is_some());
        let (lo, hi) = bt.world_bounds();
        let cam = Camera::framing(lo, hi, [0.3, -0.5, -1.0], [0.0, 0.0, 1.0], false, 64, 48);
        let levels = [IsoLevel::opaque(60.0, [1.0, 0.8, 0.3])];
        let opts = RenderOptions::default();
        assert_eq!(
            render_cpu(&bt, &cam, &levels, &opts).unwrap().rgba,
            render_cpu(&want, &cam, &levels, &opts).unwrap().rgba
        );
        let m = extract_mesh(&bt, 60.0, &MeshOptions::default()).unwrap();
        assert_eq!(
            m,
            extract_mesh(&want, 60.0, &MeshOptions::default()).unwrap()
        );
    }
    // A file on disk.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.btv");
    save_btv_samples(&p, &vol, &cases[0], &meta).unwrap();
    let (bt, _) = io::load_btv(&p).unwrap();
    assert!(bt.is_on_demand());
    // Custom kernels cannot be stored as samples.
    let custom = Kernel::Custom {
        name: "mine".into(),
        f: std::sync::Arc::new(|p: [f64; 3]| (1.0 - p[0].abs()).max(0.0)),
        radius: 1,
    };
    let e = encode_btv_samples(
        &vol,
        &recipe(custom, FitMode::Interpolate, 1, Boundary::Clamp),
        &meta,
    )
    .unwrap_err();
    assert!(e.to_string().contains("store the lattice"), "{e}");
}

/// Fixes the header CRC after an edit of the header or metadata.
fn fix_header_crc(b: &mut [u8]) {
    let meta_len = u32::from_le_bytes(b[52..56].try_into().unwrap()) as usize;
    let hend = FIXED_HEADER_BYTES + meta_len;
    let crc = crc32fast::hash(&b[..hend]);
    b[hend..hend + 4].copy_from_slice(&crc.to_le_bytes());
}

/// Fixes the payload CRC after an edit of the payload.
fn fix_payload_crc(b: &mut [u8]) {
    let meta_len = u32::from_le_bytes(b[52..56].try_into().unwrap()) as usize;
    let start = FIXED_HEADER_BYTES + meta_len + 4;
    let end = b.len() - 4;
    let crc = crc32fast::hash(&b[start..end]);
    b[end..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn corrupt_samples_files_are_clear_errors() {
    let vol = synthetic::bucky(8).unwrap();
    let r = recipe(
        Kernel::CatmullRom,
        FitMode::LeastSquares,
        1,
        Boundary::Clamp,
    );
    let good = encode_btv_samples(&vol, &r, &BtvMeta::default()).unwrap();
    let meta_len = u32::from_le_bytes(good[52..56].try_into().unwrap()) as usize;
    let recipe_at = FIXED_HEADER_BYTES + meta_len - 40;
    let err = |b: &[u8]| decode(b).map(|_| ()).unwrap_err().to_string();
    // Every single bit flipped somewhere in the file: an error or the same volume, never
    // a panic (checked with a fixed seed over the whole file).
    let mut rng = common::Rng(11);
    for _ in 0..400 {
        let mut b = good.clone();
        let bit = (rng.next_u64() as usize) % (b.len() * 8);
        b[bit / 8] ^= 1 << (bit % 8);
        if let Ok((bt, _)) = decode(&b) {
            assert_eq!(bt.dims().cubes, [7, 7, 7]);
        }
    }
    // Recipe fields out of range, with valid checksums.
    for (off, value, want) in [
        (0usize, 99u32, "unknown kernel code"),
        (24, 7, "unknown fit code"),
        (32, 9, "unknown boundary code"),
        (36, 5, "unknown shading code"),
        (28, 2, "refinement"),
    ] {
        let mut b = good.clone();
        b[recipe_at + off..recipe_at + off + 4].copy_from_slice(&value.to_le_bytes());
        fix_header_crc(&mut b);
        assert!(err(&b).contains(want), "{want}: {}", err(&b));
    }
    // A Gaussian with a NaN sigma: the recipe's fault, named.
    let mut b = good.clone();
    b[recipe_at..recipe_at + 4].copy_from_slice(&6u32.to_le_bytes());
    b[recipe_at + 4..recipe_at + 12].copy_from_slice(&f64::NAN.to_le_bytes());
    fix_header_crc(&mut b);
    assert!(err(&b).contains("recipe"), "{}", err(&b));
    // A NaN sample.
    let mut b = good.clone();
    let s0 = FIXED_HEADER_BYTES + meta_len + 4;
    b[s0 + 40..s0 + 44].copy_from_slice(&f32::NAN.to_le_bytes());
    fix_payload_crc(&mut b);
    assert!(err(&b).contains("not finite"), "{}", err(&b));
    // Truncated, and the payload CRC.
    assert!(err(&good[..good.len() - 5]).contains("bytes"));
    let mut b = good.clone();
    b[s0] ^= 1;
    assert!(err(&b).contains("checksum"));
    // Samples and culling together.
    let mut b = good.clone();
    let flags = u32::from_le_bytes(b[12..16].try_into().unwrap()) | 1;
    b[12..16].copy_from_slice(&flags.to_le_bytes());
    b[104..112].copy_from_slice(&0.0f64.to_le_bytes());
    b[112..120].copy_from_slice(&1.0f64.to_le_bytes());
    fix_header_crc(&mut b);
    assert!(err(&b).contains("not culled"), "{}", err(&b));
    // Cube counts that are not whole voxels at refinement 2.
    let mut b = good.clone();
    b[40..44].copy_from_slice(&2u32.to_le_bytes());
    fix_header_crc(&mut b);
    assert!(err(&b).contains("whole voxels") || err(&b).contains("refinement"));
    // A samples file's BT Volume may exceed the 2^32 points of a lattice file (it is
    // made on demand): 600^3 cubes pass the size check and fail on the sample count.
    let mut b = good.clone();
    for a in 0..3 {
        b[16 + 8 * a..24 + 8 * a].copy_from_slice(&600u64.to_le_bytes());
    }
    fix_header_crc(&mut b);
    assert!(err(&b).contains("declares"), "{}", err(&b));
    // Huge declared cube counts: refused before anything is allocated.
    let mut b = good.clone();
    b[16..24].copy_from_slice(&(1u64 << 40).to_le_bytes());
    fix_header_crc(&mut b);
    let e = decode(&b).map(|_| ()).unwrap_err();
    assert!(matches!(e, Error::TooLarge(_) | Error::Format(_)), "{e}");
}
