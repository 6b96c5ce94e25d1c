//! `sim-feeder score`: the metrics of a `poses.csv`, as JSON. The file carries only the
//! covariance's diagonal, so the NEES is taken with that (`"nees_covariance": "diagonal"`, and a
//! note on stderr).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use sim_feeder::envelope::Envelope;
use sim_feeder::score::{NeesCovariance, RANGE_BIN_M, read_poses_csv, score};

use super::args::SpeedPlusArgs;

#[derive(Args)]
pub(super) struct ScoreArgs {
    /// poses.csv.
    poses: PathBuf,
    #[command(flatten)]
    speedplus: SpeedPlusArgs,
    /// Envelope file whose range the range bins fit (default: the built-in one's 0.2 m bins).
    #[arg(long)]
    envelope: Option<PathBuf>,
}

pub(super) fn run(a: ScoreArgs) -> anyhow::Result<ExitCode> {
    let recs = read_poses_csv(&a.poses)?;
    let bin_m = match &a.envelope {
        Some(p) => Envelope::load(p)?.range_bin_m(),
        None => RANGE_BIN_M,
    };
    let mut m = score(&recs, a.speedplus.thresholds(), bin_m);
    // poses.csv has the diagonal only (read with zeros off it)
    m.nees_covariance = NeesCovariance::Diagonal;
    outln!("{}", serde_json::to_string_pretty(&m)?);
    eprintln!(
        "score: NEES from the covariance's diagonal only (poses.csv has no off-diagonal terms; \
         the HIL run's metrics.json uses the full 6x6): {} of {} valid frames{}",
        m.nees_frames,
        m.valid_frames,
        if m.nees_frames == 0 {
            ", nees_mean and nees_inside_95 undefined (null)"
        } else {
            ""
        }
    );
    Ok(ExitCode::SUCCESS)
}
