//! `nav-node bench`: per-stage latency of the pipeline, offline (no IPC), on synthetic frames
//! of the configured geometry (default) or a recording's; optionally the frame transport over
//! iceoryx2, a node-by-node profile, and (feature `histogram`) an SVG of the distribution.
//!
//! The flight binary does not render: frames of a scene come from a recording, made with
//! `sim-feeder render` (docs/src/design.md §3: the flight binary links no test equipment).

mod args;
mod budget;
mod frames;
#[cfg(feature = "histogram")]
mod histogram;
mod measure;
mod output;
mod profile;
mod transport;

use std::process::ExitCode;

use nav_pipeline::Pipeline;
use nav_pipeline::config::MAX_MATMUL_THREADS;
use nav_pipeline::inference::pin_current_thread;

pub use args::BenchArgs;
pub use frames::FrameSet;
pub use measure::measure;

use frames::DEFAULT_DISTINCT_FRAMES;

/// The frames `a` asks for: a recording's, or synthetic ones.
fn frame_set(a: &BenchArgs, cfg: &crate::config::Config, n: usize) -> anyhow::Result<FrameSet> {
    if let Some(scenario) = &a.scenario {
        let seed = a.seed.unwrap_or(1);
        anyhow::bail!(
            "--scenario {scenario}: nav-node does not render (the flight binary links no renderer); \
             make the frames with `sim-feeder render --scenario {scenario} --seed {seed} --frames {n} \
             --out runs/bench-{scenario}-{seed}.mcap` and pass `--recording \
             runs/bench-{scenario}-{seed}.mcap`"
        );
    }
    match &a.recording {
        Some(path) => FrameSet::recording(cfg, path, n),
        None => FrameSet::synthetic(cfg, 4),
    }
}

/// Writes the histogram of `report` to `path` (feature `histogram`).
#[cfg(feature = "histogram")]
fn write_histogram(
    path: &std::path::Path,
    report: &measure::Report,
    manifest: &nav_pipeline::manifest::Manifest,
) -> anyhow::Result<()> {
    histogram::write_svg(path, report, manifest)
        .map_err(|e| anyhow::anyhow!("--histogram {}: {e}", path.display()))
}

#[cfg(not(feature = "histogram"))]
fn write_histogram(
    path: &std::path::Path,
    _report: &measure::Report,
    _manifest: &nav_pipeline::manifest::Manifest,
) -> anyhow::Result<()> {
    anyhow::bail!(
        "--histogram {}: this nav-node was built without the `histogram` feature (plots are test \
         equipment, left out of flight builds); build one with `cargo build --release -p nav-node \
         --features histogram`",
        path.display()
    )
}

/// `nav-node bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let (mut cfg, manifest) = crate::load(&a.config)?;
    if let Some(t) = a.threads {
        anyhow::ensure!(matches!(t, 1 | 2), "--threads {t}: must be 1 or 2");
        cfg.threads.backbones = t;
    }
    if let Some(t) = a.matmul {
        anyhow::ensure!(
            (1..=MAX_MATMUL_THREADS).contains(&t),
            "--matmul {t}: must be 1 to {MAX_MATMUL_THREADS}"
        );
        cfg.threads.matmul = t;
    }
    if let Some(p) = a.period_ms {
        anyhow::ensure!(
            p.is_finite() && p > 0.0,
            "--period-ms {p}: must be a positive number of milliseconds"
        );
    }
    if let Some(g) = a.peak_gflops {
        anyhow::ensure!(
            g.is_finite() && g > 0.0,
            "--peak-gflops {g}: must be a positive number"
        );
    }
    if let (Some(n), None, None) = (a.distinct, &a.recording, &a.scenario) {
        anyhow::bail!(
            "--distinct {n}: only with --recording (synthetic frames are a few copies of one scene)"
        );
    }
    let distinct = a.distinct.unwrap_or(DEFAULT_DISTINCT_FRAMES);
    anyhow::ensure!(
        distinct >= 1,
        "--distinct {distinct}: must be at least 1 frame"
    );
    let frames = a.frames.max(1);
    let set = frame_set(&a, &cfg, (frames + 10).min(distinct))?;
    let pipeline = crate::build_pipeline(&cfg, &manifest)?;
    // the cores this process may use, before this thread is pinned to one of them
    let allowed = crate::realtime::allowed_cores();
    // pinned after the pipeline is built: the threads it starts (second backbone, `matmul` pool)
    // keep the process's cores unless the config pins them, rather than inherit this one core
    let receiver_core = a.pin.or(cfg.threads.pin_cores.first().copied());
    if let Some(core) = receiver_core {
        anyhow::ensure!(
            pin_current_thread(core),
            "--pin {core}: cannot pin to that core (this machine has {} cores)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        );
    }
    let mut report = measure(pipeline, &cfg.threads, &manifest, &set, frames)?;
    if a.transport {
        let n = a.frames.clamp(1, 2000);
        use transport::Wake;
        // a sender on the receiver's core would measure the scheduler's hand-over between the
        // two threads, not the transport between two processes on their own cores
        let sender = a.sender_core.or_else(|| {
            receiver_core.map(|r| allowed.iter().copied().find(|&c| c != r).unwrap_or(r))
        });
        report.transport = Some(transport::transport(&cfg, n, Wake::Event, sender)?);
        report.transport_polling = Some(transport::transport(&cfg, n, Wake::Poll, sender)?);
        if cfg.timing.spin_us > 0.0 {
            let spin = std::time::Duration::from_secs_f64(cfg.timing.spin_us * 1e-6);
            report.transport_spin = Some(transport::transport(
                &cfg,
                n,
                Wake::SpinThenEvent(spin),
                sender,
            )?);
            report.transport_spin_us = Some(cfg.timing.spin_us);
        }
        report.transport_receiver_core = receiver_core;
        report.transport_sender_core = sender;
    }
    let period_us = a.period_ms.unwrap_or(cfg.timing.deadline_ms) * 1e3;
    report.budget = Some(report.budget(period_us));
    report.peak = a.peak_gflops.map(|g| report.peak(g));
    if a.nodes {
        report.nodes = Some(profile::profile_nodes(
            &manifest,
            frames.min(500),
            cfg.threads.matmul,
            // the pipeline's pool has the config's cores, or floats over the process's
            if cfg.threads.pin_cores.is_empty() {
                &allowed
            } else {
                &cfg.threads.pin_cores
            },
        )?);
    }
    if let Some(path) = &a.histogram {
        write_histogram(path, &report, &manifest)?;
    }
    let holds = report.budget.as_ref().is_none_or(|b| b.holds);
    if a.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        output::print_report(&report, &manifest);
    }
    Ok(if holds {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

/// Measures the pipeline as `check` reports it: `frames` synthetic frames after warm-up.
pub fn check_budget(
    cfg: &crate::config::Config,
    manifest: &nav_pipeline::manifest::Manifest,
    pipeline: Pipeline,
    frames: usize,
) -> anyhow::Result<measure::Report> {
    measure(
        pipeline,
        &cfg.threads,
        manifest,
        &FrameSet::synthetic(cfg, 4)?,
        frames,
    )
}
