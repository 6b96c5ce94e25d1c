//! The command line of DESIGN §11: one module per subcommand (group), each with its arguments
//! and the function that runs it; [`args`] holds what several share.

/// `println!` that carries on when stdout is closed (`sim-feeder hil ... | head`): the files written and
/// the exit code matter more than lines nobody reads, and a panic on a broken pipe helps no one.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that carries on when stdout is closed (see `outln!`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

mod args;
mod dataset;
mod hil;
mod info;
mod render;
mod replay;
mod score;
mod target_model;
mod variations;
mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "sim-feeder",
    version,
    about = "Renders and replays rendezvous trajectories for HIL tests of nav-node"
)]
pub(crate) struct Cli {
    /// No progress bars or periodic progress lines.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scenario or a trajectory CSV into an MCAP recording.
    Render(render::RenderArgs),
    /// Replay a recording into shared memory on nav/frames.
    Replay(replay::ReplayArgs),
    /// Write training data (single frames and sequences) for models/.
    Dataset(dataset::DatasetArgs),
    /// Turn a folder of images, depth maps and poses.csv into a recording.
    Import(dataset::ImportArgs),
    /// Print what a recording holds.
    Info(info::InfoArgs),
    /// Replay through the real node in lockstep, score the poses, write poses.csv, metrics.json, report.html.
    Hil(Box<hil::HilArgs>),
    /// Score a poses.csv (as written by `hil`).
    Score(score::ScoreArgs),
    /// Write the target mesh (built-in mock-up or an OBJ) as a binary PLY for the node's refinement.
    TargetModel(target_model::TargetModelArgs),
    /// Serve a running node's frames, poses and health live to Foxglove (WebSocket).
    View(view::ViewArgs),
    /// List the variation profiles, show one (and what a seed draws from it), or every key.
    Variations(variations::VariationsArgs),
}

impl Cli {
    /// Runs the subcommand; the exit code for a run that did what it was asked (a failed HIL
    /// run is 2, an interrupted replay 130), or the error that stopped it.
    pub(crate) fn run(self) -> anyhow::Result<ExitCode> {
        let quiet = self.quiet;
        match self.command {
            Command::Render(a) => render::run(a, quiet),
            Command::Replay(a) => replay::run(a, quiet),
            Command::Dataset(a) => dataset::run_dataset(a, quiet),
            Command::Import(a) => dataset::run_import(a, quiet),
            Command::Info(a) => info::run(a),
            Command::Hil(a) => hil::run(*a, quiet),
            Command::Score(a) => score::run(a),
            Command::TargetModel(a) => target_model::run(a),
            Command::View(a) => view::run(a, quiet),
            Command::Variations(a) => variations::run(a),
        }
    }
}
