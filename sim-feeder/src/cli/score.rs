//! `sim-feeder score`: the metrics of a `poses.csv`, as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use sim_feeder::score::{RANGE_BIN_M, read_poses_csv, score};

use super::args::SpeedPlusArgs;

#[derive(Args)]
pub(super) struct ScoreArgs {
    /// poses.csv.
    poses: PathBuf,
    #[command(flatten)]
    speedplus: SpeedPlusArgs,
}

pub(super) fn run(a: ScoreArgs) -> anyhow::Result<ExitCode> {
    let recs = read_poses_csv(&a.poses)?;
    let m = score(&recs, a.speedplus.thresholds(), RANGE_BIN_M);
    println!("{}", serde_json::to_string_pretty(&m)?);
    Ok(ExitCode::SUCCESS)
}
