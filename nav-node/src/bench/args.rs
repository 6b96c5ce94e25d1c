//! `nav-node bench` arguments.

use std::path::PathBuf;

use clap::Args;

/// `nav-node bench` arguments.
#[derive(Args)]
pub struct BenchArgs {
    /// Configuration file.
    #[arg(long, default_value = "deploy/config/nav-node.toml")]
    pub config: PathBuf,
    /// Frames measured (after 10 of warm-up); p99.9 means something from 1000 on.
    #[arg(long, default_value_t = 500)]
    pub frames: usize,
    /// Frames from this recording (any sim-feeder MCAP of the configured geometry), e.g. one
    /// made by `sim-feeder render --scenario approach --seed 1 --out runs/bench.mcap`.
    #[arg(long, conflicts_with_all = ["scenario", "seed", "synthetic"])]
    pub recording: Option<PathBuf>,
    /// Distinct frames of the recording held in memory (about 456 KB each at the default
    /// geometry). The bench resets the pipeline each time it wraps round them, so one measured
    /// frame in this many is an acquisition; a node in flight acquires once and then tracks, and
    /// `--distinct 1000` with a recording of 1000 frames or more comes closer to it [default:
    /// 100].
    #[arg(long)]
    pub distinct: Option<usize>,
    /// Not in this binary (the flight binary does not render): the error says which
    /// `sim-feeder render` command makes the recording to pass with `--recording`.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Seed of `--scenario`.
    #[arg(long, requires = "scenario")]
    pub seed: Option<u64>,
    /// Synthetic frames of the configured geometry (no scene: a texture and a plate of depth);
    /// the default when no recording is given.
    #[arg(long, conflicts_with_all = ["scenario", "seed"])]
    pub synthetic: bool,
    /// Backbone threads (1 or 2), overriding the config.
    #[arg(long)]
    pub threads: Option<u32>,
    /// Threads sharing each matrix product (`[threads] matmul`, 1 to 16), overriding the config.
    #[arg(long)]
    pub matmul: Option<u32>,
    /// Also measure frame transport (publish → receive, 456 KB frames) over iceoryx2.
    #[arg(long)]
    pub transport: bool,
    /// Pin the measuring thread to this core (overrides the config's first pinned core).
    #[arg(long)]
    pub pin: Option<usize>,
    /// The core of the transport's sender thread, as the camera or sim-feeder process would have
    /// one of its own [default: with the receiver pinned, the first other core this process may
    /// use (the receiver's own when there is none, which the report says); else not pinned].
    #[arg(long, requires = "transport")]
    pub sender_core: Option<usize>,
    /// Budget check against this frame period, ms (default: the config's deadline): margin per
    /// stage and in total; exit code 3 when the total p99.9 does not fit.
    #[arg(long)]
    pub period_ms: Option<f64>,
    /// This machine's peak GFLOP/s on one core, to report the fraction the backbones reach.
    #[arg(long)]
    pub peak_gflops: Option<f64>,
    /// Write a histogram of the per-frame total latency as an SVG file (a build with the
    /// `histogram` feature; plots are test equipment, so flight builds leave it out).
    #[arg(long)]
    pub histogram: Option<PathBuf>,
    /// Also profile the three models node by node (tract's optimised graphs, on zero inputs):
    /// where each stage's time goes, with the matrix-product shapes and kernels tract chose.
    #[arg(long)]
    pub nodes: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}
