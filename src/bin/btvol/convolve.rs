//! `btvol convolve`: a sampled volume into a .btv file.

use std::path::PathBuf;
use std::time::Instant;

use btvol::io::{self, CullWindow, SaveOptions};
use btvol::Precision;
use clap::ValueEnum;

use crate::common::{
    convolve_volume, dims3, mb, parse_window, secs, spinner, voxels, Input, InputArgs, KernelArgs,
    Res, SizeArg,
};

/// Storage precisions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PrecisionName {
    /// 32-bit floats.
    F32,
    /// 16-bit floats (half the size, ~3 decimal digits).
    F16,
}

/// What a .btv file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StoreName {
    /// Every ordinate (about 110 B per voxel; loads without convolving).
    Lattice,
    /// The samples and the recipe (4 B per voxel): loaded on demand, convolving where
    /// a surface can be, with the samples' smooth shading normals.
    Samples,
}

/// Convolve a volume with a reconstruction kernel into a BT Volume (.btv).
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    #[command(flatten)]
    size: SizeArg,
    /// Output .btv file.
    #[arg(short, long, value_name = "OUT.btv")]
    output: PathBuf,
    #[command(flatten)]
    kernel: KernelArgs,
    /// Storage precision of the ordinates.
    #[arg(long, value_enum, default_value = "f32", help_heading = "Storage")]
    precision: PrecisionName,
    /// Store only the cubes whose range meets [lo, hi] (lossless for iso levels inside).
    #[arg(long, value_name = "LO,HI", value_parser = parse_window, allow_hyphen_values = true, help_heading = "Storage")]
    cull_window: Option<[f64; 2]>,
    /// Also drop cubes whose range is narrower than T, stored as their mean (lossy).
    #[arg(long, value_name = "T", help_heading = "Storage")]
    flat_threshold: Option<f32>,
    /// What the file holds: every ordinate, or the samples and the recipe.
    #[arg(long, value_enum, default_value = "lattice", help_heading = "Storage")]
    store: StoreName,
}

/// Runs the subcommand.
pub fn run(a: &Args) -> Res<()> {
    if let Some(t) = a.flat_threshold {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!("--flat-threshold {t} must be finite and > 0").into());
        }
    }
    let (vol, name) = match a.input.with_size(&a.size).load()? {
        Input::Volume(v, n) => (v, n),
        Input::Bt { path, .. } => {
            return Err(format!(
                "{} is already a BT Volume (.btv); convolve reads sampled volumes",
                path.display()
            )
            .into())
        }
    };
    let precision = match a.precision {
        PrecisionName::F32 => Precision::F32,
        PrecisionName::F16 => Precision::F16,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let source = format!("{name} (btvol {})", args.join(" "));
    if a.store == StoreName::Samples {
        return store_samples(a, &vol, source, precision);
    }
    let samples = vol.dims();
    let (bt, mut meta, took) =
        convolve_volume(vol, &name, &a.kernel, precision, btvol::Storage::Lattice)?;
    meta.source = source;
    outln!(
        "convolved {} samples with {} ({}, refinement {}) in {}",
        dims3(samples),
        meta.kernel,
        meta.fit_mode,
        bt.refinement(),
        secs(took)
    );
    if let Some(e) = meta.kernel_error {
        outln!(
            "kernel error: max {:.3e}, rms {:.3e} (kernel peak {:.3e})",
            e.max_abs,
            e.rms,
            e.peak
        );
    }
    let opts = SaveOptions {
        precision: None,
        cull: a.cull_window.map(|[lo, hi]| CullWindow { lo, hi }),
        flat_threshold: a.flat_threshold,
    };
    let sp = spinner(format!("writing {}", a.output.display()));
    let t = Instant::now();
    let saved = io::save_btv(&a.output, &bt, &meta, &opts);
    sp.finish_and_clear();
    saved.map_err(|e| format!("{}: {e}", a.output.display()))?;
    let size = std::fs::metadata(&a.output)?.len() as usize;
    outln!(
        "wrote {} in {}: {} cubes, {:.2} MB ({:.1} B per voxel; {:.1} B per voxel in memory)",
        a.output.display(),
        secs(t.elapsed()),
        dims3(bt.dims().cubes),
        mb(size),
        size as f64 / voxels(&bt),
        bt.bytes_per_voxel()
    );
    Ok(())
}

/// `--store samples`: the samples and the recipe, nothing convolved now.
fn store_samples(
    a: &Args,
    vol: &btvol::SampledVolume,
    source: String,
    precision: Precision,
) -> Res<()> {
    if a.kernel.method != crate::common::MethodName::Lattice {
        return Err(
            "a samples file (--store samples) is convolved by the lattice method when it is \
             loaded; --method applies to lattice files"
                .into(),
        );
    }
    if a.cull_window.is_some() || a.flat_threshold.is_some() {
        return Err(
            "--cull-window and --flat-threshold drop ordinates of a lattice file; a samples \
             file (--store samples) holds no ordinates"
                .into(),
        );
    }
    let filter = a.kernel.filter()?;
    let opts = a
        .kernel
        .convolve_options(precision, btvol::Storage::on_demand());
    let recipe = io::Recipe::new(&filter, &opts);
    let meta = io::BtvMeta::from_filter(&filter, source);
    let t = Instant::now();
    io::save_btv_samples(&a.output, vol, &recipe, &meta)
        .map_err(|e| format!("{}: {e}", a.output.display()))?;
    let size = std::fs::metadata(&a.output)?.len() as usize;
    let n = vol.data().len();
    outln!(
        "wrote {} in {}: the {} samples and the recipe ({}, {}, refinement {}), {:.2} MB \
         ({:.1} B per voxel); loaded on demand",
        a.output.display(),
        secs(t.elapsed()),
        dims3(vol.dims()),
        meta.kernel,
        meta.fit_mode,
        filter.options().refinement,
        mb(size),
        size as f64 / n as f64
    );
    Ok(())
}
