//! `btvol mesh`: exact isosurfaces as a triangle mesh (.ply, .obj, .stl, .vtp).

use std::path::PathBuf;
use std::time::Instant;

use btvol::io::{write_mesh, MeshFormat, MESH_EXTENSIONS};
use btvol::mesh::{extract_mesh_box_with_progress, Mesh, MeshOptions};
use btvol::IsoChoice;

use crate::common::{
    parse_iso_choice, resolve_isos, secs, spinner, with_bar, InputArgs, KernelArgs, Res, SizeArg,
};

/// Extract isosurfaces as a triangle mesh whose vertices lie on the exact surface.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    #[command(flatten)]
    size: SizeArg,
    /// Iso level: a value, a percentile of the data (p95) or otsu; repeat for several
    /// surfaces in one mesh (VTP, PLY: with an `iso` value per vertex). Default: 50 for
    /// the bucky default, else otsu.
    #[arg(long, value_parser = parse_iso_choice, allow_hyphen_values = true)]
    iso: Vec<IsoChoice>,
    /// Output mesh: .ply (binary), .obj, .stl (binary) or .vtp (VTK XML PolyData,
    /// compressed). Written as VTK's filters write them: normals towards lower values,
    /// triangles counter-clockwise around them.
    #[arg(short, long, value_name = "OUT.{ply,obj,stl,vtp}")]
    output: PathBuf,
    /// How far, in voxels, the flat triangles may stay from the exact surface (at their
    /// edge midpoints and centres): the mesh is refined until they do. Smaller gives
    /// more triangles.
    #[arg(long, default_value_t = MeshOptions::default().tolerance)]
    tolerance: f64,
    /// A uniform mesh instead: marching tetrahedra on this many fine cells per BT cube
    /// edge, 1..=8 (about 3 s^2 times marching cubes' triangles); 0 for the
    /// error-driven mesh.
    #[arg(long, default_value_t = MeshOptions::default().subdivisions)]
    subdivisions: usize,
    #[command(flatten)]
    kernel: KernelArgs,
}

/// Runs the subcommand.
pub fn run(a: &Args) -> Res<()> {
    let format = MeshFormat::from_path(&a.output).ok_or_else(|| {
        format!(
            "{}: unknown mesh file extension (known: {MESH_EXTENSIONS})",
            a.output.display()
        )
    })?;
    let (bt, meta) = a.input.with_size(&a.size).load_bt(&a.kernel)?;
    let isos = resolve_isos(&bt, &meta, &a.iso);
    let opts = MeshOptions {
        subdivisions: a.subdivisions,
        tolerance: a.tolerance,
        normals: a.kernel.normals(),
    };
    let mut parts = Vec::with_capacity(isos.len());
    let t = Instant::now();
    for &iso in &isos {
        let cubes = bt.dims().cubes;
        let mesh = with_bar(format!("extracting the isosurface {iso}"), |p| {
            extract_mesh_box_with_progress(&bt, iso, &opts, [0; 3], cubes, p)
        })?;
        if mesh.triangles.is_empty() {
            let [lo, hi] = bt.value_range();
            eprintln!("btvol: warning: no surface at iso {iso} (values span [{lo}, {hi}])");
        }
        parts.push((iso, mesh));
    }
    let took = t.elapsed();
    let sp = spinner(format!("writing {}", a.output.display()));
    let written = write_mesh(&a.output, &parts, format);
    sp.finish_and_clear();
    written?;
    let count = |f: fn(&Mesh) -> usize| parts.iter().map(|(_, m)| f(m)).sum::<usize>();
    let isos: Vec<String> = isos.iter().map(|v| v.to_string()).collect();
    outln!(
        "extracted iso {} in {}: {} vertices, {} triangles, area {:.6}; wrote {}",
        isos.join(", "),
        secs(took),
        count(|m| m.positions.len()),
        count(|m| m.triangles.len()),
        parts.iter().map(|(_, m)| m.area()).sum::<f64>(),
        a.output.display()
    );
    Ok(())
}
