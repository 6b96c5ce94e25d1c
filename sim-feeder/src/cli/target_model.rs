//! `sim-feeder target-model`: the target mesh as a binary PLY for the node's refinement
//! (DESIGN §6, §11), the built-in mock-up unless `--mesh` names an OBJ.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use sim_feeder::target_model::TargetModel;

#[derive(Args)]
pub(super) struct TargetModelArgs {
    /// Output file (.ply).
    #[arg(long)]
    out: PathBuf,
    /// Target mesh (Wavefront OBJ) instead of the built-in mock-up, loaded as `render --mesh`.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Scale applied to the mesh's vertices (e.g. 0.001 for a model in millimetres).
    #[arg(long, default_value_t = 1.0, requires = "mesh")]
    mesh_scale: f64,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

pub(super) fn run(a: TargetModelArgs) -> anyhow::Result<ExitCode> {
    let model = match &a.mesh {
        Some(path) => TargetModel::from_obj(path, a.mesh_scale)?,
        None => TargetModel::mockup(),
    };
    let bytes = model.write(&a.out, a.force)?;
    let (lo, hi) = model.bounding_box();
    let dropped = match model.degenerate {
        0 => String::new(),
        n => format!(" ({n} degenerate triangles left out)"),
    };
    outln!(
        "wrote {} ({} bytes): target model {} at scale {:?}, {} vertices, {} faces{dropped}, \
         bounding box x [{:.4}, {:.4}] y [{:.4}, {:.4}] z [{:.4}, {:.4}] m",
        a.out.display(),
        bytes,
        model.name,
        model.scale,
        model.vertices.len(),
        model.faces.len(),
        lo[0],
        hi[0],
        lo[1],
        hi[1],
        lo[2],
        hi[2],
    );
    Ok(ExitCode::SUCCESS)
}
