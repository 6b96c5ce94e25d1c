//! `sim-feeder replay`: a recording into shared memory on `nav/frames`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use sim_feeder::recording::Recording;
use sim_feeder::replay::{
    DEFAULT_MAX_GAP, LoopedSource, Pace, RecordingSource, ReplayOptions, ReplaySummary, replay,
};
use sim_feeder::score::Percentiles;

use super::args::IpcArgs;

#[derive(Args)]
pub(super) struct ReplayArgs {
    /// Recording to replay.
    recording: PathBuf,
    /// Pacing.
    #[arg(long, default_value = "realtime")]
    pace: Pace,
    /// Lockstep: seconds to wait for each pose (also the longest wait on a full subscriber).
    #[arg(long, default_value_t = 10.0)]
    pose_timeout_s: f64,
    /// Seconds to wait for a first subscriber (0: send at once).
    #[arg(long, default_value_t = 10.0)]
    wait_s: f64,
    /// Realtime: refuse a frame due more than this many seconds after the one before.
    #[arg(long, default_value_t = DEFAULT_MAX_GAP.as_secs_f64())]
    max_gap_s: f64,
    /// Play the recording this many times in a row (seq and time continue: soaks, long runs).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    r#loop: u64,
    /// Replay only the first N frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    ipc: IpcArgs,
}

pub(super) fn run(a: ReplayArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let rec = Recording::open(&a.recording)?;
    let mut looped;
    let mut single;
    let source: &mut dyn sim_feeder::recording::source::FrameSource = if a.r#loop > 1 {
        looped = LoopedSource::new(&rec, a.r#loop)?;
        &mut looped
    } else {
        single = RecordingSource::new(&rec)?;
        &mut single
    };
    let opts = ReplayOptions {
        pace: a.pace,
        ipc: a.ipc.config(),
        pose_timeout: Duration::from_secs_f64(a.pose_timeout_s.max(0.001)),
        wait_for_subscriber: Duration::from_secs_f64(a.wait_s.max(0.0)),
        max_frames: a.frames,
        max_gap: Duration::try_from_secs_f64(a.max_gap_s)
            .map_err(|_| anyhow::anyhow!("--max-gap-s {}: not a duration", a.max_gap_s))?,
        quiet,
    };
    // the errors name the recording, the frame or the service themselves
    let s = replay(source, &opts)?;
    if a.json {
        outln!("{}", serde_json::to_string(&s)?);
    } else {
        outln!("{}", summary_line(&s, rec.frame_count() * a.r#loop));
    }
    Ok(if s.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// The summary for people: frames, rate, losses, jitter and round trip.
fn summary_line(s: &ReplaySummary, recorded: u64) -> String {
    let fmt = |p: Option<Percentiles>| {
        p.map_or("-".to_string(), |p| {
            format!(
                "p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
                p.p50, p.p99, p.max
            )
        })
    };
    format!(
        "replayed {} of {} frames ({:?}) in {:.2} s: {:.1} frames/s; undelivered {}{}; jitter {}; round trip {}{}",
        s.frames,
        recorded,
        s.pace,
        s.elapsed_s,
        s.rate_hz,
        s.undelivered,
        if s.resent > 0 {
            format!("; sent again {} (a subscriber not yet connected)", s.resent)
        } else {
            String::new()
        },
        fmt(s.jitter_us),
        fmt(s.round_trip_us),
        if s.interrupted { "; interrupted" } else { "" }
    )
}
