//! `nav-node bench`: per-stage latency of the pipeline, offline (no IPC), on frames of a
//! rendered scenario (default), a recording, or synthetic frames of the configured geometry;
//! optionally the frame transport over iceoryx2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Args;
use nav_ipc::IpcConfig;
use nav_msgs::*;
use nav_node::config::Config;
use nav_node::manifest::Manifest;
use nav_node::pipeline::Pipeline;
use nav_node::synthetic::synthetic_frame;
use serde::Serialize;

/// Distinct frames a bench holds in memory (about 46 MB at the default geometry); a longer
/// bench cycles through them, resetting the pipeline at each wrap.
pub const MAX_DISTINCT_FRAMES: usize = 100;

/// The frames a bench feeds, in order, held in memory so that reading or rendering them costs
/// nothing inside the measurement.
pub struct FrameSet {
    /// Header and payload of each frame.
    pub frames: Vec<(FrameHeader, Vec<u8>)>,
    /// Where they came from, for the report.
    pub source: String,
}

impl FrameSet {
    /// `n` synthetic frames of the configured geometry.
    pub fn synthetic(cfg: &Config, n: usize) -> Self {
        Self {
            frames: (0..n as u64).map(|k| synthetic_frame(cfg, k)).collect(),
            source: "synthetic".into(),
        }
    }

    /// The `i`-th frame fed: frame `i mod n` of the set, its sequence number `i`, and its time
    /// moved on by whole passes so that each pass starts one frame interval after the last ended.
    fn stamped(&self, i: usize) -> (FrameHeader, &[u8]) {
        let n = self.frames.len();
        let (pass, k) = ((i / n) as u64, i % n);
        let (first, last) = (self.frames[0].0.t_ns, self.frames[n - 1].0.t_ns);
        let step = if n > 1 {
            last.saturating_sub(self.frames[n - 2].0.t_ns).max(1)
        } else {
            100_000_000
        };
        let (mut h, payload) = (self.frames[k].0, &self.frames[k].1[..]);
        h.seq = i as u64;
        h.t_ns += pass * (last.saturating_sub(first) + step);
        (h, payload)
    }
}

/// Frames of a rendered scenario or a recording, checked against the configured geometry.
#[cfg(feature = "bench-frames")]
fn load_frames(a: &BenchArgs, cfg: &Config, n: usize) -> anyhow::Result<FrameSet> {
    use sim_feeder::recording::Recording;
    use sim_feeder::replay::{FrameSource, RecordingSource, next_owned_frame};
    use sim_feeder::run::{PoseSource, RenderRun, RenderSource, SceneOptions};
    use sim_feeder::scenario::ScenarioKind;
    let collect = |source: &mut dyn FrameSource, what: String| -> anyhow::Result<FrameSet> {
        let cam = source.camera();
        let c = &cfg.camera;
        anyhow::ensure!(
            (
                cam.rgb.width,
                cam.rgb.height,
                cam.depth.width,
                cam.depth.height
            ) == (c.rgb_width, c.rgb_height, c.depth_width, c.depth_height),
            "{what}: frames are RGB {}×{} and depth {}×{}, the config expects RGB {}×{} and \
             depth {}×{}",
            cam.rgb.width,
            cam.rgb.height,
            cam.depth.width,
            cam.depth.height,
            c.rgb_width,
            c.rgb_height,
            c.depth_width,
            c.depth_height
        );
        let mut frames = Vec::with_capacity(n);
        while frames.len() < n {
            match next_owned_frame(source) {
                Some(f) => frames.push(f.map_err(|e| anyhow::anyhow!("{what}: {e}"))?),
                None => break,
            }
        }
        anyhow::ensure!(!frames.is_empty(), "{what}: holds no frames");
        Ok(FrameSet {
            source: format!("{what} ({} distinct frames)", frames.len()),
            frames,
        })
    };
    if let Some(path) = &a.recording {
        let rec = Recording::open(path)?;
        let mut src = RecordingSource::new(&rec)?;
        return collect(&mut src, format!("recording {}", path.display()));
    }
    let kind = ScenarioKind::from_name(&a.scenario).ok_or_else(|| {
        let names: Vec<_> = ScenarioKind::ALL.iter().map(|k| k.name()).collect();
        anyhow::anyhow!(
            "--scenario `{}`: not a built-in scenario ({})",
            a.scenario,
            names.join(", ")
        )
    })?;
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind,
            seed: a.seed,
            frames: Some(n),
            rate_hz: sim_feeder::scenario::DEFAULT_RATE_HZ,
        },
        &SceneOptions::default(),
    )?;
    eprintln!(
        "nav-node bench: rendering {n} frames of scenario {} seed {} ...",
        kind.name(),
        a.seed
    );
    let mut src = RenderSource::new(&run);
    collect(
        &mut src,
        format!("rendered scenario {} seed {}", kind.name(), a.seed),
    )
}

#[cfg(not(feature = "bench-frames"))]
fn load_frames(a: &BenchArgs, _cfg: &Config, _n: usize) -> anyhow::Result<FrameSet> {
    anyhow::bail!(
        "{}: this nav-node was built without the `bench-frames` feature; use --synthetic",
        a.recording
            .as_ref()
            .map_or("rendered frames".into(), |p| format!(
                "--recording {}",
                p.display()
            ))
    )
}

/// `nav-node bench` arguments.
#[derive(Args)]
pub struct BenchArgs {
    /// Configuration file.
    #[arg(long, default_value = "deploy/config/nav-node.toml")]
    config: PathBuf,
    /// Frames measured (after 10 of warm-up); p99.9 means something from 1000 on.
    #[arg(long, default_value_t = 500)]
    frames: usize,
    /// Frames from this recording (sim-feeder MCAP) instead of a rendered scenario.
    #[arg(long, conflicts_with_all = ["scenario", "seed", "synthetic"])]
    recording: Option<PathBuf>,
    /// Frames rendered from this built-in scenario before measuring (approach, approach-earth,
    /// tumble, fly-around, retreat).
    #[arg(long, default_value = "approach")]
    scenario: String,
    /// Seed of the rendered scenario.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Synthetic frames of the configured geometry (no scene: a texture and a plate of depth).
    #[arg(long, conflicts_with_all = ["scenario", "seed"])]
    synthetic: bool,
    /// Backbone threads (1 or 2), overriding the config.
    #[arg(long)]
    threads: Option<u32>,
    /// Also measure frame transport (publish → receive, 456 KB frames) over iceoryx2.
    #[arg(long)]
    transport: bool,
    /// Pin the measuring thread to this core (overrides the config's first pinned core).
    #[arg(long)]
    pin: Option<usize>,
    /// Budget check against this frame period, ms (default: the config's deadline): margin per
    /// stage and in total; exit code 3 when the total p99.9 does not fit.
    #[arg(long)]
    period_ms: Option<f64>,
    /// This machine's peak GFLOP/s on one core, to report the fraction the backbones reach.
    #[arg(long)]
    peak_gflops: Option<f64>,
    /// Write a histogram of the per-frame total latency as an SVG file.
    #[arg(long)]
    histogram: Option<PathBuf>,
    /// Also profile the three models node by node (tract's optimised graphs, on zero inputs):
    /// where each stage's time goes, with the matrix-product shapes and kernels tract chose.
    #[arg(long)]
    nodes: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Median time of one node of an optimised graph (`--nodes`).
#[derive(Debug, Clone, Serialize)]
pub struct NodeStat {
    /// Model file key in the manifest (rgb, depth, recurrent).
    pub stage: String,
    /// Node name.
    pub node: String,
    /// tract operator.
    pub op: String,
    /// For a matrix product: `m:… k:… n:… with [kernel]`; else tract's description, shortened.
    pub detail: String,
    /// Median over the profiled runs, µs.
    pub p50_us: f64,
    /// Share of the sum of the stage's node medians.
    pub share: f64,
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
    /// 99.9th percentile.
    pub p999_us: u32,
    /// Maximum.
    pub max_us: u32,
    /// Multiply-adds × 2 per frame from the manifest (backbones and recurrent step), else 0.
    pub flops: u64,
    /// `flops` over the median time, GFLOP/s (0 when `flops` is 0).
    pub gflops_at_p50: f64,
}

/// Total latency, µs.
#[derive(Debug, Clone, Serialize)]
pub struct Total {
    /// Median.
    pub p50_us: u32,
    /// 99th percentile.
    pub p99_us: u32,
    /// 99.9th percentile.
    pub p999_us: u32,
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
    /// Where the frames came from.
    pub source: String,
    /// Passes over the distinct frames (the pipeline is reset at each wrap).
    pub passes: usize,
    /// Measured frames whose pose was valid.
    pub valid_poses: usize,
    /// Measured frames refused before inference (bad frames).
    pub rejected_frames: usize,
    /// Measured frames whose estimate failed a gate at least once (each costs a recompute).
    pub gate_rejects: usize,
    /// Backbone threads.
    pub threads: u32,
    /// Transport send → receive with the event wake-up the node uses, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport: Option<Total>,
    /// Transport send → receive with a spinning receiver (the hand-off alone), when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_polling: Option<Total>,
    /// CPU time of the whole process per measured frame (all threads), µs.
    pub cpu_us_per_frame: f64,
    /// Peak resident set size of the process, KiB (it includes `frames_bytes`).
    pub peak_rss_kib: u64,
    /// Bytes of the frames the bench holds in memory (not part of a running node).
    pub frames_bytes: u64,
    /// Bytes of the model's ONNX files.
    pub model_bytes: u64,
    /// Budget check, when a period was given or the config has a deadline.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget: Option<Budget>,
    /// The told peak and the fraction of it the backbones reach at their median.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak: Option<Peak>,
    /// Node-by-node profile of the models, when asked for (`--nodes`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nodes: Option<Vec<NodeStat>>,
    /// The per-frame totals in frame order, µs, for the histogram (not in the JSON).
    #[serde(skip)]
    pub samples: Vec<u32>,
}

/// Per-frame budget against a period.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// Period, µs.
    pub period_us: f64,
    /// Per stage: its p99.9 as a fraction of the period.
    pub stage_fraction_p999: Vec<(&'static str, f64)>,
    /// Period minus the total p99.9, µs (negative: over budget).
    pub margin_p999_us: f64,
    /// Margin as a fraction of the period.
    pub margin_fraction: f64,
    /// The total p99.9 fits the period.
    pub holds: bool,
}

/// Achieved against told peak.
#[derive(Debug, Clone, Serialize)]
pub struct Peak {
    /// Told peak, GFLOP/s.
    pub peak_gflops: f64,
    /// RGB + depth backbone FLOPs over their summed medians, as a fraction of the peak.
    pub backbone_fraction: f64,
}

const STAGES: [(&str, usize); 6] = [
    ("validate", NAV_STAGE_VALIDATE),
    ("preprocess", NAV_STAGE_PREPROCESS),
    ("rgb_backbone", NAV_STAGE_RGB_BACKBONE),
    ("depth_backbone", NAV_STAGE_DEPTH_BACKBONE),
    ("recurrent", NAV_STAGE_RECURRENT),
    ("gate", NAV_STAGE_GATE),
];

/// Nearest-rank percentiles (p50, p99, p99.9) and the maximum.
fn pct(v: &mut [u32]) -> (u32, u32, u32, u32) {
    v.sort_unstable();
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (at(0.5), at(0.99), at(0.999), v[v.len() - 1])
}

fn total(v: &mut [u32]) -> Total {
    let (p50_us, p99_us, p999_us, max_us) = pct(v);
    Total {
        p50_us,
        p99_us,
        p999_us,
        max_us,
    }
}

/// CPU time of the process so far (all threads), µs.
fn process_cpu_us() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 * 1e6 + ts.tv_nsec as f64 * 1e-3
}

/// Peak RSS of the process, KiB.
fn peak_rss_kib() -> u64 {
    // SAFETY: getrusage fills a zeroed rusage through a valid pointer
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } != 0 {
        return 0;
    }
    ru.ru_maxrss.max(0) as u64
}

/// FLOPs per frame of a stage from the manifest (files named rgb, depth, recurrent).
fn stage_flops(m: &Manifest, stage: &str) -> u64 {
    let file = match stage {
        "rgb_backbone" => "rgb",
        "depth_backbone" => "depth",
        "recurrent" => "recurrent",
        _ => return 0,
    };
    m.files.get(file).map_or(0, |f| f.flops)
}

/// Bytes of the manifest's ONNX files.
fn model_bytes(m: &Manifest) -> u64 {
    let dir = m.path.parent().unwrap_or(std::path::Path::new("."));
    m.files
        .values()
        .filter_map(|f| std::fs::metadata(dir.join(&f.file)).ok())
        .map(|md| md.len())
        .sum()
}

/// The budget of `r` against `period_us`.
pub fn budget(r: &Report, period_us: f64) -> Budget {
    let margin = period_us - f64::from(r.total.p999_us);
    Budget {
        period_us,
        stage_fraction_p999: r
            .stages
            .iter()
            .map(|s| (s.name, f64::from(s.p999_us) / period_us))
            .collect(),
        margin_p999_us: margin,
        margin_fraction: margin / period_us,
        holds: margin >= 0.0,
    }
}

/// Runs `frames` frames of `set` (after 10 of warm-up, cycling through the set and resetting
/// the pipeline at each wrap) and collects the stage latencies.
pub fn measure(
    mut p: Pipeline,
    cfg: &Config,
    manifest: &Manifest,
    set: &FrameSet,
    frames: usize,
) -> anyhow::Result<Report> {
    let mut per_stage: Vec<Vec<u32>> = vec![Vec::with_capacity(frames); STAGES.len()];
    let mut totals = Vec::with_capacity(frames);
    let (mut valid_poses, mut rejected_frames, mut gate_rejects) = (0, 0, 0);
    let mut cpu_start = 0.0;
    let n = set.frames.len();
    anyhow::ensure!(n > 0, "{}: no frames to measure", set.source);
    for i in 0..frames + 10 {
        if i == 10 {
            cpu_start = process_cpu_us();
        }
        if i > 0 && i % n == 0 {
            p.reset();
        }
        let (h, payload) = set.stamped(i);
        let r = p.process(&h, payload)?;
        if i >= 10 {
            for (k, (_, idx)) in STAGES.iter().enumerate() {
                per_stage[k].push(r.pose.latency_us[*idx]);
            }
            totals.push(r.pose.latency_us[NAV_STAGE_TOTAL]);
            valid_poses += usize::from(r.pose.flags & NAV_POSE_FLAG_VALID != 0);
            rejected_frames += usize::from(r.fault.is_some());
            gate_rejects += usize::from(r.gate_reject.is_some() || r.pose.recompute_count > 0);
        }
    }
    let cpu_us_per_frame = (process_cpu_us() - cpu_start) / frames as f64;
    let stages = STAGES
        .iter()
        .zip(per_stage.iter_mut())
        .map(|((name, _), v)| {
            let (p50_us, p99_us, p999_us, max_us) = pct(v);
            let flops = stage_flops(manifest, name);
            StageStat {
                name,
                p50_us,
                p99_us,
                p999_us,
                max_us,
                flops,
                gflops_at_p50: if flops == 0 || p50_us == 0 {
                    0.0
                } else {
                    flops as f64 / (f64::from(p50_us) * 1e3)
                },
            }
        })
        .collect();
    Ok(Report {
        stages,
        samples: totals.clone(),
        total: total(&mut totals),
        frames,
        source: set.source.clone(),
        passes: (frames + 10).div_ceil(n),
        valid_poses,
        rejected_frames,
        gate_rejects,
        threads: cfg.threads.backbones,
        transport: None,
        transport_polling: None,
        cpu_us_per_frame,
        peak_rss_kib: peak_rss_kib(),
        frames_bytes: set.frames.iter().map(|(_, p)| p.len() as u64).sum(),
        model_bytes: model_bytes(manifest),
        budget: None,
        peak: None,
        nodes: None,
    })
}

/// The part of tract's description of a node that says what it computes: for a matrix product
/// `m:… k:… n:… with [kernel]`, else the first 80 characters.
fn node_detail(detail: &str) -> String {
    if let Some(i) = detail.find("Mult: ")
        && let Some(rest) = detail[i + 6..].split(" Ops:").next()
    {
        return rest.trim_end_matches(';').to_string();
    }
    detail.chars().take(80).collect()
}

/// Profiles each model of `manifest` node by node over `runs` runs (after 10 of warm-up).
pub fn profile_nodes(manifest: &Manifest, runs: usize) -> anyhow::Result<Vec<NodeStat>> {
    let mut out = Vec::new();
    for key in ["rgb", "depth", "recurrent"] {
        let spec = manifest.files.get(key).ok_or_else(|| {
            anyhow::anyhow!("manifest {}: no `{key}` file", manifest.path.display())
        })?;
        let mut stage = nav_node::inference::Stage::load(key, manifest, spec)?;
        let nodes = stage.nodes()?;
        let slots = nodes.iter().map(|n| n.id + 1).max().unwrap_or(0);
        let mut times = vec![Vec::with_capacity(runs); slots];
        for _ in 0..10 {
            stage.run_profiled(&mut [])?;
        }
        for _ in 0..runs.max(1) {
            stage.run_profiled(&mut times)?;
        }
        let medians: Vec<(usize, f64)> = nodes
            .iter()
            .map(|n| {
                let v = &mut times[n.id];
                v.sort_by(f64::total_cmp);
                (n.id, v.get(v.len() / 2).copied().unwrap_or(0.0))
            })
            .collect();
        let sum: f64 = medians.iter().map(|(_, m)| m).sum::<f64>().max(1e-9);
        for (n, (_, m)) in nodes.iter().zip(medians) {
            out.push(NodeStat {
                stage: key.to_string(),
                node: n.name.clone(),
                op: n.op.clone(),
                detail: node_detail(&n.detail),
                p50_us: m,
                share: m / sum,
            });
        }
    }
    Ok(out)
}

/// Send → receive latency of default-geometry frames between two threads over iceoryx2: the
/// receiver woken by the frames event as the node is (`poll` false), or spinning on the
/// subscriber (`poll` true: the shared-memory hand-off alone, for the budget; the node never
/// spins).
fn transport(cfg: &Config, frames: usize, poll: bool) -> anyhow::Result<Total> {
    fn fail(what: &str, e: impl std::fmt::Debug) -> anyhow::Error {
        anyhow::anyhow!("transport bench: {what} on `{NAV_FRAMES_SERVICE}`: {e:?}")
    }
    // the sender paces one frame per 2 ms; the receiver waits that long and 10 s more
    const GAP: Duration = Duration::from_millis(2);
    let sent = frames + 10;
    let wait = GAP * sent as u32 + Duration::from_secs(10);
    let ipc = IpcConfig::with_prefix(format!("nav_bench_{}_{}", std::process::id(), poll as u8));
    let (h0, payload) = synthetic_frame(cfg, 0);
    let node = ipc.node("nav-bench")?;
    let service = nav_ipc::frames(&node)?;
    let sub = service
        .subscriber_builder()
        .create()
        .map_err(|e| fail("subscriber", e))?;
    let listener = nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?;
    let ipc2 = ipc.clone();
    let sender = std::thread::spawn(move || -> anyhow::Result<()> {
        let node = ipc2.node("nav-bench-pub")?;
        let service = nav_ipc::frames(&node)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(payload.len())
            .create()
            .map_err(|e| fail("publisher", e))?;
        let notifier = nav_ipc::notifier(&node, NAV_FRAMES_SERVICE)?;
        std::thread::sleep(Duration::from_millis(50));
        for i in 0..sent {
            let s = publisher
                .loan_slice_uninit(payload.len())
                .map_err(|e| fail("loan", e))?;
            let mut s = s.write_from_slice(&payload);
            let mut h = h0;
            h.seq = i as u64;
            // the send time travels as the frame time (bench only): send → receive
            h.t_ns = nav_node::node::monotonic_ns();
            *s.user_header_mut() = h;
            s.send().map_err(|e| fail("send", e))?;
            notifier.notify().map_err(|e| fail("notify", e))?;
            std::thread::sleep(GAP);
        }
        Ok(())
    });
    let mut lat = Vec::with_capacity(sent);
    let deadline = Instant::now() + wait;
    while lat.len() < sent && Instant::now() < deadline {
        if poll {
            std::hint::spin_loop();
        } else {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        }
        while let Some(s) = sub.receive().map_err(|e| fail("receive", e))? {
            let now = nav_node::node::monotonic_ns();
            lat.push((now.saturating_sub(s.user_header().t_ns) / 1000) as u32);
        }
    }
    sender
        .join()
        .map_err(|_| anyhow::anyhow!("sender thread panicked"))??;
    // every frame sent must arrive: a bench over part of them would hide the loss
    anyhow::ensure!(
        lat.len() == sent,
        "transport bench: {} of {sent} frames received on `{NAV_FRAMES_SERVICE}` within {} s",
        lat.len(),
        wait.as_secs()
    );
    let mut lat = lat.split_off(10);
    Ok(total(&mut lat))
}

/// `nav-node bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let (mut cfg, manifest) = crate::load(&a.config)?;
    if let Some(t) = a.threads {
        anyhow::ensure!(matches!(t, 1 | 2), "--threads {t}: must be 1 or 2");
        cfg.threads.backbones = t;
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
    if let Some(core) = a.pin.or(cfg.threads.pin_cores.first().copied()) {
        anyhow::ensure!(
            nav_node::backbones::pin_current_thread(core),
            "--pin {core}: cannot pin to that core (this machine has {} cores)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        );
    }
    let frames = a.frames.max(1);
    let distinct = (frames + 10).min(MAX_DISTINCT_FRAMES);
    let set = if a.synthetic {
        FrameSet::synthetic(&cfg, 4)
    } else {
        load_frames(&a, &cfg, distinct)?
    };
    let pipeline = Pipeline::new(&cfg, &manifest)?;
    let mut report = measure(pipeline, &cfg, &manifest, &set, frames)?;
    if a.transport {
        report.transport = Some(transport(&cfg, a.frames.clamp(1, 2000), false)?);
        report.transport_polling = Some(transport(&cfg, a.frames.clamp(1, 2000), true)?);
    }
    let period_us = a.period_ms.unwrap_or(cfg.timing.deadline_ms) * 1e3;
    report.budget = Some(budget(&report, period_us));
    if let Some(peak_gflops) = a.peak_gflops {
        let backbones: Vec<_> = report
            .stages
            .iter()
            .filter(|s| s.name.ends_with("_backbone"))
            .collect();
        let flops: u64 = backbones.iter().map(|s| s.flops).sum();
        let us: u32 = backbones.iter().map(|s| s.p50_us).sum();
        report.peak = Some(Peak {
            peak_gflops,
            backbone_fraction: flops as f64 / (f64::from(us.max(1)) * 1e3) / peak_gflops,
        });
    }
    if a.nodes {
        report.nodes = Some(profile_nodes(&manifest, frames.min(500))?);
    }
    if let Some(path) = &a.histogram {
        std::fs::write(path, histogram_svg(&report, &manifest))
            .map_err(|e| anyhow::anyhow!("--histogram {}: {e}", path.display()))?;
    }
    let holds = report.budget.as_ref().is_none_or(|b| b.holds);
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report, &manifest);
    }
    Ok(if holds {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

/// A self-contained SVG histogram of the per-frame total latency, with p50, p99 and p99.9
/// marked and the budget's period when it is inside the range.
pub fn histogram_svg(r: &Report, manifest: &Manifest) -> String {
    use std::fmt::Write;
    let v = &r.samples;
    let (w, h, left, bottom, top) = (720.0, 320.0, 60.0, 40.0, 40.0);
    let lo = f64::from(v.iter().copied().min().unwrap_or(0));
    let hi = f64::from(v.iter().copied().max().unwrap_or(1)).max(lo + 1.0);
    let bins = 60usize;
    let mut counts = vec![0u32; bins];
    for &x in v {
        let b = ((f64::from(x) - lo) / (hi - lo) * bins as f64) as usize;
        counts[b.min(bins - 1)] += 1;
    }
    let cmax = f64::from(counts.iter().copied().max().unwrap_or(1).max(1));
    let (pw, ph) = (w - left - 20.0, h - bottom - top);
    let x_of = |us: f64| left + (us - lo) / (hi - lo) * pw;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(
        s,
        r#"<rect width="{w}" height="{h}" fill="white"/><text x="{left}" y="20">nav-node bench: total latency per frame, {} frames, {} backbone thread(s), {}</text>"#,
        r.frames, r.threads, manifest.name
    );
    for (i, &c) in counts.iter().enumerate() {
        let bh = f64::from(c) / cmax * ph;
        let x = left + i as f64 * pw / bins as f64;
        let _ = write!(
            s,
            r##"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="#4a78c2"/>"##,
            top + ph - bh,
            pw / bins as f64 - 1.0
        );
    }
    let mut marks = vec![
        ("p50", f64::from(r.total.p50_us)),
        ("p99", f64::from(r.total.p99_us)),
        ("p99.9", f64::from(r.total.p999_us)),
    ];
    if let Some(b) = &r.budget
        && b.period_us <= hi
    {
        marks.push(("period", b.period_us));
    }
    for (k, (name, us)) in marks.iter().enumerate() {
        let x = x_of(*us);
        // labels near the right edge go to the left of their line
        let (tx, anchor) = if x > w - 120.0 {
            (x - 3.0, "end")
        } else {
            (x + 3.0, "start")
        };
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{:.1}" stroke="#c23b22" stroke-dasharray="4 3"/><text x="{tx:.1}" y="{:.1}" text-anchor="{anchor}" fill="#c23b22">{name} {us:.0} µs</text>"##,
            top + ph,
            top + 14.0 + 14.0 * k as f64
        );
    }
    let _ = write!(
        s,
        r#"<line x1="{left}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="black"/><text x="{left}" y="{2:.1}">{lo:.0} µs</text><text x="{1:.1}" y="{2:.1}" text-anchor="end">{hi:.0} µs</text><text x="{3:.1}" y="{2:.1}" text-anchor="middle">frame received → pose, µs (frames per bin, highest bin {cmax:.0})</text></svg>"#,
        top + ph,
        left + pw,
        top + ph + 20.0,
        left + pw / 2.0
    );
    s
}

fn print_report(report: &Report, manifest: &Manifest) {
    println!(
        "nav-node bench: {} frames, {} backbone thread(s), model {}",
        report.frames,
        report.threads,
        manifest.path.display()
    );
    println!(
        "  frames: {}, {} pass(es); {} valid poses, {} frames rejected, {} gate rejects",
        report.source,
        report.passes,
        report.valid_poses,
        report.rejected_frames,
        report.gate_rejects
    );
    println!(
        "  {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "stage", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "MFLOP", "GFLOP/s"
    );
    for s in &report.stages {
        let (mflop, rate) = if s.flops > 0 {
            (
                format!("{:.1}", s.flops as f64 / 1e6),
                format!("{:.1}", s.gflops_at_p50),
            )
        } else {
            (String::new(), String::new())
        };
        println!(
            "  {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
            s.name, s.p50_us, s.p99_us, s.p999_us, s.max_us, mflop, rate
        );
    }
    let t = &report.total;
    println!(
        "  {:<16} {:>8} {:>8} {:>8} {:>8}",
        "total", t.p50_us, t.p99_us, t.p999_us, t.max_us
    );
    for (t, how) in [
        (&report.transport, "event wake-up"),
        (&report.transport_polling, "receiver spinning"),
    ] {
        if let Some(t) = t {
            println!(
                "  {:<16} {:>8} {:>8} {:>8} {:>8}   send → receive, {how}",
                "transport", t.p50_us, t.p99_us, t.p999_us, t.max_us
            );
        }
    }
    println!(
        "  CPU {:.0} µs per frame (all threads), peak RSS {:.1} MiB ({:.1} MiB of it the bench's \
         frames), model files {:.2} MB",
        report.cpu_us_per_frame,
        report.peak_rss_kib as f64 / 1024.0,
        report.frames_bytes as f64 / 1048576.0,
        report.model_bytes as f64 / 1e6
    );
    if let Some(p) = &report.peak {
        println!(
            "  backbones reach {:.1} % of the told peak of {} GFLOP/s",
            100.0 * p.backbone_fraction,
            p.peak_gflops
        );
    }
    if let Some(nodes) = &report.nodes {
        println!("  nodes (tract's optimised graphs, zero inputs; those ≥ 2 % of their stage):");
        println!(
            "    {:<10} {:>8} {:>6}  {:<18} {:<44} detail",
            "model", "p50 µs", "share", "operator", "node"
        );
        for n in nodes.iter().filter(|n| n.share >= 0.02) {
            println!(
                "    {:<10} {:>8.1} {:>5.1}%  {:<18} {:<44} {}",
                n.stage,
                n.p50_us,
                100.0 * n.share,
                n.op,
                n.node,
                n.detail
            );
        }
    }
    if let Some(b) = &report.budget {
        let stages: Vec<String> = b
            .stage_fraction_p999
            .iter()
            .filter(|(_, f)| *f >= 0.001)
            .map(|(n, f)| format!("{n} {:.1} %", 100.0 * f))
            .collect();
        println!(
            "  budget: period {:.1} ms; p99.9 per stage: {}; margin {:.0} µs ({:.0} %): {}",
            b.period_us / 1e3,
            stages.join(", "),
            b.margin_p999_us,
            100.0 * b.margin_fraction,
            if b.holds { "holds" } else { "DOES NOT HOLD" }
        );
    }
}
