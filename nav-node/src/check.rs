//! `nav-node check`: validates a configuration and its models, prints what was resolved and
//! the per-stage budget on synthetic frames.

use std::path::Path;
use std::process::ExitCode;

use crate::load;

/// `nav-node check --config FILE`.
pub fn check(config: &Path) -> anyhow::Result<ExitCode> {
    let (cfg, manifest) = load(config)?;
    // what `run` refuses before it starts, refused here with the same message
    crate::node::checked_ipc_config(&cfg)?;
    crate::realtime::check_cores(&cfg)?;
    outln!("config     {}", cfg.path.display());
    outln!(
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
        outln!(
            "  {name:<10} {} sha256 ok; in {}; out {}; {:.1} MFLOP",
            f.file,
            ins.join(", "),
            outs.join(", "),
            f.flops as f64 / 1e6
        );
    }
    match &manifest.target {
        Some(t) => outln!(
            "  {:<10} {} sha256 ok; mesh {} at scale {}, {} vertices, {} faces",
            "target",
            t.file,
            t.mesh,
            t.scale,
            t.vertices,
            t.faces
        ),
        None => outln!("  {:<10} none (refinement needs one)", "target"),
    }
    if let Some(want) = &cfg.model.target_sha256 {
        outln!("  {:<10} [model] target_sha256 {want} matches", "");
    }
    let c = &cfg.camera;
    let intrinsics = match c.intrinsics() {
        Some([fx, fy, cx, cy]) => format!(
            "fx {fx} fy {fy} cx {cx} cy {cy} px (a frame of other intrinsics is rejected, geometry)"
        ),
        None => "intrinsics from each frame (the config states none)".into(),
    };
    outln!(
        "camera     rgb {}x{}, depth {}x{}, {intrinsics}; {}",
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
    );
    if let Some(k) = manifest.camera.and_then(|m| m.depth_sigma_per_m2)
        && (k - cfg.refine.depth_sigma_per_m2).abs() > 1e-12
    {
        outln!(
            "           note: [refine] depth_sigma_per_m2 {} differs from the training data's {k}",
            cfg.refine.depth_sigma_per_m2
        );
    }
    outln!(
        "gate       tau_orth {}, tau_det {}, motion gate {} ({} deg/s + {} deg, {} m/s + {} m)",
        cfg.gate.tau_orth,
        cfg.gate.tau_det,
        if cfg.gate.motion_gate { "on" } else { "off" },
        cfg.gate.max_rate_deg_s,
        cfg.gate.motion_margin_deg,
        cfg.gate.max_speed_m_s,
        cfg.gate.motion_margin_m
    );
    outln!(
        "tracker    acquire {} frames, LOST after {} rejects or a {} ms gap, {} recompute(s)",
        cfg.tracker.acquire_frames,
        cfg.tracker.max_consecutive_rejects,
        cfg.tracker.max_gap_ms,
        cfg.tracker.max_recomputes
    );
    let r = &cfg.refine;
    if r.enabled {
        outln!(
            "refine     on: {}{}{}; {} iterations at most{}; depth σ {} m·z², edges σ {} px ({} px at creases) searched ±{} px every {} px; \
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
            format!(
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
            ),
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
        );
    } else {
        outln!("refine     off: the network's poses are published, with its measured covariance");
    }
    let ipc = crate::node::ipc_config(&cfg);
    outln!(
        "timing     {:?} pacing, deadline {} ms, health every {} ms, {}; {} backbone thread(s), {} thread(s) per matrix product; iceoryx2 prefix {}",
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
    );
    let rt = &cfg.realtime;
    outln!(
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
    let pipeline = crate::build_pipeline(&cfg, &manifest)?;
    let report = crate::bench::check_budget(&cfg, &manifest, pipeline, 30)?;
    outln!(
        "budget     per-stage latency over 30 frames after warm-up (p50 / p99 µs), deadline {} ms:",
        cfg.timing.deadline_ms
    );
    for s in &report.stages {
        outln!("  {:<16} {:>8} / {:>8}", s.name, s.p50_us, s.p99_us);
    }
    let margin = cfg.timing.deadline_ms * 1000.0 - report.total.p99_us as f64;
    outln!(
        "  {:<16} {:>8} / {:>8}   margin to the deadline at p99: {:.0} µs ({:.0} %)",
        "total",
        report.total.p50_us,
        report.total.p99_us,
        margin,
        100.0 * margin / (cfg.timing.deadline_ms * 1000.0)
    );
    Ok(ExitCode::SUCCESS)
}
