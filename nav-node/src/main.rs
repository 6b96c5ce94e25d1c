//! `nav-node run | check | bench` (DESIGN §11).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use nav_node::config::{Config, LogFormat};
use nav_node::manifest::Manifest;
use nav_node::pipeline::Pipeline;

mod bench;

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
    /// Per-stage latency, offline (no IPC), on synthetic frames.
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
    Ok((cfg, manifest))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run { config } => run(&config),
        Command::Check { config } => check(&config),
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
    init_logging(&cfg);
    // before the models load: pages locked from here on, the backbone thread inherits the policy
    let rt = nav_node::realtime::apply(&cfg).map_err(|r| {
        anyhow::anyhow!(
            "config {}: {r} (realtime.on_failure = \"stop\")",
            cfg.path.display()
        )
    })?;
    for d in &rt.done {
        tracing::info!("real-time: {d}");
    }
    for r in &rt.refused {
        tracing::warn!("real-time setting not applied, continuing without it: {r}");
    }
    tracing::info!(model = %manifest.path.display(), model_id = format!("{:016x}", manifest.model_id), "loading models");
    let pipeline = Pipeline::new(&cfg, &manifest)?;
    nav_node::node::run(&cfg, pipeline)?;
    Ok(ExitCode::SUCCESS)
}

fn check(config: &Path) -> anyhow::Result<ExitCode> {
    let (cfg, manifest) = load(config)?;
    println!("config     {}", cfg.path.display());
    println!(
        "manifest   {} (model id {:016x}, {} parameters)",
        manifest.path.display(),
        manifest.model_id,
        manifest.parameters
    );
    for (name, f) in &manifest.files {
        let ins: Vec<String> = f
            .inputs
            .iter()
            .map(|t| format!("{} {:?}", t.name, t.shape))
            .collect();
        let outs: Vec<String> = f
            .outputs
            .iter()
            .map(|t| format!("{} {:?}", t.name, t.shape))
            .collect();
        println!(
            "  {name:<10} {} sha256 ok; in {}; out {}; {:.1} MFLOP",
            f.file,
            ins.join(", "),
            outs.join(", "),
            f.flops as f64 / 1e6
        );
    }
    println!(
        "camera     rgb {}x{}, depth {}x{} (matches the model inputs)",
        cfg.camera.rgb_width,
        cfg.camera.rgb_height,
        cfg.camera.depth_width,
        cfg.camera.depth_height
    );
    println!(
        "gate       tau_orth {}, tau_det {}, motion gate {} ({} deg/s + {} deg, {} m/s + {} m)",
        cfg.gate.tau_orth,
        cfg.gate.tau_det,
        if cfg.gate.motion_gate { "on" } else { "off" },
        cfg.gate.max_rate_deg_s,
        cfg.gate.motion_margin_deg,
        cfg.gate.max_speed_m_s,
        cfg.gate.motion_margin_m
    );
    println!(
        "tracker    acquire {} frames, LOST after {} rejects or a {} ms gap, {} recompute(s)",
        cfg.tracker.acquire_frames,
        cfg.tracker.max_consecutive_rejects,
        cfg.tracker.max_gap_ms,
        cfg.tracker.max_recomputes
    );
    let ipc = nav_node::node::ipc_config(&cfg);
    println!(
        "timing     {:?} pacing, deadline {} ms, health every {} ms; {} backbone thread(s); iceoryx2 prefix {}",
        cfg.timing.pacing,
        cfg.timing.deadline_ms,
        cfg.timing.health_period_ms,
        cfg.threads.backbones,
        ipc.prefix.as_deref().unwrap_or("(default)")
    );
    let rt = &cfg.realtime;
    println!(
        "realtime   mlockall {}, {}, pin cores {:?}; when refused: {:?}",
        if rt.mlockall { "on" } else { "off" },
        match rt.sched_fifo_priority {
            0 => "normal scheduling".to_string(),
            p => format!("SCHED_FIFO priority {p}"),
        },
        cfg.threads.pin_cores,
        rt.on_failure
    );
    // the budget: load the models and time each stage on synthetic frames
    let pipeline = Pipeline::new(&cfg, &manifest)?;
    let report = bench::measure(
        pipeline,
        &cfg,
        &manifest,
        &bench::FrameSet::synthetic(&cfg, 4),
        30,
    )?;
    println!(
        "budget     per-stage latency over 30 frames after warm-up (p50 / p99 µs), deadline {} ms:",
        cfg.timing.deadline_ms
    );
    for s in &report.stages {
        println!("  {:<16} {:>8} / {:>8}", s.name, s.p50_us, s.p99_us);
    }
    let margin = cfg.timing.deadline_ms * 1000.0 - report.total.p99_us as f64;
    println!(
        "  {:<16} {:>8} / {:>8}   margin to the deadline at p99: {:.0} µs ({:.0} %)",
        "total",
        report.total.p50_us,
        report.total.p99_us,
        margin,
        100.0 * margin / (cfg.timing.deadline_ms * 1000.0)
    );
    Ok(ExitCode::SUCCESS)
}
