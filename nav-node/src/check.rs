//! `nav-node check`: validates a configuration and its models, prints what was resolved and
//! the per-stage budget on synthetic frames.
//!
//! A list of named checks ([`CHECKS`]), run in order: each reports what it found as a
//! [`Finding`], or fails with the error `run` would refuse to start with.

use std::path::Path;
use std::process::ExitCode;

use nav_pipeline::manifest::Manifest;

use crate::config::Config;
use crate::load;

/// What one check found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Finding {
    /// What was resolved, one line after the check's name (`None`: the check passed and has
    /// nothing to print).
    pub summary: Option<String>,
    /// Lines under it.
    pub details: Vec<String>,
    /// Remarks worth a look that do not fail the check.
    pub notes: Vec<String>,
}

impl Finding {
    fn line(summary: String) -> Self {
        Self {
            summary: Some(summary),
            ..Self::default()
        }
    }
}

/// The configuration and model a check looks at.
pub struct Subject {
    /// The node configuration.
    pub cfg: Config,
    /// Its model manifest.
    pub manifest: Manifest,
}

/// A named check.
pub struct Check {
    /// Its name, printed before its finding.
    pub name: &'static str,
    /// The check.
    pub run: fn(&Subject) -> anyhow::Result<Finding>,
}

/// Every check, in the order they run and print.
pub const CHECKS: [Check; 11] = [
    Check {
        name: "services",
        run: services,
    },
    Check {
        name: "cores",
        run: cores,
    },
    Check {
        name: "config",
        run: config,
    },
    Check {
        name: "manifest",
        run: manifest,
    },
    Check {
        name: "camera",
        run: camera,
    },
    Check {
        name: "gate",
        run: gate,
    },
    Check {
        name: "tracker",
        run: tracker,
    },
    Check {
        name: "refine",
        run: refine,
    },
    Check {
        name: "timing",
        run: timing,
    },
    Check {
        name: "realtime",
        run: realtime,
    },
    Check {
        name: "budget",
        run: budget,
    },
];

/// `nav-node check --config FILE`.
pub fn check(config: &Path) -> anyhow::Result<ExitCode> {
    let (cfg, manifest) = load(config)?;
    let subject = Subject { cfg, manifest };
    for c in &CHECKS {
        let f = (c.run)(&subject)?;
        if let Some(summary) = &f.summary {
            outln!("{:<10} {summary}", c.name);
        }
        for d in &f.details {
            outln!("  {d}");
        }
        for n in &f.notes {
            outln!("           note: {n}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The iceoryx2 services `run` would open: refused here with the same message.
fn services(s: &Subject) -> anyhow::Result<Finding> {
    crate::node::checked_ipc_config(&s.cfg)?;
    Ok(Finding::default())
}

/// The cores to pin to exist.
fn cores(s: &Subject) -> anyhow::Result<Finding> {
    crate::realtime::check_cores(&s.cfg)?;
    Ok(Finding::default())
}

/// The file the configuration was read from.
fn config(s: &Subject) -> anyhow::Result<Finding> {
    Ok(Finding::line(s.cfg.path.display().to_string()))
}

/// The manifest, each model file (its sha256 was checked on load), the target model.
fn manifest(s: &Subject) -> anyhow::Result<Finding> {
    let (cfg, manifest) = (&s.cfg, &s.manifest);
    let mut f = Finding::line(format!(
        "{} (model id {:016x}, {} parameters)",
        manifest.path.display(),
        manifest.model_id,
        manifest.parameters
    ));
    for (name, file) in &manifest.files {
        let tensors = |ts: &[nav_pipeline::manifest::TensorSpec]| {
            ts.iter()
                .map(|t| format!("{} {:?}", t.name, t.shape))
                .collect::<Vec<String>>()
                .join(", ")
        };
        f.details.push(format!(
            "{name:<10} {} sha256 ok; in {}; out {}; {:.1} MFLOP",
            file.file,
            tensors(&file.inputs),
            tensors(&file.outputs),
            file.flops as f64 / 1e6
        ));
    }
    f.details.push(match &manifest.target {
        Some(t) => format!(
            "{:<10} {} sha256 ok; mesh {} at scale {}, {} vertices, {} faces",
            "target", t.file, t.mesh, t.scale, t.vertices, t.faces
        ),
        None => format!("{:<10} none (refinement needs one)", "target"),
    });
    if let Some(want) = &cfg.model.target_sha256 {
        f.details
            .push(format!("{:<10} [model] target_sha256 {want} matches", ""));
    }
    Ok(f)
}

/// The camera against the model's, and the depth noise it was trained with.
fn camera(s: &Subject) -> anyhow::Result<Finding> {
    let (cfg, manifest) = (&s.cfg, &s.manifest);
    let c = &cfg.camera;
    let intrinsics = match c.intrinsics() {
        Some([fx, fy, cx, cy]) => format!(
            "fx {fx} fy {fy} cx {cx} cy {cy} px (a frame of other intrinsics is rejected, geometry)"
        ),
        None => "intrinsics from each frame (the config states none)".into(),
    };
    let mut f = Finding::line(format!(
        "rgb {}x{}, depth {}x{}, {intrinsics}; {}",
        c.rgb_width,
        c.rgb_height,
        c.depth_width,
        c.depth_height,
        match &manifest.camera {
            Some(m) => format!(
                "the model's [camera] is the same (trained at fx {} px{})",
                m.fx_px,
                m.depth_sigma_per_m2
                    .map_or_else(String::new, |k| format!(", depth σ {k} m·z²"))
            ),
            None => "matches the model inputs (the manifest states no [camera])".into(),
        }
    ));
    if let Some(k) = manifest.camera.and_then(|m| m.depth_sigma_per_m2)
        && (k - cfg.refine.depth_sigma_per_m2).abs() > 1e-12
    {
        f.notes.push(format!(
            "[refine] depth_sigma_per_m2 {} differs from the training data's {k}",
            cfg.refine.depth_sigma_per_m2
        ));
    }
    Ok(f)
}

/// The SO(3) and motion gates.
fn gate(s: &Subject) -> anyhow::Result<Finding> {
    let g = &s.cfg.gate;
    Ok(Finding::line(format!(
        "tau_orth {}, tau_det {}, motion gate {} ({} deg/s + {} deg, {} m/s + {} m)",
        g.tau_orth,
        g.tau_det,
        if g.motion_gate { "on" } else { "off" },
        g.max_rate_deg_s,
        g.motion_margin_deg,
        g.max_speed_m_s,
        g.motion_margin_m
    )))
}

/// The mode machine's limits.
fn tracker(s: &Subject) -> anyhow::Result<Finding> {
    let t = &s.cfg.tracker;
    Ok(Finding::line(format!(
        "acquire {} frames, LOST after {} rejects or a {} ms gap, {} recompute(s)",
        t.acquire_frames, t.max_consecutive_rejects, t.max_gap_ms, t.max_recomputes
    )))
}

/// The refinement, its fit gate and its covariance.
fn refine(s: &Subject) -> anyhow::Result<Finding> {
    let r = &s.cfg.refine;
    if !r.enabled {
        return Ok(Finding::line(
            "off: the network's poses are published, with its measured covariance".into(),
        ));
    }
    // the coarse stage and the acquisition's starts
    let stages = format!(
        "{}{}",
        if r.contour_iterations > 0 && r.depth_term && r.image_term {
            format!(
                ", and {} more for a start whose outer contour in the depth map is off by more than {} px \
                 (that contour alone, searched ±{} px)",
                r.contour_iterations, r.contour_gate_px, r.contour_search_px
            )
        } else {
            String::new()
        },
        if r.tilt_hypotheses_deg > 0.0 {
            format!(
                "; at acquisition (not tracking) tried again from its result tilted ±{}° about camera x and y, \
                 and from its mirror image through the network's estimate where it ended more than 2σ of the \
                 network's error from it, the best fit kept (up to 6× those iterations)",
                r.tilt_hypotheses_deg
            )
        } else {
            String::new()
        }
    );
    Ok(Finding::line(
    format!(
            "on: {}{}{}; {} iterations at most{}; depth σ {} m·z², edges σ {} px ({} px at creases) searched ±{} px every {} px; \
             fit gate ≥ {} depth / ≥ {} edge inliers, RMS ≤ {}σ, measured depth left uncovered ≤ {} %, correction ≤ {}° / {} m; network prior σ {:?}° (× {} in the fit) {:?} m; \
             covariance × {} + floor {}° / {} m",
            if r.depth_term { "depth" } else { "" },
            if r.image_term {
                if r.depth_term {
                    " + image edges"
                } else {
                    "image edges"
                }
            } else {
                ""
            },
            match (r.second_start, r.second_start_deg > 0.0) {
                (true, true) => format!(
                    ", tried from the last refined pose too while tracking when it fails or ends more than {}° from it, \
                     the better fit kept (with the iterations the first start left, at most {} after a pass)",
                    r.second_start_deg,
                    nav_pipeline::pipeline::DISAGREEMENT_ITERATIONS
                ),
                (true, false) => ", retried from the last refined pose when that fails while tracking (with the iterations the first start left)".to_string(),
                (false, _) => String::new(),
            },
            r.max_iterations,
            stages,
            r.depth_sigma_per_m2,
            r.edge_sigma_px,
            r.crease_sigma_px,
            r.edge_search_px,
            r.edge_step_px,
            r.min_depth_inliers,
            r.min_edge_inliers,
            r.max_rms_sigmas,
            (1000.0 * r.max_unexplained_fraction).round() / 10.0,
            r.max_correction_deg,
            r.max_correction_m,
            r.prior_sigma_rot_deg,
            r.prior_rot_scale,
            r.prior_sigma_t_m,
            r.covariance_scale,
            r.covariance_floor_rot_deg,
            r.covariance_floor_t_m
        ),
    ))
}

/// Pacing, deadline, health, threads, the iceoryx2 prefix.
fn timing(s: &Subject) -> anyhow::Result<Finding> {
    let cfg = &s.cfg;
    let ipc = crate::node::ipc_config(cfg);
    Ok(Finding::line(format!(
        "{:?} pacing, deadline {} ms, health every {} ms, {}; {} backbone thread(s), {} thread(s) per matrix product; iceoryx2 prefix {}",
        cfg.timing.pacing,
        cfg.timing.deadline_ms,
        cfg.timing.health_period_ms,
        if cfg.timing.spin_us > 0.0 {
            format!(
                "frames polled {} µs before each event wait (that core busy that long after every frame)",
                cfg.timing.spin_us
            )
        } else {
            "woken by the frames event (no spin)".to_string()
        },
        cfg.threads.backbones,
        cfg.threads.matmul,
        ipc.prefix.as_deref().unwrap_or("(default)")
    )))
}

/// Memory locking, scheduling and pinning.
fn realtime(s: &Subject) -> anyhow::Result<Finding> {
    let cfg = &s.cfg;
    let rt = &cfg.realtime;
    Ok(Finding::line(format!(
        "mlockall {}, {}, pin cores {:?}; when refused: {:?}",
        if rt.mlockall { "on" } else { "off" },
        match rt.sched_fifo_priority {
            0 => "normal scheduling".to_string(),
            p => format!("SCHED_FIFO priority {p}"),
        },
        cfg.threads.pin_cores,
        rt.on_failure
    )))
}

/// The budget: the models loaded and each stage timed on synthetic frames.
fn budget(s: &Subject) -> anyhow::Result<Finding> {
    let (cfg, manifest) = (&s.cfg, &s.manifest);
    let pipeline = crate::build_pipeline(cfg, manifest)?;
    let report = crate::bench::check_budget(cfg, manifest, pipeline, 30)?;
    let mut f = Finding::line(format!(
        "per-stage latency over 30 frames after warm-up (p50 / p99 µs), deadline {} ms:",
        cfg.timing.deadline_ms
    ));
    for st in &report.stages {
        f.details.push(format!(
            "{:<16} {:>8} / {:>8}",
            st.name, st.p50_us, st.p99_us
        ));
    }
    let margin = cfg.timing.deadline_ms * 1000.0 - report.total.p99_us as f64;
    f.details.push(format!(
        "{:<16} {:>8} / {:>8}   margin to the deadline at p99: {:.0} µs ({:.0} %)",
        "total",
        report.total.p50_us,
        report.total.p99_us,
        margin,
        100.0 * margin / (cfg.timing.deadline_ms * 1000.0)
    ));
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_check_has_its_own_name_short_enough_for_the_column() {
        let names: Vec<&str> = CHECKS.iter().map(|c| c.name).collect();
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        assert!(names.iter().all(|n| n.len() <= 10), "{names:?}");
    }
}
