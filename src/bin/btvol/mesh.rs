//! `btvol mesh`: the exact isosurface as a triangle mesh (.ply, .obj, .vtp).

use std::path::PathBuf;
use std::time::Instant;

use btvol::mesh::{extract_mesh, MeshOptions};

use crate::common::{
    default_iso, parse_finite, secs, spinner, InputArgs, KernelArgs, Res, SizeArg,
};
use crate::meshio::{write_mesh, MeshFormat};

/// Extract an isosurface as a triangle mesh whose vertices lie on the exact surface.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    #[command(flatten)]
    size: SizeArg,
    /// Iso value. Default: 50 for the bucky default, else the middle of the value range.
    #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
    iso: Option<f64>,
    /// Output mesh: .ply (binary), .obj or .vtp (VTK XML PolyData).
    #[arg(short, long, value_name = "OUT.{ply,obj,vtp}")]
    output: PathBuf,
    /// Fine cells per BT cube edge, 1..=8 (more gives smaller triangles).
    #[arg(long, default_value_t = MeshOptions::default().subdivisions)]
    subdivisions: usize,
    #[command(flatten)]
    kernel: KernelArgs,
}

/// Runs the subcommand.
pub fn run(a: &Args) -> Res<()> {
    let format = MeshFormat::from_path(&a.output)?;
    let (bt, meta) = a.input.with_size(&a.size).load_bt(&a.kernel)?;
    let iso = a.iso.unwrap_or_else(|| default_iso(&bt, &meta));
    let sp = spinner(format!("extracting the isosurface {iso}"));
    let t = Instant::now();
    let mesh = extract_mesh(
        &bt,
        iso,
        &MeshOptions {
            subdivisions: a.subdivisions,
        },
    );
    let took = t.elapsed();
    sp.finish_and_clear();
    let mesh = mesh?;
    if mesh.triangles.is_empty() {
        let [lo, hi] = bt.value_range();
        eprintln!("btvol: warning: no surface at iso {iso} (values span [{lo}, {hi}])");
    }
    let sp = spinner(format!("writing {}", a.output.display()));
    let written = write_mesh(&a.output, &mesh, format);
    sp.finish_and_clear();
    written?;
    outln!(
        "extracted iso {iso} in {}: {} vertices, {} triangles, area {:.6}; wrote {}",
        secs(took),
        mesh.positions.len(),
        mesh.triangles.len(),
        mesh.area(),
        a.output.display()
    );
    Ok(())
}
