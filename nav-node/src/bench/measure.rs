//! The measurement loop and the report it fills.

use nav_msgs::codes::Stage;
use nav_msgs::*;
use nav_pipeline::Pipeline;
use nav_pipeline::config::ThreadsConfig;
use nav_pipeline::manifest::Manifest;
use nav_stats::Summary;
use serde::Serialize;

use super::budget::{Budget, Peak, model_bytes, stage_flops};
use super::frames::FrameSet;
use super::profile::NodeStat;
use crate::sys::{peak_rss_kib, process_cpu_us};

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

/// The refine stage's latency apart for the frames the refinement acquired on (no refined pose
/// to track from: several starts, `Refined::starts` > 1) and for the others. The bench resets
/// the pipeline at each pass, so a recording of n frames makes about one frame in n an
/// acquisition, where a node in flight acquires once and then tracks.
#[derive(Debug, Clone, Serialize)]
pub struct RefineSplit {
    /// Measured frames refined as acquisitions.
    pub acquisitions: usize,
    /// Their refine latency, µs (zero when there were none).
    pub acquisition: Total,
    /// The refine latency of every other measured frame, µs.
    pub other: Total,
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
    /// Threads sharing each matrix product (`[threads] matmul`).
    pub matmul_threads: u32,
    /// The refine stage on acquisitions and on the other frames.
    pub refine_split: RefineSplit,
    /// Transport send → receive with the event wake-up the node uses, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport: Option<Total>,
    /// Transport send → receive with a spinning receiver (the hand-off alone), when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_polling: Option<Total>,
    /// Transport send → receive with the config's `[timing] spin_us` poll before the event
    /// wait (frames every 2 ms), when measured with a spin configured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_spin: Option<Total>,
    /// The spin of `transport_spin`, µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_spin_us: Option<f64>,
    /// The core of the transport's receiver (the bench's pinned core), when pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_receiver_core: Option<usize>,
    /// The core of the transport's sender thread, when pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transport_sender_core: Option<usize>,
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
    #[cfg_attr(not(feature = "histogram"), allow(dead_code))] // read by --histogram only
    pub samples: Vec<u32>,
}

/// The stages of the pose message's latency fields, the total apart (named by the wire's table,
/// [`nav_msgs::codes::Stage`]).
pub const STAGES: [Stage; 7] = [
    Stage::Validate,
    Stage::Preprocess,
    Stage::RgbBackbone,
    Stage::DepthBackbone,
    Stage::Recurrent,
    Stage::Gate,
    Stage::Refine,
];

/// Nearest-rank p50, p99, p99.9 and the maximum of µs samples (all zero when there are none).
pub fn total(v: &[u32]) -> Total {
    let s = Summary::of_u32(v).unwrap_or(Summary {
        count: 0,
        p50: 0.0,
        p99: 0.0,
        p999: 0.0,
        max: 0.0,
    });
    // the samples are whole µs, so their percentiles are too
    Total {
        p50_us: s.p50 as u32,
        p99_us: s.p99 as u32,
        p999_us: s.p999 as u32,
        max_us: s.max as u32,
    }
}

/// Runs `frames` frames of `set` (after 10 of warm-up, cycling through the set and resetting
/// the pipeline at each wrap) and collects the stage latencies.
pub fn measure(
    mut p: Pipeline,
    threads: &ThreadsConfig,
    manifest: &Manifest,
    set: &FrameSet,
    frames: usize,
) -> anyhow::Result<Report> {
    let mut per_stage: Vec<Vec<u32>> = vec![Vec::with_capacity(frames); STAGES.len()];
    let mut totals = Vec::with_capacity(frames);
    let (mut refine_acquired, mut refine_other) = (Vec::new(), Vec::with_capacity(frames));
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
            for (k, stage) in STAGES.iter().enumerate() {
                per_stage[k].push(r.pose.latency_us[stage.code()]);
            }
            totals.push(r.pose.latency_us[NAV_STAGE_TOTAL]);
            let refine_us = r.pose.latency_us[NAV_STAGE_REFINE];
            if p.last_refinement().is_some_and(|o| o.starts > 1) {
                refine_acquired.push(refine_us);
            } else {
                refine_other.push(refine_us);
            }
            valid_poses += usize::from(r.pose.flags & NAV_POSE_FLAG_VALID != 0);
            rejected_frames += usize::from(r.fault.is_some());
            gate_rejects += usize::from(r.gate_reject.is_some() || r.pose.recompute_count > 0);
        }
    }
    let cpu_us_per_frame = (process_cpu_us() - cpu_start) / frames as f64;
    let stages = STAGES
        .iter()
        .zip(per_stage.iter_mut())
        .map(|(stage, v)| {
            let name = stage.name();
            let Total {
                p50_us,
                p99_us,
                p999_us,
                max_us,
            } = total(v);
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
        total: total(&totals),
        frames,
        source: set.source.clone(),
        passes: (frames + 10).div_ceil(n),
        valid_poses,
        rejected_frames,
        gate_rejects,
        threads: threads.backbones,
        matmul_threads: threads.matmul,
        refine_split: RefineSplit {
            acquisitions: refine_acquired.len(),
            acquisition: total(&refine_acquired),
            other: total(&refine_other),
        },
        transport: None,
        transport_polling: None,
        transport_spin: None,
        transport_spin_us: None,
        transport_receiver_core: None,
        transport_sender_core: None,
        cpu_us_per_frame,
        peak_rss_kib: peak_rss_kib(),
        frames_bytes: set.frames.iter().map(|(_, p)| p.len() as u64).sum(),
        model_bytes: model_bytes(manifest),
        budget: None,
        peak: None,
        nodes: None,
    })
}

impl Report {
    /// The budget of `r` against `period_us`.
    pub fn budget(&self, period_us: f64) -> Budget {
        let r = self;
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

    /// The told peak and the fraction of it the backbones reach at their median.
    pub fn peak(&self, peak_gflops: f64) -> Peak {
        let r = self;
        let backbones: Vec<_> = r
            .stages
            .iter()
            .filter(|s| s.name.ends_with("_backbone"))
            .collect();
        let flops: u64 = backbones.iter().map(|s| s.flops).sum();
        let us: u32 = backbones.iter().map(|s| s.p50_us).sum();
        Peak {
            peak_gflops,
            backbone_fraction: flops as f64 / (f64::from(us.max(1)) * 1e3) / peak_gflops,
        }
    }
}
