//! Hostile files for every reader: each small valid fixture is truncated at every byte,
//! has random bits flipped and bytes overwritten (fixed seeds), and has its header
//! fields set to extreme values (binary headers field by field, text headers number by
//! number, compressed containers re-packed so that their checksums still match). Every
//! mutant must give `Ok` or an error: no panic, no hang (each decode is timed) and no
//! allocation larger than the file justifies (a counting global allocator records the
//! largest single request). Then: a ~100-byte file of each format declaring 2^40
//! voxels fails at once, wrong magic and future versions are errors. The number of
//! mutated files is printed (`cargo test --test io_hostile -- --nocapture`).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use btvol::io::*;
use btvol::*;
use common::Rng;

// ---------------------------------------------------------------------------------
// The largest single allocation, recorded by the global allocator.

struct Tracking;

static LARGEST: AtomicUsize = AtomicUsize::new(0);
/// Bytes allocated now, and the most at once since the last reset.
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call is forwarded unchanged to the system allocator; the wrapper only
// records the requested sizes.
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        grew(l.size());
        // SAFETY: the caller's contract is forwarded as is.
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        grew(l.size());
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        grew(new_size);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Tracking = Tracking;

/// The tests of this file share LARGEST: they run one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

/// Slowest decode allowed for a file of a few hundred bytes.
const MAX_DECODE: Duration = Duration::from_secs(2);

/// Allocation allowed whatever the file (headers, messages, small tables).
const SLACK: usize = 1 << 20;

// ---------------------------------------------------------------------------------
// The harness

type Decode = Box<dyn Fn(&[u8]) -> Result<()>>;

/// One reader and a valid file for it.
struct Target {
    name: &'static str,
    bytes: Vec<u8>,
    decode: Decode,
    /// Bytes a reader may allocate per byte of file (decoded f32 samples and copies;
    /// compressed formats: times the deflate expansion).
    ratio: usize,
    /// Every proper prefix must be an error (formats whose data ends the file).
    prefixes_fail: bool,
}

#[derive(Default)]
struct Tally {
    mutants: usize,
    rejected: usize,
    slowest: Duration,
    largest_ratio: f64,
}

impl Tally {
    /// Decodes one mutant of `t` and checks it: no panic, fast, bounded allocation.
    fn run(&mut self, t: &Target, m: &[u8], what: &dyn Fn() -> String) -> bool {
        self.check(t.name, t.ratio, &*t.decode, m, what)
    }

    /// Decodes `m` with `decode` and checks it; true when it was accepted.
    fn check(
        &mut self,
        name: &str,
        ratio: usize,
        decode: &dyn Fn(&[u8]) -> Result<()>,
        m: &[u8],
        what: &dyn Fn() -> String,
    ) -> bool {
        LARGEST.store(0, Ordering::Relaxed);
        let t0 = Instant::now();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| decode(m)));
        let dt = t0.elapsed();
        let largest = LARGEST.load(Ordering::Relaxed);
        let ok = match r {
            Ok(r) => r.is_ok(),
            Err(_) => panic!("{name}: {}: the reader panicked", what()),
        };
        assert!(
            dt < MAX_DECODE,
            "{name}: {}: took {dt:?} for {} bytes",
            what(),
            m.len()
        );
        let allowed = m.len().max(64) * ratio + SLACK;
        assert!(
            largest <= allowed,
            "{name}: {}: allocated {largest} bytes at once for a {}-byte file (allowed {allowed})",
            what(),
            m.len()
        );
        self.mutants += 1;
        self.rejected += usize::from(!ok);
        self.slowest = self.slowest.max(dt);
        self.largest_ratio = self
            .largest_ratio
            .max(largest as f64 / m.len().max(1) as f64);
        ok
    }

    /// Every truncation; they must fail when the target says so.
    fn truncations(&mut self, t: &Target) {
        for n in 0..t.bytes.len() {
            let ok = self.run(t, &t.bytes[..n], &|| format!("truncated to {n} bytes"));
            assert!(
                !(ok && t.prefixes_fail),
                "{}: truncation to {n} of {} bytes was accepted",
                t.name,
                t.bytes.len()
            );
        }
    }

    /// `count` single-bit flips at random positions (fixed seed).
    fn bit_flips(&mut self, t: &Target, count: usize, seed: u64) {
        let mut rng = Rng(seed);
        let mut m = t.bytes.clone();
        for _ in 0..count {
            let bit = (rng.next_u64() as usize) % (m.len() * 8);
            m[bit / 8] ^= 1 << (bit % 8);
            self.run(t, &m, &|| format!("bit {bit} flipped"));
            m[bit / 8] ^= 1 << (bit % 8);
        }
    }

    /// `count` mutants with 1..=4 bytes overwritten by extreme or random values.
    fn overwrites(&mut self, t: &Target, count: usize, seed: u64) {
        let mut rng = Rng(seed);
        for _ in 0..count {
            let mut m = t.bytes.clone();
            let k = 1 + (rng.next_u64() % 4) as usize;
            let at = (rng.next_u64() as usize) % m.len();
            for b in m.iter_mut().skip(at).take(k) {
                *b = match rng.next_u64() % 5 {
                    0 => 0x00,
                    1 => 0xff,
                    2 => 0x7f,
                    3 => 0x80,
                    _ => rng.next_u64() as u8,
                };
            }
            self.run(t, &m, &|| format!("{k} bytes overwritten at {at}"));
        }
    }

    /// Every run of ASCII digits in `bytes[..text_len]` replaced by each extreme number.
    fn numbers(&mut self, t: &Target, text_len: usize) {
        const EXTREMES: [&str; 10] = [
            "0",
            "-1",
            "4294967296",
            "1099511627776",
            "18446744073709551616",
            "99999999999999999999999",
            "1e309",
            "nan",
            "-inf",
            "",
        ];
        let b = &t.bytes;
        let mut i = 0;
        while i < text_len.min(b.len()) {
            if !b[i].is_ascii_digit() {
                i += 1;
                continue;
            }
            let j = (i..b.len())
                .find(|&j| !b[j].is_ascii_digit())
                .unwrap_or(b.len());
            for x in EXTREMES {
                let mut m = b[..i].to_vec();
                m.extend_from_slice(x.as_bytes());
                m.extend_from_slice(&b[j..]);
                self.run(t, &m, &|| format!("number at {i} replaced by '{x}'"));
            }
            i = j;
        }
    }

    /// Every line of a text file deleted, and duplicated, one at a time.
    fn lines(&mut self, t: &Target) {
        let text = t.bytes.split_inclusive(|&c| c == b'\n').collect::<Vec<_>>();
        for k in 0..text.len() {
            for dup in [false, true] {
                let mut m = Vec::new();
                for (i, l) in text.iter().enumerate() {
                    if i != k || dup {
                        m.extend_from_slice(l);
                    }
                    if i == k && dup {
                        m.extend_from_slice(l);
                    }
                }
                self.run(t, &m, &|| {
                    format!("line {k} {}", if dup { "doubled" } else { "deleted" })
                });
            }
        }
    }

    /// Little-endian fields of a binary header set to extreme values: every 2-byte
    /// offset to extreme i16 values, every 4-byte offset to extreme f32 / i32 values.
    /// `pack` turns the mutated plain bytes into the file (e.g. gzip).
    fn binary_fields(&mut self, t: &Target, header_len: usize, pack: &dyn Fn(&[u8]) -> Vec<u8>) {
        let plain = &t.bytes;
        let i16s: [i16; 4] = [0, -1, i16::MAX, i16::MIN];
        let f32s: [f32; 6] = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e38,
            -1.0,
            3.5e9,
        ];
        for at in (0..header_len.min(plain.len()) - 1).step_by(2) {
            for v in i16s {
                let mut m = plain.clone();
                m[at..at + 2].copy_from_slice(&v.to_le_bytes());
                self.run(t, &pack(&m), &|| format!("i16 at {at} set to {v}"));
            }
        }
        for at in (0..header_len.min(plain.len()) - 3).step_by(4) {
            for v in f32s {
                let mut m = plain.clone();
                m[at..at + 4].copy_from_slice(&v.to_le_bytes());
                self.run(t, &pack(&m), &|| format!("f32 at {at} set to {v}"));
            }
            let mut m = plain.clone();
            m[at..at + 4].copy_from_slice(&i32::MAX.to_le_bytes());
            self.run(t, &pack(&m), &|| format!("i32 at {at} set to i32::MAX"));
        }
    }
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(data(name)).unwrap()
}

fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

/// The entries of a gzip tar (name, bytes).
fn untar(b: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut ar = tar::Archive::new(flate2::read::GzDecoder::new(b));
    ar.entries()
        .unwrap()
        .map(|e| {
            let mut e = e.unwrap();
            let name = e.path().unwrap().to_string_lossy().into_owned();
            let mut v = Vec::new();
            e.read_to_end(&mut v).unwrap();
            (name, v)
        })
        .collect()
}

/// A gzip tar of the entries.
fn tar_gz(entries: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut b = tar::Builder::new(Vec::new());
    for (name, bytes) in entries {
        let mut h = tar::Header::new_gnu();
        h.set_size(bytes.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        b.append_data(&mut h, name, &bytes[..]).unwrap();
    }
    gzip(&b.into_inner().unwrap())
}

fn target(
    name: &'static str,
    bytes: Vec<u8>,
    ratio: usize,
    prefixes_fail: bool,
    decode: impl Fn(&[u8]) -> Result<()> + 'static,
) -> Target {
    assert!(decode(&bytes).is_ok(), "{name}: the fixture must be valid");
    Target {
        name,
        bytes,
        decode: Box::new(decode),
        ratio,
        prefixes_fail,
    }
}

/// Uncompressed formats: f32 samples (4 bytes per byte of u8 data), a copy, slack.
const PLAIN: usize = 16;
/// Compressed formats: up to the deflate expansion of each byte, decoded to f32.
const DEFLATED: usize = 8 * 1032;

fn report(name: &str, t: &Tally) {
    println!(
        "{name:<22} {:>6} mutants, {:>6} rejected, slowest {:>9.3?}, largest allocation {:>6.1} x the file",
        t.mutants, t.rejected, t.slowest, t.largest_ratio
    );
}

// ---------------------------------------------------------------------------------
// The mutation runs

#[test]
fn mutated_files_never_panic_hang_or_overallocate() {
    let _g = serial();
    let mut total = 0;
    let mut rejected = 0;
    let mut run = |t: &Target, f: &dyn Fn(&mut Tally, &Target)| {
        let mut tally = Tally::default();
        f(&mut tally, t);
        report(t.name, &tally);
        total += tally.mutants;
        rejected += tally.rejected;
    };

    // NIfTI-1, plain and gzip: the 348-byte header field by field.
    let nii = fixture("tiny.nii");
    let t = target("tiny.nii", nii.clone(), PLAIN, true, |b| {
        nifti::decode_nifti("m.nii", b).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 101);
        s.overwrites(t, 500, 102);
        s.binary_fields(t, 352, &|m| m.to_vec());
    });
    let t = target(
        "tiny.nii.gz",
        fixture("tiny.nii.gz"),
        DEFLATED,
        false,
        |b| nifti::decode_nifti("m.nii.gz", b).map(drop),
    );
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 103);
        s.overwrites(t, 500, 104);
    });
    // The gzip header mutants with valid checksums: the plain header, re-compressed.
    let t = target("tiny.nii (re-gzipped)", nii, DEFLATED, true, |b| {
        nifti::decode_nifti("m.nii.gz", b).map(drop)
    });
    run(&t, &|s, t| s.binary_fields(t, 352, &|m| gzip(m)));

    // NumPy: the magic, version, header length and the header dict.
    for file in ["tiny_c.npy", "tiny_f.npy", "tiny_be.npy"] {
        let bytes = fixture(file);
        let header_len = 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        let t = target(file, bytes, PLAIN, true, |b| {
            npy::decode_npy("m.npy", b).map(drop)
        });
        run(&t, &|s, t| {
            s.truncations(t);
            s.bit_flips(t, 1000, 105);
            s.overwrites(t, 500, 106);
            s.numbers(t, header_len);
            s.binary_fields(t, 10, &|m| m.to_vec());
        });
    }
    let t = target("tiny.npz", fixture("tiny.npz"), DEFLATED, true, |b| {
        npy::decode_npz("m.npz", b, Some("second")).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 107);
        s.overwrites(t, 500, 108);
    });

    // OpenDX: every number, every line.
    for file in ["tiny.dx", "tiny_datafirst.dx"] {
        let t = target(file, fixture(file), PLAIN, false, |b| {
            dx::decode_dx("m.dx", b).map(drop)
        });
        run(&t, &|s, t| {
            s.truncations(t);
            s.bit_flips(t, 1000, 109);
            s.overwrites(t, 500, 110);
            s.numbers(t, usize::MAX);
            s.lines(t);
        });
    }

    // InVesalius: the archive as is, then main.plist mutated inside a valid archive.
    let t = target("tiny.inv3", fixture("tiny.inv3"), DEFLATED, false, |b| {
        inv3::decode_inv3("m.inv3", b).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 111);
        s.overwrites(t, 500, 112);
    });
    let entries = untar(&fixture("tiny.inv3"));
    let plist_at = entries
        .iter()
        .position(|(n, _)| n.ends_with("main.plist"))
        .unwrap();
    let repack = move |plist: &[u8]| {
        let mut e = entries.clone();
        e[plist_at].1 = plist.to_vec();
        tar_gz(&e)
    };
    let plist = untar(&fixture("tiny.inv3"))[plist_at].1.clone();
    let t = target("tiny.inv3 main.plist", plist, DEFLATED, false, move |b| {
        inv3::decode_inv3("m.inv3", &repack(b)).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.numbers(t, usize::MAX);
        s.lines(t);
        s.overwrites(t, 300, 113);
    });

    // The formats tests/io.rs mutates too, here with the allocation and time bounds.
    let t = target("tiny.nrrd", fixture("tiny.nrrd"), PLAIN, true, |b| {
        nrrd::decode_nrrd("m.nrrd", b, None).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 114);
        s.numbers(t, 200);
    });
    let t = target("tiny.mha", fixture("tiny.mha"), PLAIN, true, |b| {
        metaimage::decode_metaimage("m.mha", b, None).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 115);
        s.numbers(t, 250);
    });
    // Legacy VTK structured points (binary, as VTK's writer makes it; its trailing
    // newline may be cut, so not every prefix fails).
    let t = target("tiny.vtk", fixture("tiny.vtk"), PLAIN, false, |b| {
        vtk::decode_vtk("v.vtk", b).map(drop)
    });
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 118);
        s.numbers(t, 250);
    });
    // VTK XML image data as vtkXMLImageDataWriter makes it: zlib blocks appended raw,
    // and inline base64 (the closing tags may be cut, so not every prefix fails).
    for (name, seed) in [("tiny.vti", 119), ("tiny-base64.vti", 120)] {
        let t = target(name, fixture(name), DEFLATED, false, |b| {
            vti::decode_vti("v.vti", b, None).map(drop)
        });
        run(&t, &|s, t| {
            s.truncations(t);
            s.bit_flips(t, 1000, seed);
            s.numbers(t, 400);
        });
    }
    let bt = btv_fixture();
    let t = target("small.btv", bt, PLAIN, true, |b| btv::decode(b).map(drop));
    run(&t, &|s, t| {
        s.truncations(t);
        s.bit_flips(t, 1000, 116);
        s.overwrites(t, 500, 117);
    });
    println!("io_hostile: {total} mutated files decoded, {rejected} rejected, none panicked");
    assert!(total > 20_000, "{total}");
}

/// A small .btv file.
fn btv_fixture() -> Vec<u8> {
    let n = btvol::lattice::LatticeDims { cubes: [2, 2, 1] }.len();
    let ord: Vec<f32> = (0..n).map(|i| (i % 7) as f32 - 2.0).collect();
    let bt = BtVolume::from_lattice([2, 2, 1], 1, ord, WorldTransform::default(), Precision::F32)
        .unwrap();
    btv::encode(&bt, &BtvMeta::default(), &SaveOptions::default()).unwrap()
}

/// Raw files with a header skip: every truncation and every layout mistake.
#[test]
fn raw_with_header_skip_survives_truncations_and_bad_specs() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let spec = RawSpec {
        dims: [4, 3, 2],
        dtype: DType::F32,
        endian: Endian::Big,
        spacing: [0.5, 1.0, 2.0],
        origin: [1.0, 2.0, 3.0],
        header_skip: 37,
    };
    let mut bytes = vec![0xAB; 37];
    for i in 0..24 {
        bytes.extend_from_slice(&(i as f32 * 0.5).to_be_bytes());
    }
    let p = dir.path().join("v.raw");
    let mut tally = Tally::default();
    // Writes the mutant, then reads it back with `s`.
    let mut try_file = |m: &[u8], s: RawSpec, what: &dyn Fn() -> String| {
        std::fs::write(&p, m).unwrap();
        let read = |_: &[u8]| raw::read_raw(&p, &s).map(drop);
        tally.check("v.raw (skip 37)", PLAIN, &read, m, what)
    };
    assert!(try_file(&bytes, spec, &|| "the valid file".into()));
    for n in 0..bytes.len() {
        let ok = try_file(&bytes[..n], spec, &|| format!("truncated to {n}"));
        assert!(!ok, "truncation to {n} accepted");
    }
    // One byte too many is an error too (the layout does not match).
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(!try_file(&longer, spec, &|| "one byte more".into()));
    // Bit flips in the data: NaN/Inf samples are errors, the rest are values.
    let mut rng = Rng(118);
    for _ in 0..500 {
        let mut m = bytes.clone();
        let bit = 37 * 8 + (rng.next_u64() as usize) % ((bytes.len() - 37) * 8);
        m[bit / 8] ^= 1 << (bit % 8);
        try_file(&m, spec, &|| format!("bit {bit} flipped"));
    }
    // Layout mistakes: huge or overflowing dims and skips, zero dims, bad spacing.
    let mut bad = Vec::new();
    for dims in [
        [1 << 20, 1 << 20, 1],
        [usize::MAX, 2, 1],
        [0, 3, 2],
        [4, 3, 3],
        [1 << 14, 1 << 13, 1 << 13],
    ] {
        bad.push(RawSpec { dims, ..spec });
    }
    for header_skip in [0, 36, 38, u64::MAX, u64::MAX - 95, 1 << 40] {
        bad.push(RawSpec {
            header_skip,
            ..spec
        });
    }
    for spacing in [[0.0, 1.0, 1.0], [1.0, -1.0, 1.0], [f64::NAN, 1.0, 1.0]] {
        bad.push(RawSpec { spacing, ..spec });
    }
    bad.push(RawSpec {
        origin: [f64::INFINITY, 0.0, 0.0],
        ..spec
    });
    bad.push(RawSpec {
        dtype: DType::F64,
        ..spec
    });
    for s in bad {
        assert!(!try_file(&bytes, s, &|| format!("{s:?}")), "{s:?} accepted");
    }
    report("v.raw (skip 37)", &tally);
    println!("io_hostile: {} raw files and layouts tried", tally.mutants);
}

// ---------------------------------------------------------------------------------
// Small files declaring huge volumes, wrong magic, future versions

/// Decodes `bytes`: must fail within a second, allocating no more than SLACK.
fn fails_fast(what: &str, bytes: &[u8], decode: impl Fn(&[u8]) -> Result<()>) -> Error {
    LARGEST.store(0, Ordering::Relaxed);
    let t0 = Instant::now();
    let r = decode(bytes);
    let (dt, largest) = (t0.elapsed(), LARGEST.load(Ordering::Relaxed));
    let e = r.expect_err(what);
    assert!(dt < Duration::from_secs(1), "{what}: took {dt:?}");
    assert!(
        largest <= SLACK,
        "{what}: allocated {largest} bytes at once"
    );
    assert!(
        matches!(
            e,
            Error::Format(_) | Error::TooLarge(_) | Error::Unsupported(_)
        ),
        "{what}: {e}"
    );
    e
}

#[test]
fn small_files_declaring_2_pow_40_voxels_fail_fast() {
    let _g = serial();
    // 1024 x 1024 x 1048576 = 2^40 voxels.
    let (a, b, c) = (1024usize, 1024usize, 1usize << 20);
    let mut n = 0;
    let mut check = |what: &str, bytes: &[u8], f: &dyn Fn(&[u8]) -> Result<()>| {
        fails_fast(what, bytes, f);
        n += 1;
    };
    let npy = {
        let dict =
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({c}, {b}, {a}), }}");
        let mut h = dict.into_bytes();
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(b' ');
        }
        h.push(b'\n');
        let mut f = b"\x93NUMPY\x01\x00".to_vec();
        f.extend_from_slice(&(h.len() as u16).to_le_bytes());
        f.extend_from_slice(&h);
        f.extend_from_slice(&[0u8; 16]);
        f
    };
    check(".npy", &npy, &|b| npy::decode_npy("h.npy", b).map(drop));
    let nrrd = format!(
        "NRRD0004\ntype: float\ndimension: 3\nsizes: {a} {b} {c}\nendian: little\nencoding: raw\n\n0123456789"
    );
    check(".nrrd", nrrd.as_bytes(), &|b| {
        nrrd::decode_nrrd("h.nrrd", b, None).map(drop)
    });
    for enc in ["gzip", "ascii"] {
        let t = nrrd.replace("encoding: raw", &format!("encoding: {enc}"));
        check(".nrrd", t.as_bytes(), &|b| {
            nrrd::decode_nrrd("h.nrrd", b, None).map(drop)
        });
    }
    for comp in ["False", "True"] {
        let mha = format!(
            "NDims = 3\nDimSize = {a} {b} {c}\nElementType = MET_FLOAT\nCompressedData = {comp}\nElementDataFile = LOCAL\n0123"
        );
        check(".mha", mha.as_bytes(), &|b| {
            metaimage::decode_metaimage("h.mha", b, None).map(drop)
        });
    }
    let dx = format!(
        "object 1 class gridpositions counts {a} {b} {c}\norigin 0 0 0\ndelta 1 0 0\ndelta 0 1 0\ndelta 0 0 1\n\
         object 3 class array type float rank 0 items {} data follows\n1 2 3\n",
        a * b * c
    );
    check(".dx", dx.as_bytes(), &|b| {
        dx::decode_dx("h.dx", b).map(drop)
    });
    // NIfTI: dims are i16 (at most 32767): 32767 x 32767 x 1024 ~ 2^40, in a 352-byte file.
    let mut nii = fixture("tiny.nii");
    nii.truncate(352);
    for (d, v) in [(1, 32767i16), (2, 32767), (3, 1024)] {
        nii[40 + 2 * d..42 + 2 * d].copy_from_slice(&v.to_le_bytes());
    }
    check(".nii", &nii, &|b| nifti::decode_nifti("h.nii", b).map(drop));
    check(".nii.gz", &gzip(&nii), &|b| {
        nifti::decode_nifti("h.nii.gz", b).map(drop)
    });
    // InVesalius: main.plist declaring the shape, a 4-byte matrix.dat.
    let mut entries = untar(&fixture("tiny.inv3"));
    for (name, bytes) in entries.iter_mut() {
        if name.ends_with("main.plist") {
            let s = String::from_utf8(bytes.clone()).unwrap();
            let (i, j) = (
                s.find("<key>shape</key>").unwrap(),
                s.find("</array>").unwrap(),
            );
            let shape = format!(
                "<key>shape</key>\n\t\t<array>\n\t\t\t<integer>{c}</integer>\n\t\t\t<integer>{b}</integer>\n\t\t\t<integer>{a}</integer>\n\t\t"
            );
            *bytes = format!("{}{shape}{}", &s[..i], &s[j..]).into_bytes();
        } else if name.ends_with("matrix.dat") {
            *bytes = vec![0; 4];
        }
    }
    check(".inv3", &tar_gz(&entries), &|b| {
        inv3::decode_inv3("h.inv3", b).map(drop)
    });
    // .btv: a header (with a valid checksum) declaring 2^13 cubes per axis.
    let mut btv = btv_fixture();
    for k in 0..3 {
        btv[BTV_CUBES_AT + 8 * k..BTV_CUBES_AT + 8 * k + 8]
            .copy_from_slice(&(1u64 << 13).to_le_bytes());
    }
    fix_btv_header_crc(&mut btv);
    check(".btv", &btv, &|b| btv::decode(b).map(drop));
    // Raw: 2^40 samples declared for a 100-byte file.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("h.raw");
    std::fs::write(&p, [0u8; 100]).unwrap();
    let spec = RawSpec {
        dims: [a, b, c],
        ..RawSpec::default()
    };
    check(".raw", &[], &|_| raw::read_raw(&p, &spec).map(drop));
    println!("io_hostile: {n} small files declaring 2^40 voxels, all refused at once");
}

/// Offsets of the cube counts and the metadata length in a .btv header
/// (docs/btv-format.md).
const BTV_CUBES_AT: usize = 16;
const BTV_META_LEN_AT: usize = 52;

/// Recomputes the header checksum of a patched .btv file.
fn fix_btv_header_crc(b: &mut [u8]) {
    let meta = u32::from_le_bytes(b[BTV_META_LEN_AT..BTV_META_LEN_AT + 4].try_into().unwrap());
    let end = btv::FIXED_HEADER_BYTES + meta as usize;
    let crc = crc32fast::hash(&b[..end]);
    b[end..end + 4].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn wrong_magic_and_future_versions_are_errors() {
    let _g = serial();
    // NumPy: versions 1.0, 2.0 and 3.0 exist; 9.0 and 0.0 do not.
    let npy = fixture("tiny_c.npy");
    for (major, minor) in [(9u8, 0u8), (0, 0), (255, 255)] {
        let mut m = npy.clone();
        m[6] = major;
        m[7] = minor;
        fails_fast(&format!(".npy version {major}.{minor}"), &m, |b| {
            npy::decode_npy("v.npy", b).map(drop)
        });
    }
    let mut m = npy.clone();
    m[1] = b'N' ^ 0x20;
    fails_fast(".npy magic", &m, |b| npy::decode_npy("v.npy", b).map(drop));
    // NIfTI-2 (sizeof_hdr 540, magic n+2) and a bad magic.
    let mut nii = fixture("tiny.nii");
    nii[0..4].copy_from_slice(&540i32.to_le_bytes());
    nii[344..348].copy_from_slice(b"n+2\0");
    fails_fast("NIfTI-2", &nii, |b| {
        nifti::decode_nifti("v.nii", b).map(drop)
    });
    let mut nii = fixture("tiny.nii");
    nii[344..348].copy_from_slice(b"xyz\0");
    fails_fast("NIfTI magic", &nii, |b| {
        nifti::decode_nifti("v.nii", b).map(drop)
    });
    fails_fast("NIfTI all zero", &[0u8; 400], |b| {
        nifti::decode_nifti("v.nii", b).map(drop)
    });
    // NRRD0009, MetaImage without an image, DX without objects, inv3 not gzip.
    fails_fast("NRRD0009", b"NRRD0009\ntype: float\n\n", |b| {
        nrrd::decode_nrrd("v.nrrd", b, None).map(drop)
    });
    fails_fast("PNG as NRRD", b"\x89PNG\r\n\x1a\n", |b| {
        nrrd::decode_nrrd("v.nrrd", b, None).map(drop)
    });
    fails_fast(".mha garbage", b"\x00\x01\x02 not a header", |b| {
        metaimage::decode_metaimage("v.mha", b, None).map(drop)
    });
    fails_fast(".dx empty", b"# nothing here\n", |b| {
        dx::decode_dx("v.dx", b).map(drop)
    });
    fails_fast(".inv3 not gzip", b"PK\x03\x04 a zip", |b| {
        inv3::decode_inv3("v.inv3", b).map(drop)
    });
    fails_fast(
        ".inv3 gzip of garbage",
        &gzip(b"not a tar file at all"),
        |b| inv3::decode_inv3("v.inv3", b).map(drop),
    );
    fails_fast(".npz not zip", b"PK\x05\x06", |b| {
        npy::decode_npz("v.npz", b, None).map(drop)
    });
    // .btv: a future version and a wrong magic.
    let mut b = btv_fixture();
    b[8..12].copy_from_slice(&3u32.to_le_bytes());
    fix_btv_header_crc(&mut b);
    let e = fails_fast(".btv version 3", &b, |b| btv::decode(b).map(drop));
    assert!(e.to_string().contains("newer"), "{e}");
    let mut b = btv_fixture();
    b[0] ^= 0xff;
    fails_fast(".btv magic", &b, |b| btv::decode(b).map(drop));
}

/// Loading holds at most the file, its inflated bytes and one f32 copy of the samples
/// at once (it used to hold up to twice the inflated bytes, as the buffer grew by
/// doubling, and a second f32 copy): a gzip NRRD of 96^3 f32 samples.
#[test]
fn a_load_holds_the_bytes_and_one_copy_of_the_samples() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let n = 96;
    let vol = SampledVolume::from_fn([n; 3], WorldTransform::default(), |p| {
        (p[0] * 0.1).sin() + p[1] * 0.01 - p[2]
    })
    .unwrap();
    let path = dir.path().join("v.nrrd");
    let opts = WriteOptions {
        dtype: DType::F32,
        endian: Endian::Little,
        compress: true,
    };
    write_volume(&path, &vol, &opts).unwrap();
    let samples = 4 * n * n * n;
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let back = read_volume(&path, &ReadOptions::default()).unwrap();
    let peak = PEAK.load(Ordering::Relaxed) - before;
    assert_eq!(back.data(), vol.data());
    let file = std::fs::metadata(&path).unwrap().len() as usize;
    println!("load peak {peak} bytes for a {file}-byte file of {samples} bytes of samples");
    assert!(
        peak <= file + 2 * samples + (256 << 10),
        "the load peaked at {peak} bytes for a {file}-byte file of {samples} bytes of samples"
    );
}
