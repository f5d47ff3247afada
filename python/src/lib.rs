//! `btvol._btvol`: the Rust library behind the Python module `btvol` (see
//! `python/btvol/__init__.py` for the Python-facing API and its documentation).
//!
//! Every long call releases the GIL and runs on a worker thread while the calling
//! thread checks for signals every 50 ms: Ctrl-C (KeyboardInterrupt) cancels it through
//! btvol's `Progress`, and nothing it made is kept.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{
    PyKeyboardInterrupt, PyMemoryError, PyNotImplementedError, PyOSError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use btvol::io::{load_btv, save_btv, save_btv_samples, BtvMeta, Recipe, SaveOptions};
use btvol::mesh::{extract_mesh_box_with_progress, MeshOptions};
use btvol::render::{render_cpu_with_progress, Camera, IsoLevel, RenderOptions, MAX_LEVELS};
use btvol::sampling::sample_surface;
use btvol::{
    convolve::convolve_with_progress, Boundary, BtFilter, BtVolume, ConvolveOptions, Error,
    FilterOptions, FitMode, Kernel, Precision, Progress, SampledVolume, Storage, WorldTransform,
};

pyo3::create_exception!(
    _btvol,
    FormatError,
    PyValueError,
    "A file's contents are not what its format promises."
);

pyo3::create_exception!(
    _btvol,
    Cancelled,
    pyo3::exceptions::PyException,
    "A long call stopped because its progress callback returned False."
);

/// btvol's error as the Python exception a user expects.
fn py_err(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::InvalidArgument(_) => PyValueError::new_err(msg),
        Error::TooLarge(_) => PyMemoryError::new_err(msg),
        Error::Io(_) => PyOSError::new_err(msg),
        Error::Format(_) => FormatError::new_err(msg),
        Error::Unsupported(_) | Error::NoAdapter(_) => PyNotImplementedError::new_err(msg),
        Error::NoConvergence(_) => PyRuntimeError::new_err(msg),
        Error::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
    }
}

/// Runs one step of a long call with a progress of its own that reports into `[a, b]`
/// of `outer` and stops once `outer` is cancelled.
fn in_part<T>(
    outer: &Progress,
    a: f64,
    b: f64,
    work: impl FnOnce(&Progress) -> btvol::Result<T>,
) -> btvol::Result<T> {
    let forward = |f: f64| outer.stage().sub(a, b).report(f).is_ok();
    let r = work(&Progress::new(&forward));
    outer.stage().check()?;
    r
}

/// The Python side of a long call's progress: the callable it reports to and what it
/// answered.
struct Reporter {
    callback: Option<Py<PyAny>>,
    reported: f64,
    /// The callable returned False.
    refused: bool,
    /// A signal (Ctrl-C) or the callable raised.
    raised: Option<PyErr>,
}

impl Reporter {
    /// Tells the callable the fraction `f` when it moved; false once the call is to stop.
    fn tell(&mut self, py: Python<'_>, f: f64) -> bool {
        if self.refused || self.raised.is_some() {
            return false;
        }
        let Some(cb) = &self.callback else {
            return true;
        };
        if f == self.reported {
            return true;
        }
        self.reported = f;
        match cb.bind(py).call1((f,)) {
            Ok(r)
                if r.is_instance_of::<pyo3::types::PyBool>() && !r.is_truthy().unwrap_or(true) =>
            {
                self.refused = true;
                false
            }
            Ok(_) => true,
            Err(e) => {
                self.raised = Some(e);
                false
            }
        }
    }
}

/// Runs `work` without the GIL on a worker thread; the calling thread checks for
/// signals meanwhile and cancels `work`'s progress when one raises (the exception,
/// e.g. KeyboardInterrupt, is what the call then raises). `report`, a Python callable
/// or None, is called on the calling thread with the fraction done (0 first, then as it
/// grows, at most every 50 ms, 1 at the end); returning False cancels (`btvol.Cancelled`),
/// and an exception it raises cancels the call and is what the call raises.
fn run_cancellable<T: Send>(
    py: Python<'_>,
    report: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&Progress) -> btvol::Result<T> + Send,
) -> PyResult<T> {
    let fraction = AtomicU64::new(0f64.to_bits());
    let record = |f: f64| {
        fraction.store(f.to_bits(), Ordering::Relaxed);
        true
    };
    let progress = Progress::new(&record);
    let done = AtomicBool::new(false);
    let mut reporter = Reporter {
        callback: report.filter(|r| !r.is_none()).map(|r| r.clone().unbind()),
        reported: f64::NAN,
        refused: false,
        raised: None,
    };
    if !reporter.tell(py, 0.0) {
        progress.cancel();
    }
    let result = py.allow_threads(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = work(&progress);
                done.store(true, Ordering::Release);
                r
            });
            while !done.load(Ordering::Acquire) {
                std::thread::park_timeout(Duration::from_millis(50));
                if progress.is_cancelled() {
                    continue;
                }
                let go_on = Python::with_gil(|py| match py.check_signals() {
                    Err(e) => {
                        reporter.raised = Some(e);
                        false
                    }
                    Ok(()) => reporter.tell(py, f64::from_bits(fraction.load(Ordering::Relaxed))),
                });
                if !go_on {
                    progress.cancel();
                }
            }
            worker.join()
        })
    });
    let result = match result {
        Ok(r) => r,
        Err(_) => {
            return Err(PyRuntimeError::new_err(
                "btvol: internal error (a worker panicked)",
            ))
        }
    };
    if result.is_ok() {
        reporter.tell(py, 1.0);
    }
    if let Some(e) = reporter.raised {
        return Err(e);
    }
    match result {
        Err(Error::Cancelled) if reporter.refused => Err(Cancelled::new_err(
            "cancelled: the progress callback returned False",
        )),
        r => r.map_err(py_err),
    }
}

/// The kernel a name (as the command line spells it) and its parameters give.
fn kernel_of(name: &str, sigma: f64, radius: usize, b: f64, c: f64) -> PyResult<Kernel> {
    Ok(match name {
        "box" => Kernel::Box,
        "tent" => Kernel::Tent,
        "cubic-bspline" | "bspline" => Kernel::CubicBSpline,
        "prefiltered-bspline" => Kernel::PrefilteredBSpline,
        "catmull-rom" => Kernel::CatmullRom,
        "mitchell-netravali" | "mitchell" => Kernel::MitchellNetravali { b, c },
        "gaussian" => Kernel::Gaussian { sigma, radius },
        "lanczos" => Kernel::Lanczos { a: radius },
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown kernel '{other}' (box, tent, cubic-bspline, prefiltered-bspline, \
                 catmull-rom, mitchell-netravali, gaussian, lanczos)"
            )))
        }
    })
}

fn three(v: Vec<f64>, what: &str) -> PyResult<[f64; 3]> {
    v.try_into()
        .map_err(|_| PyValueError::new_err(format!("{what} must have 3 values")))
}

/// The samples of a 3-D array: numpy's (z, y, x) axis order for C-ordered arrays (x
/// fastest in memory, as VTK keeps image data); `fortran` arrays are (x, y, z).
fn volume_from<T: btvol::volume::Sample + numpy::Element>(
    array: &Bound<'_, PyAny>,
    fortran: bool,
    transform: WorldTransform,
) -> PyResult<SampledVolume> {
    let a: PyReadonlyArray3<'_, T> = array.extract()?;
    let view = a.as_array();
    // A (x, y, z) array read as (z, y, x): the same memory when it is F-ordered.
    let view = if fortran { view.reversed_axes() } else { view };
    SampledVolume::from_array(view, transform).map_err(py_err)
}

/// Convolves a 3-D numpy array (see `btvol.convolve`).
#[pyfunction]
#[pyo3(signature = (array, spacing, origin, kernel, fit, refinement, boundary, precision, storage, sigma, radius, b, c, progress=None, direction=None))]
#[allow(clippy::too_many_arguments)]
fn convolve(
    py: Python<'_>,
    array: &Bound<'_, PyAny>,
    spacing: Vec<f64>,
    origin: Vec<f64>,
    kernel: &str,
    fit: &str,
    refinement: usize,
    boundary: &str,
    precision: &str,
    storage: &str,
    sigma: f64,
    radius: usize,
    b: f64,
    c: f64,
    progress: Option<Bound<'_, PyAny>>,
    direction: Option<Vec<f64>>,
) -> PyResult<PyBtVolume> {
    let direction = match direction {
        None => btvol::transform::IDENTITY,
        Some(d) if d.len() == 9 => btvol::transform::orthonormalize(
            std::array::from_fn(|r| std::array::from_fn(|c| d[3 * r + c])),
            "direction",
        )
        .map_err(py_err)?,
        Some(d) => {
            return Err(PyValueError::new_err(format!(
                "direction has {} values, 9 are needed",
                d.len()
            )))
        }
    };
    let transform = WorldTransform {
        spacing: three(spacing, "spacing")?,
        origin: three(origin, "origin")?,
        direction,
    };
    let arr: &Bound<'_, numpy::PyUntypedArray> = array.downcast()?;
    if arr.ndim() != 3 {
        return Err(PyValueError::new_err(format!(
            "a volume is a 3-D array, got {} dimensions",
            arr.ndim()
        )));
    }
    let fortran = !arr.is_c_contiguous() && arr.is_fortran_contiguous();
    let dtype = arr.dtype();
    let volume = match (dtype.kind(), dtype.itemsize()) {
        (b'u', 1) => volume_from::<u8>(array, fortran, transform)?,
        (b'u', 2) => volume_from::<u16>(array, fortran, transform)?,
        (b'i', 2) => volume_from::<i16>(array, fortran, transform)?,
        (b'u', 4) => volume_from::<u32>(array, fortran, transform)?,
        (b'i', 4) => volume_from::<i32>(array, fortran, transform)?,
        (b'f', 4) => volume_from::<f32>(array, fortran, transform)?,
        (b'f', 8) => volume_from::<f64>(array, fortran, transform)?,
        _ => {
            return Err(PyValueError::new_err(format!(
                "samples of dtype {dtype} (uint8, uint16, int16, uint32, int32, float32 and \
                 float64 are read)"
            )))
        }
    };
    let kernel = kernel_of(kernel, sigma, radius, b, c)?;
    let fit = match fit {
        "interpolate" => FitMode::Interpolate,
        "least-squares" => FitMode::LeastSquares,
        f => {
            return Err(PyValueError::new_err(format!(
                "fit '{f}' (interpolate, least-squares)"
            )))
        }
    };
    let boundary = match boundary {
        "clamp" => Boundary::Clamp,
        "zero" => Boundary::Zero,
        "mirror" => Boundary::Mirror,
        x => {
            return Err(PyValueError::new_err(format!(
                "boundary '{x}' (clamp, zero, mirror)"
            )))
        }
    };
    let precision = match precision {
        "f32" => Precision::F32,
        "f16" => Precision::F16,
        p => return Err(PyValueError::new_err(format!("precision '{p}' (f32, f16)"))),
    };
    let storage = match storage {
        "lattice" => Storage::Lattice,
        "on-demand" => Storage::on_demand(),
        s => {
            return Err(PyValueError::new_err(format!(
                "storage '{s}' (lattice, on-demand)"
            )))
        }
    };
    let name = kernel.name();
    let opts = ConvolveOptions {
        boundary,
        precision,
        storage,
        ..ConvolveOptions::default()
    };
    let (bt, filter) = run_cancellable(py, progress.as_ref(), |p| {
        let filter = in_part(p, 0.0, 0.1, |p| {
            BtFilter::new_with_progress(kernel, FilterOptions { fit, refinement }, p)
        })?;
        let bt = in_part(p, 0.1, 1.0, |p| {
            convolve_with_progress(&volume, &filter, &opts, p)
        })?;
        Ok((bt, filter))
    })?;
    let recipe = Recipe::new(&filter, &opts);
    Ok(PyBtVolume {
        bt,
        meta: BtvMeta::from_filter(&filter, format!("python: {name}")),
        samples: Some(std::sync::Arc::new((volume, recipe))),
    })
}

/// Loads a `.btv` file.
#[pyfunction]
#[pyo3(signature = (path, progress=None))]
fn load(
    py: Python<'_>,
    path: std::path::PathBuf,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<PyBtVolume> {
    // Reports 0 and 1 only; a False at 0 (or a cancel during the read) keeps nothing.
    let (bt, meta) = run_cancellable(py, progress.as_ref(), |p| {
        p.stage().check()?;
        let loaded = load_btv(&path)?;
        p.stage().check()?;
        Ok(loaded)
    })?;
    Ok(PyBtVolume {
        bt,
        meta,
        samples: None,
    })
}

/// Values (n,) and gradients (n, 3).
type ValuesGradients<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);
/// Vertices (n, 3), faces (m, 3), normals (n, 3).
type MeshArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<u32>>,
    Bound<'py, PyArray2<f64>>,
);
/// Surface samples: positions (n, 3) and unit normals (n, 3).
type SampleArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);
/// RGBA (h, w, 4) and depth (h, w).
type ImageArrays<'py> = (Bound<'py, PyArray3<u8>>, Bound<'py, PyArray2<f32>>);

/// A BT Volume (see `btvol.BtVolume`).
#[pyclass(name = "BtVolume", module = "btvol", frozen)]
struct PyBtVolume {
    bt: BtVolume,
    meta: BtvMeta,
    /// The samples and the recipe of a convolved volume (None when loaded from a
    /// file): what `save(store="samples")` writes.
    samples: Option<std::sync::Arc<(SampledVolume, Recipe)>>,
}

/// Points as a list of [x, y, z] from an (n, 3) array.
fn points_of(points: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 3]>> {
    let a = points.as_array();
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "points must be an (n, 3) array, got {:?}",
            a.shape()
        )));
    }
    let pts: Vec<[f64; 3]> = a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    if let Some(p) = pts.iter().find(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(PyValueError::new_err(format!("point {p:?} is not finite")));
    }
    Ok(pts)
}

#[pymethods]
impl PyBtVolume {
    /// Facts about the volume: cubes, refinement, spacing, origin, bounds, value range,
    /// kernel, fit.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let t = self.bt.transform();
        let (lo, hi) = self.bt.world_bounds();
        d.set_item("cubes", self.bt.dims().cubes.to_vec())?;
        d.set_item("refinement", self.bt.refinement())?;
        d.set_item("spacing", t.spacing.to_vec())?;
        d.set_item("origin", t.origin.to_vec())?;
        d.set_item("direction", t.direction.map(|r| r.to_vec()).to_vec())?;
        d.set_item("bounds", (lo.to_vec(), hi.to_vec()))?;
        d.set_item("value_range", self.bt.value_range().map(f64::from).to_vec())?;
        d.set_item("kernel", &self.meta.kernel)?;
        d.set_item("fit", &self.meta.fit_mode)?;
        Ok(d)
    }

    /// Field values at world points, an (n, 3) array -> (n,).
    fn value<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let pts = points_of(&points)?;
        let v: Vec<f64> = py.allow_threads(|| pts.iter().map(|p| self.bt.value(*p)).collect());
        Ok(v.into_pyarray(py))
    }

    /// Field values and world gradients at world points: (n, 3) -> ((n,), (n, 3)).
    fn value_gradient<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<ValuesGradients<'py>> {
        let pts = points_of(&points)?;
        let vg: Vec<(f64, [f64; 3])> =
            py.allow_threads(|| pts.iter().map(|p| self.bt.value_gradient(*p)).collect());
        let v: Vec<f64> = vg.iter().map(|x| x.0).collect();
        let g = Array2::from_shape_fn((vg.len(), 3), |(i, k)| vg[i].1[k]);
        Ok((v.into_pyarray(py), g.into_pyarray(py)))
    }

    /// Writes a `.btv` file (atomically): every ordinate (`store="lattice"`), or the
    /// samples and the recipe (`store="samples"`, about 4 bytes per voxel; loaded on
    /// demand, with the ordinates of the lattice method). A volume from `convolve`
    /// keeps its float32 samples for this (4 bytes per voxel while it lives).
    #[pyo3(signature = (path, progress=None, store="lattice"))]
    fn save(
        &self,
        py: Python<'_>,
        path: std::path::PathBuf,
        progress: Option<Bound<'_, PyAny>>,
        store: &str,
    ) -> PyResult<()> {
        let samples = match store {
            "lattice" => None,
            "samples" => Some(self.samples.clone().ok_or_else(|| {
                PyValueError::new_err(
                    "this BT Volume was loaded from a .btv file and holds no samples: save it \
                     with store=\"lattice\", or convolve the volume again",
                )
            })?),
            s => {
                return Err(PyValueError::new_err(format!(
                    "store '{s}' (lattice, samples)"
                )))
            }
        };
        // Reports 0 and 1 only; a False at 0 writes nothing (the write itself is atomic).
        run_cancellable(py, progress.as_ref(), |p| {
            p.stage().check()?;
            match &samples {
                Some(s) => save_btv_samples(&path, &s.0, &s.1, &self.meta),
                None => save_btv(&path, &self.bt, &self.meta, &SaveOptions::default()),
            }
        })
    }

    /// The mesh of the isosurface `iso`: (vertices (n, 3), faces (m, 3) uint32,
    /// normals (n, 3)), vertices on the exact surface (see `btvol.BtVolume.mesh`).
    #[pyo3(name = "_mesh", signature = (iso, subdivisions, tolerance, progress=None))]
    fn mesh<'py>(
        &self,
        py: Python<'py>,
        iso: f64,
        subdivisions: usize,
        tolerance: f64,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<MeshArrays<'py>> {
        let opts = MeshOptions {
            subdivisions,
            tolerance,
            ..MeshOptions::default()
        };
        let cubes = self.bt.dims().cubes;
        let m = run_cancellable(py, progress.as_ref(), |p| {
            extract_mesh_box_with_progress(&self.bt, iso, &opts, [0; 3], cubes, p)
        })?;
        let rows = |v: &[[f64; 3]]| Array2::from_shape_fn((v.len(), 3), |(i, k)| v[i][k]);
        let faces = Array2::from_shape_fn((m.triangles.len(), 3), |(i, k)| m.triangles[i][k]);
        Ok((
            rows(&m.positions).into_pyarray(py),
            faces.into_pyarray(py),
            rows(&m.normals).into_pyarray(py),
        ))
    }

    /// `n` points uniform by area on the exact isosurface `iso` and their unit normals
    /// (the field's gradient direction), seeded from a mesh of `subdivisions`:
    /// ((n, 3), (n, 3)); see `btvol.BtVolume.sample_surface`.
    #[pyo3(name = "_sample_surface", signature = (iso, n, seed, subdivisions, progress=None))]
    fn sample_surface<'py>(
        &self,
        py: Python<'py>,
        iso: f64,
        n: usize,
        seed: u64,
        subdivisions: usize,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<SampleArrays<'py>> {
        let opts = MeshOptions {
            subdivisions,
            ..MeshOptions::default()
        };
        let cubes = self.bt.dims().cubes;
        let samples = run_cancellable(py, progress.as_ref(), |p| {
            let mesh = in_part(p, 0.0, 0.9, |p| {
                extract_mesh_box_with_progress(&self.bt, iso, &opts, [0; 3], cubes, p)
            })?;
            let samples = sample_surface(&self.bt, &mesh, iso, n, seed)?;
            p.stage().check()?; // cancelled while sampling: nothing is returned
            Ok(samples)
        })?;
        let rows = |v: &[[f64; 3]]| Array2::from_shape_fn((v.len(), 3), |(i, k)| v[i][k]);
        Ok((
            rows(&samples.positions).into_pyarray(py),
            rows(&samples.normals).into_pyarray(py),
        ))
    }

    /// Renders with the CPU ray tracer: (h, w, 4) uint8 RGBA and (h, w) float32 depth
    /// (see `btvol.BtVolume.render`).
    #[pyo3(name = "_render", signature = (levels, width, height, view, up, perspective, zoom, background, supersample, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn render<'py>(
        &self,
        py: Python<'py>,
        levels: Vec<(f64, (f32, f32, f32), f32)>,
        width: u32,
        height: u32,
        view: Vec<f64>,
        up: Vec<f64>,
        perspective: bool,
        zoom: f64,
        background: (f32, f32, f32, f32),
        supersample: u32,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<ImageArrays<'py>> {
        if levels.len() > MAX_LEVELS {
            return Err(PyValueError::new_err(format!(
                "{} levels given, at most {MAX_LEVELS} are drawn",
                levels.len()
            )));
        }
        if !(zoom.is_finite() && zoom > 0.0) {
            return Err(PyValueError::new_err("zoom must be positive"));
        }
        let levels: Vec<IsoLevel> = levels
            .into_iter()
            .map(|(value, (r, g, b), opacity)| IsoLevel {
                value,
                color: [r, g, b],
                opacity,
            })
            .collect();
        // Framed as `btvol render` frames it: the box of the cubes the surfaces pass.
        let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
        let bt = &self.bt;
        let (lo, hi) = run_cancellable(py, None, |_| bt.active_bounds(&isos))?
            .unwrap_or_else(|| bt.world_bounds());
        let mut camera = Camera::framing(
            lo,
            hi,
            three(view, "view")?,
            three(up, "up")?,
            perspective,
            width,
            height,
        );
        camera.zoom(zoom);
        camera.validate().map_err(py_err)?;
        let (r, g, b, a) = background;
        let opts = RenderOptions {
            background: [r, g, b, a],
            supersample,
            ..RenderOptions::default()
        };
        let img = run_cancellable(py, progress.as_ref(), |p| {
            render_cpu_with_progress(&self.bt, &camera, &levels, &opts, p)
        })?;
        let (w, h) = (img.width as usize, img.height as usize);
        let rgba = Array3::from_shape_vec((h, w, 4), img.rgba)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let depth = Array2::from_shape_vec((h, w), img.depth)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((rgba.into_pyarray(py), depth.into_pyarray(py)))
    }

    fn __repr__(&self) -> String {
        let c = self.bt.dims().cubes;
        format!(
            "BtVolume({}x{}x{} cubes, refinement {}, kernel {})",
            c[0],
            c[1],
            c[2],
            self.bt.refinement(),
            if self.meta.kernel.is_empty() {
                "-"
            } else {
                &self.meta.kernel
            }
        )
    }
}

/// The library's defaults (`btvol::defaults`), for the Python layer's keyword defaults.
#[pyfunction]
fn defaults<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    use btvol::defaults as d;
    let out = PyDict::new(py);
    out.set_item("kernel", d::KERNEL_NAME)?;
    out.set_item("fit", d::FIT_NAME)?;
    out.set_item("refinement", d::REFINEMENT)?;
    out.set_item("mesh_subdivisions", d::MESH_SUBDIVISIONS)?;
    out.set_item("mesh_tolerance", d::MESH_TOLERANCE)?;
    out.set_item("gaussian_sigma", d::GAUSSIAN_SIGMA)?;
    out.set_item("gaussian_radius", d::GAUSSIAN_RADIUS)?;
    out.set_item("mitchell_bc", d::MITCHELL_BC)?;
    out.set_item("surface_color", d::SURFACE_COLOR.map(f64::from).to_vec())?;
    let levels: Vec<Vec<f64>> = d::LEVEL_COLORS
        .iter()
        .map(|c| c.map(f64::from).to_vec())
        .collect();
    out.set_item("level_colors", levels)?;
    out.set_item("see_through", f64::from(d::SEE_THROUGH))?;
    out.set_item("background", d::BACKGROUND.map(f64::from).to_vec())?;
    Ok(out)
}

#[pymodule]
fn _btvol(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(convolve, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    m.add_class::<PyBtVolume>()?;
    m.add("FormatError", m.py().get_type::<FormatError>())?;
    m.add("Cancelled", m.py().get_type::<Cancelled>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
