//! Voxels land where the file puts them: flipped and permuted grids in NIfTI (sform,
//! qform with qfac, checked against nibabel's affine on files nibabel writes), NRRD
//! `space directions`, MetaImage `TransformMatrix` and OpenDX deltas are reordered so
//! that every sample keeps its world position; rotated grids (NIfTI, NRRD, MetaImage)
//! keep their samples and get a direction matrix; meshes come out in world space;
//! sheared grids and spacings that make no sense are errors naming the field.

use std::path::Path;
use std::process::Command;

use btvol::io::{read_volume, ReadOptions};
use btvol::mesh::{extract_mesh, MeshOptions};
use btvol::{convolve, BtFilter, ConvolveOptions, FilterOptions, Kernel, SampledVolume};

/// The sample of `v` at world point `p`, which must be a grid point.
fn sample_at(v: &SampledVolume, p: [f64; 3]) -> f32 {
    let t = v.transform();
    let d = v.dims();
    let voxel = t.to_voxel(p);
    let m: [usize; 3] = std::array::from_fn(|k| {
        let x = voxel[k];
        let r = x.round();
        assert!(
            (x - r).abs() < 1e-4,
            "world {p:?} is not on the grid (axis {k}: {x})"
        );
        assert!(
            r >= 0.0 && (r as usize) < d[k],
            "world {p:?} is outside the grid"
        );
        r as usize
    });
    v.data()[[m[2], m[1], m[0]]]
}

/// Writes `body` as a Python script using nibabel and numpy, runs it, returns stdout.
fn python(dir: &Path, body: &str) -> String {
    let script = dir.join("make.py");
    std::fs::write(&script, body).unwrap();
    let out = Command::new("/usr/bin/python3")
        .arg(&script)
        .current_dir(dir)
        .output()
        .expect("run /usr/bin/python3 (python3-nibabel is in scripts/install-deps.sh)");
    assert!(
        out.status.success(),
        "the nibabel script failed (python3-nibabel is in scripts/install-deps.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// NIfTI files written by nibabel: every voxel's value at the world position nibabel's
/// affine gives it (the MNI template's x flip, a permuted and flipped sform, a
/// qform-only file with qfac = -1, a rotated sform, a rotated qform with qfac = -1).
#[test]
fn nifti_voxels_sit_where_nibabel_puts_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = python(
        dir.path(),
        r#"
import numpy as np, nibabel as nib
shape = (10, 12, 8)
i, j, k = np.indices(shape)
data = (i + 100 * j + 10000 * k).astype(np.float32)
def save(name, affine, sform=True):
    img = nib.Nifti1Image(data, None)
    if sform:
        img.set_sform(affine, code=4)
        img.set_qform(None, code=0)
    else:
        img.set_sform(None, code=0)
        img.set_qform(affine, code=1)
    nib.save(img, name)
    back = nib.load(name)
    assert np.allclose(back.affine, affine, atol=1e-5)
    # The world position of a few voxels, as nibabel computes it.
    for idx in [(0, 0, 0), (9, 0, 0), (3, 11, 2), (9, 11, 7), (5, 6, 4)]:
        w = back.affine @ np.array([*idx, 1.0])
        print(name, data[idx], *w[:3])
save("mni.nii", np.array([[-2, 0, 0, 90], [0, 2, 0, -126], [0, 0, 2, -72], [0, 0, 0, 1.0]]))
save("perm.nii.gz", np.array([[0, 0, 1.0, 5], [-1.5, 0, 0, 20], [0, 2, 0, -3], [0, 0, 0, 1]]))
save("qfac.nii", np.array([[1.2, 0, 0, -4], [0, 1.2, 0, 8], [0, 0, -3, 40], [0, 0, 0, 1]]), sform=False)
# A real MNI-space atlas (mricron-data): sform with -2 on x.
real = "/usr/share/mricron/templates/AICHAmc.nii.gz"
img = nib.load(real)
vol = np.asarray(img.dataobj)
rng = np.random.default_rng(7)
for _ in range(20):
    idx = tuple(int(rng.integers(0, n)) for n in vol.shape)
    w = img.affine @ np.array([*idx, 1.0])
    print(real, float(vol[idx]), *w[:3])
c, s = np.cos(0.5), np.sin(0.5)
save("rot.nii", np.array([[1.5 * c, -s, 0, 3], [1.5 * s, c, 0, -7], [0, 0, 2, 11], [0, 0, 0, 1.0]]))
# Rotated about x with z flipped (qfac = -1 in the qform).
save("rotq.nii", np.array([[1, 0, 0, 0], [0, c, s, 0], [0, s, -c, 0], [0, 0, 0, 1.0]]), sform=False)
"#,
    );
    let mut checked = 0;
    for line in out.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let v = read_volume(dir.path().join(f[0]), &ReadOptions::default()).unwrap();
        assert!(v.transform().spacing.iter().all(|&s| s > 0.0));
        let value: f32 = f[1].parse().unwrap();
        let p: [f64; 3] = std::array::from_fn(|k| f[2 + k].parse().unwrap());
        assert_eq!(sample_at(&v, p), value, "{line}");
        checked += 1;
    }
    assert_eq!(checked, 45);
    // The atlas spans x in [-90, 90] (it was placed at [90, 270] before).
    let atlas = read_volume(
        "/usr/share/mricron/templates/AICHAmc.nii.gz",
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(atlas.transform().origin, [-90.0, -126.0, -72.0]);
    // x = 90 - 2 i over 10 voxels: the grid spans [72, 90], not [90, 108].
    let mni = read_volume(dir.path().join("mni.nii"), &ReadOptions::default()).unwrap();
    assert_eq!(mni.transform().origin[0], 72.0);
    let rot = read_volume(dir.path().join("rot.nii"), &ReadOptions::default()).unwrap();
    let t = rot.transform();
    assert!(!t.is_axis_aligned() && !t.is_mirrored(), "{t:?}");
    assert_eq!(rot.dims(), [10, 12, 8]);
    let rotq = read_volume(dir.path().join("rotq.nii"), &ReadOptions::default()).unwrap();
    assert!(rotq.transform().is_mirrored(), "{:?}", rotq.transform());
}

/// The issue's NRRD: directions (-1,0,0), (0,-1,0), (0,0,2) and origin (10,20,30); a
/// blob at index (5,10,10) lies at (5,10,50), and so does its mesh.
#[test]
fn a_flipped_nrrd_places_its_blob_and_mesh_at_the_true_centre() {
    let dir = tempfile::tempdir().unwrap();
    let (nx, ny, nz) = (16usize, 24usize, 20usize);
    let mut data = Vec::with_capacity(nx * ny * nz * 4);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                // Distance in world units from the blob's centre at index (5, 10, 10).
                let d = [(x as f64 - 5.0), (y as f64 - 10.0), 2.0 * (z as f64 - 10.0)];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() as f32;
                data.extend_from_slice(&r.to_le_bytes());
            }
        }
    }
    let header = format!(
        "NRRD0004\ntype: float\ndimension: 3\nspace: left-posterior-superior\n\
         sizes: {nx} {ny} {nz}\nspace directions: (-1,0,0) (0,-1,0) (0,0,2)\n\
         space origin: (10,20,30)\nendian: little\nencoding: raw\n\n"
    );
    let path = dir.path().join("flip.nrrd");
    let mut bytes = header.into_bytes();
    bytes.extend_from_slice(&data);
    std::fs::write(&path, &bytes).unwrap();
    let v = read_volume(&path, &ReadOptions::default()).unwrap();
    assert_eq!(sample_at(&v, [5.0, 10.0, 50.0]), 0.0);
    // Index (0,0,0) is at the origin; (15, 23, 19) at (10-15, 20-23, 30+38).
    assert_eq!(sample_at(&v, [10.0, 20.0, 30.0]), {
        let d = [-5.0f64, -10.0, -20.0];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() as f32
    });
    let f = BtFilter::new(Kernel::CatmullRom, FilterOptions::LEAST_SQUARES).unwrap();
    let bt = convolve(&v, &f, &ConvolveOptions::default()).unwrap();
    let mesh = extract_mesh(&bt, 3.0, &MeshOptions::default()).unwrap();
    let n = mesh.positions.len() as f64;
    let c: [f64; 3] = std::array::from_fn(|k| mesh.positions.iter().map(|p| p[k]).sum::<f64>() / n);
    for (k, want) in [5.0, 10.0, 50.0].into_iter().enumerate() {
        assert!((c[k] - want).abs() < 0.05, "mesh centroid {c:?}");
    }
    // The same blob on a rotated grid: index axes 0, 1 turned about z (its samples
    // stay in file order, with a direction matrix); the blob's centre, index
    // (5, 10, 10), lies at (10, 20, 30) + 5 (0.8, 0.6, 0) + 10 (-0.6, 0.8, 0) + 10 (0, 0, 2).
    let h = format!(
        "NRRD0004\ntype: float\ndimension: 3\nspace: left-posterior-superior\n\
         sizes: {nx} {ny} {nz}\nspace directions: (0.8,0.6,0) (-0.6,0.8,0) (0,0,2)\n\
         space origin: (10,20,30)\nendian: little\nencoding: raw\n\n"
    );
    let mut b = h.into_bytes();
    b.extend_from_slice(&data);
    std::fs::write(&path, &b).unwrap();
    let v = read_volume(&path, &ReadOptions::default()).unwrap();
    let centre = [8.0, 31.0, 50.0];
    assert_eq!(sample_at(&v, centre), 0.0);
    let bt = convolve(&v, &f, &ConvolveOptions::default()).unwrap();
    let mesh = extract_mesh(&bt, 3.0, &MeshOptions::default()).unwrap();
    let n = mesh.positions.len() as f64;
    let c: [f64; 3] = std::array::from_fn(|k| mesh.positions.iter().map(|p| p[k]).sum::<f64>() / n);
    for k in 0..3 {
        assert!(
            (c[k] - centre[k]).abs() < 0.05,
            "rotated mesh centroid {c:?}"
        );
    }
    // Every vertex on the sphere of radius 3 about the true centre.
    for p in &mesh.positions {
        let r = (0..3)
            .map(|k| (p[k] - centre[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((r - 3.0).abs() < 0.1, "vertex {p:?} at radius {r}");
    }
    // Sheared directions and spacings that make no sense are errors naming the field.
    let cases = [
        (
            "space directions: (0.8,0.6,0) (0,1,0) (0,0,1)",
            "not orthonormal",
        ),
        ("spacings: nan 1 1", "spacings"),
        ("spacings: -1 1 1", "spacings"),
        ("spacings: 5e-324 1 1", "spacings"),
        ("space directions: (0,0,0) (0,1,0) (0,0,1)", "index axis 0"),
        (
            "space directions: (1,0,0) (2,0,0) (0,0,1)",
            "same world axis",
        ),
    ];
    for (field, want) in cases {
        let h = format!(
            "NRRD0004\ntype: float\ndimension: 3\nsizes: {nx} {ny} {nz}\n{field}\n\
             endian: little\nencoding: raw\n\n"
        );
        let mut b = h.into_bytes();
        b.extend_from_slice(&data);
        std::fs::write(&path, &b).unwrap();
        let e = read_volume(&path, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains(want), "{field}: {e}");
    }
}

/// MetaImage `TransformMatrix` (ITK's layout: the direction of index axis a as values
/// 3a..3a+3) and OpenDX deltas that swap and flip axes.
#[test]
fn metaimage_and_dx_axes_are_reordered_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let (nx, ny, nz) = (3usize, 4usize, 2usize);
    let value = |x: usize, y: usize, z: usize| (x + 10 * y + 100 * z) as f32;
    // Index axis 0 runs along -y (spacing 2), axis 1 along +x (0.5), axis 2 along +z (3).
    let world = |x: usize, y: usize, z: usize| {
        [
            1.0 + 0.5 * y as f64,
            2.0 - 2.0 * x as f64,
            3.0 + 3.0 * z as f64,
        ]
    };
    let mut raw = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                raw.extend_from_slice(&value(x, y, z).to_le_bytes());
            }
        }
    }
    let mha = dir.path().join("swap.mha");
    let mut b = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {nx} {ny} {nz}\nElementSpacing = 2 0.5 3\n\
         Offset = 1 2 3\nTransformMatrix = 0 -1 0 1 0 0 0 0 1\nElementType = MET_FLOAT\n\
         ElementDataFile = LOCAL\n"
    )
    .into_bytes();
    b.extend_from_slice(&raw);
    std::fs::write(&mha, &b).unwrap();
    // DX: the last count fastest; the same grid and placement through its deltas.
    let mut dx = format!(
        "object 1 class gridpositions counts {nx} {ny} {nz}\norigin 1 2 3\n\
         delta 0 -2 0\ndelta 0.5 0 0\ndelta 0 0 3\n\
         object 2 class gridconnections counts {nx} {ny} {nz}\n\
         object 3 class array type float rank 0 items {} data follows\n",
        nx * ny * nz
    );
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                dx += &format!("{}\n", value(x, y, z));
            }
        }
    }
    dx += "object \"v\" class field\ncomponent \"positions\" value 1\n\
           component \"connections\" value 2\ncomponent \"data\" value 3\n";
    let dxp = dir.path().join("swap.dx");
    std::fs::write(&dxp, dx).unwrap();
    for path in [&mha, &dxp] {
        let v = read_volume(path, &ReadOptions::default()).unwrap();
        assert_eq!(v.dims(), [ny, nx, nz], "{}", path.display());
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    assert_eq!(
                        sample_at(&v, world(x, y, z)),
                        value(x, y, z),
                        "{}",
                        path.display()
                    );
                }
            }
        }
    }
    let rotated =
        String::from_utf8_lossy(&b).replace("0 -1 0 1 0 0 0 0 1", "0.8 0.6 0 -0.6 0.8 0 0 0 1");
    let mut r = rotated
        .split("ElementDataFile = LOCAL\n")
        .next()
        .unwrap()
        .to_string();
    r += "ElementDataFile = LOCAL\n";
    let mut rb = r.into_bytes();
    rb.extend_from_slice(&raw);
    std::fs::write(&mha, &rb).unwrap();
    // Rotated: index axis a runs along row a of the matrix, so sample (x, y, z) lies at
    // the offset + 2x (0.8, 0.6, 0) + 0.5y (-0.6, 0.8, 0) + 3z (0, 0, 1).
    let v = read_volume(&mha, &ReadOptions::default()).unwrap();
    assert_eq!(v.dims(), [nx, ny, nz]);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let (x2, y5) = (2.0 * x as f64, 0.5 * y as f64);
                let w = [
                    1.0 + 0.8 * x2 - 0.6 * y5,
                    2.0 + 0.6 * x2 + 0.8 * y5,
                    3.0 + 3.0 * z as f64,
                ];
                assert_eq!(sample_at(&v, w), value(x, y, z));
            }
        }
    }
    // A sheared matrix is an error naming the field.
    let sheared = String::from_utf8_lossy(&rb).replace("0.8 0.6 0 -0.6 0.8 0", "0.8 0.6 0 0 1 0");
    std::fs::write(&mha, sheared.as_bytes()).unwrap();
    let e = read_volume(&mha, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("TransformMatrix"), "{e}");
}
