//! `sim-feeder render`: a scenario or a trajectory CSV into an MCAP recording.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use sim_feeder::run::{BackgroundChoice, PoseSource, RenderRun, RunError, SceneOptions};
use sim_feeder::scenario::{DEFAULT_RATE_HZ, ScenarioKind};

use super::args::{CameraArgs, MeshArgs, default_threads, parse_vec3};

#[derive(Args)]
#[group(id = "poses", required = true, multiple = false)]
struct PoseArgs {
    /// Built-in scenario.
    #[arg(long, group = "poses", requires = "seed")]
    scenario: Option<ScenarioKind>,
    /// Trajectory CSV (header t_s,x,y,z,qw,qx,qy,qz).
    #[arg(long, group = "poses")]
    trajectory: Option<PathBuf>,
}

#[derive(Args)]
pub(super) struct RenderArgs {
    #[command(flatten)]
    poses: PoseArgs,
    /// Scenario seed (also seeds the sensor noise; 0 for trajectories if not given).
    #[arg(long)]
    seed: Option<u64>,
    /// Number of frames (scenarios: default 200; trajectories: the first N rows).
    #[arg(long)]
    frames: Option<usize>,
    /// Scenario frame rate, Hz.
    #[arg(long, default_value_t = DEFAULT_RATE_HZ)]
    rate_hz: f64,
    /// Output recording (.mcap).
    #[arg(long)]
    out: PathBuf,
    /// Background instead of the scenario's (trajectories: black).
    #[arg(long)]
    background: Option<BackgroundChoice>,
    /// Direction towards the sun in the camera frame, `x,y,z` (default: the scenario's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    sun: Option<[f64; 3]>,
    #[command(flatten)]
    mesh: MeshArgs,
    /// No sensor noise (RGB shot/read noise and depth error).
    #[arg(long)]
    no_noise: bool,
    /// Gaussian blur of the RGB image, σ in pixels.
    #[arg(long, default_value_t = 0.0)]
    blur_px: f32,
    /// Variation profile: a built-in name (nominal, harsh-light, plenoptic, optics,
    /// model-error, miscalibrated) or a profile file; its ranges are drawn from the seed.
    #[arg(long, value_name = "NAME|FILE")]
    variation: Option<String>,
    #[command(flatten)]
    camera: CameraArgs,
    /// Render threads (frames are identical for any count).
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

pub(super) fn run(a: RenderArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let source = match (a.poses.scenario, a.poses.trajectory) {
        (Some(kind), None) => PoseSource::Scenario {
            kind,
            seed: a.seed.expect("clap requires --seed with --scenario"),
            frames: a.frames,
            rate_hz: a.rate_hz,
        },
        (None, Some(path)) => PoseSource::Trajectory {
            path,
            frames: a.frames,
            seed: a.seed.unwrap_or(0),
        },
        _ => bail!("give exactly one of --scenario or --trajectory"),
    };
    let opts = SceneOptions {
        camera: a.camera.model()?,
        background: a.background,
        sun: a.sun,
        mesh: a.mesh.mesh(),
        no_noise: a.no_noise,
        blur_px: a.blur_px,
        variation: a
            .variation
            .as_deref()
            .map(sim_feeder::variation::Profile::load)
            .transpose()?,
        ..SceneOptions::default()
    }
    .with_files(
        a.camera.files.camera.as_deref(),
        a.camera.files.envelope.as_deref(),
    )?;
    let run = RenderRun::new(&source, &opts)?;
    sim_feeder::signal::install();
    let s = match run.render_to_recording(&a.out, a.force, a.threads, quiet) {
        Err(e @ RunError::Interrupted { .. }) => {
            eprintln!("render: {e}");
            return Ok(ExitCode::from(130));
        }
        r => r?,
    };
    outln!(
        "rendered {} frames ({}, seed {}, variation {}, {} background) to {} in {:.2} s: {:.0} frames/s on {} thread(s)",
        s.frames,
        run.info.scenario,
        run.info.seed,
        run.info
            .extra
            .get("variation")
            .map_or("nominal", String::as_str),
        run.info.background,
        s.path.display(),
        s.elapsed_s,
        s.frames_per_s,
        s.threads
    );
    Ok(ExitCode::SUCCESS)
}
