//! DICOM series: files written here with dicom-rs (CT with Rescale Slope/Intercept,
//! MR without, explicit and implicit VR), read back through `read_volume` and the
//! command line: slices sorted by position (not file name), values through the
//! Modality LUT, voxels where Image Position/Orientation (Patient) put them (flipped
//! axes reordered), and clear errors for what btvol cannot read as one volume.

use std::path::{Path, PathBuf};

use dicom_core::{DataElement, PrimitiveValue, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

use btvol::io::{read_volume, ReadOptions};
use btvol::{Error, SampledVolume};

/// A slice to write: geometry, pixels (stored values, row-major) and tags.
#[derive(Clone)]
struct SliceSpec {
    series: String,
    instance: u32,
    rows: usize,
    columns: usize,
    /// Row spacing, column spacing (DICOM's order).
    pixel_spacing: [f64; 2],
    orientation: [f64; 6],
    position: [f64; 3],
    stored: Vec<i16>,
    rescale: Option<(f64, f64)>,
    implicit_vr: bool,
    frames: Option<u32>,
}

fn ds(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join("\\")
}

fn write_slice(path: &Path, s: &SliceSpec) {
    let sop = format!(
        "1.2.826.0.1.3680043.2.1125.{}.{}",
        s.series.len(),
        s.instance
    );
    let mut obj = InMemDicomObject::new_empty();
    let mut put = |tag, vr, v: PrimitiveValue| obj.put(DataElement::new(tag, vr, v));
    put(tags::SOP_CLASS_UID, VR::UI, uids::CT_IMAGE_STORAGE.into());
    put(tags::SOP_INSTANCE_UID, VR::UI, sop.as_str().into());
    put(tags::MODALITY, VR::CS, "CT".into());
    put(tags::SERIES_INSTANCE_UID, VR::UI, s.series.as_str().into());
    put(
        tags::SERIES_DESCRIPTION,
        VR::LO,
        format!("series {}", s.series).as_str().into(),
    );
    put(
        tags::INSTANCE_NUMBER,
        VR::IS,
        format!("{}", s.instance).as_str().into(),
    );
    put(
        tags::IMAGE_POSITION_PATIENT,
        VR::DS,
        ds(&s.position).as_str().into(),
    );
    put(
        tags::IMAGE_ORIENTATION_PATIENT,
        VR::DS,
        ds(&s.orientation).as_str().into(),
    );
    put(
        tags::PIXEL_SPACING,
        VR::DS,
        ds(&s.pixel_spacing).as_str().into(),
    );
    put(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
    put(
        tags::PHOTOMETRIC_INTERPRETATION,
        VR::CS,
        "MONOCHROME2".into(),
    );
    put(tags::ROWS, VR::US, PrimitiveValue::from(s.rows as u16));
    put(
        tags::COLUMNS,
        VR::US,
        PrimitiveValue::from(s.columns as u16),
    );
    put(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16));
    put(tags::BITS_STORED, VR::US, PrimitiveValue::from(16u16));
    put(tags::HIGH_BIT, VR::US, PrimitiveValue::from(15u16));
    put(
        tags::PIXEL_REPRESENTATION,
        VR::US,
        PrimitiveValue::from(1u16),
    );
    if let Some(frames) = s.frames {
        put(
            tags::NUMBER_OF_FRAMES,
            VR::IS,
            format!("{frames}").as_str().into(),
        );
    }
    if let Some((slope, intercept)) = s.rescale {
        put(tags::RESCALE_SLOPE, VR::DS, ds(&[slope]).as_str().into());
        put(
            tags::RESCALE_INTERCEPT,
            VR::DS,
            ds(&[intercept]).as_str().into(),
        );
    }
    let words: Vec<u16> = s.stored.iter().map(|&v| v as u16).collect();
    put(tags::PIXEL_DATA, VR::OW, PrimitiveValue::U16(words.into()));
    let ts = if s.implicit_vr {
        uids::IMPLICIT_VR_LITTLE_ENDIAN
    } else {
        uids::EXPLICIT_VR_LITTLE_ENDIAN
    };
    let file = obj
        .with_meta(
            FileMetaTableBuilder::new()
                .transfer_syntax(ts)
                .media_storage_sop_class_uid(uids::CT_IMAGE_STORAGE)
                .media_storage_sop_instance_uid(sop.as_str()),
        )
        .unwrap();
    file.write_to_file(path).unwrap();
}

/// Hounsfield units of the test field at a world point (mm, LPS): a ball of bone in
/// water, with a ramp so that every voxel differs.
fn hu(p: [f64; 3]) -> f64 {
    let d = ((p[0] + 4.0).powi(2) + (p[1] - 22.0).powi(2) + (p[2] - 40.0).powi(2)).sqrt();
    let ball = if d < 3.0 { 1000.0 } else { 0.0 };
    (ball + 2.0 * p[0] - 3.0 * p[1] + 5.0 * p[2]).round()
}

/// A CT series of `n` slices of 20 x 16 pixels, one file per slice; world of pixel
/// (column i, row j) of slice k: `origin + i * r * 0.5 + j * c * 0.75 + k * step`.
fn ct_series(
    series: &str,
    r: [f64; 3],
    c: [f64; 3],
    origin: [f64; 3],
    step: [f64; 3],
    n: usize,
) -> Vec<SliceSpec> {
    let (rows, columns) = (16, 20);
    (0..n)
        .map(|k| {
            let position: [f64; 3] = std::array::from_fn(|a| origin[a] + k as f64 * step[a]);
            let mut stored = Vec::with_capacity(rows * columns);
            for j in 0..rows {
                for i in 0..columns {
                    let p: [f64; 3] = std::array::from_fn(|a| {
                        position[a] + i as f64 * 0.5 * r[a] + j as f64 * 0.75 * c[a]
                    });
                    stored.push(((hu(p) + 1024.0) / 2.0).round() as i16);
                }
            }
            SliceSpec {
                series: series.to_string(),
                instance: k as u32 + 1,
                rows,
                columns,
                pixel_spacing: [0.75, 0.5],
                orientation: [r[0], r[1], r[2], c[0], c[1], c[2]],
                position,
                stored,
                rescale: Some((2.0, -1024.0)),
                implicit_vr: k % 2 == 1,
                frames: None,
            }
        })
        .collect()
}

/// Writes the slices into `dir` with names that do not follow their order.
fn write_series(dir: &Path, slices: &[SliceSpec], prefix: &str) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    let n = slices.len();
    slices
        .iter()
        .enumerate()
        .map(|(k, s)| {
            // A scrambled order: 11k + 3 mod n is a permutation for n < 11 and n = 12.
            assert!(!n.is_multiple_of(11));
            let p = dir.join(format!("{prefix}{:03}.dcm", (11 * k + 3) % n));
            write_slice(&p, s);
            p
        })
        .collect()
}

/// Every voxel of `v` equals `field` at its world position within `tol`.
fn assert_matches(v: &SampledVolume, field: fn([f64; 3]) -> f64, tol: f64, what: &str) {
    let t = v.transform();
    let d = v.dims();
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let p: [f64; 3] =
                    std::array::from_fn(|a| t.origin[a] + [x, y, z][a] as f64 * t.spacing[a]);
                let (got, want) = (f64::from(v.data()[[z, y, x]]), field(p));
                assert!(
                    (got - want).abs() <= tol,
                    "{what}: voxel ({x}, {y}, {z}) at {p:?}: {got}, field {want}"
                );
            }
        }
    }
}

/// [`hu`] as stored ((hu + 1024) / 2 rounded) and rescaled (x 2 - 1024): within 1 HU.
fn assert_matches_field(v: &SampledVolume) {
    assert_matches(v, hu, 1.0, "dicom-rs series");
}

const AXIAL: ([f64; 3], [f64; 3]) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);

#[test]
fn a_ct_series_is_sorted_rescaled_and_placed() {
    let dir = tempfile::tempdir().unwrap();
    let series = ct_series(
        "1.2.3.1",
        AXIAL.0,
        AXIAL.1,
        [-10.0, 20.0, 30.0],
        [0.0, 0.0, 2.5],
        12,
    );
    let files = write_series(dir.path(), &series, "IM");
    std::fs::write(dir.path().join("README.txt"), "not DICOM").unwrap();
    let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
    assert_eq!(v.dims(), [20, 16, 12]);
    let t = v.transform();
    assert_eq!(t.spacing, [0.5, 0.75, 2.5]);
    assert_eq!(t.origin, [-10.0, 20.0, 30.0]);
    assert_matches_field(&v);
    // One file of the series reads the whole series, the same volume.
    let w = read_volume(&files[5], &ReadOptions::default()).unwrap();
    assert_eq!(w.data(), v.data());
    // Feet first (positions decreasing with the instance number): the same volume.
    let dir2 = tempfile::tempdir().unwrap();
    let mut reversed = ct_series(
        "1.2.3.2",
        AXIAL.0,
        AXIAL.1,
        [-10.0, 20.0, 57.5],
        [0.0, 0.0, -2.5],
        12,
    );
    for (k, s) in reversed.iter_mut().enumerate() {
        s.instance = k as u32 + 1;
    }
    write_series(dir2.path(), &reversed, "");
    let r = read_volume(dir2.path(), &ReadOptions::default()).unwrap();
    assert_eq!(r.transform().origin, [-10.0, 20.0, 30.0]);
    assert_eq!(r.data(), v.data());
}

#[test]
fn flipped_and_permuted_orientations_are_placed() {
    // Rows along -x, columns along -y (normal +z); and a sagittal-like stack whose
    // rows run along y, columns along -z, slices along +x (normal r x c = -x: sorted
    // by position along it, placed increasing in x).
    for (r, c, step) in [
        ([-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.5]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.25, 0.0, 0.0]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        write_series(
            dir.path(),
            &ct_series("1.2.3.3", r, c, [5.0, 30.0, 45.0], step, 10),
            "s",
        );
        let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
        let t = v.transform();
        assert!(t.spacing.iter().all(|&s| s > 0.0));
        assert_matches_field(&v);
        let n = v.dims().iter().product::<usize>();
        assert_eq!(n, 20 * 16 * 10);
    }
}

/// `e` is an `Unsupported` error whose message says `what`.
fn assert_unsupported(e: &Error, what: &str) {
    assert!(
        matches!(e, Error::Unsupported(_)) && e.to_string().contains(what),
        "{e}"
    );
}

fn read_err(dir: &Path) -> Error {
    read_volume(dir, &ReadOptions::default()).unwrap_err()
}

#[test]
fn series_btvol_cannot_read_as_one_volume_are_clear_errors() {
    let base = || {
        ct_series(
            "1.2.3.9",
            AXIAL.0,
            AXIAL.1,
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 2.0],
            8,
        )
    };
    // A missing slice.
    let dir = tempfile::tempdir().unwrap();
    let mut s = base();
    s.remove(4);
    write_series(dir.path(), &s, "");
    let e = read_err(dir.path()).to_string();
    assert!(
        e.contains("not evenly spaced") && e.contains("missing slice"),
        "{e}"
    );
    // Two slices at one position (two acquisitions).
    let dir = tempfile::tempdir().unwrap();
    let mut s = base();
    s[3].position = s[2].position;
    write_series(dir.path(), &s, "");
    let e = read_err(dir.path()).to_string();
    assert!(e.contains("same position"), "{e}");
    // Two series: listed; one file of either reads that one.
    let dir = tempfile::tempdir().unwrap();
    write_series(dir.path(), &base(), "a");
    let other = ct_series(
        "1.2.3.10",
        AXIAL.0,
        AXIAL.1,
        [0.0, 0.0, 100.0],
        [0.0, 0.0, 1.0],
        5,
    );
    let other_files = write_series(dir.path(), &other, "b");
    let e = read_err(dir.path());
    assert!(matches!(e, Error::InvalidArgument(_)), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("2 series") && e.contains("1.2.3.9") && e.contains("1.2.3.10"),
        "{e}"
    );
    assert!(
        e.contains("8 files") && e.contains("5 files") && e.contains("give one file"),
        "{e}"
    );
    let v = read_volume(&other_files[0], &ReadOptions::default()).unwrap();
    assert_eq!(v.dims(), [20, 16, 5]);
    let dir = tempfile::tempdir().unwrap();
    let (cs, sn) = (0.5f64.cos(), 0.5f64.sin());
    write_series(
        dir.path(),
        &ct_series(
            "1.2.3.11",
            [cs, sn, 0.0],
            [-sn, cs, 0.0],
            [0.0; 3],
            [0.0, 0.0, 2.0],
            4,
        ),
        "",
    );
    // A rotated grid keeps its slices in order, with a direction matrix.
    let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
    let d = v.transform().direction;
    for (a, want) in [[cs, sn, 0.0], [-sn, cs, 0.0], [0.0, 0.0, 1.0]]
        .iter()
        .enumerate()
    {
        for r in 0..3 {
            assert!((d[r][a] - want[r]).abs() < 1e-6, "{d:?}");
        }
    }
    // A gantry tilt: every slice shifted sideways by the same step.
    let dir = tempfile::tempdir().unwrap();
    write_series(
        dir.path(),
        &ct_series("1.2.3.15", AXIAL.0, AXIAL.1, [0.0; 3], [0.0, 0.35, 2.0], 6),
        "",
    );
    let e = read_err(dir.path());
    assert_unsupported(&e, "gantry tilt");
    // One slice offset sideways from the line of the others.
    let dir = tempfile::tempdir().unwrap();
    let mut s = base();
    s[5].position[1] += 0.8;
    write_series(dir.path(), &s, "");
    let e = read_err(dir.path()).to_string();
    assert!(e.contains("off the line"), "{e}");
    // A slice whose header is unusable is skipped, and named when the rest fails.
    let dir = tempfile::tempdir().unwrap();
    let files = write_series(dir.path(), &base(), "");
    let mut obj = dicom_object::open_file(&files[4]).unwrap();
    obj.remove_element(tags::PIXEL_SPACING);
    obj.write_to_file(&files[4]).unwrap();
    let e = read_err(dir.path()).to_string();
    assert!(
        e.contains("1 DICOM file skipped") && e.contains("no Pixel Spacing"),
        "{e}"
    );
    // One slice.
    let dir = tempfile::tempdir().unwrap();
    write_series(dir.path(), &base()[..1], "");
    assert!(read_err(dir.path()).to_string().contains("one slice"));
    // No position.
    let dir = tempfile::tempdir().unwrap();
    let files = write_series(dir.path(), &base()[..2], "");
    let mut obj = dicom_object::open_file(&files[0]).unwrap();
    obj.remove_element(tags::IMAGE_POSITION_PATIENT);
    obj.write_to_file(&files[0]).unwrap();
    let e = read_volume(&files[0], &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no Image Position (Patient)"), "{e}");
    // Multi-frame images are refused with their name.
    let dir = tempfile::tempdir().unwrap();
    let mut s = base();
    s[0].frames = Some(8);
    let files = write_series(dir.path(), &s[..1], "");
    let e = read_volume(&files[0], &ReadOptions::default()).unwrap_err();
    assert_unsupported(&e, "multi-frame");
    // No DICOM images at all; a truncated file named directly is a format error.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.txt"), "text").unwrap();
    assert!(read_err(dir.path()).to_string().contains("no DICOM images"));
    let files = write_series(dir.path(), &base()[..2], "");
    let bytes = std::fs::read(&files[0]).unwrap();
    std::fs::write(&files[0], &bytes[..bytes.len() / 2]).unwrap();
    let e = read_volume(&files[0], &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Format(_)), "{e:?}");
}

/// Inserts a private element (0009,1010) of VR UN with an undefined length (as
/// anonymisers leave them) holding one item with `inner` (explicit VR little endian
/// bytes), before the Series Instance UID.
fn with_private_un_sequence(file: &Path, inner: &[u8]) {
    let mut b = std::fs::read(file).unwrap();
    let at = b
        .windows(6)
        .position(|w| w == b"\x20\x00\x0e\x00UI")
        .expect("(0020,000E) in the file");
    let mut el = Vec::new();
    el.extend_from_slice(&[0x09, 0x00, 0x10, 0x00, b'L', b'O', 4, 0]);
    el.extend_from_slice(b"PRIV");
    el.extend_from_slice(&[
        0x09, 0x00, 0x10, 0x10, b'U', b'N', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF,
    ]);
    el.extend_from_slice(&[0xFE, 0xFF, 0x00, 0xE0, 0xFF, 0xFF, 0xFF, 0xFF]);
    el.extend_from_slice(inner);
    el.extend_from_slice(&[0xFE, 0xFF, 0x0D, 0xE0, 0, 0, 0, 0]);
    el.extend_from_slice(&[0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0]);
    b.splice(at..at, el);
    std::fs::write(file, b).unwrap();
}

#[test]
fn undefined_length_private_elements_are_read_and_checked() {
    let series = ct_series("1.2.3.16", AXIAL.0, AXIAL.1, [0.0; 3], [0.0, 0.0, 2.0], 4);
    let dir = tempfile::tempdir().unwrap();
    let files = write_series(dir.path(), &series, "");
    let plain = read_volume(dir.path(), &ReadOptions::default()).unwrap();
    // (0009,1011) LO "abcd" inside: read as dicom-rs reads it, the same volume (slices
    // 0 and 2 are explicit VR).
    with_private_un_sequence(
        &files[0],
        &[
            0x09, 0x00, 0x11, 0x10, b'L', b'O', 4, 0, b'a', b'b', b'c', b'd',
        ],
    );
    let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
    assert_eq!(v.data(), plain.data());
    // A length inside it that the file cannot hold is refused before dicom-rs sees it.
    let dir = tempfile::tempdir().unwrap();
    let files = write_series(dir.path(), &series, "");
    with_private_un_sequence(
        &files[2],
        &[
            0x09, 0x00, 0x11, 0x10, b'O', b'B', 0, 0, 0x00, 0xFF, 0xFF, 0x7F,
        ],
    );
    let e = read_volume(&files[2], &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("(0009,1011) declares 2147483392 bytes"), "{e}");
}

#[cfg(unix)]
#[test]
fn directories_are_read_safely() {
    // A FIFO in the directory is not opened (no hang); a symbolic link to a slice
    // outside the directory is not followed unless allowed.
    let outside = tempfile::tempdir().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let series = ct_series("1.2.3.12", AXIAL.0, AXIAL.1, [0.0; 3], [0.0, 0.0, 2.0], 6);
    let files = write_series(outside.path(), &series, "");
    for f in &files[..5] {
        std::fs::copy(f, dir.path().join(f.file_name().unwrap())).unwrap();
    }
    std::os::unix::fs::symlink(&files[5], dir.path().join("link.dcm")).unwrap();
    let status = std::process::Command::new("mkfifo")
        .arg(dir.path().join("fifo"))
        .status()
        .unwrap();
    assert!(status.success());
    // The outside slice is the last by position: without it, 5 evenly spaced slices.
    let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
    assert_eq!(v.dims()[2], 5, "the link out of the directory was followed");
    let opts = ReadOptions {
        allow_outside_dir: true,
        ..ReadOptions::default()
    };
    assert_eq!(read_volume(dir.path(), &opts).unwrap().dims()[2], 6);
}

#[test]
fn the_command_line_reads_a_series_directory() {
    let dir = tempfile::tempdir().unwrap();
    write_series(
        dir.path(),
        &ct_series(
            "1.2.3.13",
            AXIAL.0,
            AXIAL.1,
            [-10.0, 20.0, 30.0],
            [0.0, 0.0, 2.5],
            12,
        ),
        "",
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_btvol"))
        .arg("info")
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("20x16x12 samples, spacing [0.5, 0.75, 2.5], origin [-10.0, 20.0, 30.0]"),
        "{text}"
    );
}

/// The largest single allocation since the last reset: a corrupt length must not make
/// the reader ask for more than the file holds.
struct Largest;
static LARGEST: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
unsafe impl std::alloc::GlobalAlloc for Largest {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), std::sync::atomic::Ordering::Relaxed);
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: std::alloc::Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), std::sync::atomic::Ordering::Relaxed);
        unsafe { std::alloc::System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, n: usize) -> *mut u8 {
        LARGEST.fetch_max(n, std::sync::atomic::Ordering::Relaxed);
        unsafe { std::alloc::System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) }
    }
}
#[global_allocator]
static ALLOC: Largest = Largest;

#[test]
fn corrupt_slices_never_panic_hang_or_overallocate() {
    // Mutants of one slice of a 3-slice series (explicit VR, then implicit VR): every
    // truncation, bit flips over the header, and lengths overwritten with huge values.
    // Each read returns (an error, or a volume when the damage is in pixel values) in
    // well under a second, allocating at most 8 MB at once (the files are ~1 kB).
    let dir = tempfile::tempdir().unwrap();
    let mut series = ct_series("1.2.3.14", AXIAL.0, AXIAL.1, [0.0; 3], [0.0, 0.0, 2.0], 3);
    for (k, implicit) in [(0usize, false), (1, true)] {
        series[k].implicit_vr = implicit;
    }
    let files = write_series(dir.path(), &series, "");
    let mut mutants = 0;
    let mut rejected = 0;
    for file in &files[..2] {
        let good = std::fs::read(file).unwrap();
        let header_end = good.len() - 20 * 16 * 2;
        let mut cases: Vec<Vec<u8>> = (0..good.len())
            .step_by(3)
            .map(|n| good[..n].to_vec())
            .collect();
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for _ in 0..600 {
            let mut m = good.clone();
            let at = 128 + (next() as usize) % (header_end - 128);
            m[at] ^= 1 << (next() % 8);
            cases.push(m);
        }
        for at in (132..header_end.saturating_sub(4)).step_by(2) {
            let mut m = good.clone();
            m[at..at + 4].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
            cases.push(m);
        }
        for m in cases {
            std::fs::write(file, &m).unwrap();
            LARGEST.store(0, std::sync::atomic::Ordering::Relaxed);
            let start = std::time::Instant::now();
            let r = read_volume(file, &ReadOptions::default());
            let took = start.elapsed();
            let largest = LARGEST.load(std::sync::atomic::Ordering::Relaxed);
            assert!(took.as_secs_f64() < 1.0, "a mutant took {took:?}");
            let first_diff = m.iter().zip(&good).position(|(a, b)| a != b);
            assert!(
                largest <= 8 << 20,
                "a mutant ({} bytes, first change at {first_diff:?}) allocated {largest} bytes \
                 at once: {r:?}",
                m.len()
            );
            mutants += 1;
            rejected += usize::from(r.is_err());
        }
        std::fs::write(file, &good).unwrap();
    }
    println!("{mutants} mutants, {rejected} rejected");
    assert!(rejected > mutants / 2, "{rejected} of {mutants}");
}

/// The Hounsfield field of tests/data/make-dicom-series.py.
fn pydicom_hu(p: [f64; 3]) -> f64 {
    let d = ((p[0] - 6.0).powi(2) + (p[1] - 4.0).powi(2) + (p[2] - 40.0).powi(2)).sqrt();
    let ball = if d < 4.0 { 1000.0 } else { 0.0 };
    (ball + 3.0 * p[0] - 2.0 * p[1] + 4.0 * p[2]).round()
}

#[test]
fn series_written_by_pydicom_are_read_exactly() {
    // pydicom (python3-pydicom, scripts/install-deps.sh): another implementation's
    // files, native and RLE Lossless, axes as written and flipped.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/make-dicom-series.py");
    for flags in [
        &[][..],
        &["--rle"][..],
        &["--flip"][..],
        &["--rle", "--flip"][..],
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = std::process::Command::new("/usr/bin/python3")
            .arg(&script)
            .arg(dir.path())
            .args(flags)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "make-dicom-series.py (needs python3-pydicom): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = read_volume(dir.path(), &ReadOptions::default()).unwrap();
        assert_eq!(v.dims(), [24, 20, 9], "{flags:?}");
        let t = v.transform();
        assert_eq!(t.spacing, [0.6, 0.8, 2.5], "{flags:?}");
        // Lowest world corner: slices from z = 50 down to 30; rows and columns from
        // the first pixel towards +x, +y (or -x, -y with --flip).
        let lo = if flags.contains(&"--flip") {
            [10.0 - 23.0 * 0.6, 8.0 - 19.0 * 0.8, 30.0]
        } else {
            [-5.0, -3.0, 30.0]
        };
        assert!(
            t.origin.iter().zip(lo).all(|(o, l)| (o - l).abs() < 1e-9),
            "{flags:?}: {:?}",
            t.origin
        );
        assert_matches(&v, pydicom_hu, 0.0, &format!("pydicom series {flags:?}"));
    }
}
