//! Hostile files and paths (issue 16, second round): FIFOs and devices as inputs,
//! outputs and detached data files, gzip bombs, detached headers naming files outside
//! their directory, saves onto special files and symbolic links, stale temporary
//! files, control bytes in messages, transforms and fields that produce garbage.
//! Every read that could block runs in a thread with a 10 s timeout.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::RwLock;
use std::time::{Duration, Instant};

use btvol::io::{self, BtvMeta, ReadOptions, SaveOptions, WriteOptions};
use btvol::{BtVolume, Error, Result, SampledVolume, WorldTransform};
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression;

/// Held for reading by every test that reads files; for writing by the one test that
/// lowers the process-wide memory limit.
static LIMIT: RwLock<()> = RwLock::new(());

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Runs `f` in a thread; fails the test when it does not return within 10 s.
fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(10))
        .unwrap_or_else(|_| panic!("{what}: did not return within 10 s"))
}

fn mkfifo(p: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .expect("mkfifo")
        .success();
    assert!(ok, "mkfifo {}", p.display());
}

fn read(p: &Path, opts: ReadOptions) -> Result<SampledVolume> {
    let p = p.to_path_buf();
    within(&p.display().to_string(), move || io::read_volume(&p, &opts))
}

fn err_text<T: std::fmt::Debug>(r: Result<T>) -> String {
    r.expect_err("expected an error").to_string()
}

fn small_volume() -> SampledVolume {
    let v: Vec<f32> = (0..512).map(|i| (i % 7) as f32).collect();
    SampledVolume::from_slice(&v, [8, 8, 8], WorldTransform::default()).unwrap()
}

fn small_bt() -> BtVolume {
    btvol::fit(
        &|p| p[0] + p[1],
        &btvol::Grid {
            transform: WorldTransform::default(),
            voxels: [2, 2, 2],
        },
        &btvol::FitOptions::default(),
    )
    .unwrap()
}

const NHDR: &str = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\n";
const MHD: &str = "ObjectType = Image\nNDims = 3\nDimSize = 8 8 8\nElementType = MET_UCHAR\n";

// ---------------------------------------------------------------------------------
// 1, 2: FIFOs and devices are refused, never read

#[test]
fn fifos_are_refused_as_inputs_by_every_reader() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "f.nrrd", "f.nhdr", "f.mha", "f.mhd", "f.nii", "f.nii.gz", "f.npy", "f.npz", "f.dx",
        "f.inv3", "f.raw",
    ] {
        let p = dir.path().join(name);
        mkfifo(&p);
        let opts = ReadOptions {
            raw: name.ends_with(".raw").then(|| io::RawSpec {
                dims: [2, 2, 2],
                ..io::RawSpec::default()
            }),
            ..ReadOptions::default()
        };
        let e = err_text(read(&p, opts));
        assert!(e.contains("is not a regular file (a FIFO)"), "{name}: {e}");
    }
    let p = dir.path().join("f.btv");
    mkfifo(&p);
    let q = p.clone();
    let e = err_text(within("load_btv", move || io::load_btv(&q)));
    assert!(e.contains("is not a regular file (a FIFO)"), "{e}");
    // A name no format claims is tested by its magic bytes: without blocking.
    let q = dir.path().join("noext");
    mkfifo(&q);
    assert!(!within("is_btv_file", move || io::is_btv_file(&q)));
}

#[test]
fn fifos_and_devices_are_refused_as_detached_data_files() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    mkfifo(&dir.path().join("fifo.raw"));
    let cases = [
        ("fifo.raw", "a FIFO"),
        ("/dev/zero", "a character device"),
        ("/dev/urandom", "a character device"),
    ];
    for (file, kind) in cases {
        let opts = ReadOptions {
            allow_outside_dir: true,
            ..ReadOptions::default()
        };
        let h = dir.path().join("a.nhdr");
        std::fs::write(&h, format!("{NHDR}data file: {file}\n")).unwrap();
        let e = err_text(read(&h, opts.clone()));
        assert!(
            e.contains(&format!("is not a regular file ({kind})")),
            "{e}"
        );
        let h = dir.path().join("a.mhd");
        std::fs::write(&h, format!("{MHD}ElementDataFile = {file}\n")).unwrap();
        let e = err_text(read(&h, opts));
        assert!(
            e.contains(&format!("is not a regular file ({kind})")),
            "{e}"
        );
    }
    // Devices and directories as inputs.
    for (p, kind) in [
        ("/dev/zero", "a character device"),
        ("/dev/urandom", "a character device"),
    ] {
        let opts = ReadOptions {
            raw: Some(io::RawSpec::default()),
            ..ReadOptions::default()
        };
        let e = err_text(read(Path::new(p), opts));
        assert!(
            e.contains(&format!("is not a regular file ({kind})")),
            "{e}"
        );
        let e = err_text(io::load_btv(p));
        assert!(
            e.contains(&format!("is not a regular file ({kind})")),
            "{e}"
        );
    }
    let d = dir.path().join("d.nrrd");
    std::fs::create_dir(&d).unwrap();
    let e = err_text(read(&d, ReadOptions::default()));
    assert!(e.contains("is not a regular file (a directory)"), "{e}");
}

#[test]
fn detached_data_is_read_only_as_far_as_the_header_needs() {
    let _g = LIMIT.read().unwrap();
    // A sparse 1 TiB data file: reading it in full would fail the memory limit.
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.raw");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(1 << 40)
        .unwrap();
    let t = Instant::now();
    for (name, text) in [
        ("a.nhdr", format!("{NHDR}data file: big.raw\n")),
        (
            "b.nhdr",
            format!("{NHDR}byte skip: -1\ndata file: big.raw\n"),
        ),
        ("c.mhd", format!("{MHD}ElementDataFile = big.raw\n")),
        (
            "d.mhd",
            format!("{MHD}HeaderSize = -1\nElementDataFile = big.raw\n"),
        ),
    ] {
        let h = dir.path().join(name);
        std::fs::write(&h, text).unwrap();
        let v = read(&h, ReadOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(v.dims(), [8, 8, 8]);
    }
    assert!(t.elapsed() < Duration::from_secs(5));
}

#[test]
fn the_memory_limit_applies_before_reading() {
    let _g = LIMIT.write().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.nrrd");
    io::write_volume(&p, &small_volume(), &WriteOptions::default()).unwrap();
    btvol::error::set_memory_limit(1000);
    let r = io::read_volume(&p, &ReadOptions::default());
    btvol::error::set_memory_limit(0);
    assert!(matches!(r, Err(Error::TooLarge(_))), "{r:?}");
    assert!(io::read_volume(&p, &ReadOptions::default()).is_ok());
}

// ---------------------------------------------------------------------------------
// 4: compressed data that inflates beyond what the header declares

/// 100 MB of zeros through `w` (about 100 kB compressed).
fn zeros(mut w: impl Write) {
    let chunk = vec![0u8; 1 << 20];
    for _ in 0..100 {
        w.write_all(&chunk).unwrap();
    }
}

fn gzip(head: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::fast());
    e.write_all(head).unwrap();
    zeros(&mut e);
    e.finish().unwrap()
}

fn npy_header_8cubed() -> Vec<u8> {
    let mut dict = "{'descr': '|u1', 'fortran_order': False, 'shape': (8, 8, 8), }".to_string();
    while !(10 + dict.len() + 1).is_multiple_of(64) {
        dict.push(' ');
    }
    dict.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    b.extend_from_slice(dict.as_bytes());
    b
}

#[test]
fn gzip_bombs_fail_fast_in_every_compressed_format() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut files: Vec<(PathBuf, &str)> = Vec::new();

    // NIfTI .nii.gz: the fixture's 400 bytes, then the zeros.
    let nii = std::fs::read(data("tiny.nii")).unwrap();
    std::fs::write(d.join("b.nii.gz"), gzip(&nii)).unwrap();
    files.push((d.join("b.nii.gz"), "inflates beyond"));

    // NRRD gzip, attached and detached.
    let head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: gzip\n";
    let mut b = format!("{head}\n").into_bytes();
    b.extend_from_slice(&gzip(&[]));
    std::fs::write(d.join("b.nrrd"), &b).unwrap();
    files.push((d.join("b.nrrd"), "inflates beyond"));
    std::fs::write(d.join("b.raw.gz"), gzip(&[])).unwrap();
    std::fs::write(d.join("b.nhdr"), format!("{head}data file: b.raw.gz\n")).unwrap();
    files.push((d.join("b.nhdr"), "inflates beyond"));

    // MetaImage zlib.
    let mut b = format!("{MHD}CompressedData = True\nElementDataFile = LOCAL\n").into_bytes();
    let mut z = ZlibEncoder::new(Vec::new(), Compression::fast());
    zeros(&mut z);
    b.extend_from_slice(&z.finish().unwrap());
    std::fs::write(d.join("b.mha"), &b).unwrap();
    files.push((d.join("b.mha"), "inflates beyond"));

    // .npz: an 8^3 u8 array header followed by the zeros.
    let mut zw = zip::ZipWriter::new(std::fs::File::create(d.join("b.npz")).unwrap());
    let o = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .large_file(true);
    zw.start_file("a.npy", o).unwrap();
    zw.write_all(&npy_header_8cubed()).unwrap();
    zeros(&mut zw);
    zw.finish().unwrap();
    files.push((d.join("b.npz"), "inflates beyond"));

    // .inv3: main.plist declares 8^3 u8; matrix.dat holds the zeros.
    let plist = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<plist version=\"1.0\"><dict>\
        <key>matrix</key><dict><key>dtype</key><string>uint8</string>\
        <key>filename</key><string>matrix.dat</string><key>shape</key><array>\
        <integer>8</integer><integer>8</integer><integer>8</integer></array></dict>\
        <key>spacing</key><array><real>1</real><real>1</real><real>1</real></array>\
        </dict></plist>\n";
    let gz = GzEncoder::new(
        std::fs::File::create(d.join("b.inv3")).unwrap(),
        Compression::fast(),
    );
    let mut t = tar::Builder::new(gz);
    let mut h = tar::Header::new_gnu();
    h.set_size(plist.len() as u64);
    h.set_mode(0o644);
    t.append_data(&mut h, "main.plist", plist.as_bytes())
        .unwrap();
    let mut h = tar::Header::new_gnu();
    h.set_size(100 << 20);
    h.set_mode(0o644);
    t.append_data(
        &mut h,
        "matrix.dat",
        std::io::Read::take(std::io::repeat(0), 100 << 20),
    )
    .unwrap();
    t.into_inner().unwrap().finish().unwrap();
    files.push((d.join("b.inv3"), "more than the 512 allowed"));

    for (p, want) in files {
        let len = std::fs::metadata(&p).unwrap().len();
        assert!(len < 1 << 20, "{}: {len} bytes", p.display());
        let t = Instant::now();
        let e = err_text(read(&p, ReadOptions::default()));
        assert!(e.contains(want), "{}: {e}", p.display());
        assert!(t.elapsed() < Duration::from_secs(5), "{}", p.display());
    }
}

// ---------------------------------------------------------------------------------
// 5: detached data files outside the header's directory

#[test]
fn detached_data_outside_the_header_directory_needs_the_flag() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let outside = dir.path().join("outside.raw");
    std::fs::write(&outside, [7u8; 512]).unwrap();
    std::fs::write(sub.join("inside.raw"), [7u8; 512]).unwrap();
    std::os::unix::fs::symlink("../outside.raw", sub.join("link.raw")).unwrap();
    std::os::unix::fs::symlink("inside.raw", sub.join("ok.raw")).unwrap();
    let abs = outside.display().to_string();
    for file in [abs.as_str(), "../outside.raw", "link.raw"] {
        for (h, text) in [
            ("a.nhdr", format!("{NHDR}data file: {file}\n")),
            ("a.mhd", format!("{MHD}ElementDataFile = {file}\n")),
        ] {
            let h = sub.join(h);
            std::fs::write(&h, text).unwrap();
            let r = read(&h, ReadOptions::default());
            assert!(
                matches!(&r, Err(Error::Unsupported(m)) if m.contains("outside")),
                "{file}: {r:?}"
            );
            let allow = ReadOptions {
                allow_outside_dir: true,
                ..ReadOptions::default()
            };
            read(&h, allow).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
    }
    // Inside (a file below the directory, a link that stays inside) is fine.
    std::fs::create_dir(sub.join("deeper")).unwrap();
    std::fs::write(sub.join("deeper/d.raw"), [7u8; 512]).unwrap();
    for file in [
        "inside.raw",
        "ok.raw",
        "deeper/d.raw",
        "./deeper/../inside.raw",
    ] {
        let h = sub.join("a.nhdr");
        std::fs::write(&h, format!("{NHDR}data file: {file}\n")).unwrap();
        read(&h, ReadOptions::default()).unwrap_or_else(|e| panic!("{file}: {e}"));
    }
}

// ---------------------------------------------------------------------------------
// 6: saves onto special files and symbolic links; temporary files

fn temp_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    v.sort();
    v
}

#[test]
fn saving_onto_a_fifo_or_directory_is_refused() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("out.btv");
    mkfifo(&f);
    let g = f.clone();
    let r = within("save_btv", move || {
        io::save_btv(
            &g,
            &small_bt(),
            &BtvMeta::default(),
            &SaveOptions::default(),
        )
    });
    let e = err_text(r);
    assert!(e.contains("is not a regular file (a FIFO)"), "{e}");
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(&f).unwrap().file_type().is_fifo());
    for name in ["out.nrrd", "out.npy", "out.raw"] {
        let p = dir.path().join(name);
        mkfifo(&p);
        let e = err_text(io::write_volume(
            &p,
            &small_volume(),
            &WriteOptions::default(),
        ));
        assert!(e.contains("is not a regular file (a FIFO)"), "{name}: {e}");
    }
    // A detached pair whose data file name is a FIFO: neither file is written.
    mkfifo(&dir.path().join("pair.raw"));
    let e = err_text(io::write_volume(
        dir.path().join("pair.nhdr"),
        &small_volume(),
        &WriteOptions::default(),
    ));
    assert!(e.contains("a FIFO"), "{e}");
    assert!(!dir.path().join("pair.nhdr").exists());
    let d = dir.path().join("d.btv");
    std::fs::create_dir(&d).unwrap();
    let e = err_text(io::save_btv(
        &d,
        &small_bt(),
        &BtvMeta::default(),
        &SaveOptions::default(),
    ));
    assert!(e.contains("is not a regular file (a directory)"), "{e}");
    assert!(temp_files(dir.path()).is_empty());
}

#[test]
fn saving_through_a_symlink_replaces_its_target_and_keeps_the_link() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let real = other.join("real.btv");
    std::fs::write(&real, b"old").unwrap();
    let link = dir.path().join("link.btv");
    std::os::unix::fs::symlink("other/real.btv", &link).unwrap();
    let bt = small_bt();
    io::save_btv(&link, &bt, &BtvMeta::default(), &SaveOptions::default()).unwrap();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let (back, _) = io::load_btv(&real).unwrap();
    assert_eq!(back.dims(), bt.dims());
    // A dangling link: its target is created.
    let dangling = dir.path().join("dangling.nrrd");
    std::os::unix::fs::symlink("other/new.nrrd", &dangling).unwrap();
    io::write_volume(&dangling, &small_volume(), &WriteOptions::default()).unwrap();
    assert!(other.join("new.nrrd").is_file());
    assert!(std::fs::symlink_metadata(&dangling)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(temp_files(dir.path()).is_empty() && temp_files(&other).is_empty());
}

#[test]
fn saving_into_a_read_only_directory_fails_cleanly() {
    use std::os::unix::fs::PermissionsExt;
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::write(ro.join("probe"), b"").is_ok() {
        eprintln!("skipped: this user (root?) can write a read-only directory");
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
        return;
    }
    let r = io::save_btv(
        ro.join("a.btv"),
        &small_bt(),
        &BtvMeta::default(),
        &SaveOptions::default(),
    );
    let e = err_text(r);
    assert!(e.contains("a.btv") && e.contains("ermission denied"), "{e}");
    assert_eq!(std::fs::read_dir(&ro).unwrap().count(), 0);
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn a_save_removes_stale_temporary_files() {
    let _g = LIMIT.read().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let me = std::process::id();
    let stale_dead = format!(".btvol-{dead}-abcdef.tmp");
    let stale_old = format!(".btvol-{me}-old123.tmp");
    let fresh = format!(".btvol-{me}-fresh1.tmp");
    let unrelated = ".btvol-notes.tmp".to_string();
    for n in [&stale_dead, &stale_old, &fresh, &unrelated] {
        std::fs::write(dir.path().join(n), b"x").unwrap();
    }
    let two_hours_ago = std::time::SystemTime::now() - Duration::from_secs(7200);
    std::fs::File::options()
        .write(true)
        .open(dir.path().join(&stale_old))
        .unwrap()
        .set_modified(two_hours_ago)
        .unwrap();
    io::save_btv(
        dir.path().join("a.btv"),
        &small_bt(),
        &BtvMeta::default(),
        &SaveOptions::default(),
    )
    .unwrap();
    let mut want = vec![fresh, unrelated];
    want.sort();
    assert_eq!(temp_files(dir.path()), want);
}

// ---------------------------------------------------------------------------------
// 7: control bytes from files are escaped in messages

#[test]
fn control_bytes_from_files_are_escaped_in_messages() {
    let _g = LIMIT.read().unwrap();
    let evil = "\x1b[2J\x1b]0;pwned\x07";
    let msgs = [
        err_text(io::nrrd::decode_nrrd(
            "e.nrrd",
            format!("NRRD0004\ntype: {evil}\n\n").as_bytes(),
            None,
        )),
        err_text(io::metaimage::decode_metaimage(
            "e.mha",
            format!(
                "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = {evil}\n\
                     ElementDataFile = LOCAL\n"
            )
            .as_bytes(),
            None,
        )),
        err_text(io::dx::decode_dx(
            "e.dx",
            format!("object 1 class gridpositions counts 2 2 2\norigin 0 {evil} 0\n").as_bytes(),
        )),
        err_text(io::nrrd::decode_nrrd(
            &format!("name{evil}.nrrd"),
            b"garbage",
            None,
        )),
    ];
    for m in msgs {
        assert!(!m.chars().any(|c| c.is_control()), "{m:?}");
        assert!(m.contains("\\x1b"), "{m:?}");
    }
    // A detached data file with control bytes in its name.
    let dir = tempfile::tempdir().unwrap();
    let h = dir.path().join("a.nhdr");
    std::fs::write(&h, format!("{NHDR}data file: x{evil}.raw\n")).unwrap();
    let m = err_text(read(&h, ReadOptions::default()));
    assert!(
        !m.chars().any(|c| c.is_control()) && m.contains("\\x1b"),
        "{m:?}"
    );
}

// ---------------------------------------------------------------------------------
// 8: values that produce garbage are refused

#[test]
fn transforms_must_be_within_sane_bounds() {
    let t = |origin: [f64; 3], spacing: [f64; 3]| {
        WorldTransform {
            origin,
            spacing,
            ..Default::default()
        }
        .validate()
    };
    for s in [5e-324, 1e-31, 1e31, 0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(t([0.0; 3], [1.0, s, 1.0]).is_err(), "spacing {s}");
    }
    for o in [1e31, -1e31, f64::NAN, f64::NEG_INFINITY] {
        assert!(t([o, 0.0, 0.0], [1.0; 3]).is_err(), "origin {o}");
    }
    assert!(t([-1e30, 0.0, 1e30], [1e-30, 1e30, 1.0]).is_ok());
    let _g = LIMIT.read().unwrap();
    let nrrd = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nspacings: 1 5e-324 1\n\
                encoding: raw\n\n\x07";
    let r = io::nrrd::decode_nrrd("s.nrrd", nrrd.as_bytes(), None);
    assert!(
        matches!(&r, Err(Error::Format(m)) if m.contains("spacing")),
        "{r:?}"
    );
}

/// Sets the f64 at `at` of a `.btv` file and fixes the header checksum.
fn patch_btv(bytes: &[u8], at: usize, v: f64) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    let meta_len = u32::from_le_bytes(b[52..56].try_into().unwrap()) as usize;
    let hend = io::btv::FIXED_HEADER_BYTES + meta_len;
    let crc = crc32fast::hash(&b[..hend]);
    b[hend..hend + 4].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn btv_fields_set_without_their_flag_bits_are_refused() {
    let bytes = io::encode(&small_bt(), &BtvMeta::default(), &SaveOptions::default()).unwrap();
    assert!(io::decode(&bytes).is_ok());
    for (at, what) in [(104, "window"), (112, "window"), (120, "threshold")] {
        let r = io::decode(&patch_btv(&bytes, at, 0.5));
        assert!(
            matches!(&r, Err(Error::Format(m)) if m.contains(what) && m.contains("flag bit is clear")),
            "{at}: {:?}",
            r.map(drop)
        );
    }
    // Spacing 5e-324 used to pass and give NaN coordinates.
    let r = io::decode(&patch_btv(&bytes, 88, 5e-324));
    assert!(matches!(&r, Err(Error::Format(m)) if m.contains("spacing")));
}

#[test]
fn dx_with_more_values_than_items_is_refused() {
    let good = std::fs::read_to_string(data("tiny.dx")).unwrap();
    assert!(io::dx::decode_dx("t.dx", good.as_bytes()).is_ok());
    let last = "11.3 2.3 12.3\n";
    assert!(good.contains(last));
    for extra in ["11.3 2.3 12.3 99\n", "11.3 2.3 12.3\n99 98\n"] {
        let bad = good.replacen(last, extra, 1);
        let r = io::dx::decode_dx("t.dx", bad.as_bytes());
        assert!(
            matches!(&r, Err(Error::Format(m)) if m.contains("more values")),
            "{extra:?}: {r:?}"
        );
    }
}
