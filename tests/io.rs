//! Tests of the file layer: the .btv format, every volume reader and writer, malformed
//! input, atomic saves and the real volumes of Debian packages (when installed).

mod common;

use std::path::{Path, PathBuf};

use btvol::io::btv::{decode, encode, FIXED_HEADER_BYTES};
use btvol::io::*;
use btvol::lattice::LatticeDims;
use btvol::*;
use common::*;
use proptest::prelude::*;

// ---------------------------------------------------------------------------------
// Helpers

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The fixture pattern: v(x, y, z) = x + 10 y + 100 z on a 4 x 3 x 2 grid.
fn v(x: usize, y: usize, z: usize) -> f64 {
    (x + 10 * y + 100 * z) as f64
}

/// Checks every voxel of a fixture against `f(v)`.
fn check_pattern(vol: &SampledVolume, f: impl Fn(f64) -> f64) {
    assert_eq!(vol.dims(), [4, 3, 2]);
    let d = vol.data();
    for z in 0..2 {
        for y in 0..3 {
            for x in 0..4 {
                let want = f(v(x, y, z));
                let got = d[[z, y, x]] as f64;
                assert!(
                    (got - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "voxel ({x},{y},{z}): got {got}, want {want}"
                );
            }
        }
    }
}

fn assert_transform(vol: &SampledVolume, spacing: [f64; 3], origin: [f64; 3]) {
    let t = vol.transform();
    for d in 0..3 {
        assert!(
            (t.spacing[d] - spacing[d]).abs() < 1e-6,
            "spacing {:?}",
            t.spacing
        );
        assert!(
            (t.origin[d] - origin[d]).abs() < 1e-6,
            "origin {:?}",
            t.origin
        );
    }
}

fn read(path: &Path) -> Result<SampledVolume> {
    read_volume(path, &ReadOptions::default())
}

/// A small volume with negative, fractional and large samples.
fn test_volume(dims: [usize; 3], seed: u64) -> SampledVolume {
    let mut rng = Rng(seed);
    let vals: Vec<f32> = (0..dims[0] * dims[1] * dims[2])
        .map(|_| (rng.range(-300.0, 300.0)).round() as f32)
        .collect();
    SampledVolume::from_slice(
        &vals,
        dims,
        WorldTransform {
            origin: [-1.5, 2.25, 100.0],
            spacing: [0.5, 0.957, 1.25],
            ..Default::default()
        },
    )
    .unwrap()
}

fn same_volume(a: &SampledVolume, b: &SampledVolume) {
    assert_eq!(a.dims(), b.dims());
    assert_eq!(a.data(), b.data());
    let (ta, tb) = (a.transform(), b.transform());
    for d in 0..3 {
        assert!((ta.spacing[d] - tb.spacing[d]).abs() < 1e-12);
        assert!((ta.origin[d] - tb.origin[d]).abs() < 1e-12);
    }
}

fn is_format_error<T>(r: &Result<T>) -> bool {
    matches!(r, Err(Error::Format(_)) | Err(Error::TooLarge(_)))
}

/// Every proper prefix of `bytes` must fail with a format error.
fn every_truncation_fails<T>(bytes: &[u8], f: impl Fn(&[u8]) -> Result<T>) {
    for n in 0..bytes.len() {
        let r = f(&bytes[..n]);
        assert!(
            r.is_err(),
            "truncation at {n} of {} was accepted",
            bytes.len()
        );
    }
}

/// Flips `count` random bits (fixed seed); returns how many mutants were rejected.
/// A panic fails the test.
fn flip_bits<T>(bytes: &[u8], count: usize, seed: u64, f: impl Fn(&[u8]) -> Result<T>) -> usize {
    let mut rng = Rng(seed);
    let mut rejected = 0;
    let mut m = bytes.to_vec();
    for _ in 0..count {
        let bit = (rng.next_u64() as usize) % (bytes.len() * 8);
        m[bit / 8] ^= 1 << (bit % 8);
        if f(&m).is_err() {
            rejected += 1;
        }
        m[bit / 8] ^= 1 << (bit % 8);
    }
    rejected
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.ends_with(".tmp"), "temporary file {n} left behind");
    }
}

// ---------------------------------------------------------------------------------
// Fixtures written by tests/data/make-fixtures.py (standard-library Python, run once)

#[test]
fn nrrd_attached_big_endian_fixture() {
    let vol = read(&data("tiny.nrrd")).unwrap();
    check_pattern(&vol, |v| v - 50.0);
    assert_transform(&vol, [0.5, 0.75, 2.0], [1.0, 2.0, 3.0]);
}

#[test]
fn nrrd_detached_gzip_fixture() {
    let vol = read(&data("tiny_gzip.nhdr")).unwrap();
    check_pattern(&vol, |v| v / 2.0);
    assert_transform(&vol, [1.0, 2.0, 3.0], [0.0; 3]);
}

#[test]
fn nrrd_ascii_fixture() {
    let vol = read(&data("tiny_ascii.nrrd")).unwrap();
    check_pattern(&vol, |v| v);
}

#[test]
fn metaimage_attached_msb_fixture() {
    let vol = read(&data("tiny.mha")).unwrap();
    check_pattern(&vol, |v| v + 1000.0);
    assert_transform(&vol, [0.25, 0.5, 1.5], [-1.0, -2.5, 4.0]);
}

#[test]
fn metaimage_detached_zlib_fixture() {
    let vol = read(&data("tiny_zlib.mhd")).unwrap();
    check_pattern(&vol, |v| -v);
    assert_transform(&vol, [1.0; 3], [0.0; 3]);
}

#[test]
fn nifti_fixture_with_scaling() {
    let vol = read(&data("tiny.nii")).unwrap();
    check_pattern(&vol, |v| 2.0 * v - 1.0);
    assert_transform(&vol, [0.5, 0.75, 2.0], [1.0, 2.0, 3.0]);
}

#[test]
fn nifti_gz_big_endian_fixture() {
    let vol = read(&data("tiny.nii.gz")).unwrap();
    check_pattern(&vol, |v| v / 4.0);
    assert_transform(&vol, [1.0; 3], [-10.0, 0.0, 5.0]);
}

#[test]
fn npy_fixtures_c_fortran_big_endian() {
    check_pattern(&read(&data("tiny_c.npy")).unwrap(), |v| v - 0.5);
    check_pattern(&read(&data("tiny_f.npy")).unwrap(), |v| -v);
    check_pattern(&read(&data("tiny_be.npy")).unwrap(), |v| 3.0 * v);
}

#[test]
fn npz_first_and_named_arrays() {
    let p = data("tiny.npz");
    check_pattern(&read(&p).unwrap(), |v| v);
    let named = ReadOptions {
        npz_array: Some("second".into()),
        ..ReadOptions::default()
    };
    check_pattern(&read_volume(&p, &named).unwrap(), |v| v + 0.25);
    let missing = ReadOptions {
        npz_array: Some("third".into()),
        ..ReadOptions::default()
    };
    let e = read_volume(&p, &missing).unwrap_err().to_string();
    assert!(e.contains("third") && e.contains("tiny.npz"), "{e}");
}

#[test]
fn dx_fixture_is_reordered_from_z_fastest() {
    let vol = read(&data("tiny.dx")).unwrap();
    check_pattern(&vol, |v| v / 10.0);
    assert_transform(&vol, [0.1, 0.2, 0.5], [-1.0, -3.0, -2.0]);
    // The layout of watermolecule.dx: data object first, field with bare ids.
    let vol = read(&data("tiny_datafirst.dx")).unwrap();
    check_pattern(&vol, |v| v);
    assert_transform(&vol, [1.0; 3], [0.0; 3]);
}

#[test]
fn inv3_fixture() {
    let vol = read(&data("tiny.inv3")).unwrap();
    check_pattern(&vol, |v| v - 1024.0);
    assert_transform(&vol, [0.9570312, 0.9570312, 1.5], [0.0; 3]);
}

// ---------------------------------------------------------------------------------
// Writers and round trips

const DTYPES: [DType; 8] = [
    DType::U8,
    DType::I8,
    DType::U16,
    DType::I16,
    DType::U32,
    DType::I32,
    DType::F32,
    DType::F64,
];

/// A volume whose samples fit every dtype (0..=127).
fn small_positive_volume() -> SampledVolume {
    let mut rng = Rng(9);
    let vals: Vec<f32> = (0..5 * 4 * 3)
        .map(|_| (rng.f64() * 127.0).floor() as f32)
        .collect();
    SampledVolume::from_slice(
        &vals,
        [5, 4, 3],
        WorldTransform {
            origin: [0.5, -7.0, 3.25],
            spacing: [0.3, 0.6, 2.0],
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn raw_round_trip_every_dtype_endian_and_header_skip() {
    let dir = tempfile::tempdir().unwrap();
    let vol = small_positive_volume();
    for dt in DTYPES {
        for en in [Endian::Little, Endian::Big] {
            let p = dir.path().join("v.raw");
            let spec = raw::write_raw(&p, &vol, dt, en).unwrap();
            let back = read_volume(
                &p,
                &ReadOptions {
                    raw: Some(spec),
                    ..ReadOptions::default()
                },
            )
            .unwrap();
            same_volume(&vol, &back);
            // A header in front of the same samples.
            let mut bytes = vec![0xAB; 17];
            bytes.extend(std::fs::read(&p).unwrap());
            let q = dir.path().join("v_hdr.bin");
            std::fs::write(&q, &bytes).unwrap();
            let spec2 = RawSpec {
                header_skip: 17,
                ..spec
            };
            same_volume(&vol, &raw::read_raw(&q, &spec2).unwrap());
            // Sizes that do not match the file.
            let too_big = RawSpec {
                dims: [5, 4, 4],
                ..spec2
            };
            let e = raw::read_raw(&q, &too_big).unwrap_err();
            assert!(matches!(e, Error::Format(_)) && e.to_string().contains("v_hdr.bin"));
            let huge = RawSpec {
                dims: [1 << 20, 1 << 20, 1 << 20],
                ..spec2
            };
            assert!(matches!(raw::read_raw(&q, &huge), Err(Error::TooLarge(_))));
        }
    }
    // A raw file needs a spec.
    let p = dir.path().join("v.raw");
    assert!(matches!(read(&p), Err(Error::InvalidArgument(_))));
}

/// Writes `vol` in four layouts (type, endianness, compression) to the files `names`
/// (attached and detached headers), then every type to `every_dtype`; each must read back
/// as written. `detached` are the data files the detached headers must have written.
fn header_writer_round_trips(
    vol: &SampledVolume,
    names: [&str; 4],
    every_dtype: &str,
    detached: [&str; 2],
) {
    let dir = tempfile::tempdir().unwrap();
    let layouts = [
        (DType::F32, Endian::Little, false),
        (DType::I16, Endian::Big, true),
        (DType::F64, Endian::Big, false),
        (DType::I32, Endian::Little, true),
    ];
    for (file, (dtype, endian, compress)) in names.into_iter().zip(layouts) {
        let p = dir.path().join(file);
        let opts = WriteOptions {
            dtype,
            endian,
            compress,
        };
        write_volume(&p, vol, &opts).unwrap();
        same_volume(vol, &read(&p).unwrap());
    }
    for d in detached {
        assert!(dir.path().join(d).exists(), "{d} was not written");
    }
    for dt in DTYPES {
        let p = dir.path().join(every_dtype);
        let small = small_positive_volume();
        write_volume(
            &p,
            &small,
            &WriteOptions {
                dtype: dt,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        same_volume(&small, &read(&p).unwrap());
    }
}

#[test]
fn nrrd_writer_round_trips() {
    header_writer_round_trips(
        &test_volume([6, 5, 4], 1),
        ["a.nrrd", "b.nrrd", "c.nhdr", "d.nhdr"],
        "e.nrrd",
        ["c.raw", "d.raw.gz"],
    );
}

#[test]
fn metaimage_writer_round_trips() {
    header_writer_round_trips(
        &test_volume([3, 7, 5], 2),
        ["a.mha", "b.mha", "c.mhd", "d.mhd"],
        "e.mha",
        ["c.raw", "d.zraw"],
    );
}

#[test]
fn npy_writer_round_trips_every_dtype() {
    let dir = tempfile::tempdir().unwrap();
    let small = small_positive_volume();
    for dt in DTYPES {
        let p = dir.path().join("a.npy");
        write_volume(
            &p,
            &small,
            &WriteOptions {
                dtype: dt,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let back = read(&p).unwrap();
        // .npy carries no transform.
        assert_eq!(back.dims(), small.dims());
        assert_eq!(back.data(), small.data());
        assert_transform(&back, [1.0; 3], [0.0; 3]);
    }
}

#[test]
fn writers_reject_samples_out_of_range_and_keep_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let vol = test_volume([3, 3, 3], 3); // has negative samples
    for file in ["a.nrrd", "a.mha", "a.npy", "a.raw", "b.nhdr", "b.mhd"] {
        let p = dir.path().join(file);
        std::fs::write(&p, b"old contents").unwrap();
        let opts = WriteOptions {
            dtype: DType::U8,
            ..WriteOptions::default()
        };
        let e = write_volume(&p, &vol, &opts).unwrap_err();
        assert!(matches!(e, Error::InvalidArgument(_)), "{file}: {e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"old contents");
    }
    no_temp_files(dir.path());
    // Writing .vtk is not supported (reading is); .xyz is no format at all.
    let e = write_volume(dir.path().join("x.vtk"), &vol, &WriteOptions::default());
    assert!(matches!(e, Err(Error::Unsupported(_))));
    assert!(matches!(
        read(&dir.path().join("x.xyz")),
        Err(Error::Unsupported(_))
    ));
}

#[test]
fn readers_reject_non_finite_samples_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let vol = small_positive_volume();
    let p = dir.path().join("nan.nrrd");
    write_volume(&p, &vol, &WriteOptions::default()).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let e = read(&p).unwrap_err().to_string();
    assert!(e.contains("nan.nrrd") && e.contains("finite"), "{e}");
    // f64 beyond the f32 range.
    let p = dir.path().join("big.mha");
    write_volume(
        &p,
        &vol,
        &WriteOptions {
            dtype: DType::F64,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    let n = bytes.len();
    bytes[n - 8..].copy_from_slice(&1e300f64.to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let e = read(&p).unwrap_err().to_string();
    assert!(e.contains("big.mha"), "{e}");
}

// ---------------------------------------------------------------------------------
// Malformed headers and data

#[test]
fn nrrd_truncations_and_bit_flips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.nrrd");
    write_volume(
        &p,
        &small_positive_volume(),
        &WriteOptions {
            compress: true,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    let f = |b: &[u8]| nrrd::decode_nrrd("mutant.nrrd", b, None);
    for bytes in [
        std::fs::read(data("tiny.nrrd")).unwrap(),
        std::fs::read(&p).unwrap(),
    ] {
        assert!(f(&bytes).is_ok());
        every_truncation_fails(&bytes, f);
        let rejected = flip_bits(&bytes, 2000, 42, f);
        assert!(rejected > 0);
    }
    // ASCII data: a cut inside the last number can still be valid; none may panic,
    // and every cut inside the header fails.
    let bytes = std::fs::read(data("tiny_ascii.nrrd")).unwrap();
    let hdr_len = bytes.windows(2).position(|w| w == b"\n\n").unwrap() + 2;
    for n in 0..bytes.len() {
        let r = f(&bytes[..n]);
        assert!(n >= hdr_len || r.is_err(), "cut at {n} accepted");
    }
    flip_bits(&bytes, 2000, 41, f);
    // Header bit flips alone: most are rejected, none panics.
    let bytes = std::fs::read(data("tiny.nrrd")).unwrap();
    let hdr_len = bytes.windows(2).position(|w| w == b"\n\n").unwrap() + 2;
    let f = |b: &[u8]| nrrd::decode_nrrd("mutant.nrrd", b, None);
    let rejected = flip_bits(&bytes[..hdr_len], 2000, 7, |h| {
        let mut m = h.to_vec();
        m.extend_from_slice(&bytes[hdr_len..]);
        f(&m)
    });
    // About a third of this header is a comment and fields btvol ignores, and many
    // digit flips give other digits: those mutants stay valid files.
    assert!(
        rejected > 800,
        "only {rejected} of 2000 header flips rejected"
    );
    // Every bit of the magic (but its version digit, which may become another valid
    // version) and of each required field's "key: " and line end.
    let text = String::from_utf8_lossy(&bytes[..hdr_len]).into_owned();
    let mut positions: Vec<usize> = vec![0, 1, 2, 3, 4, 5, 6, 8];
    for key in ["type: ", "dimension: ", "sizes: ", "endian: ", "encoding: "] {
        let at = text.find(&format!("\n{key}")).unwrap() + 1;
        positions.extend(at..at + key.len());
        positions.push(at + text[at..].find('\n').unwrap());
    }
    for i in positions {
        for bit in 0..8 {
            if bit == 5 && bytes[i].is_ascii_alphabetic() && i > 8 {
                continue; // a case flip: field names are read case-insensitively
            }
            let mut m = bytes.clone();
            m[i] ^= 1 << bit;
            assert!(f(&m).is_err(), "flip of bit {bit} of byte {i} accepted");
        }
    }
}

#[test]
fn metaimage_truncations_and_bit_flips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.mha");
    write_volume(
        &p,
        &small_positive_volume(),
        &WriteOptions {
            compress: true,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    for bytes in [
        std::fs::read(data("tiny.mha")).unwrap(),
        std::fs::read(&p).unwrap(),
    ] {
        let f = |b: &[u8]| metaimage::decode_metaimage("mutant.mha", b, None);
        assert!(f(&bytes).is_ok());
        every_truncation_fails(&bytes, f);
        assert!(flip_bits(&bytes, 2000, 43, f) > 0);
    }
}

#[test]
fn other_readers_survive_truncations_and_bit_flips() {
    // Data at the end: every truncation must fail.
    for file in ["tiny.nii", "tiny.nii.gz"] {
        let bytes = std::fs::read(data(file)).unwrap();
        let f = |b: &[u8]| nifti::decode_nifti(file, b);
        assert!(f(&bytes).is_ok());
        if file == "tiny.nii" {
            every_truncation_fails(&bytes, f);
        } else {
            for n in 0..bytes.len() {
                let _ = f(&bytes[..n]);
            }
        }
        flip_bits(&bytes, 2000, 44, f);
    }
    for file in ["tiny_c.npy", "tiny_f.npy", "tiny_be.npy"] {
        let bytes = std::fs::read(data(file)).unwrap();
        let f = |b: &[u8]| npy::decode_npy(file, b);
        assert!(f(&bytes).is_ok());
        every_truncation_fails(&bytes, f);
        flip_bits(&bytes, 2000, 45, f);
    }
    let bytes = std::fs::read(data("tiny.npz")).unwrap();
    let f = |b: &[u8]| npy::decode_npz("tiny.npz", b, Some("second"));
    assert!(f(&bytes).is_ok());
    every_truncation_fails(&bytes, f);
    flip_bits(&bytes, 2000, 46, f);
    // DX and InVesalius: prefixes may still be valid files; none may panic.
    for file in ["tiny.dx", "tiny_datafirst.dx"] {
        let bytes = std::fs::read(data(file)).unwrap();
        let f = |b: &[u8]| dx::decode_dx(file, b);
        assert!(f(&bytes).is_ok());
        for n in 0..bytes.len() {
            let _ = f(&bytes[..n]);
        }
        flip_bits(&bytes, 2000, 47, f);
    }
    let bytes = std::fs::read(data("tiny.inv3")).unwrap();
    let f = |b: &[u8]| inv3::decode_inv3("tiny.inv3", b);
    assert!(f(&bytes).is_ok());
    for n in 0..bytes.len() {
        let _ = f(&bytes[..n]);
    }
    flip_bits(&bytes, 2000, 48, f);
}

#[test]
fn huge_declared_sizes_fail_without_allocating() {
    let nrrd = |sizes: &str, enc: &str| {
        format!(
            "NRRD0004\ntype: float\ndimension: 3\nsizes: {sizes}\nendian: little\nencoding: {enc}\n\n\
             0123456789abcdef"
        )
    };
    for enc in ["raw", "gzip", "ascii"] {
        // Beyond btvol's limit.
        let r = nrrd::decode_nrrd("h.nrrd", nrrd("100000 100000 100000", enc).as_bytes(), None);
        assert!(matches!(r, Err(Error::TooLarge(_))), "{enc}: {r:?}");
        // Within the limit but far more than the file holds (16 GB of floats).
        let r = nrrd::decode_nrrd("h.nrrd", nrrd("2000 2000 1000", enc).as_bytes(), None);
        assert!(matches!(r, Err(Error::Format(_))), "{enc}: {r:?}");
        let r = nrrd::decode_nrrd(
            "h.nrrd",
            nrrd("18446744073709551615 2 2", enc).as_bytes(),
            None,
        );
        assert!(is_format_error(&r), "{enc}: {r:?}");
    }
    let mha = |dims: &str, comp: &str| {
        format!(
            "ObjectType = Image\nNDims = 3\nDimSize = {dims}\nElementType = MET_FLOAT\n\
             CompressedData = {comp}\nElementDataFile = LOCAL\n0123456789abcdef"
        )
    };
    for comp in ["False", "True"] {
        let r = metaimage::decode_metaimage(
            "h.mha",
            mha("100000 100000 100000", comp).as_bytes(),
            None,
        );
        assert!(matches!(r, Err(Error::TooLarge(_))), "{r:?}");
        let r = metaimage::decode_metaimage("h.mha", mha("2000 2000 1000", comp).as_bytes(), None);
        assert!(matches!(r, Err(Error::Format(_))), "{r:?}");
    }
    // NIfTI: dims patched to 32767^3.
    let mut b = std::fs::read(data("tiny.nii")).unwrap();
    for d in 1..=3 {
        b[40 + 2 * d..42 + 2 * d].copy_from_slice(&32767i16.to_le_bytes());
    }
    assert!(is_format_error(&nifti::decode_nifti("h.nii", &b)));
    // .npy: shape patched to huge.
    let b = std::fs::read(data("tiny_c.npy")).unwrap();
    // Same header length: the padding absorbs the longer shape.
    let (from, to) = (b"(2, 3, 4), }       ", b"(9999, 99999, 4), }");
    let at = b.windows(from.len()).position(|w| w == from).unwrap();
    let mut s = b.clone();
    s[at..at + to.len()].copy_from_slice(to);
    assert!(is_format_error(&npy::decode_npy("h.npy", &s)));
    // DX: items far beyond the data.
    let s = std::fs::read_to_string(data("tiny.dx"))
        .unwrap()
        .replace("items 24", "items 4000000000")
        .replace("counts 4 3 2", "counts 2000 2000 1000");
    assert!(is_format_error(&dx::decode_dx("h.dx", s.as_bytes())));
}

#[test]
fn bad_headers_give_clear_errors() {
    let cases: [(&str, &str, &str); 8] = [
        ("NRRD0009\n", "newer", "a.nrrd"),
        ("PNG\n", "not a NRRD", "a.nrrd"),
        (
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2\nencoding: raw\n\n",
            "sizes",
            "a.nrrd",
        ),
        (
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 1 1 1\nspace directions: (1,1,0) (0,1,0) (0,0,1)\nendian: little\nencoding: raw\n\n0000",
            "not orthonormal",
            "a.nrrd",
        ),
        (
            "NRRD0004\ntype: complex\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n",
            "unknown NRRD type",
            "a.nrrd",
        ),
        (
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n0000",
            "endian",
            "a.nrrd",
        ),
        (
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nspacings: 0 1 1\nencoding: raw\n\n0",
            "spacing",
            "a.nrrd",
        ),
        (
            "NRRD0004\ntype: uchar\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n0",
            "twice",
            "a.nrrd",
        ),
    ];
    for (text, needle, name) in cases {
        let e = nrrd::decode_nrrd(name, text.as_bytes(), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle) && e.contains(name), "{text:?}: {e}");
    }
    let m = "ObjectType = Image\nNDims = 3\nDimSize = 1 1 1\nElementType = MET_FLOAT\n\
             TransformMatrix = 0.8 0.6 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n0000";
    let e = metaimage::decode_metaimage("r.mha", m.as_bytes(), None).unwrap_err();
    assert!(
        e.to_string().contains("r.mha") && e.to_string().contains("not orthonormal"),
        "{e}"
    );
    let e = metaimage::decode_metaimage("r.mha", b"hello world", None).unwrap_err();
    assert!(e.to_string().contains("r.mha"), "{e}");
    // Wrong magic everywhere.
    assert!(is_format_error(&nifti::decode_nifti("x.nii", &[0u8; 400])));
    assert!(is_format_error(&npy::decode_npy("x.npy", b"NUMPY nope")));
    assert!(is_format_error(&npy::decode_npz("x.npz", b"PK nope", None)));
    assert!(is_format_error(&inv3::decode_inv3("x.inv3", b"not gzip")));
    assert!(is_format_error(&dx::decode_dx("x.dx", b"# nothing\n")));
    // A missing file names itself.
    let e = read(Path::new("/nonexistent/dir/file.nrrd")).unwrap_err();
    assert!(matches!(e, Error::Io(_)) && e.to_string().contains("/nonexistent/dir/file.nrrd"));
}

#[test]
fn nrrd_skips_and_options() {
    let dir = tempfile::tempdir().unwrap();
    let vals: Vec<u8> = (0..24).map(|i| i as u8).collect();
    let want = |vol: &SampledVolume| {
        assert_eq!(vol.dims(), [4, 3, 2]);
        let got: Vec<f32> = vol.data().iter().copied().collect();
        assert_eq!(got, (0..24).map(|i| i as f32).collect::<Vec<_>>());
    };
    let head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\n";
    // byte skip -1: the data are the last bytes of the file.
    let mut b = format!("{head}encoding: raw\nbyte skip: -1\nspacings: 1 2 1\n\n").into_bytes();
    b.extend_from_slice(b"junk before the data");
    b.extend_from_slice(&vals);
    let vol = nrrd::decode_nrrd("s.nrrd", &b, None).unwrap();
    want(&vol);
    assert_transform(&vol, [1.0, 2.0, 1.0], [0.0; 3]);
    // byte skip after gzip decompression.
    let mut raw = vec![9u8; 5];
    raw.extend_from_slice(&vals);
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    std::io::Write::write_all(&mut e, &raw).unwrap();
    let mut b = format!("{head}encoding: gzip\nbyte skip: 5\n\n").into_bytes();
    b.extend_from_slice(&e.finish().unwrap());
    want(&nrrd::decode_nrrd("s.nrrd", &b, None).unwrap());
    // line skip in a detached data file, resolved beside the header.
    let mut d = b"line one\nline two\n".to_vec();
    d.extend_from_slice(&vals);
    std::fs::write(dir.path().join("s.dat"), &d).unwrap();
    let h = dir.path().join("s.nhdr");
    std::fs::write(
        &h,
        format!("{head}encoding: raw\nline skip: 2\ndata file: s.dat\n"),
    )
    .unwrap();
    want(&read(&h).unwrap());
    // A missing data file is an i/o error naming it.
    std::fs::write(&h, format!("{head}encoding: raw\ndata file: gone.raw\n")).unwrap();
    let e = read(&h).unwrap_err();
    assert!(
        matches!(e, Error::Io(_)) && e.to_string().contains("gone.raw"),
        "{e}"
    );
    // Without a directory a data file cannot be found.
    let r = nrrd::decode_nrrd(
        "s.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\ndata file: x\n",
        None,
    );
    assert!(matches!(r, Err(Error::Format(_))));
    // Upper-case extensions dispatch too.
    let up = dir.path().join("UP.NRRD");
    write_volume(&up, &small_positive_volume(), &WriteOptions::default()).unwrap();
    same_volume(&small_positive_volume(), &read(&up).unwrap());
    assert_eq!(
        Format::from_path(Path::new("a/b.NII.GZ")),
        Some(Format::Nifti)
    );
}

#[test]
fn metaimage_header_size_ascii_and_aliases() {
    let dir = tempfile::tempdir().unwrap();
    let vals: Vec<u8> = (0..24).map(|i| i as u8).collect();
    let want = |vol: &SampledVolume| {
        let got: Vec<f32> = vol.data().iter().copied().collect();
        assert_eq!(got, (0..24).map(|i| i as f32).collect::<Vec<_>>());
    };
    let head = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_UCHAR\n";
    for (hs, prefix) in [("-1", &b"some header of any length"[..]), ("3", b"abc")] {
        let mut d = prefix.to_vec();
        d.extend_from_slice(&vals);
        std::fs::write(dir.path().join("m.raw"), &d).unwrap();
        let h = dir.path().join("m.mhd");
        std::fs::write(
            &h,
            format!("{head}HeaderSize = {hs}\nElementSize = 2 3 4\nPosition = 1 1 1\nElementDataFile = m.raw\n"),
        )
        .unwrap();
        let vol = read(&h).unwrap();
        want(&vol);
        assert_transform(&vol, [2.0, 3.0, 4.0], [1.0; 3]);
    }
    let text: Vec<String> = (0..24).map(|i| i.to_string()).collect();
    let a = format!(
        "{head}BinaryData = False\nElementDataFile = LOCAL\n{}\n",
        text.join(" ")
    );
    want(&metaimage::decode_metaimage("a.mha", a.as_bytes(), None).unwrap());
    let r = metaimage::decode_metaimage(
        "a.mha",
        format!("{head}ElementNumberOfChannels = 3\nElementDataFile = LOCAL\n").as_bytes(),
        None,
    );
    assert!(matches!(r, Err(Error::Unsupported(_))));
}

#[test]
fn npy_misaligned_buffer_is_read() {
    // The same file one byte off any alignment: the crate's view refuses it, the
    // reader then reads it (its size already checked).
    for file in ["tiny_c.npy", "tiny_be.npy", "tiny_f.npy"] {
        let b = std::fs::read(data(file)).unwrap();
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(&b);
        let a = npy::decode_npy(file, &b).unwrap();
        let s = npy::decode_npy(file, &shifted[1..]).unwrap();
        same_volume(&a, &s);
    }
}

#[test]
fn unsupported_features_are_reported() {
    let unsupported = |r: Result<SampledVolume>| {
        let e = r.unwrap_err();
        assert!(matches!(e, Error::Unsupported(_)), "{e}");
    };
    // DX: a sheared grid is an error naming the field.
    let dx = std::fs::read_to_string(data("tiny.dx")).unwrap();
    let e = dx::decode_dx(
        "r.dx",
        dx.replace("delta 0.1 0 0", "delta 0.1 0.1 0").as_bytes(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("not orthonormal"), "{e}");
    // DX: binary data, cell-centred data.
    let dx = std::fs::read_to_string(data("tiny.dx")).unwrap();
    unsupported(dx::decode_dx(
        "b.dx",
        dx.replace(
            "rank 0 items 24 data follows",
            "rank 0 items 24 binary data follows",
        )
        .as_bytes(),
    ));
    unsupported(dx::decode_dx(
        "c.dx",
        dx.replace(
            "\"positions\"\nobject \"tiny\"",
            "\"connections\"\nobject \"tiny\"",
        )
        .as_bytes(),
    ));
    // NIfTI: a 4-D series, a .hdr/.img header, an unsupported datatype.
    let nii = std::fs::read(data("tiny.nii")).unwrap();
    let mut b = nii.clone();
    b[40..42].copy_from_slice(&4i16.to_le_bytes());
    b[48..50].copy_from_slice(&2i16.to_le_bytes());
    unsupported(nifti::decode_nifti("s.nii", &b));
    let mut b = nii.clone();
    b[344..348].copy_from_slice(b"ni1\0");
    unsupported(nifti::decode_nifti("s.nii", &b));
    let mut b = nii.clone();
    b[70..72].copy_from_slice(&32i16.to_le_bytes()); // complex64
    b[72..74].copy_from_slice(&64i16.to_le_bytes());
    unsupported(nifti::decode_nifti("s.nii", &b));
    // bitpix not matching the datatype is malformed.
    let mut b = nii.clone();
    b[72..74].copy_from_slice(&8i16.to_le_bytes());
    assert!(is_format_error(&nifti::decode_nifti("s.nii", &b)));
    // NRRD: 2-D, bzip2.
    unsupported(nrrd::decode_nrrd(
        "t.nrrd",
        b"NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 2\nencoding: raw\n\n0000",
        None,
    ));
    unsupported(nrrd::decode_nrrd(
        "t.nrrd",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: bzip2\n\n0",
        None,
    ));
    // .npy: a 2-D array is malformed for a volume reader; bool is unsupported.
    let b = std::fs::read(data("tiny_c.npy")).unwrap();
    let mut m = b.clone();
    let at = m.windows(9).position(|w| w == b"(2, 3, 4)").unwrap();
    m[at..at + 9].copy_from_slice(b"(6, 4)   ");
    assert!(is_format_error(&npy::decode_npy("m.npy", &m)));
    let mut m = b.clone();
    let at = m.windows(3).position(|w| w == b"<f4").unwrap();
    m[at..at + 3].copy_from_slice(b"|b1");
    unsupported(npy::decode_npy("m.npy", &m));
}

// ---------------------------------------------------------------------------------
// .btv

fn random_bt(cubes: [usize; 3], refinement: usize, seed: u64, p: Precision) -> BtVolume {
    let n = LatticeDims { cubes }.len();
    let mut rng = Rng(seed);
    let ord = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let t = WorldTransform {
        origin: [1.0, -2.0, 0.5],
        spacing: [0.5, 0.25, 2.0],
        ..Default::default()
    };
    BtVolume::from_lattice(cubes, refinement, ord, t, p).unwrap()
}

/// A smooth BT Volume with structure: many cubes are far from any iso window.
fn smooth_bt(p: Precision) -> BtVolume {
    let vol = marschner_lobb_volume(17);
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    convolve(
        &vol,
        &filter,
        &ConvolveOptions {
            precision: p,
            ..ConvolveOptions::default()
        },
    )
    .unwrap()
}

fn meta() -> BtvMeta {
    BtvMeta {
        kernel: "catmull-rom".into(),
        fit_mode: "least-squares".into(),
        kernel_error: Some(KernelError {
            max_abs: 1e-3,
            rms: 2e-4,
            peak: 1.0,
        }),
        source: "tests/io.rs: Marschner-Lobb 17^3 — ünïcödé".into(),
    }
}

fn same_bt(a: &BtVolume, b: &BtVolume) {
    assert_eq!(a.dims(), b.dims());
    assert_eq!(a.refinement(), b.refinement());
    assert_eq!(a.transform(), b.transform());
    assert_eq!(a.ordinates().unwrap(), b.ordinates().unwrap());
    assert_eq!(a.cube_ranges().unwrap(), b.cube_ranges().unwrap());
    assert_eq!(a.macrocell_size(), b.macrocell_size());
    assert_eq!(a.macro_ranges(), b.macro_ranges());
}

#[test]
fn btv_round_trip_f32_is_identical() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.btv");
    for (cubes, r) in [([1, 1, 1], 1), ([3, 5, 2], 2), ([9, 8, 17], 1)] {
        let bt = random_bt(cubes, r, 5, Precision::F32);
        save_btv(&p, &bt, &meta(), &SaveOptions::default()).unwrap();
        let (back, m) = load_btv(&p).unwrap();
        same_bt(&bt, &back);
        assert_eq!(m, meta());
    }
    // Metadata without a kernel error, empty strings.
    let bt = random_bt([2, 2, 2], 1, 6, Precision::F32);
    let (back, m) =
        decode(&encode(&bt, &BtvMeta::default(), &SaveOptions::default()).unwrap()).unwrap();
    same_bt(&bt, &back);
    assert_eq!(m, BtvMeta::default());
}

#[test]
fn btv_round_trip_f16() {
    // An f16 volume round-trips bit for bit.
    let bt16 = random_bt([4, 3, 5], 1, 7, Precision::F16);
    let (back, _) = decode(&encode(&bt16, &meta(), &SaveOptions::default()).unwrap()).unwrap();
    same_bt(&bt16, &back);
    // An f32 volume saved as f16 is within 1e-3 of its value range.
    let bt = smooth_bt(Precision::F32);
    let opts = SaveOptions {
        precision: Some(Precision::F16),
        ..SaveOptions::default()
    };
    let bytes = encode(&bt, &meta(), &opts).unwrap();
    let full = encode(&bt, &meta(), &SaveOptions::default()).unwrap();
    assert!(bytes.len() < full.len() * 6 / 10);
    let (back, _) = decode(&bytes).unwrap();
    assert_eq!(back.ordinates().unwrap().precision(), Precision::F16);
    let r = bt.value_range();
    let tol = 1e-3 * (r[1] - r[0]) as f64;
    for i in 0..bt.ordinates().unwrap().len() {
        let d = (bt.ordinates().unwrap().get(i) - back.ordinates().unwrap().get(i)).abs();
        assert!(d <= tol, "ordinate {i}: {d} > {tol}");
    }
}

#[test]
fn btv_meta_from_filter_round_trips() {
    let filter = BtFilter::new(Kernel::CubicBSpline, FilterOptions::LEAST_SQUARES).unwrap();
    let vol = random_volume([5, 4, 3], 11);
    let bt = convolve(&vol, &filter, &ConvolveOptions::default()).unwrap();
    let m = BtvMeta::from_filter(&filter, "random 5x4x3");
    assert_eq!(m.kernel, "cubic-bspline");
    assert_eq!(m.fit_mode, "least-squares");
    assert_eq!(m.kernel_error, Some(filter.error()));
    let (back, m2) = decode(&encode(&bt, &m, &SaveOptions::default()).unwrap()).unwrap();
    same_bt(&bt, &back);
    assert_eq!(m, m2);
}

/// Checks a culled load against the original: kept cubes identical, culled cubes'
/// ranges still outside the window, the same surfaces at iso levels in the window.
fn check_culled(orig: &BtVolume, back: &BtVolume, w: CullWindow) -> (usize, usize) {
    let dims = orig.dims();
    let c = dims.cubes;
    let p = dims.points();
    let (mut kept, mut culled) = (0, 0);
    for (i, r) in orig.cube_ranges().unwrap().iter().enumerate() {
        let cube = [i % c[0], (i / c[0]) % c[1], i / (c[0] * c[1])];
        let below = (r[1] as f64) < w.lo;
        let above = (r[0] as f64) > w.hi;
        let nr = back.cube_ranges().unwrap()[i];
        if below {
            assert!(
                (nr[1] as f64) < w.lo,
                "culled-below cube {cube:?} now {nr:?}"
            );
            culled += 1;
        } else if above {
            assert!(
                (nr[0] as f64) > w.hi,
                "culled-above cube {cube:?} now {nr:?}"
            );
            culled += 1;
        } else {
            kept += 1;
            for dz in 0..4 {
                for dy in 0..4 {
                    for dx in 0..4 {
                        let idx = (3 * cube[0] + dx)
                            + p[0] * ((3 * cube[1] + dy) + p[1] * (3 * cube[2] + dz));
                        assert_eq!(
                            orig.ordinates().unwrap().get(idx).to_bits(),
                            back.ordinates().unwrap().get(idx).to_bits(),
                            "kept cube {cube:?} differs"
                        );
                    }
                }
            }
        }
    }
    // Same active tetrahedra and the same side of every iso level in the window.
    let isos: Vec<f64> = (0..5)
        .map(|k| w.lo + (w.hi - w.lo) * k as f64 / 4.0)
        .collect();
    assert_eq!(
        orig.count_active_tets(&isos).unwrap(),
        back.count_active_tets(&isos).unwrap()
    );
    let mut rng = Rng(99);
    let ext = orig.extent_voxels();
    for _ in 0..4000 {
        let q = [rng.f64() * ext[0], rng.f64() * ext[1], rng.f64() * ext[2]];
        let (a, b) = (orig.value_voxel(q), back.value_voxel(q));
        for &t in &isos {
            assert_eq!(a < t, b < t, "side of iso {t} differs at {q:?}: {a} vs {b}");
        }
        if (w.lo..=w.hi).contains(&a) {
            assert!(
                (a - b).abs() < 1e-12,
                "value in the window changed at {q:?}"
            );
        }
    }
    (kept, culled)
}

#[test]
fn btv_culled_window_keeps_every_surface_in_the_window() {
    for prec in [Precision::F32, Precision::F16] {
        let bt = smooth_bt(prec);
        let w = CullWindow { lo: 0.45, hi: 0.55 };
        let opts = SaveOptions {
            cull: Some(w),
            ..SaveOptions::default()
        };
        let bytes = encode(&bt, &meta(), &opts).unwrap();
        let full = encode(&bt, &meta(), &SaveOptions::default()).unwrap();
        let (back, m) = decode(&bytes).unwrap();
        assert_eq!(m, meta());
        let (kept, culled) = check_culled(&bt, &back, w);
        assert!(kept > 0 && culled > kept, "kept {kept}, culled {culled}");
        assert!(
            bytes.len() < full.len() * 3 / 4,
            "{} vs {}",
            bytes.len(),
            full.len()
        );
        // A window covering everything stores everything.
        let all = SaveOptions {
            cull: Some(CullWindow {
                lo: -10.0,
                hi: 10.0,
            }),
            ..SaveOptions::default()
        };
        let (back, _) = decode(&encode(&bt, &meta(), &all).unwrap()).unwrap();
        same_bt(&bt, &back);
    }
}

#[test]
fn btv_flat_threshold_is_lossy_but_bounded() {
    let bt = smooth_bt(Precision::F32);
    // The median cube range: about half the cubes are flat.
    let mut widths: Vec<f32> = bt
        .cube_ranges()
        .unwrap()
        .iter()
        .map(|r| r[1] - r[0])
        .collect();
    widths.sort_by(f32::total_cmp);
    let t = widths[widths.len() / 2];
    let opts = SaveOptions {
        flat_threshold: Some(t),
        ..SaveOptions::default()
    };
    let bytes = encode(&bt, &meta(), &opts).unwrap();
    let full = encode(&bt, &meta(), &SaveOptions::default()).unwrap();
    assert!(bytes.len() < full.len());
    let (back, _) = decode(&bytes).unwrap();
    let c = bt.dims().cubes;
    let p = bt.dims().points();
    let mut flat = 0;
    for (i, r) in bt.cube_ranges().unwrap().iter().enumerate() {
        let cube = [i % c[0], (i / c[0]) % c[1], i / (c[0] * c[1])];
        let is_flat = r[1] - r[0] < t;
        flat += usize::from(is_flat);
        let mut mean = 0.0;
        for dz in 0..4 {
            for dy in 0..4 {
                for dx in 0..4 {
                    let idx = (3 * cube[0] + dx)
                        + p[0] * ((3 * cube[1] + dy) + p[1] * (3 * cube[2] + dz));
                    let (a, b) = (
                        bt.ordinates().unwrap().get(idx),
                        back.ordinates().unwrap().get(idx),
                    );
                    mean += a / 64.0;
                    if is_flat {
                        // Own mean, a neighbour's, or the exact value: within 2 t.
                        assert!((a - b).abs() < 2.0 * t as f64);
                    } else {
                        assert_eq!(a, b);
                    }
                }
            }
        }
        if is_flat {
            // Points only this flat cube holds carry its mean: the centre (1..3)^3
            // block is shared with no other cube.
            let idx = (3 * cube[0] + 1) + p[0] * ((3 * cube[1] + 1) + p[1] * (3 * cube[2] + 1));
            assert!((back.ordinates().unwrap().get(idx) - mean).abs() < 1e-6);
        }
    }
    assert!(flat > 0);
    // Window and threshold together, in f16.
    let opts = SaveOptions {
        precision: Some(Precision::F16),
        cull: Some(CullWindow { lo: 0.3, hi: 0.7 }),
        flat_threshold: Some(0.001),
    };
    let (back, _) = decode(&encode(&bt, &meta(), &opts).unwrap()).unwrap();
    assert_eq!(back.ordinates().unwrap().precision(), Precision::F16);
    // Invalid options.
    for bad in [
        SaveOptions {
            cull: Some(CullWindow { lo: 1.0, hi: 0.0 }),
            ..SaveOptions::default()
        },
        SaveOptions {
            cull: Some(CullWindow {
                lo: f64::NAN,
                hi: 0.0,
            }),
            ..SaveOptions::default()
        },
        SaveOptions {
            flat_threshold: Some(-1.0),
            ..SaveOptions::default()
        },
    ] {
        assert!(matches!(
            encode(&bt, &meta(), &bad),
            Err(Error::InvalidArgument(_))
        ));
    }
}

/// Recomputes the header checksum after a header field was patched.
fn fix_header_crc(b: &mut [u8]) {
    let meta_len = u32::from_le_bytes(b[52..56].try_into().unwrap()) as usize;
    let end = FIXED_HEADER_BYTES + meta_len;
    let crc = crc32fast::hash(&b[..end]);
    b[end..end + 4].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn btv_malformed_bytes_are_errors() {
    let bt = random_bt([2, 3, 2], 1, 8, Precision::F32);
    let culled_src = smooth_bt(Precision::F16);
    let small_culled = {
        // A small culled file: a 3x3x3 corner of a linear ramp.
        let cubes = [3, 3, 3];
        let d = LatticeDims { cubes };
        let p = d.points();
        let ord: Vec<f32> = (0..d.len()).map(|i| (i % p[0]) as f32 / 9.0).collect();
        BtVolume::from_lattice(cubes, 1, ord, WorldTransform::default(), Precision::F32).unwrap()
    };
    let files = [
        encode(&bt, &meta(), &SaveOptions::default()).unwrap(),
        encode(
            &small_culled,
            &meta(),
            &SaveOptions {
                cull: Some(CullWindow { lo: 0.4, hi: 0.5 }),
                flat_threshold: Some(0.01),
                ..SaveOptions::default()
            },
        )
        .unwrap(),
    ];
    assert!(decode(&files[1]).is_ok());
    for bytes in &files {
        for n in 0..bytes.len() {
            let r = decode(&bytes[..n]);
            assert!(
                is_format_error(&r),
                "truncation at {n}: {:?}",
                r.map(|_| ())
            );
        }
        let mut rng = Rng(2024);
        let mut m = bytes.clone();
        for _ in 0..2000 {
            let bit = (rng.next_u64() as usize) % (m.len() * 8);
            m[bit / 8] ^= 1 << (bit % 8);
            let r = decode(&m);
            assert!(is_format_error(&r), "bit flip {bit} accepted");
            m[bit / 8] ^= 1 << (bit % 8);
        }
    }
    // Bigger culled file: random flips still all rejected.
    let big = encode(
        &culled_src,
        &meta(),
        &SaveOptions {
            cull: Some(CullWindow { lo: 0.4, hi: 0.6 }),
            ..SaveOptions::default()
        },
    )
    .unwrap();
    assert_eq!(flip_bits(&big, 200, 77, decode), 200);

    let good = &files[0];
    // Wrong magic.
    let mut b = good.clone();
    b[0] = b'X';
    let e = decode(&b).unwrap_err();
    assert!(matches!(e, Error::Format(_)) && e.to_string().contains("magic"));
    // Future version: a clear error even with a valid checksum.
    let mut b = good.clone();
    b[8..12].copy_from_slice(&3u32.to_le_bytes());
    fix_header_crc(&mut b);
    let e = decode(&b).unwrap_err();
    assert!(
        matches!(e, Error::Format(_)) && e.to_string().contains("newer"),
        "{e}"
    );
    // Huge declared sizes, with valid checksums: fail fast, no allocation.
    for (field, value) in [
        (16usize, 1u64 << 40),
        (16, u64::MAX),
        (24, 1 << 21),
        (128, u64::MAX),
        (136, u64::MAX),
        (144, 1 << 50),
    ] {
        let mut b = good.clone();
        b[field..field + 8].copy_from_slice(&value.to_le_bytes());
        fix_header_crc(&mut b);
        let t = std::time::Instant::now();
        let r = decode(&b);
        assert!(is_format_error(&r), "field {field} = {value}");
        assert!(t.elapsed().as_secs_f64() < 1.0);
    }
    // All cube counts at 1 << 20 (the lattice exceeds the limit).
    let mut b = good.clone();
    for f in [16, 24, 32] {
        b[f..f + 8].copy_from_slice(&(1u64 << 20).to_le_bytes());
    }
    fix_header_crc(&mut b);
    assert!(matches!(decode(&b), Err(Error::TooLarge(_))));
    // Metadata length beyond the file.
    let mut b = good.clone();
    b[52..56].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(is_format_error(&decode(&b)));
    // Empty and garbage input.
    assert!(is_format_error(&decode(&[])));
    assert!(is_format_error(&decode(&[0u8; 1000])));
}

#[test]
fn btv_atomic_save() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.btv");
    let a = random_bt([2, 2, 2], 1, 1, Precision::F32);
    let b = random_bt([3, 2, 1], 1, 2, Precision::F32);
    save_btv(&p, &a, &meta(), &SaveOptions::default()).unwrap();
    // Saving over an existing file replaces it.
    save_btv(&p, &b, &meta(), &SaveOptions::default()).unwrap();
    same_bt(&b, &load_btv(&p).unwrap().0);
    let before = std::fs::read(&p).unwrap();
    // A failing save (ordinates beyond f16) leaves the old file intact.
    let n = LatticeDims { cubes: [1, 1, 1] }.len();
    let big = BtVolume::from_lattice(
        [1, 1, 1],
        1,
        vec![1e6; n],
        WorldTransform::default(),
        Precision::F32,
    )
    .unwrap();
    let r = save_btv(
        &p,
        &big,
        &meta(),
        &SaveOptions {
            precision: Some(Precision::F16),
            ..SaveOptions::default()
        },
    );
    assert!(r.is_err());
    // So does one with invalid options and one into a missing directory.
    let bad = SaveOptions {
        flat_threshold: Some(f32::NAN),
        ..SaveOptions::default()
    };
    assert!(save_btv(&p, &a, &meta(), &bad).is_err());
    assert!(matches!(
        save_btv(
            dir.path().join("no/such/dir/v.btv"),
            &a,
            &meta(),
            &SaveOptions::default()
        ),
        Err(Error::Io(_))
    ));
    assert_eq!(std::fs::read(&p).unwrap(), before);
    no_temp_files(dir.path());
    // Load errors name the file.
    std::fs::write(&p, b"BTVOL\0\0\0garbage").unwrap();
    let e = load_btv(&p).unwrap_err().to_string();
    assert!(e.contains("v.btv"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random ramps with noise, random windows, both precisions: culled files load
    /// with kept cubes exact and culled cubes outside the window.
    #[test]
    fn btv_culled_round_trip_prop(
        cx in 1usize..5, cy in 1usize..5, cz in 1usize..4,
        seed in 0u64..1000,
        lo in 0.0f64..1.0, width in 0.0f64..0.5,
        f16 in any::<bool>(),
        flat in prop::option::of(0.001f32..0.05),
    ) {
        let cubes = [cx, cy, cz];
        let d = LatticeDims { cubes };
        let p = d.points();
        let mut rng = Rng(seed);
        let ord: Vec<f32> = (0..d.len())
            .map(|i| {
                let x = (i % p[0]) as f64 / (p[0] - 1).max(1) as f64;
                let z = (i / (p[0] * p[1])) as f64 / (p[2] - 1).max(1) as f64;
                (0.7 * x + 0.3 * z + 0.02 * rng.range(-1.0, 1.0)) as f32
            })
            .collect();
        let prec = if f16 { Precision::F16 } else { Precision::F32 };
        let bt = BtVolume::from_lattice(cubes, 1, ord, WorldTransform::default(), prec).unwrap();
        let w = CullWindow { lo, hi: lo + width };
        let opts = SaveOptions { cull: Some(w), flat_threshold: flat, precision: None };
        let (back, _) = decode(&encode(&bt, &BtvMeta::default(), &opts).unwrap()).unwrap();
        if flat.is_none() {
            check_culled(&bt, &back, w);
        } else {
            for (i, r) in bt.cube_ranges().unwrap().iter().enumerate() {
                let nr = back.cube_ranges().unwrap()[i];
                if (r[1] as f64) < w.lo { prop_assert!((nr[1] as f64) < w.lo); }
                if (r[0] as f64) > w.hi { prop_assert!((nr[0] as f64) > w.hi); }
            }
        }
    }

    /// Random byte edits of a valid file never panic and are always rejected.
    #[test]
    fn btv_random_edits_are_rejected(
        pos in any::<usize>(),
        x in 1u8..=255,
        cut in any::<usize>(),
        tail in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        let bt = random_bt([2, 1, 2], 1, 3, Precision::F16);
        let good = encode(&bt, &meta(), &SaveOptions::default()).unwrap();
        // One byte changed (a burst CRC32 always detects).
        let mut b = good.clone();
        let i = pos % b.len();
        b[i] ^= x;
        prop_assert!(is_format_error(&decode(&b)));
        // Cut anywhere and followed by garbage.
        let mut b = good[..cut % good.len()].to_vec();
        b.extend_from_slice(&tail);
        prop_assert!(b == good || is_format_error(&decode(&b)));
    }
}

// ---------------------------------------------------------------------------------
// Real volumes from Debian packages (scripts/install-deps.sh installs them)

fn real(path: &str, package: &str) -> Option<SampledVolume> {
    let p = Path::new(path);
    if !p.exists() {
        println!("skipped: {path} not installed (apt-get install {package})");
        return None;
    }
    Some(read(p).unwrap())
}

fn at(v: &SampledVolume, x: usize, y: usize, z: usize) -> f32 {
    v.data()[[z, y, x]]
}

#[test]
fn real_cranium_inv3() {
    let Some(v) = real(
        "/usr/share/doc/invesalius-examples/examples/Cranium.inv3",
        "invesalius-examples",
    ) else {
        return;
    };
    assert_eq!(v.dims(), [256, 256, 108]);
    assert_transform(&v, [0.9570312, 0.9570312, 1.5], [0.0; 3]);
    assert_eq!(v.range(), [-1024.0, 2986.0]);
    assert_eq!(at(&v, 0, 0, 0), -998.0);
    assert_eq!(at(&v, 128, 128, 54), 3.0);
    assert_eq!(at(&v, 85, 64, 21), 29.0);
    assert_eq!(at(&v, 128, 85, 54), 9.0);
    assert_eq!(at(&v, 255, 255, 107), -995.0);
}

#[test]
fn real_watermolecule_dx() {
    let Some(v) = real("/usr/share/dx/samples/data/watermolecule.dx", "dxsamples") else {
        return;
    };
    assert_eq!(v.dims(), [40, 60, 20]);
    assert_transform(&v, [0.1; 3], [-1.0, -3.0, -2.0]);
    assert_eq!(v.range(), [0.0, 9.63576]);
    assert_eq!(at(&v, 20, 30, 10), 0.908265);
    assert_eq!(at(&v, 13, 15, 4), 0.003091);
    assert_eq!(at(&v, 20, 20, 10), 0.073416);
    assert_eq!(at(&v, 21, 30, 10), 9.63576); // the maximum
}

/// Binary OpenDX in the same file (`msb ieee data 0`: big-endian floats after the
/// `end` line), as in dxsamples' imide potential; values checked against Python's
/// `struct` reading the same bytes.
#[test]
fn real_imide_potential_binary_dx() {
    let Some(v) = real("/usr/share/dx/samples/data/imide_potential.dx", "dxsamples") else {
        return;
    };
    assert_eq!(v.dims(), [23, 43, 48]);
    assert_transform(&v, [0.4; 3], [9.427, 8.383, 4.3]);
    assert_eq!(v.range(), [-0.08183, 52.19675]);
    assert_eq!(at(&v, 0, 0, 0), 0.00282);
    assert_eq!(at(&v, 11, 21, 24), 7.24084);
    assert_eq!(at(&v, 22, 42, 47), 0.00182);
    assert_eq!(at(&v, 5, 30, 10), -0.01731);
}

/// Binary DX made here: big- and little-endian, float and double, equal to the same
/// grid in ASCII; short, misplaced or unknown binary data are errors.
#[test]
fn binary_dx_matches_ascii_and_bad_binary_is_an_error() {
    let (nx, ny, nz) = (3usize, 2usize, 4usize);
    let vals: Vec<f64> = (0..nx * ny * nz).map(|i| i as f64 * 0.5 - 3.0).collect();
    let head = |kind: &str| {
        format!(
            "object 1 class gridpositions counts {nx} {ny} {nz}\norigin 0 0 0\n\
             delta 1 0 0\ndelta 0 1 0\ndelta 0 0 1\n\
             object 2 class array type {kind} rank 0 items {} ",
            nx * ny * nz
        )
    };
    let mut ascii = head("float") + "data follows\n";
    for v in &vals {
        ascii += &format!("{v}\n");
    }
    ascii += "object 3 class field\ncomponent \"positions\" value 1\ncomponent \"data\" value 2\n";
    let want = dx::decode_dx("a.dx", ascii.as_bytes()).unwrap();
    let field =
        "object 3 class field\ncomponent \"positions\" value 1\ncomponent \"data\" value 2\nend\n";
    for (kind, order, size) in [
        ("float", "msb", 4),
        ("float", "lsb", 4),
        ("double", "msb", 8),
    ] {
        let mut b = (head(kind) + &format!("{order} ieee data 5\n") + field).into_bytes();
        b.extend_from_slice(b"skip!");
        for &v in &vals {
            match (size, order) {
                (4, "msb") => b.extend_from_slice(&(v as f32).to_be_bytes()),
                (4, _) => b.extend_from_slice(&(v as f32).to_le_bytes()),
                _ => b.extend_from_slice(&v.to_be_bytes()),
            }
        }
        let got = dx::decode_dx("b.dx", &b).unwrap();
        assert_eq!(got.data(), want.data(), "{kind} {order}");
        // One byte short.
        let e = dx::decode_dx("b.dx", &b[..b.len() - 1]).unwrap_err();
        assert!(e.to_string().contains("binary"), "{e}");
    }
    let no_end = head("float") + "msb ieee data 0\n" + &field.replace("end\n", "");
    let e = dx::decode_dx("n.dx", no_end.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("no 'end' line"), "{e}");
    let odd = head("complex") + "msb ieee data 0\n" + field;
    let e = dx::decode_dx("c.dx", odd.as_bytes()).unwrap_err();
    assert!(matches!(e, Error::Unsupported(_)), "{e}");
}

#[test]
fn real_ch2_nifti() {
    let Some(v) = real("/usr/share/mricron/templates/ch2.nii.gz", "mricron-data") else {
        return;
    };
    assert_eq!(v.dims(), [181, 217, 181]);
    assert_transform(&v, [1.0; 3], [-90.0, -125.0, -71.0]);
    assert_eq!(v.range(), [0.0, 254.0]);
    assert_eq!(at(&v, 90, 108, 90), 33.0);
    assert_eq!(at(&v, 60, 54, 36), 92.0);
    assert_eq!(at(&v, 90, 72, 90), 41.0);
}

#[test]
fn real_volume_round_trips_through_nrrd_and_btv() {
    let Some(v) = real("/usr/share/dx/samples/data/watermolecule.dx", "dxsamples") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("water.nrrd");
    write_volume(
        &p,
        &v,
        &WriteOptions {
            compress: true,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    same_volume(&v, &read(&p).unwrap());
    let filter = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&v, &filter, &ConvolveOptions::default()).unwrap();
    let q = dir.path().join("water.btv");
    let m = BtvMeta::from_filter(&filter, "watermolecule.dx");
    let w = CullWindow { lo: 0.5, hi: 2.0 };
    save_btv(
        &q,
        &bt,
        &m,
        &SaveOptions {
            cull: Some(w),
            ..SaveOptions::default()
        },
    )
    .unwrap();
    let (back, m2) = load_btv(&q).unwrap();
    assert_eq!(m, m2);
    let (kept, culled) = check_culled(&bt, &back, w);
    assert!(culled > kept, "kept {kept} culled {culled}");
}

#[test]
fn detached_data_file_names_and_skips() {
    let dir = tempfile::tempdir().unwrap();
    let samples: Vec<u8> = (0..8).flat_map(|i| (i as f32).to_le_bytes()).collect();
    // A data file whose name merely starts with LIST is an ordinary file.
    std::fs::write(dir.path().join("LISTS.raw"), &samples).unwrap();
    let nrrd = |data_file: &str, skip: &str| {
        let p = dir.path().join("v.nhdr");
        std::fs::write(
            &p,
            format!(
                "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\
                 endian: little\n{skip}data file: {data_file}\n"
            ),
        )
        .unwrap();
        read(&p)
    };
    let v = nrrd("LISTS.raw", "").unwrap();
    assert_eq!(v.data()[[1, 1, 1]], 7.0);
    assert_eq!(
        nrrd("LISTS.raw", "byte skip: -1\n").unwrap().data()[[1, 1, 1]],
        7.0
    );
    for (file, want_unsupported) in [("LIST", true), ("v%03d.raw 1 10 1", true), ("", false)] {
        match nrrd(file, "") {
            Err(Error::Unsupported(m)) if want_unsupported => {
                assert!(m.contains("data file"), "{m}")
            }
            Err(Error::Format(m)) if !want_unsupported => {
                assert!(m.contains("names no file"), "{m}")
            }
            other => panic!("data file '{file}': {other:?}"),
        }
    }
    match nrrd("LISTS.raw", "byte skip: 4\n") {
        Err(Error::Format(m)) => assert!(m.contains("byte skip 4"), "{m}"),
        other => panic!("{other:?}"),
    }
    // MetaImage names its field in the same errors.
    let mhd = |data_file: &str, header_size: i64| {
        let p = dir.path().join("v.mhd");
        std::fs::write(
            &p,
            format!(
                "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_FLOAT\n\
                 HeaderSize = {header_size}\nElementDataFile = {data_file}\n"
            ),
        )
        .unwrap();
        read(&p)
    };
    assert_eq!(mhd("LISTS.raw", 0).unwrap().data()[[0, 0, 1]], 1.0);
    match mhd("slice%03d.raw 1 2 1", 0) {
        Err(Error::Unsupported(m)) => assert!(m.contains("ElementDataFile"), "{m}"),
        other => panic!("{other:?}"),
    }
    match mhd("LISTS.raw", 8) {
        Err(Error::Format(m)) => assert!(m.contains("HeaderSize 8"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn culled_files_refuse_the_levels_they_did_not_keep() {
    use btvol::mesh::{extract_mesh, MeshOptions};
    use btvol::render::{render_cpu, Camera, IsoLevel, RenderOptions};
    let bt = smooth_bt(Precision::F32);
    let [lo, hi] = bt.value_range();
    assert!(lo < 0.3 && hi > 0.7, "test volume spans [{lo}, {hi}]");
    let opts = SaveOptions {
        cull: Some(CullWindow { lo: 0.45, hi: 0.55 }),
        ..SaveOptions::default()
    };
    let (back, _) = decode(&encode(&bt, &meta(), &opts).unwrap()).unwrap();
    assert_eq!(back.kept_levels().window, Some([0.45, 0.55]));
    assert_eq!(
        bt.kept_levels().window,
        None,
        "a volume in memory keeps every level"
    );
    let (a, b) = back.world_bounds();
    let cam = Camera::framing(a, b, [1.0, 0.4, -0.7], [0.0, 0.0, 1.0], false, 40, 30);
    let level = |v| [IsoLevel::opaque(v, [0.8, 0.8, 0.8])];
    // Inside the window: as before.
    render_cpu(&back, &cam, &level(0.5), &RenderOptions::default()).unwrap();
    extract_mesh(&back, 0.5, &MeshOptions::default()).unwrap();
    // Outside: an error naming the window, from every consumer.
    let msg = |e: Error| {
        let m = e.to_string();
        assert!(matches!(e, Error::InvalidArgument(_)), "{m}");
        assert!(m.contains("[0.45, 0.55]"), "{m}");
        assert!(!m.contains("  "), "a run of spaces in {m:?}");
        m
    };
    msg(render_cpu(&back, &cam, &level(0.3), &RenderOptions::default()).unwrap_err());
    msg(extract_mesh(&back, 0.7, &MeshOptions::default()).unwrap_err());
    let mesh = extract_mesh(&back, 0.5, &MeshOptions::default()).unwrap();
    msg(btvol::sampling::sample_surface(&back, &mesh, 0.3, 10, 1).unwrap_err());
    // Saved again without a window, it keeps its window; a disjoint window is refused.
    let (again, _) = decode(&encode(&back, &meta(), &SaveOptions::default()).unwrap()).unwrap();
    assert_eq!(again.kept_levels().window, Some([0.45, 0.55]));
    let disjoint = SaveOptions {
        cull: Some(CullWindow { lo: 0.6, hi: 0.7 }),
        ..SaveOptions::default()
    };
    assert!(encode(&back, &meta(), &disjoint).is_err());
    // Flat culling: levels inside a flat-stored cube's range are refused, others kept.
    // The threshold is the 10th percentile of the cube ranges' widths.
    let mut widths: Vec<f32> = bt
        .cube_ranges()
        .unwrap()
        .iter()
        .map(|r| r[1] - r[0])
        .collect();
    widths.sort_by(f32::total_cmp);
    let flat = SaveOptions {
        flat_threshold: Some(widths[widths.len() / 10]),
        ..SaveOptions::default()
    };
    let (fb, _) = decode(&encode(&bt, &meta(), &flat).unwrap()).unwrap();
    let ranges = &fb.kept_levels().flat;
    assert!(!ranges.is_empty(), "no flat cubes");
    assert!(
        ranges.windows(2).all(|w| w[0][1] < w[1][0]),
        "sorted, disjoint"
    );
    let inside = 0.5 * (ranges[0][0] + ranges[0][1]) as f64;
    let m = extract_mesh(&fb, inside, &MeshOptions::default())
        .unwrap_err()
        .to_string();
    assert!(m.contains("flat") && !m.contains("  "), "{m}");
    assert!(encode(&fb, &meta(), &SaveOptions::default()).is_err());
    // The default iso level of a culled volume is one it kept.
    for v in [&back, &fb] {
        let t = btvol::iso::default_iso(v);
        assert!(v.check_isos([t]).is_ok(), "default iso {t}");
    }
}

/// Legacy `.vtk` structured points written by VTK's own writer (python3-vtk9), ASCII
/// and binary, in several scalar types: the samples, spacing and origin VTK wrote.
#[test]
fn legacy_vtk_files_written_by_vtk_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("w.py");
    std::fs::write(
        &script,
        r#"
import sys, vtk
types = {"short": vtk.vtkShortArray, "float": vtk.vtkFloatArray,
         "uchar": vtk.vtkUnsignedCharArray, "double": vtk.vtkDoubleArray}
for t, cls in types.items():
    img = vtk.vtkImageData()
    img.SetDimensions(5, 4, 3)
    img.SetSpacing(0.5, 1.25, 2.0)
    img.SetOrigin(-1.0, 2.0, 3.5)
    a = cls(); a.SetName("v"); a.SetNumberOfTuples(60)
    for i in range(60):
        a.SetTuple1(i, (i * 7) % 200 if t == "uchar" else i * 1.5 - 40)
    img.GetPointData().SetScalars(a)
    for mode in ("ascii", "binary"):
        w = vtk.vtkStructuredPointsWriter()
        w.SetInputData(img)
        w.SetFileName(f"{sys.argv[1]}/{t}_{mode}.vtk")
        if mode == "binary":
            w.SetFileTypeToBinary()
        w.Write()
"#,
    )
    .unwrap();
    let ok = std::process::Command::new("/usr/bin/python3")
        .arg(&script)
        .arg(dir.path())
        .status()
        .expect("python3 with python3-vtk9 (scripts/install-deps.sh)");
    assert!(
        ok.success(),
        "VTK's writer failed (python3-vtk9 is in install-deps)"
    );
    for t in ["short", "float", "uchar", "double"] {
        for mode in ["ascii", "binary"] {
            let path = dir.path().join(format!("{t}_{mode}.vtk"));
            let v = read(&path).unwrap();
            assert_eq!(v.dims(), [5, 4, 3], "{t} {mode}");
            assert_transform(&v, [0.5, 1.25, 2.0], [-1.0, 2.0, 3.5]);
            let got: Vec<f32> = v.data().iter().copied().collect();
            let want: Vec<f32> = (0..60)
                .map(|i| {
                    if t == "uchar" {
                        ((i * 7) % 200) as f32
                    } else {
                        i as f32 * 1.5 - 40.0
                    }
                })
                .map(|x| if t == "short" { x.trunc() } else { x })
                .collect();
            assert_eq!(got, want, "{t} {mode}");
        }
    }
    // Truncated data, other datasets and vectors are errors, never a panic.
    let full = std::fs::read(dir.path().join("float_binary.vtk")).unwrap();
    let data_at = full
        .windows(21)
        .position(|w| w == b"LOOKUP_TABLE default\n")
        .unwrap()
        + 21;
    // One byte short of the 60 floats, half the file, inside the header.
    for cut in [data_at + 4 * 60 - 1, full.len() / 2, 30] {
        assert!(
            vtk::decode_vtk("t.vtk", &full[..cut]).is_err(),
            "cut at {cut}"
        );
    }
    let text = String::from_utf8_lossy(&std::fs::read(dir.path().join("float_ascii.vtk")).unwrap())
        .into_owned();
    for (from, to, want) in [
        ("STRUCTURED_POINTS", "POLYDATA", "STRUCTURED_POINTS"),
        ("SCALARS v float", "VECTORS v float", "VECTORS"),
        (
            "SCALARS v float",
            "SCALARS v float 3",
            "more than one component",
        ),
        ("SPACING 0.5", "SPACING -0.5", "SPACING"),
        ("POINT_DATA 60", "POINT_DATA 61", "POINT_DATA"),
    ] {
        let e = vtk::decode_vtk("m.vtk", text.replacen(from, to, 1).as_bytes()).unwrap_err();
        assert!(e.to_string().contains(want), "{to}: {e}");
    }
}
