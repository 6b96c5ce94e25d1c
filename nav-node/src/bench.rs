//! `nav-node bench`: per-stage latency of the pipeline, offline (no IPC), on synthetic frames
//! of the configured geometry; optionally the frame transport over iceoryx2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Args;
use nav_ipc::IpcConfig;
use nav_msgs::*;
use nav_node::config::Config;
use nav_node::pipeline::Pipeline;
use nav_node::synthetic::synthetic_frame;
use serde::Serialize;

/// `nav-node bench` arguments.
#[derive(Args)]
pub struct BenchArgs {
    /// Configuration file.
    #[arg(long, default_value = "deploy/config/nav-node.toml")]
    config: PathBuf,
    /// Frames measured (after 10 of warm-up).
    #[arg(long, default_value_t = 500)]
    frames: usize,
    /// Backbone threads (1 or 2), overriding the config.
    #[arg(long)]
    threads: Option<u32>,
    /// Also measure frame transport (publish → receive, 456 KB frames) over iceoryx2.
    #[arg(long)]
    transport: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Latency figures of one stage, µs.
#[derive(Debug, Clone, Serialize)]
pub struct StageStat {
    /// Stage.
    pub name: &'static str,
    /// Median.
    pub p50_us: u32,
    /// 99th percentile.
    pub p99_us: u32,
    /// Maximum.
    pub max_us: u32,
}

/// Total latency, µs.
#[derive(Debug, Clone, Serialize)]
pub struct Total {
    /// Median.
    pub p50_us: u32,
    /// 99th percentile.
    pub p99_us: u32,
    /// Maximum.
    pub max_us: u32,
}

/// The report (`--json` prints it).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Per stage.
    pub stages: Vec<StageStat>,
    /// Whole pipeline per frame.
    pub total: Total,
    /// Frames measured.
    pub frames: usize,
    /// Backbone threads.
    pub threads: u32,
    /// Transport send → receive with the event wake-up the node uses, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport: Option<Total>,
    /// Transport send → receive with a spinning receiver (the hand-off alone), when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_polling: Option<Total>,
}

const STAGES: [(&str, usize); 6] = [
    ("validate", NAV_STAGE_VALIDATE),
    ("preprocess", NAV_STAGE_PREPROCESS),
    ("rgb_backbone", NAV_STAGE_RGB_BACKBONE),
    ("depth_backbone", NAV_STAGE_DEPTH_BACKBONE),
    ("recurrent", NAV_STAGE_RECURRENT),
    ("gate", NAV_STAGE_GATE),
];

fn pct(v: &mut [u32]) -> (u32, u32, u32) {
    v.sort_unstable();
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (at(0.5), at(0.99), v[v.len() - 1])
}

/// Runs `frames` synthetic frames (after 10 of warm-up) and collects the stage latencies.
pub fn measure(mut p: Pipeline, cfg: &Config, frames: usize) -> anyhow::Result<Report> {
    let mut per_stage: Vec<Vec<u32>> = vec![Vec::with_capacity(frames); STAGES.len()];
    let mut total = Vec::with_capacity(frames);
    let inputs: Vec<_> = (0..4).map(|k| synthetic_frame(cfg, k)).collect();
    for i in 0..frames + 10 {
        let (mut h, payload) = inputs[i % inputs.len()].clone();
        h.seq = i as u64;
        h.t_ns = i as u64 * 100_000_000;
        let r = p.process(&h, &payload)?;
        if i >= 10 {
            for (k, (_, idx)) in STAGES.iter().enumerate() {
                per_stage[k].push(r.pose.latency_us[*idx]);
            }
            total.push(r.pose.latency_us[NAV_STAGE_TOTAL]);
        }
    }
    let stages = STAGES
        .iter()
        .zip(per_stage.iter_mut())
        .map(|((name, _), v)| {
            let (p50_us, p99_us, max_us) = pct(v);
            StageStat {
                name,
                p50_us,
                p99_us,
                max_us,
            }
        })
        .collect();
    let (p50_us, p99_us, max_us) = pct(&mut total);
    Ok(Report {
        stages,
        total: Total {
            p50_us,
            p99_us,
            max_us,
        },
        frames,
        threads: cfg.threads.backbones,
        transport: None,
        transport_polling: None,
    })
}

/// Send → receive latency of default-geometry frames between two threads over iceoryx2: the
/// receiver woken by the frames event as the node is (`poll` false), or spinning on the
/// subscriber (`poll` true: the shared-memory hand-off alone, for the budget; the node never
/// spins).
fn transport(cfg: &Config, frames: usize, poll: bool) -> anyhow::Result<Total> {
    let ipc = IpcConfig::with_prefix(format!("nav_bench_{}_{}", std::process::id(), poll as u8));
    let (h0, payload) = synthetic_frame(cfg, 0);
    let node = ipc.node("nav-bench")?;
    let service = nav_ipc::frames(&node)?;
    let sub = service
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("subscriber: {e:?}"))?;
    let listener = nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?;
    let ipc2 = ipc.clone();
    let n = frames;
    let sender = std::thread::spawn(move || -> anyhow::Result<()> {
        let node = ipc2.node("nav-bench-pub")?;
        let service = nav_ipc::frames(&node)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(payload.len())
            .create()
            .map_err(|e| anyhow::anyhow!("publisher: {e:?}"))?;
        let notifier = nav_ipc::notifier(&node, NAV_FRAMES_SERVICE)?;
        std::thread::sleep(Duration::from_millis(50));
        for i in 0..n + 10 {
            let s = publisher
                .loan_slice_uninit(payload.len())
                .map_err(|e| anyhow::anyhow!("loan: {e:?}"))?;
            let mut s = s.write_from_slice(&payload);
            let mut h = h0;
            h.seq = i as u64;
            // the send time travels as the frame time (bench only): send → receive
            h.t_ns = nav_node::node::monotonic_ns();
            *s.user_header_mut() = h;
            s.send().map_err(|e| anyhow::anyhow!("send: {e:?}"))?;
            notifier
                .notify()
                .map_err(|e| anyhow::anyhow!("notify: {e:?}"))?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    });
    let mut lat = Vec::with_capacity(frames);
    let deadline = Instant::now() + Duration::from_secs(30);
    while lat.len() < frames + 10 && Instant::now() < deadline {
        if poll {
            std::hint::spin_loop();
        } else {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        }
        while let Some(s) = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
        {
            let now = nav_node::node::monotonic_ns();
            lat.push((now.saturating_sub(s.user_header().t_ns) / 1000) as u32);
        }
    }
    sender
        .join()
        .map_err(|_| anyhow::anyhow!("sender thread panicked"))??;
    let mut lat = lat.split_off(10.min(lat.len()));
    anyhow::ensure!(!lat.is_empty(), "no frame received in the transport bench");
    let (p50_us, p99_us, max_us) = pct(&mut lat);
    Ok(Total {
        p50_us,
        p99_us,
        max_us,
    })
}

/// `nav-node bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let (mut cfg, manifest) = crate::load(&a.config)?;
    if let Some(t) = a.threads {
        anyhow::ensure!(matches!(t, 1 | 2), "--threads {t}: must be 1 or 2");
        cfg.threads.backbones = t;
    }
    if let Some(&core) = cfg.threads.pin_cores.first() {
        nav_node::backbones::pin_current_thread(core);
    }
    let pipeline = Pipeline::new(&cfg, &manifest)?;
    let mut report = measure(pipeline, &cfg, a.frames.max(1))?;
    if a.transport {
        report.transport = Some(transport(&cfg, a.frames.clamp(1, 2000), false)?);
        report.transport_polling = Some(transport(&cfg, a.frames.clamp(1, 2000), true)?);
    }
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "nav-node bench: {} frames, {} backbone thread(s), model {}",
            report.frames,
            report.threads,
            manifest.path.display()
        );
        println!(
            "  {:<16} {:>8} {:>8} {:>8}",
            "stage", "p50 µs", "p99 µs", "max µs"
        );
        for s in &report.stages {
            println!(
                "  {:<16} {:>8} {:>8} {:>8}",
                s.name, s.p50_us, s.p99_us, s.max_us
            );
        }
        let t = &report.total;
        println!(
            "  {:<16} {:>8} {:>8} {:>8}",
            "total", t.p50_us, t.p99_us, t.max_us
        );
        for (t, how) in [
            (&report.transport, "event wake-up"),
            (&report.transport_polling, "receiver spinning"),
        ] {
            if let Some(t) = t {
                println!(
                    "  {:<16} {:>8} {:>8} {:>8}   send → receive, {how}",
                    "transport", t.p50_us, t.p99_us, t.max_us
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
