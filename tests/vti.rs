//! VTK XML image data (.vti): files written by VTK's own vtkXMLImageDataWriter
//! (python3-vtk9) in every data mode (ascii, inline binary, appended raw and base64,
//! uncompressed and zlib, UInt32 and UInt64 headers, both byte orders, a flipped
//! Direction, an extent that does not start at 0, two arrays) read with the right
//! samples and world placement; btvol's writer read back by btvol and by VTK; broken
//! files give clear errors.

use std::path::Path;
use std::process::Command;

use btvol::io::{read_volume, write_volume, DType, Endian, ReadOptions, WriteOptions};
use btvol::{Error, SampledVolume, WorldTransform};

/// Debian's python3-vtk9 lives in the system Python, which may not be first on PATH.
fn python() -> &'static str {
    if Path::new("/usr/bin/python3").exists() {
        "/usr/bin/python3"
    } else {
        "python3"
    }
}

/// Runs a VTK Python script; None (after a message) where python3-vtk9 is missing.
fn vtk_python(script: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output();
    match out {
        Ok(o) if o.status.success() => Some(String::from_utf8_lossy(&o.stdout).into_owned()),
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            if err.contains("No module named") {
                eprintln!("skipped: python3-vtk9 is not installed ({err})");
                None
            } else {
                panic!("VTK script failed: {err}");
            }
        }
        Err(e) => {
            eprintln!("skipped: no python3 ({e})");
            None
        }
    }
}

/// Writes a 6x6x4 image with extent (2..7, -1..4, 3..6), spacing (0.5, 0.25, 2),
/// origin (1, 2, 3), arrays f = i + 10 j + 100 k (index from the extent start) and
/// g = 2 f, in the mode the arguments name.
const WRITE: &str = r#"
import sys, numpy as np
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkIOXML import vtkXMLImageDataWriter
from vtkmodules.util.numpy_support import numpy_to_vtk
path, mode, enc, comp, header, order, dtype, flip = sys.argv[1:9]
img = vtkImageData()
img.SetExtent(2, 7, -1, 4, 3, 6)
img.SetSpacing(0.5, 0.25, 2.0)
img.SetOrigin(1.0, 2.0, 3.0)
if flip == "flip":
    img.SetDirectionMatrix(-1, 0, 0, 0, 1, 0, 0, 0, 1)
if flip == "rot":
    img.SetDirectionMatrix(0.8, 0, 0.6, 0, 1, 0, 0.6, 0, -0.8)
k, j, i = np.meshgrid(np.arange(4), np.arange(6), np.arange(6), indexing="ij")
f = (i + 10 * j + 100 * k).astype(dtype).ravel()
g = numpy_to_vtk(2 * f, deep=1)
g.SetName("g")
a = numpy_to_vtk(f, deep=1)
a.SetName("f")
img.GetPointData().AddArray(g)
img.GetPointData().SetScalars(a)
w = vtkXMLImageDataWriter()
w.SetInputData(img)
w.SetFileName(path)
{"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary, "appended": w.SetDataModeToAppended}[mode]()
w.SetEncodeAppendedData(enc == "base64")
if comp == "zlib":
    w.SetCompressorTypeToZLib()
else:
    w.SetCompressorTypeToNone()
{"UInt32": w.SetHeaderTypeToUInt32, "UInt64": w.SetHeaderTypeToUInt64}[header]()
{"little": w.SetByteOrderToLittleEndian, "big": w.SetByteOrderToBigEndian}[order]()
assert w.Write() == 1
if flip == "rot":
    # Where VTK puts a few samples: value and world point.
    for ijk in [(2, -1, 3), (7, 4, 6), (3, 0, 5), (6, 2, 4)]:
        n = (ijk[0] - 2) + 6 * (ijk[1] + 1) + 36 * (ijk[2] - 3)
        p = [0.0, 0.0, 0.0]
        img.TransformIndexToPhysicalPoint(ijk, p)
        print(f[n], *p)
print("ok")
"#;

fn sample(v: &SampledVolume, x: usize, y: usize, z: usize) -> f32 {
    v.data()[[z, y, x]]
}

/// A rotated and mirrored Direction: btvol's samples sit at the world points VTK's
/// `TransformIndexToPhysicalPoint` gives them.
#[test]
fn a_rotated_vti_puts_its_samples_where_vtk_does() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, comp) in [("ascii", "none"), ("appended", "zlib")] {
        let path = dir.path().join(format!("rot-{mode}.vti"));
        let p = path.to_str().unwrap();
        let Some(out) = vtk_python(
            WRITE,
            &[p, mode, "raw", comp, "UInt64", "little", "float32", "rot"],
        ) else {
            return;
        };
        let v = read_volume(&path, &ReadOptions::default()).unwrap();
        let t = v.transform();
        assert!(t.is_mirrored(), "{t:?}");
        let mut n = 0;
        for line in out.lines().filter(|l| *l != "ok") {
            let f: Vec<f64> = line
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            let m = t.to_voxel([f[1], f[2], f[3]]);
            let i = m.map(|c| {
                assert!((c - c.round()).abs() < 1e-9, "{line}: voxel {m:?}");
                c.round() as usize
            });
            assert_eq!(sample(&v, i[0], i[1], i[2]) as f64, f[0], "{line}");
            n += 1;
        }
        assert_eq!(n, 4);
    }
}

#[test]
fn files_vtk_writes_read_with_their_samples_and_placement() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = 0;
    for (mode, enc, comp) in [
        ("ascii", "raw", "none"),
        ("binary", "raw", "none"),
        ("binary", "raw", "zlib"),
        ("appended", "raw", "none"),
        ("appended", "raw", "zlib"),
        ("appended", "base64", "none"),
        ("appended", "base64", "zlib"),
    ] {
        for (header, order, dtype, flip) in [
            ("UInt32", "little", "float64", "none"),
            ("UInt64", "big", "int16", "flip"),
            ("UInt64", "little", "uint8", "none"),
        ] {
            let name = format!("{mode}-{enc}-{comp}-{header}-{order}-{dtype}-{flip}.vti");
            let path = dir.path().join(&name);
            let p = path.to_str().unwrap();
            if vtk_python(WRITE, &[p, mode, enc, comp, header, order, dtype, flip]).is_none() {
                return;
            }
            let v = read_volume(&path, &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(v.dims(), [6, 6, 4], "{name}");
            let t = v.transform();
            assert_eq!(t.spacing, [0.5, 0.25, 2.0], "{name}");
            let flipped = flip == "flip";
            // Index (2, -1, 3) lies at origin + D diag(spacing) index.
            let x0 = if flipped {
                1.0 - 0.5 * 7.0
            } else {
                1.0 + 0.5 * 2.0
            };
            assert_eq!(t.origin, [x0, 2.0 - 0.25, 3.0 + 2.0 * 3.0], "{name}");
            for (x, y, z) in [(0, 0, 0), (5, 0, 0), (1, 4, 2), (5, 5, 3)] {
                let i = if flipped { 5 - x } else { x };
                let want = (i + 10 * y + 100 * z) as f32;
                let want = if dtype == "uint8" { want % 256.0 } else { want };
                assert_eq!(sample(&v, x, y, z), want, "{name} at ({x}, {y}, {z})");
            }
            // The second array by name.
            let g = read_volume(
                &path,
                &ReadOptions {
                    npz_array: Some("g".into()),
                    ..ReadOptions::default()
                },
            )
            .unwrap();
            assert_eq!(
                sample(&g, 1, 2, 3),
                2.0 * sample(&v, 1, 2, 3),
                "{name}: array g"
            );
            let missing = read_volume(
                &path,
                &ReadOptions {
                    npz_array: Some("h".into()),
                    ..ReadOptions::default()
                },
            );
            assert!(
                matches!(&missing, Err(Error::Format(m)) if m.contains("'h'")),
                "{missing:?}"
            );
            cases += 1;
        }
    }
    assert_eq!(cases, 21);
}

/// Reads a .vti with VTK and prints dims, spacing, origin and the scalar range.
const READ: &str = r#"
import sys
from vtkmodules.vtkIOXML import vtkXMLImageDataReader
r = vtkXMLImageDataReader()
r.SetFileName(sys.argv[1])
r.Update()
img = r.GetOutput()
s = img.GetPointData().GetScalars()
print(*img.GetDimensions(), *img.GetSpacing(), *img.GetOrigin(), *s.GetRange(), s.GetValue(7))
"#;

#[test]
fn btvol_writes_vti_that_vtk_and_btvol_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let t = WorldTransform {
        origin: [-1.5, 0.25, 7.0],
        spacing: [0.5, 1.25, 0.75],
        ..Default::default()
    };
    let vol =
        SampledVolume::from_fn([5, 4, 3], t, |p| (p[0] * 3.0 + p[1] * 7.0 - p[2]).round()).unwrap();
    for (compress, dtype, endian) in [
        (false, DType::F32, Endian::Little),
        (true, DType::F32, Endian::Little),
        (true, DType::I16, Endian::Big),
        (false, DType::F64, Endian::Big),
    ] {
        let path = dir
            .path()
            .join(format!("out-{compress}-{dtype:?}-{endian:?}.vti"));
        let opts = WriteOptions {
            dtype,
            endian,
            compress,
        };
        write_volume(&path, &vol, &opts).unwrap();
        let back = read_volume(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.dims(), vol.dims());
        assert_eq!(back.transform().origin, t.origin);
        assert_eq!(back.transform().spacing, t.spacing);
        assert_eq!(back.data(), vol.data(), "{}", path.display());
        let Some(out) = vtk_python(READ, &[path.to_str().unwrap()]) else {
            continue;
        };
        let got: Vec<f64> = out.split_whitespace().map(|w| w.parse().unwrap()).collect();
        let (lo, hi) = vol
            .data()
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let want = [
            5.0,
            4.0,
            3.0,
            0.5,
            1.25,
            0.75,
            -1.5,
            0.25,
            7.0,
            lo as f64,
            hi as f64,
            vol.data().iter().nth(7).copied().unwrap() as f64,
        ];
        assert_eq!(got, want, "VTK reads {}", path.display());
    }
}

#[test]
fn broken_vti_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let vol = SampledVolume::from_fn([4, 4, 4], WorldTransform::default(), |p| p[0]).unwrap();
    let good = dir.path().join("good.vti");
    for compress in [false, true] {
        write_volume(
            &good,
            &vol,
            &WriteOptions {
                compress,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let text_end = bytes.windows(1).position(|w| w == b"_").unwrap() + 1;
        let write = |name: &str, b: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, b).unwrap();
            read_volume(&p, &ReadOptions::default())
        };
        // Truncated anywhere: an error naming the file, never a panic.
        for cut in [
            10,
            text_end - 1,
            text_end + 3,
            text_end + 12,
            bytes.len() - 40,
        ] {
            let r = write("cut.vti", &bytes[..cut]);
            assert!(r.is_err(), "cut at {cut}: {r:?}");
            assert!(r.unwrap_err().to_string().contains("cut.vti"));
        }
        // A header declaring far more data than is there (a bomb when compressed).
        let mut lying = bytes.clone();
        let at = text_end + if compress { 8 } else { 0 };
        lying[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        assert!(write("lying.vti", &lying).is_err());
    }
    let text = |name: &str, s: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, s).unwrap();
        read_volume(&p, &ReadOptions::default())
    };
    let wrap = |attrs: &str, array: &str| {
        format!(
            "<VTKFile type=\"ImageData\" version=\"1.0\"><ImageData WholeExtent=\"0 1 0 1 0 0\" {attrs}>\
             <Piece Extent=\"0 1 0 1 0 0\"><PointData>{array}</PointData></Piece></ImageData></VTKFile>"
        )
    };
    let ok = text(
        "ascii.vti",
        &wrap(
            "",
            "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 2 3 4</DataArray>",
        ),
    )
    .unwrap();
    assert_eq!(
        ok.data().iter().copied().collect::<Vec<_>>(),
        [1.0, 2.0, 3.0, 4.0]
    );
    for (name, body, want) in [
        ("few.vti", wrap("", "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 2 3</DataArray>"), "samples"),
        ("nan.vti", wrap("", "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 nan 3 4</DataArray>"), "finite"),
        ("vec.vti", wrap("", "<DataArray type=\"Float32\" Name=\"a\" NumberOfComponents=\"3\" format=\"ascii\">1 2 3</DataArray>"), "one-component"),
        ("b64.vti", wrap("", "<DataArray type=\"Float32\" Name=\"a\" format=\"binary\">!!!!!!!!!!!!!!!!</DataArray>"), "base64"),
        ("spacing.vti", wrap("Spacing=\"0 1 1\"", "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 2 3 4</DataArray>"), "spacing"),
        ("sheared.vti", wrap("Direction=\"1 0.5 0 0 1 0 0 0 1\"", "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 2 3 4</DataArray>"), "not orthonormal"),
        ("appended.vti", wrap("", "<DataArray type=\"Float32\" Name=\"a\" format=\"appended\" offset=\"0\"/>"), "AppendedData"),
        ("negative.vti", wrap("Spacing=\"-1 1 1\"", "<DataArray type=\"Float32\" Name=\"a\" format=\"ascii\">1 2 3 4</DataArray>"), "Spacing"),
        // A UInt64 header whose base64 ends early (7 bytes): short, not a panic.
        ("header.vti", String::from(
            "<VTKFile type=\"ImageData\" version=\"1.0\" header_type=\"UInt64\"><ImageData WholeExtent=\"0 1 0 1 0 0\">\
             <Piece Extent=\"0 1 0 1 0 0\"><PointData><DataArray type=\"Float32\" Name=\"a\" format=\"binary\">\
             AAAAAAAAAA==AAAAAAAAAAAAAAAAAAAAAAAAAAAA</DataArray></PointData></Piece></ImageData></VTKFile>"), "ends after"),
        ("poly.vti", "<VTKFile type=\"PolyData\"></VTKFile>".to_string(), "ImageData"),
        ("xml.vti", "<VTKFile type=\"ImageData\"><ImageData".to_string(), "malformed XML"),
        ("noimage.vti", "<VTKFile type=\"ImageData\"></VTKFile>".to_string(), "no ImageData"),
        ("empty.vti", String::new(), "VTKFile"),
    ] {
        let r = text(name, &body);
        let msg = r.as_ref().map(|_| ()).unwrap_err().to_string();
        assert!(msg.contains(name) && msg.contains(want), "{name}: {msg}");
    }
}
