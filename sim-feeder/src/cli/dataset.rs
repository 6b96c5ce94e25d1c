//! `sim-feeder dataset` (training data for models/) and `sim-feeder import` (a folder into a
//! recording): the two ways images become files for something other than replay.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use sim_feeder::dataset::{DatasetScene, DatasetSpec, write_dataset};
use sim_feeder::import::import_folder;
use sim_feeder::scenario::DEFAULT_RATE_HZ;

use super::args::{MeshArgs, SceneFileArgs, default_threads};

#[derive(Args)]
pub(super) struct DatasetArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Single frames sampled over the envelope.
    #[arg(long, default_value_t = 10_000)]
    singles: usize,
    /// Sequences (the built-in scenarios in turn, each with its own seed).
    #[arg(long, default_value_t = 300)]
    sequences: usize,
    /// Frames per sequence.
    #[arg(long, default_value_t = 40)]
    sequence_length: usize,
    /// Master seed (keep training and evaluation seeds apart).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fraction of single frames with the Earth behind the target (default: the envelope's,
    /// 0.5 for the built-in one).
    #[arg(long)]
    earth_fraction: Option<f64>,
    /// Variation profiles and their shares, `NAME|FILE[:FRACTION],…` (fractions add up to 1),
    /// e.g. `nominal:0.4,harsh-light:0.2,plenoptic:0.2,optics:0.2`; one profile alone is all.
    #[arg(long, value_name = "MIX", default_value = "nominal")]
    variation: String,
    #[command(flatten)]
    mesh: MeshArgs,
    #[command(flatten)]
    files: SceneFileArgs,
    /// Render threads (files are identical for any count).
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    /// Overwrite a complete dataset.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
pub(super) struct ImportArgs {
    /// Folder with poses.csv, images and depth maps.
    dir: PathBuf,
    /// Output recording (.mcap).
    #[arg(long)]
    out: PathBuf,
    /// Camera file instead of the folder's camera.toml (sizes, when given, must match the
    /// images).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

pub(super) fn run_dataset(a: DatasetArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let spec = DatasetSpec {
        singles: a.singles,
        sequences: a.sequences,
        sequence_length: a.sequence_length,
        rate_hz: DEFAULT_RATE_HZ,
        seed: a.seed,
        earth_fraction: a.earth_fraction,
        variation: sim_feeder::variation::Mix::parse(&a.variation)?,
    };
    let scene = DatasetScene {
        mesh: a.mesh.mesh(),
        camera: a.files.camera,
        envelope: a.files.envelope,
    };
    let start = std::time::Instant::now();
    let n = write_dataset(&a.out, &spec, &scene, a.threads, a.force, quiet)?;
    let s = start.elapsed().as_secs_f64();
    outln!(
        "dataset {}: {n} frames ({} singles, {} sequences of {}) in {s:.1} s ({:.0} frames/s)",
        a.out.display(),
        spec.singles,
        spec.sequences,
        spec.sequence_length,
        n as f64 / s
    );
    Ok(ExitCode::SUCCESS)
}

pub(super) fn run_import(a: ImportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let s = import_folder(&a.dir, &a.out, a.camera.as_deref(), a.force, quiet)?;
    outln!(
        "imported {} frames ({}x{}, depth {}x{}) into {}; {} non-finite depth values written as 0",
        s.frames,
        s.camera.rgb.width,
        s.camera.rgb.height,
        s.camera.depth.width,
        s.camera.depth.height,
        a.out.display(),
        s.non_finite_depth
    );
    Ok(ExitCode::SUCCESS)
}
