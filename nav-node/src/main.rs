//! # nav-node: the flight node, `nav-node run | check | bench` (DESIGN §11)
//!
//! A thin binary around the pure pipeline (nav-pipeline): [`node`] runs it between the
//! iceoryx2 services (frames in on `nav/frames`, a pose per frame out on `nav/pose`, health at
//! its period on `nav/health`, commands on `nav/command`); [`check`] explains what a
//! configuration resolves to; [`bench`] measures the budget offline. It links no test
//! equipment (tests/dependency_rule.rs checks it).
#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use nav_pipeline::Pipeline;
use nav_pipeline::manifest::Manifest;

use crate::config::{Config, LogFormat};

#[global_allocator]
static ALLOC: sys::CountingAlloc = sys::CountingAlloc;

/// `println!` that carries on when stdout is closed (`nav-node check ... | head`): the exit code
/// matters more than lines nobody reads, and a panic on a broken pipe helps no one.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod bench;
mod check;
mod config;
mod node;
mod realtime;
mod sys;

#[derive(Parser)]
#[command(
    name = "nav-node",
    version,
    about = "Deterministic real-time relative-navigation node"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the flight node.
    Run {
        /// Configuration file.
        #[arg(long, default_value = "deploy/config/nav-node.toml")]
        config: PathBuf,
    },
    /// Validate the configuration and models; print what was resolved and the per-stage budget.
    Check {
        /// Configuration file.
        #[arg(long, default_value = "deploy/config/nav-node.toml")]
        config: PathBuf,
    },
    /// Per-stage latency, offline (no IPC), on synthetic or recorded frames.
    Bench(bench::BenchArgs),
}

fn init_logging(cfg: &Config) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(&cfg.logging.level));
    let b = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(filter);
    match cfg.logging.format {
        LogFormat::Text => b.init(),
        LogFormat::Json => b.json().init(),
    }
}

/// Loads and checks config and manifest (files present, sha256).
pub fn load(config: &Path) -> anyhow::Result<(Config, Manifest)> {
    let cfg = Config::load(config)?;
    let manifest = Manifest::load(&cfg.manifest_path())
        .with_context(|| format!("config {}: [model] manifest", config.display()))?;
    manifest.verify_files()?;
    if let Some(want) = &cfg.model.target_sha256 {
        let got = manifest.target.as_ref().map(|t| t.sha256.as_str());
        if got.is_none_or(|g| !g.eq_ignore_ascii_case(want)) {
            anyhow::bail!(
                "config {}: [model] target_sha256 is {want}, but the model {} has {}: this model \
                 registers against another target",
                config.display(),
                manifest.path.display(),
                got.map_or_else(
                    || "no [target]".to_owned(),
                    |g| format!("target sha256 {g}")
                ),
            );
        }
    }
    Ok((cfg, manifest))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run { config } => run(&config),
        Command::Check { config } => check::check(&config),
        Command::Bench(a) => bench::run(a),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(config: &Path) -> anyhow::Result<ExitCode> {
    let (cfg, manifest) = load(config)?;
    // refused before anything starts, with the message `check` gives
    node::checked_ipc_config(&cfg)?;
    init_logging(&cfg);
    // before the models load: pages locked from here on, the backbone thread inherits the policy
    let rt = realtime::apply(&cfg).map_err(|r| realtime::stop_error(&cfg, &r))?;
    for d in &rt.done {
        tracing::info!("real-time: {d}");
    }
    for r in &rt.refused {
        tracing::warn!("real-time setting not applied, continuing without it: {r}");
    }
    tracing::info!(model = %manifest.path.display(), model_id = format!("{:016x}", manifest.model_id), "loading models");
    let pipeline = build_pipeline(&cfg, &manifest)?;
    node::run(&cfg, pipeline)?;
    Ok(ExitCode::SUCCESS)
}

/// Builds the pipeline of `cfg`; a refusal names the config file.
pub fn build_pipeline(cfg: &Config, manifest: &Manifest) -> anyhow::Result<Pipeline> {
    Pipeline::new(&cfg.pipeline(), manifest)
        .with_context(|| format!("config {}", cfg.path.display()))
}
