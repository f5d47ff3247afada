//! The `btvol` command line, run as a built binary: convolve -> info -> render -> mesh
//! on small volumes, checking every output, and one-line errors on bad input.

#![cfg(feature = "cli")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use btvol::io::{self, WriteOptions};
use btvol::BtVolume;

const BIN: &str = env!("CARGO_BIN_EXE_btvol");

/// Runs `btvol args...` with a private XDG_RUNTIME_DIR (for the Vulkan loader).
fn btvol(args: &[&str]) -> Output {
    let xdg = std::env::temp_dir().join(format!("btvol-cli-xdg-{}", std::process::id()));
    std::fs::create_dir_all(&xdg).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&xdg, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    Command::new(BIN)
        .args(args)
        .env("XDG_RUNTIME_DIR", &xdg)
        .output()
        .expect("run btvol")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs and requires success; returns stdout.
fn ok(args: &[&str]) -> String {
    let o = btvol(args);
    assert!(
        o.status.success(),
        "btvol {args:?} failed ({}):\n{}{}",
        o.status,
        stdout(&o),
        stderr(&o)
    );
    stdout(&o)
}

/// Runs and requires failure with exactly one `btvol: error:` line and no panic.
fn fails(args: &[&str]) -> String {
    let o = btvol(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "btvol {args:?} should fail");
    assert!(!err.contains("panicked"), "btvol {args:?} panicked:\n{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "btvol {args:?}: not one line:\n{err}");
    assert!(
        lines[0].starts_with("btvol: error: "),
        "btvol {args:?}: {err}"
    );
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The synthetic Marschner-Lobb 24^3 written as NRRD.
fn ml_nrrd(dir: &Path) -> PathBuf {
    let p = dir.join("ml.nrrd");
    let vol = btvol::synthetic::marschner_lobb_volume(24).unwrap();
    io::write_volume(&p, &vol, &WriteOptions::default()).unwrap();
    p
}

/// Fraction of pixels that differ from the background colour.
fn coverage(rgba: &[u8], bg: [u8; 3]) -> f64 {
    let n = rgba.len() / 4;
    rgba.chunks(4).filter(|p| p[..3] != bg).count() as f64 / n as f64
}

/// A triangle mesh as read back from a file.
struct ReadMesh {
    positions: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
}

/// Reads the binary little-endian PLY that `btvol mesh` writes (float x y z nx ny nz,
/// uchar/int face lists), checking its header.
fn read_ply(path: &Path) -> ReadMesh {
    let b = std::fs::read(path).unwrap();
    let end = b"end_header\n";
    let h = b.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&b[..h]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |el: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {el} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let props: Vec<&str> = header
        .lines()
        .filter_map(|l| l.strip_prefix("property float "))
        .collect();
    assert_eq!(props, ["x", "y", "z", "nx", "ny", "nz"]);
    assert!(header.contains("property list uchar int vertex_indices"));
    let f = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as f64;
    let mut m = ReadMesh {
        positions: vec![],
        normals: vec![],
        triangles: vec![],
    };
    let mut at = h;
    for _ in 0..nv {
        m.positions.push([f(at), f(at + 4), f(at + 8)]);
        m.normals.push([f(at + 12), f(at + 16), f(at + 20)]);
        at += 24;
    }
    for _ in 0..nf {
        assert_eq!(b[at], 3, "faces are triangles");
        let i = |o: usize| i32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
        m.triangles.push([i(at + 1), i(at + 5), i(at + 9)]);
        at += 13;
    }
    assert_eq!(at, b.len(), "PLY has trailing bytes");
    m
}

/// Reads the OBJ that `btvol mesh` writes (v, vn, f a//a b//b c//c).
fn read_obj(path: &Path) -> ReadMesh {
    let text = std::fs::read_to_string(path).unwrap();
    let mut m = ReadMesh {
        positions: vec![],
        normals: vec![],
        triangles: vec![],
    };
    let nums = |rest: &str| -> [f64; 3] {
        let v: Vec<f64> = rest
            .split_whitespace()
            .map(|t| t.parse().unwrap())
            .collect();
        [v[0], v[1], v[2]]
    };
    for line in text.lines() {
        if let Some(r) = line.strip_prefix("v ") {
            m.positions.push(nums(r));
        } else if let Some(r) = line.strip_prefix("vn ") {
            m.normals.push(nums(r));
        } else if let Some(r) = line.strip_prefix("f ") {
            let idx: Vec<usize> = r
                .split_whitespace()
                .map(|t| {
                    let (v, n) = t.split_once("//").unwrap();
                    assert_eq!(v, n, "vertex and normal indices agree");
                    v.parse::<usize>().unwrap() - 1
                })
                .collect();
            assert_eq!(idx.len(), 3);
            m.triangles.push([idx[0], idx[1], idx[2]]);
        } else {
            assert!(line.starts_with('#') || line.is_empty(), "OBJ line {line}");
        }
    }
    m
}

/// Every vertex of `m` lies on the surface `iso` of `bt` (within 1e-5 of the value
/// range), normals are unit, indices are in range and there are enough triangles.
fn check_on_surface(m: &ReadMesh, bt: &BtVolume, iso: f64, what: &str) {
    let [lo, hi] = bt.value_range();
    let tol = 1e-5 * (hi - lo) as f64;
    assert!(
        m.triangles.len() > 200,
        "{what}: {} triangles",
        m.triangles.len()
    );
    assert_eq!(m.positions.len(), m.normals.len());
    let mut worst = 0.0f64;
    for p in &m.positions {
        worst = worst.max((bt.value(*p) - iso).abs());
    }
    eprintln!(
        "{what}: {} vertices, {} triangles, worst |f - iso| = {worst:.2e} (tolerance {tol:.2e})",
        m.positions.len(),
        m.triangles.len()
    );
    assert!(worst < tol, "{what}: a vertex is {worst} off the surface");
    for n in &m.normals {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((l - 1.0).abs() < 1e-4, "{what}: normal of length {l}");
    }
    for t in &m.triangles {
        assert!(
            t.iter().all(|&i| i < m.positions.len()),
            "{what}: index out of range"
        );
    }
}

/// Reads a .vtp back with VTK's own reader (python3-vtk9) and returns its point and
/// cell counts, or None (with a message) when VTK's Python module is not installed.
fn vtk_counts(path: &Path) -> Option<(usize, usize)> {
    let script = format!(
        "import vtkmodules.vtkIOXML as x\n\
         r = x.vtkXMLPolyDataReader()\n\
         r.SetFileName({:?})\n\
         r.Update()\n\
         o = r.GetOutput()\n\
         n = o.GetPointData().GetNormals()\n\
         print(o.GetNumberOfPoints(), o.GetNumberOfPolys(), n.GetNumberOfTuples() if n else -1, r.GetErrorCode())\n",
        s(path)
    );
    // Debian's python3-vtk9 lives in the system Python, which may not be first on PATH.
    let python = if Path::new("/usr/bin/python3").exists() {
        "/usr/bin/python3"
    } else {
        "python3"
    };
    let out = Command::new(python).args(["-c", &script]).output();
    match out {
        Ok(o) if o.status.success() => {
            let text = stdout(&o);
            let v: Vec<i64> = text
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            assert_eq!(v[3], 0, "VTK reader error code; stderr: {}", stderr(&o));
            assert_eq!(v[2], v[0], "normals per point");
            Some((v[0] as usize, v[1] as usize))
        }
        Ok(o) if stderr(&o).contains("ModuleNotFoundError") => {
            eprintln!("skipped the VTK read-back: python3-vtk9 is not installed");
            None
        }
        Ok(o) => panic!("VTK could not read {}: {}", path.display(), stderr(&o)),
        Err(e) => {
            eprintln!("skipped the VTK read-back: no python3 ({e})");
            None
        }
    }
}

/// Compares the orientation of a .vtp written by `btvol mesh` with vtkFlyingEdges3D's
/// on the same volume and iso (python3-vtk9): the mean dot product of btvol's normals
/// with FlyingEdges' at the nearest FlyingEdges vertex, and for both meshes the share of
/// triangles wound counter-clockwise around their vertex normals. None without VTK.
fn vtk_orientation(vtp: &Path, volume: &Path, iso: f64) -> Option<(f64, f64, f64)> {
    let script = format!(
        "import numpy as np\n\
         from vtkmodules.util.numpy_support import vtk_to_numpy as n\n\
         from vtkmodules.vtkIOXML import vtkXMLPolyDataReader\n\
         from vtkmodules.vtkIOImage import vtkNrrdReader\n\
         from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D\n\
         from vtkmodules.vtkCommonDataModel import vtkPointLocator\n\
         r = vtkXMLPolyDataReader(); r.SetFileName({vtp:?}); r.Update(); bt = r.GetOutput()\n\
         v = vtkNrrdReader(); v.SetFileName({vol:?}); v.Update()\n\
         fe = vtkFlyingEdges3D(); fe.SetInputData(v.GetOutput()); fe.SetValue(0, {iso}); fe.ComputeNormalsOn(); fe.Update(); fe = fe.GetOutput()\n\
         def wind(m):\n\
         \x20   p = n(m.GetPoints().GetData()); nr = n(m.GetPointData().GetNormals()); t = n(m.GetPolys().GetConnectivityArray()).reshape(-1, 3)\n\
         \x20   f = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])\n\
         \x20   return float(np.mean(np.einsum('ij,ij->i', f, nr[t].sum(axis=1)) > 0))\n\
         loc = vtkPointLocator(); loc.SetDataSet(fe); loc.BuildLocator()\n\
         pb = n(bt.GetPoints().GetData()); nb = n(bt.GetPointData().GetNormals()); nf = n(fe.GetPointData().GetNormals())\n\
         idx = [loc.FindClosestPoint(pb[i]) for i in range(0, len(pb), max(1, len(pb) // 2000))]\n\
         sub = nb[::max(1, len(pb) // 2000)][:len(idx)]\n\
         print(float(np.mean(np.einsum('ij,ij->i', sub, nf[idx]))), wind(bt), wind(fe))\n",
        vtp = s(vtp),
        vol = s(volume),
    );
    let python = if Path::new("/usr/bin/python3").exists() {
        "/usr/bin/python3"
    } else {
        "python3"
    };
    let out = Command::new(python).args(["-c", &script]).output().ok()?;
    if !out.status.success() {
        if stderr(&out).contains("ModuleNotFoundError") {
            eprintln!("skipped the VTK orientation check: python3-vtk9 is not installed");
            return None;
        }
        panic!("VTK orientation check failed: {}", stderr(&out));
    }
    let v: Vec<f64> = stdout(&out)
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    Some((v[0], v[1], v[2]))
}

#[test]
fn convolve_info_render_mesh_on_a_nrrd_volume() {
    let dir = tempfile::tempdir().unwrap();
    let nrrd = ml_nrrd(dir.path());
    let btv = dir.path().join("ml.btv");
    let out = ok(&[
        "convolve",
        s(&nrrd),
        "-o",
        s(&btv),
        "--kernel",
        "bspline",
        "--fit",
        "interpolate",
    ]);
    assert!(
        out.contains("convolved 24x24x24 samples with cubic-bspline"),
        "{out}"
    );
    let (bt, meta) = io::load_btv(&btv).unwrap();
    assert_eq!(bt.dims().cubes, [23, 23, 23]);
    assert_eq!(meta.kernel, "cubic-bspline");
    assert_eq!(meta.fit_mode, "interpolate");
    assert!(meta.kernel_error.is_some());
    assert!(meta.source.starts_with("ml.nrrd"), "{}", meta.source);

    let info = ok(&["info", s(&btv)]);
    for want in [
        "dims: 24x24x24 samples",
        "cubes: 23x23x23",
        "refinement 1",
        "precision: f32",
        "value range: [",
        "B per voxel",
        "kernel: cubic-bspline (interpolate)",
        "kernel error: max",
        "culled: none",
    ] {
        assert!(info.contains(want), "info lacks '{want}':\n{info}");
    }

    let png = dir.path().join("ml.png");
    let out = ok(&[
        "render",
        s(&btv),
        "-o",
        s(&png),
        "--iso",
        "0.5",
        "--size",
        "160x120",
    ]);
    assert!(
        out.contains("rendered 160x120") && out.contains(" s ("),
        "{out}"
    );
    let (w, h, rgba) = btvol::render::read_png(&png).unwrap();
    assert_eq!((w, h), (160, 120));
    let c = coverage(&rgba, [255, 255, 255]);
    assert!(c > 0.08, "the surface covers only {c} of the image");

    // A volume renders directly too (convolved on the fly), like its .btv when shaded
    // with the BT gradient (a .btv keeps no samples for the smooth normals).
    let png2 = dir.path().join("ml2.png");
    ok(&[
        "render",
        s(&nrrd),
        "-o",
        s(&png2),
        "--iso",
        "0.5",
        "--size",
        "160x120",
        "--kernel",
        "bspline",
        "--fit",
        "interpolate",
        "--shading",
        "bt",
    ]);
    assert_eq!(btvol::render::read_png(&png2).unwrap().2, rgba);

    let ply = dir.path().join("ml.ply");
    let out = ok(&["mesh", s(&btv), "--iso", "0.5", "-o", s(&ply)]);
    assert!(out.contains("triangles"), "{out}");
    let m = read_ply(&ply);
    check_on_surface(&m, &bt, 0.5, "ml.ply");
    // The box `render` frames holds the whole surface.
    let (lo, hi) = bt.active_bounds(&[0.5]).unwrap().unwrap();
    for p in &m.positions {
        assert!(
            (0..3).all(|k| lo[k] - 1e-4 <= p[k] && p[k] <= hi[k] + 1e-4),
            "{p:?}"
        );
    }

    let obj = dir.path().join("ml.obj");
    ok(&[
        "mesh",
        s(&btv),
        "--iso",
        "0.5",
        "-o",
        s(&obj),
        "--subdivisions",
        "2",
    ]);
    let mo = read_obj(&obj);
    check_on_surface(&mo, &bt, 0.5, "ml.obj");

    let vtp = dir.path().join("ml.vtp");
    ok(&["mesh", s(&btv), "--iso", "0.5", "-o", s(&vtp)]);
    let bytes = std::fs::read(&vtp).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.starts_with("<?xml") && text.contains("<VTKFile type=\"PolyData\""));
    assert!(
        text.contains("compressor=\"vtkZLibDataCompressor\""),
        "compressed like VTK's writer"
    );
    if let Some((points, polys)) = vtk_counts(&vtp) {
        assert_eq!((points, polys), (m.positions.len(), m.triangles.len()));
    }
    if let Some((agree, winding_bt, winding_fe)) = vtk_orientation(&vtp, &nrrd, 0.5) {
        eprintln!("orientation: normals agree with FlyingEdges' {agree:.3}, winding {winding_bt:.3} (FE {winding_fe:.3})");
        // The mean cosine to the nearest FlyingEdges vertex's normal: about -0.9 for
        // normals the other way; 0.88 measured (the error-driven mesh has more
        // vertices where the surface bends, where the nearest FE normal differs more).
        assert!(
            agree > 0.8,
            "btvol's normals point the other way from vtkFlyingEdges3D's"
        );
        assert!(
            winding_fe > 0.9 && winding_bt > 0.9,
            "triangles not counter-clockwise around their normals"
        );
    }
}

#[test]
fn the_embedded_default_goes_through_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let btv = dir.path().join("bucky.btv");
    let out = ok(&["convolve", "-o", s(&btv)]);
    assert!(out.contains("64x64x64"), "{out}");
    let (bt, meta) = io::load_btv(&btv).unwrap();
    assert_eq!(bt.dims().cubes, [63, 63, 63]);
    assert_eq!(meta.kernel, btvol::defaults::KERNEL.name());
    assert!(
        meta.source.starts_with("synthetic bucky 64^3"),
        "{}",
        meta.source
    );

    let info = ok(&["info"]);
    assert!(
        info.contains("synthetic bucky 64^3") && info.contains("dims: 64x64x64"),
        "{info}"
    );
    let info = ok(&["info", s(&btv)]);
    assert!(info.contains("dims: 64x64x64 samples"), "{info}");

    // No input and no --iso: the bucky default at BUCKY_ISO (50), on a dark background.
    let png = dir.path().join("bucky.png");
    let out = ok(&[
        "render",
        "-o",
        s(&png),
        "--size",
        "200x150",
        "--background",
        "#102030",
    ]);
    assert!(out.contains("iso 50"), "{out}");
    let (w, h, rgba) = btvol::render::read_png(&png).unwrap();
    assert_eq!((w, h), (200, 150));
    assert_eq!(&rgba[..4], &[0x10, 0x20, 0x30, 255], "corner is background");
    let c = coverage(&rgba, [0x10, 0x20, 0x30]);
    assert!(c > 0.05, "the molecule covers only {c} of the image");

    let ply = dir.path().join("bucky.ply");
    let out = ok(&["mesh", "-o", s(&ply)]);
    assert!(out.contains("iso 50"), "{out}");
    check_on_surface(
        &read_ply(&ply),
        &bt,
        btvol::synthetic::BUCKY_ISO,
        "bucky.ply",
    );
}

#[test]
fn f16_and_culled_files_render_like_the_full_file() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.btv");
    let culled = dir.path().join("culled.btv");
    let base = ["--synthetic", "ml:24", "--precision", "f16"];
    ok(&[&["convolve", "-o", s(&full)], &base[..]].concat());
    ok(&[
        &["convolve", "-o", s(&culled), "--cull-window", "0.45,0.55"],
        &base[..],
    ]
    .concat());
    let info = ok(&["info", s(&culled)]);
    assert!(info.contains("precision: f16"), "{info}");
    let line = info.lines().find(|l| l.starts_with("culled: ")).unwrap();
    let pct: f64 = line["culled: ".len()..]
        .split('%')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(pct > 10.0 && pct < 100.0, "{line}");
    assert!(line.contains("window [0.45, 0.55]"), "{line}");
    assert!(std::fs::metadata(&culled).unwrap().len() < std::fs::metadata(&full).unwrap().len());
    // Culling is lossless for iso levels inside the window.
    let render = |btv: &Path, png: &str| {
        let p = dir.path().join(png);
        ok(&[
            "render",
            s(btv),
            "-o",
            s(&p),
            "--iso",
            "0.5",
            "--size",
            "120x90",
            "--perspective",
        ]);
        btvol::render::read_png(&p).unwrap().2
    };
    assert_eq!(render(&full, "a.png"), render(&culled, "b.png"));
    // A level the culling did not keep is refused, naming the window.
    let err = fails(&[
        "render",
        s(&culled),
        "-o",
        s(&dir.path().join("c.png")),
        "--iso",
        "0.2",
    ]);
    assert!(err.contains("[0.45, 0.55]"), "{err}");
    assert!(
        info.contains("exact iso levels: [0.45, 0.55] only"),
        "{info}"
    );
}

#[test]
fn iso_levels_by_percentile_and_otsu_and_stl_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["--synthetic", "ml:20"];
    let info = ok(&[&["info"], &base[..]].concat());
    assert!(info.contains("histogram of the samples"), "{info}");
    let line = info
        .lines()
        .find(|l| l.starts_with("suggested iso levels:"))
        .unwrap();
    let otsu: f64 = line
        .split_whitespace()
        .nth(4)
        .unwrap()
        .trim_end_matches(',')
        .parse()
        .unwrap();
    assert!(otsu > 0.05 && otsu < 0.95, "{line}");
    // Percentiles and Otsu resolve against the data; the printed level says which.
    let png = dir.path().join("p.png");
    let out = ok(&[
        &["render", "-o", s(&png), "--size", "80x60", "--iso", "p50"],
        &base[..],
    ]
    .concat());
    let p50: f64 = out
        .split("(iso ")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(p50 > 0.2 && p50 < 0.8, "{out}");
    let out = ok(&[&["render", "-o", s(&png), "--size", "80x60"], &base[..]].concat());
    assert!(out.contains("(iso "), "{out}");
    // An iso outside the data warns that nothing is in the image.
    let o = btvol(
        &[
            &["render", "-o", s(&png), "--size", "80x60", "--iso", "7"],
            &base[..],
        ]
        .concat(),
    );
    assert!(
        o.status.success() && stderr(&o).contains("no surface in the image"),
        "{}",
        stderr(&o)
    );
    // Several isos in one mesh; STL has as many facets as the PLY has triangles.
    let ply = dir.path().join("two.ply");
    let stl = dir.path().join("two.stl");
    ok(&[
        &["mesh", "-o", s(&ply), "--iso", "0.3", "--iso", "p90"],
        &base[..],
    ]
    .concat());
    ok(&[
        &["mesh", "-o", s(&stl), "--iso", "0.3", "--iso", "p90"],
        &base[..],
    ]
    .concat());
    let b = std::fs::read(&ply).unwrap();
    let header =
        String::from_utf8_lossy(&b[..b.windows(10).position(|w| w == b"end_header").unwrap()])
            .to_string();
    assert!(header.contains("property float iso"), "{header}");
    let faces: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element face "))
        .unwrap()
        .parse()
        .unwrap();
    let st = std::fs::read(&stl).unwrap();
    let n = u32::from_le_bytes(st[80..84].try_into().unwrap()) as usize;
    assert_eq!(n, faces);
    assert_eq!(st.len(), 84 + 50 * n);
}

#[test]
fn render_options_and_kernels() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("two.png");
    let out = ok(&[
        "render",
        "--synthetic",
        "bucky:32",
        "-o",
        s(&png),
        "--size",
        "96x64",
        "--iso",
        "40:#3366ff:0.35",
        "--iso",
        "120:#ffcc44",
        "--view",
        "0,0,-1",
        "--zoom",
        "1.5",
        "--supersample",
        "2",
        "--kernel",
        "mitchell",
        "--b",
        "0.2",
        "--c",
        "0.4",
    ]);
    assert!(out.contains("iso 40, 120"), "{out}");
    let (w, h, rgba) = btvol::render::read_png(&png).unwrap();
    assert_eq!((w, h), (96, 64));
    assert!(coverage(&rgba, [255, 255, 255]) > 0.15);
    // Zoomed in on the molecule, the translucent outer level is seen over the inner.
    let centre = &rgba[4 * (32 * 96 + 48)..][..4];
    assert!(
        centre[2] > centre[0],
        "centre pixel {centre:?} should be bluish"
    );

    let info = ok(&[
        "info",
        "--synthetic",
        "ml",
        "--size",
        "12",
        "--kernel",
        "gaussian",
        "--sigma",
        "0.8",
        "--radius",
        "2",
        "--method",
        "separable",
        "--refinement",
        "2",
        "--boundary",
        "mirror",
    ]);
    assert!(info.contains("gaussian(sigma=0.8, radius=2)"), "{info}");
    assert!(info.contains("cubes: 22x22x22"), "{info}");
    assert!(info.contains("refinement 2"), "{info}");
}

#[test]
fn raw_volumes_with_their_layout() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("v.raw");
    let vol = btvol::synthetic::bucky(20).unwrap();
    io::write_volume(
        &raw,
        &vol,
        &WriteOptions {
            dtype: io::DType::I16,
            endian: io::Endian::Big,
            compress: false,
        },
    )
    .unwrap();
    let raw_info = [
        "info",
        s(&raw),
        "--raw-dims",
        "20,20,20",
        "--raw-type",
        "i16",
        "--raw-endian",
        "big",
        "--spacing",
        "0.5,0.5,2",
    ];
    let info = ok(&raw_info);
    assert!(
        info.contains("20x20x20 samples, spacing [0.5, 0.5, 2.0]"),
        "{info}"
    );
    assert!(
        info.contains("world bounds: [0.0, 0.0, 0.0] .. [9.5, 9.5, 38.0]"),
        "{info}"
    );
    let info = ok(&[&raw_info[..], &["--crop", "2,2,2,12,12,12"]].concat());
    assert!(
        info.contains("10x10x10 samples, spacing [0.5, 0.5, 2.0], origin [1.0, 1.0, 4.0]"),
        "{info}"
    );
    fails(&[
        "info",
        s(&raw),
        "--raw-dims",
        "20,20,20",
        "--raw-type",
        "i16",
        "--raw-endian",
        "big",
        "--crop",
        "0,0,0,21,20,20",
    ]);
    // Wrong layout: the file's size does not match.
    fails(&[
        "info",
        s(&raw),
        "--raw-dims",
        "20,20,21",
        "--raw-type",
        "i16",
    ]);
}

#[test]
fn the_gpu_renderer_matches_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let args = |png: &Path| {
        vec![
            "render".to_string(),
            "--synthetic".into(),
            "bucky:32".into(),
            "-o".into(),
            s(png).into(),
            "--size".into(),
            "240x180".into(),
            "--iso".into(),
            "40:#4d99ff:0.35".into(),
            "--iso".into(),
            "120:#ffcc4d".into(),
        ]
    };
    let gpu_png = dir.path().join("gpu.png");
    let mut a = args(&gpu_png);
    a.push("--gpu".into());
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = btvol(&a);
    if !o.status.success() {
        let err = stderr(&o);
        assert!(
            err.lines().count() == 1 && err.starts_with("btvol: error: --gpu: "),
            "{err}"
        );
        if std::env::var_os("BTVOL_REQUIRE_GPU").is_some() {
            panic!("BTVOL_REQUIRE_GPU is set but {err}");
        }
        eprintln!("skipped the GPU render: {err}");
        return;
    }
    assert!(stdout(&o).contains("GPU"), "{}", stdout(&o));
    let cpu_png = dir.path().join("cpu.png");
    let a = args(&cpu_png);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (_, _, g) = btvol::render::read_png(&gpu_png).unwrap();
    let (_, _, c) = btvol::render::read_png(&cpu_png).unwrap();
    let n = c.len() / 4;
    let mean = c
        .iter()
        .zip(&g)
        .map(|(a, b)| a.abs_diff(*b) as f64)
        .sum::<f64>()
        / c.len() as f64;
    let within = c
        .chunks(4)
        .zip(g.chunks(4))
        .filter(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| x.abs_diff(*y) <= 2))
        .count() as f64
        / n as f64;
    eprintln!(
        "GPU vs CPU: mean diff {mean:.4}/255, {:.3}% within 2/255",
        100.0 * within
    );
    assert!(mean <= 1.0, "mean difference {mean}/255");
    assert!(
        within >= 0.99,
        "only {:.3}% of pixels within 2/255",
        100.0 * within
    );
}

#[test]
fn bad_inputs_give_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let out = s(&d("out.btv")).to_string();
    let png = s(&d("out.png")).to_string();
    std::fs::write(d("junk.nrrd"), b"this is not a volume").unwrap();
    std::fs::write(d("junk.btv"), b"BTVOL\0\0\0 truncated").unwrap();
    std::fs::write(d("v.xyz"), b"?").unwrap();
    let missing = s(&d("missing.nrrd")).to_string();
    let junk = s(&d("junk.nrrd")).to_string();
    let junk_btv = s(&d("junk.btv")).to_string();
    let xyz = s(&d("v.xyz")).to_string();
    let e = fails(&["info", &missing]);
    assert!(e.contains("missing.nrrd"), "{e}");
    let e = fails(&["convolve", &junk, "-o", &out]);
    assert!(e.contains("junk.nrrd"), "{e}");
    let e = fails(&["render", &junk_btv, "-o", &png]);
    assert!(e.contains("junk.btv"), "{e}");
    let e = fails(&["info", &xyz]);
    assert!(e.contains("unknown volume file extension"), "{e}");
    let e = fails(&["convolve", "--kernel", "foo", "-o", &out]);
    assert!(e.contains("catmull-rom"), "lists the kernels: {e}");
    fails(&["render", "-o", &png, "--iso", "abc"]);
    fails(&["render", "-o", &png, "--iso", "1:#12345"]);
    fails(&["render", "-o", &png, "--size", "0x5"]);
    fails(&["render", "-o", &png, "--zoom", "-2"]);
    fails(&["render", "-o", &png, "--supersample", "9", "--size", "8x8"]);
    fails(&["render", "-o", &png, "--view", "1,0", "--size", "8x8"]);
    fails(&[
        "render", "-o", &png, "--iso", "1", "--iso", "2", "--iso", "3", "--iso", "4", "--iso", "5",
    ]);
    fails(&["convolve", "-o", &out, "--refinement", "9"]);
    fails(&["convolve", "-o", &out, "--sigma", "2"]);
    fails(&[
        "convolve", "-o", &out, "--kernel", "gaussian", "--sigma", "-1",
    ]);
    fails(&["convolve", "-o", &out, "--cull-window", "5,1"]);
    fails(&["convolve", "-o", &out, "--flat-threshold", "0"]);
    fails(&["convolve", "-o", &out, "--synthetic", "ml:1"]);
    fails(&["convolve", "-o", &out, "--synthetic", "cube"]);
    fails(&["convolve", "-o", s(&d("no/such/dir/x.btv"))]);
    fails(&["info", "--size", "12"]);
    fails(&["mesh", "-o", s(&d("m.xyz")), "--synthetic", "ml:8"]);
    fails(&[
        "mesh",
        "-o",
        s(&d("m.ply")),
        "--synthetic",
        "ml:8",
        "--subdivisions",
        "9",
    ]);
    fails(&["frobnicate"]);
    fails(&["convolve"]);
    // A .btv is not convolved again.
    ok(&["convolve", "--synthetic", "ml:8", "-o", &out]);
    let e = fails(&["convolve", &out, "-o", s(&d("again.btv"))]);
    assert!(e.contains("already a BT Volume"), "{e}");
}

#[test]
fn detached_data_outside_the_header_directory_needs_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::create_dir(&a).unwrap();
    std::fs::create_dir(&b).unwrap();
    let vol = btvol::synthetic::marschner_lobb_volume(8).unwrap();
    io::write_volume(a.join("ml.nhdr"), &vol, &WriteOptions::default()).unwrap();
    let text = std::fs::read_to_string(a.join("ml.nhdr")).unwrap();
    let h = b.join("h.nhdr");
    std::fs::write(
        &h,
        text.replace("data file: ml.raw", "data file: ../a/ml.raw"),
    )
    .unwrap();
    let err = fails(&["info", s(&h)]);
    assert!(err.contains("outside the header's directory"), "{err}");
    ok(&["info", "--allow-detached-outside", s(&h)]);
}

/// Volume files render, mesh and report on demand by default, with the images and
/// meshes of the whole lattice; `info` makes no ordinates; a cache budget too small
/// for the surface is one clear error.
#[test]
fn on_demand_storage_is_the_default_and_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let nrrd = ml_nrrd(dir.path());
    let common = ["--iso", "0.5", "--size", "96x72", "--brick-cubes", "4"];
    let mut outputs = Vec::new();
    for storage in ["on-demand", "lattice"] {
        let png = dir.path().join(format!("{storage}.png"));
        let ply = dir.path().join(format!("{storage}.ply"));
        let mut args = vec!["render", s(&nrrd), "-o", s(&png), "--storage", storage];
        args.extend(common);
        let out = ok(&args);
        assert_eq!(out.contains("on demand:"), storage == "on-demand", "{out}");
        ok(&[
            "mesh",
            s(&nrrd),
            "--iso",
            "0.5",
            "-o",
            s(&ply),
            "--storage",
            storage,
        ]);
        outputs.push((std::fs::read(&png).unwrap(), std::fs::read(&ply).unwrap()));
    }
    assert!(outputs[0].0 == outputs[1].0, "the PNGs differ");
    assert!(outputs[0].1 == outputs[1].1, "the meshes differ");
    let info = ok(&["info", s(&nrrd), "--brick-cubes", "4"]);
    assert!(
        info.contains("storage: on demand, 216 bricks of 4^3 cubes (0 made"),
        "{info}"
    );
    let png = dir.path().join("small.png");
    let err = fails(&[
        "render",
        s(&nrrd),
        "-o",
        s(&png),
        "--iso",
        "0.5",
        "--cache-mb",
        "0",
    ]);
    assert!(err.contains("cannot hold one brick"), "{err}");
    assert!(!png.exists());
}

/// Starts `btvol args...`, sends it SIGINT (Ctrl-C) after `after`, and returns its
/// exit status and stderr.
#[cfg(unix)]
fn interrupted(args: &[&str], after: std::time::Duration) -> (Option<i32>, String) {
    use rustix::process::{kill_process, Pid, Signal};
    let child = Command::new(BIN)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run btvol");
    std::thread::sleep(after);
    let pid = Pid::from_child(&child);
    kill_process(pid, Signal::INT).expect("send SIGINT");
    let out = child.wait_with_output().expect("wait for btvol");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Ctrl-C stops a long convolution or mesh extraction: status 130, "interrupted",
/// no output file and no temporary file left.
#[cfg(unix)]
#[test]
fn ctrl_c_stops_long_work_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let btv = dir.path().join("big.btv");
    let ply = dir.path().join("big.ply");
    let runs: [(Vec<&str>, &Path); 2] = [
        (
            vec![
                "convolve",
                "--synthetic",
                "bucky:256",
                "--method",
                "lattice",
                "-o",
                s(&btv),
            ],
            &btv,
        ),
        (
            vec![
                "mesh",
                "--synthetic",
                "bucky:128",
                "--subdivisions",
                "8",
                "-o",
                s(&ply),
            ],
            &ply,
        ),
    ];
    for (args, output) in runs {
        let t = std::time::Instant::now();
        let (code, err) = interrupted(&args, std::time::Duration::from_millis(1500));
        assert_eq!(code, Some(130), "{args:?}: {err}");
        assert!(err.contains("btvol: interrupted"), "{args:?}: {err}");
        // It stopped soon after the signal, not at the end of the work.
        assert!(
            t.elapsed().as_secs_f64() < 6.0,
            "{args:?}: {:?}",
            t.elapsed()
        );
        assert!(!output.exists(), "{args:?} wrote {}", output.display());
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

#[test]
fn vti_inputs_pick_their_array_and_renders_default_to_the_library_background() {
    let dir = tempfile::tempdir().unwrap();
    // An ASCII .vti with two point arrays: "ramp" (x) active, "flat" (all 7).
    let (n, mut ramp, mut flat) = (8, String::new(), String::new());
    for _row in 0..n * n {
        for i in 0..n {
            ramp.push_str(&format!("{i} "));
            flat.push_str("7 ");
        }
    }
    let vti = dir.path().join("two.vti");
    std::fs::write(
        &vti,
        format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\">\n\
             <ImageData WholeExtent=\"0 7 0 7 0 7\" Origin=\"0 0 0\" Spacing=\"1 1 1\">\n\
             <Piece Extent=\"0 7 0 7 0 7\"><PointData Scalars=\"ramp\">\n\
             <DataArray type=\"Float32\" Name=\"flat\" format=\"ascii\">{flat}</DataArray>\n\
             <DataArray type=\"Float32\" Name=\"ramp\" format=\"ascii\">{ramp}</DataArray>\n\
             </PointData></Piece></ImageData></VTKFile>\n"
        ),
    )
    .unwrap();
    let info = ok(&["info", s(&vti)]);
    assert!(info.contains("8x8x8"), "{info}");
    assert!(info.contains("[0, 7]"), "the active scalars (ramp): {info}");
    let info = ok(&["info", s(&vti), "--array", "flat"]);
    assert!(info.contains("[7, 7]"), "the array named: {info}");
    let err = fails(&["info", s(&vti), "--array", "none"]);
    assert!(err.contains("no point array 'none'"), "{err}");

    // No --background: btvol::defaults::BACKGROUND, as the viewer and the demo.
    let png = dir.path().join("ramp.png");
    ok(&[
        "render",
        s(&vti),
        "--iso",
        "3.5",
        "--size",
        "64x48",
        "-o",
        s(&png),
    ]);
    let (_, _, rgba) = btvol::render::read_png(&png).unwrap();
    let bg = btvol::defaults::BACKGROUND.map(|c| (c * 255.0).round() as u8);
    assert_eq!(&rgba[..3], &bg, "corner is the default background");
}

/// A rotated (and mirrored) NRRD: `info` names the direction, `convolve` keeps it in
/// the .btv, and the mesh `mesh` writes lies on the world-space surface; `render`
/// shows it.
#[test]
fn a_rotated_volume_is_meshed_and_rendered_in_world_space() {
    let dir = tempfile::tempdir().unwrap();
    let mut vol = btvol::synthetic::marschner_lobb_volume(24).unwrap();
    let (s8, c8) = 0.6f64.sin_cos();
    let mut t = vol.transform();
    t.origin = [10.0, -5.0, 2.0];
    t.direction = [[c8, 0.0, s8], [0.0, 1.0, 0.0], [s8, 0.0, -c8]];
    vol.set_transform(t).unwrap();
    let nrrd = dir.path().join("rot.nrrd");
    io::write_volume(&nrrd, &vol, &WriteOptions::default()).unwrap();
    let info = ok(&["info", s(&nrrd)]);
    assert!(info.contains("direction: index axes run along"), "{info}");
    assert!(info.contains("mirrored"), "{info}");
    // A crop keeps the grid's direction, its first sample where the grid puts it.
    let crop = ok(&["info", s(&nrrd), "--crop", "2,3,4,20,20,20"]);
    let first = t.to_world([2.0, 3.0, 4.0]);
    assert!(crop.contains("direction: index axes run along"), "{crop}");
    assert!(
        crop.contains(&format!("origin {first:?}")),
        "{first:?}: {crop}"
    );
    let btv = dir.path().join("rot.btv");
    ok(&["convolve", s(&nrrd), "-o", s(&btv)]);
    let (bt, _) = io::load_btv(&btv).unwrap();
    let d = bt.transform().direction;
    for r in 0..3 {
        for c in 0..3 {
            assert!((d[r][c] - t.direction[r][c]).abs() < 1e-12, "{d:?}");
        }
    }
    let ply = dir.path().join("rot.ply");
    ok(&["mesh", s(&btv), "--iso", "0.5", "-o", s(&ply)]);
    check_on_surface(&read_ply(&ply), &bt, 0.5, "rotated PLY");
    // Uniform meshes are made in index space alone: vertex for vertex the axis-aligned
    // grid's (error-driven ones decide in world space, to rounding).
    ok(&[
        "mesh",
        s(&btv),
        "--iso",
        "0.5",
        "-o",
        s(&ply),
        "--subdivisions",
        "1",
    ]);
    let m = read_ply(&ply);
    assert!(m.positions.len() > 1000);
    check_on_surface(&m, &bt, 0.5, "rotated uniform PLY");
    // The same surface from the axis-aligned grid, carried into world space by hand.
    let mut abt = bt.clone();
    abt.set_transform(t.grid_frame()).unwrap();
    let c = |pts: &[[f64; 3]]| -> [f64; 3] {
        std::array::from_fn(|k| pts.iter().map(|p| p[k]).sum::<f64>() / pts.len() as f64)
    };
    let uniform = btvol::mesh::MeshOptions {
        subdivisions: 1,
        ..Default::default()
    };
    let am = btvol::mesh::extract_mesh(&abt, 0.5, &uniform).unwrap();
    let want = t.to_world(t.grid_frame().to_voxel(c(&am.positions)));
    let got = c(&m.positions);
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() < 1e-4,
            "centroid {got:?}, want {want:?}"
        );
    }
    let png = dir.path().join("rot.png");
    ok(&[
        "render",
        s(&btv),
        "--iso",
        "0.5",
        "-o",
        s(&png),
        "--size",
        "160x120",
    ]);
    let (_, _, rgba) = btvol::render::read_png(&png).unwrap();
    let c = coverage(&rgba, [rgba[0], rgba[1], rgba[2]]);
    assert!(c > 0.03, "the rotated surface covers only {c} of the image");
    std::fs::copy(&png, "/tmp/rot-cli.png").ok();
}

/// `convolve --store samples`: a file of ~4 B per voxel that renders exactly as the
/// volume itself (on demand, with the samples' shading normals), where the lattice
/// file shades with the BT gradient; culling options are refused with it.
#[test]
fn a_samples_btv_renders_like_its_volume() {
    let dir = tempfile::tempdir().unwrap();
    let nrrd = ml_nrrd(dir.path());
    let btv = dir.path().join("s.btv");
    let out = ok(&["convolve", s(&nrrd), "-o", s(&btv), "--store", "samples"]);
    assert!(out.contains("the 24x24x24 samples and the recipe"), "{out}");
    let size = std::fs::metadata(&btv).unwrap().len();
    assert!(size < 4 * 24 * 24 * 24 + 1000, "{size} bytes");
    let render = |input: &Path, png: &str| {
        let p = dir.path().join(png);
        ok(&[
            "render",
            s(input),
            "--iso",
            "0.5",
            "--size",
            "96x72",
            "-o",
            s(&p),
        ]);
        btvol::render::read_png(&p).unwrap().2
    };
    assert_eq!(render(&btv, "a.png"), render(&nrrd, "b.png"));
    let info = ok(&["info", s(&btv)]);
    assert!(info.contains("on demand"), "{info}");
    let e = fails(&[
        "convolve",
        s(&nrrd),
        "-o",
        s(&btv),
        "--store",
        "samples",
        "--cull-window",
        "0,1",
    ]);
    assert!(e.contains("holds no ordinates"), "{e}");
}

#[test]
fn meshes_are_error_driven_to_the_tolerance_or_uniform() {
    let dir = tempfile::tempdir().unwrap();
    let btv = dir.path().join("b.btv");
    ok(&["convolve", "--synthetic", "bucky:32", "-o", s(&btv)]);
    let (bt, _) = io::load_btv(&btv).unwrap();
    let count = |extra: &[&str]| {
        let out = dir.path().join("m.ply");
        let mut args = vec!["mesh", s(&btv), "--iso", "50", "-o", s(&out)];
        args.extend_from_slice(extra);
        let text = ok(&args);
        assert!(text.contains("triangles"), "{text}");
        read_ply(&out)
    };
    let coarse = count(&["--tolerance", "1"]);
    let default = count(&[]);
    let fine = count(&["--tolerance", "0.0125"]);
    let uniform = count(&["--subdivisions", "1"]);
    let (c, d, f) = (
        coarse.triangles.len(),
        default.triangles.len(),
        fine.triangles.len(),
    );
    assert!(
        c > 100 && d > c && f > d,
        "tolerance 1: {c}, default: {d}, 0.0125: {f}"
    );
    // Unrefined, the mesh has marching cubes' size, a third of uniform marching
    // tetrahedra's (this small bucky's surface bends within a voxel: at the default
    // tolerance it is refined to about the uniform mesh's size).
    let u = uniform.triangles.len();
    assert!(u > 2 * c, "uniform {u}, unrefined {c}");
    check_on_surface(&fine, &bt, 50.0, "fine.ply");
    let bad = dir.path().join("bad.ply");
    let err = fails(&["mesh", s(&btv), "-o", s(&bad), "--tolerance=-1"]);
    assert!(err.contains("tolerance") && !bad.exists(), "{err}");
}
