//! Refinement figures on recordings with ground truth (sim-feeder MCAP files).
//!
//! ```text
//! cargo run --release -p nav-pipeline --example refine_eval -- floor    CONFIG REC.mcap...
//! cargo run --release -p nav-pipeline --example refine_eval -- pipeline CONFIG REC.mcap...
//! ```
//! `floor`: each frame's truth perturbed by a seeded random rotation and translation
//! (`NAV_PERTURB_DEG`, default 5; `NAV_PERTURB_M`, default 0.03), refined with the depth term
//! alone, the image term alone and both, each as an acquisition (`Refiner::acquire`: the tilt
//! hypotheses when `tilt_hypotheses_deg` is set): what the refinement can reach, and its basin.
//! `pipeline`: the whole pipeline with refinement off and on (the config's `[refine]`, forced on
//! for the second run): errors of the published poses, the refined fraction, the covariance's
//! calibration (mean NEES over 6 degrees of freedom, and the fraction inside the 95 % ellipsoid)
//! and the refine stage's latency. One JSON object per line on stdout, a table on stderr.
//! `NAV_DIAG=1` adds one JSON line a frame, for studies of the fit gate: to `floor`, of the
//! combined refinement (verdict, error, iterations, each term's samples, inliers and RMS); to
//! `pipeline`, of every frame the refinement ran on (the same, with the network's own error).
//! `NAV_BOTH_ONLY=1`: `floor` with both terms only (a quicker study of the basin);
//! `NAV_TRUTH_START=1`: `floor` also refines each frame from the truth and prints that fit's
//! [`fit_cost`] before the frame's diag line (which has the acquisition's): where the truth's is
//! lower, the search missed a better fit; where it is higher, the cost prefers the wrong one;
//! `NAV_PRIOR_DEG`: `floor` with the prior this wide per axis (default: the perturbation's; the
//! fit widens its rotation by the config's `prior_rot_scale`, as it does the network's).

use std::path::Path;

use nalgebra::{Matrix6, Rotation3, Vector3, Vector6};
use nav_msgs::*;
use nav_pipeline::manifest::Manifest;
use nav_pipeline::refine::model::TargetModel;
use nav_pipeline::refine::{FrameView, TermStats};
use nav_pipeline::refine::{Grids, Refiner, fit_cost};
use nav_pipeline::{Pipeline, PipelineConfig, so3};
use nav_recording::Recording;
use nav_recording::pose::Pose;
use nav_recording::source::{RecordingSource, next_owned_frame};

type Frame = (FrameHeader, Vec<u8>, Pose);

fn frames(path: &Path) -> anyhow::Result<Vec<Frame>> {
    let rec = Recording::open(path)?;
    let truth: Vec<Pose> = rec
        .frames()?
        .map(|f| f.map(|f| f.truth.expect("recording with truth")))
        .collect::<Result<_, _>>()?;
    let mut src = RecordingSource::new(&rec)?;
    let mut out = Vec::new();
    for p in truth {
        let (h, b) = next_owned_frame(&mut src).expect("as many frames as truths")?;
        out.push((h, b, p));
    }
    Ok(out)
}

fn view<'a>(h: &'a FrameHeader, b: &'a [u8]) -> FrameView<'a> {
    FrameView::new(h, b)
}

/// Errors of (r, t) against the truth: e_q in degrees, e_t normalised.
fn errors(r: &Rotation3<f64>, t: &Vector3<f64>, truth: &Pose) -> (f64, f64) {
    (
        so3::angle_between(r, &truth.rotation).to_degrees(),
        (t - truth.translation).norm() / truth.translation.norm(),
    )
}

/// NEES of (r, t) with covariance `c` against the truth.
fn nees(r: &Rotation3<f64>, t: &Vector3<f64>, c: &[[f64; 6]; 6], truth: &Pose) -> f64 {
    let dth = so3::log(&(truth.rotation * r.inverse()));
    let dt = truth.translation - t;
    let e = Vector6::new(dth.x, dth.y, dth.z, dt.x, dt.y, dt.z);
    let m = Matrix6::from_fn(|i, j| c[i][j]);
    match m.try_inverse() {
        Some(inv) => (e.transpose() * inv * e)[(0, 0)],
        None => f64::NAN,
    }
}

/// One term's figures in a diagnostic line.
fn term_json(s: &TermStats) -> serde_json::Value {
    serde_json::json!({"samples": s.samples, "inliers": s.inliers, "rms": s.rms(), "unexplained": s.unexplained})
}

/// A small deterministic generator (xorshift), for the perturbations.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn direction(&mut self) -> Vector3<f64> {
        loop {
            let v =
                Vector3::new(self.unit(), self.unit(), self.unit()) * 2.0 - Vector3::repeat(1.0);
            if v.norm() > 0.1 && v.norm() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// A refinement converged when it ends this close to the truth (and passes the fit gate).
const CONVERGED_DEG: f64 = 3.0;
const CONVERGED_M: f64 = 0.02;

#[derive(Default)]
struct Acc {
    n: usize,
    ok: usize,
    /// Ended within CONVERGED_* of the truth, passing the fit gate or not.
    close: usize,
    /// Passed the fit gate and ended within CONVERGED_*.
    ok_close: usize,
    e_q: Vec<f64>,
    e_t: Vec<f64>,
    nees: Vec<f64>,
    refine_us: Vec<f64>,
}

impl Acc {
    fn report(&mut self, name: &str) {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let mut lat = self.refine_us.clone();
        let lat = nav_stats::Summary::of(&mut lat);
        let inside = self.nees.iter().filter(|x| **x <= 12.592).count() as f64
            / self.nees.len().max(1) as f64;
        let mut eq = self.e_q.clone();
        let p95 = nav_stats::Summary::of(&mut eq)
            .map_or(0.0, |_| nav_stats::percentile_sorted(&eq, 0.95));
        if self.close > 0 {
            eprintln!(
                "{name:<34} converged (fit gate passed, within {CONVERGED_DEG}° and {CONVERGED_M} m) {:>5.1} %; within, gate or not {:>5.1} %; passed but further {} frames",
                100.0 * self.ok_close as f64 / self.n.max(1) as f64,
                100.0 * self.close as f64 / self.n.max(1) as f64,
                self.ok - self.ok_close
            );
        }
        eprintln!(
            "{name:<34} n {:>5}  refined {:>5.1} %  e_q {:>7.3}° (p95 {:>6.3}°)  e_t {:.5}  NEES {:>6.2}  in 95 % {:>5.1} %  refine p50/p99 {:>5.0}/{:>5.0} µs",
            self.n,
            100.0 * self.ok as f64 / self.n.max(1) as f64,
            mean(&self.e_q),
            p95,
            mean(&self.e_t),
            mean(&self.nees),
            100.0 * inside,
            lat.map_or(0.0, |s| s.p50),
            lat.map_or(0.0, |s| s.p99),
        );
        println!(
            "{}",
            serde_json::json!({
                "case": name, "frames": self.n, "refined_fraction": self.ok as f64 / self.n.max(1) as f64,
                "converged_fraction": self.ok_close as f64 / self.n.max(1) as f64,
                "e_q_mean_deg": mean(&self.e_q), "e_q_p95_deg": p95, "e_t_mean": mean(&self.e_t),
                "nees_mean": mean(&self.nees), "inside_95": inside,
                "refine_p50_us": lat.map_or(0.0, |s| s.p50), "refine_p99_us": lat.map_or(0.0, |s| s.p99),
            })
        );
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 3,
        "usage: refine_eval floor|pipeline CONFIG REC.mcap..."
    );
    let config = Path::new(&args[1]);
    let cfg = PipelineConfig::from_toml(&std::fs::read_to_string(config)?)?;
    let manifest_path = {
        let t: toml::Table = toml::from_str(&std::fs::read_to_string(config)?)?;
        let rel = t["model"]["manifest"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        config.parent().unwrap_or(Path::new(".")).join(rel)
    };
    let manifest = Manifest::load(&manifest_path)?;
    manifest.verify_files()?;
    let mut all: Vec<Frame> = Vec::new();
    for p in &args[2..] {
        all.extend(frames(Path::new(p))?);
    }
    match args[0].as_str() {
        "floor" => floor(&cfg, &manifest, &all),
        "pipeline" => pipeline(&cfg, &manifest, &args[2..]),
        m => anyhow::bail!("mode `{m}`: floor or pipeline"),
    }
}

fn floor(cfg: &PipelineConfig, manifest: &Manifest, all: &[Frame]) -> anyhow::Result<()> {
    let deg: f64 = std::env::var("NAV_PERTURB_DEG")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5.0);
    let m: f64 = std::env::var("NAV_PERTURB_M")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.03);
    let diag = std::env::var_os("NAV_DIAG").is_some();
    // NAV_BOTH_ONLY: the two terms together only (a quicker study of the basin)
    let both_only = std::env::var_os("NAV_BOTH_ONLY").is_some();
    // NAV_TRUTH_START: each frame also refined from the truth (a line before its diag line)
    let truth_start = std::env::var_os("NAV_TRUTH_START").is_some();
    let target = manifest.target.as_ref().expect("manifest [target]");
    let model = TargetModel::load(&manifest.resolve(&target.file), cfg.refine.crease_angle_deg)?;
    let h0 = &all[0].0;
    let grids = Grids {
        rgb: (h0.rgb.width as usize, h0.rgb.height as usize),
        depth: (h0.depth.width as usize, h0.depth.height as usize),
    };
    let mut start = Acc::default();
    for (name, depth, image) in [
        ("depth term", true, false),
        ("image term", false, true),
        ("both", true, true),
    ] {
        if both_only && name != "both" {
            continue;
        }
        let mut rc = cfg.refine;
        (rc.enabled, rc.depth_term, rc.image_term) = (true, depth, image);
        // the perturbation is the prior here: its size is what the prior should say
        // (NAV_PRIOR_DEG: another width, per axis, for a study of how much the prior holds)
        let prior_deg = std::env::var("NAV_PRIOR_DEG")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(deg / 3f64.sqrt());
        rc.prior_sigma_rot_deg = [prior_deg; 3];
        rc.prior_sigma_t_m = [m / 3f64.sqrt(); 3];
        let mut refiner = Refiner::new(rc, model.clone(), grids);
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut acc = Acc::default();
        let mut statuses = [0u32; NAV_REFINE_REASON_SLOTS];
        for (h, b, truth) in all {
            let r0 = so3::exp(&(rng.direction() * deg.to_radians())) * truth.rotation;
            let t0 = truth.translation + rng.direction() * m;
            if name == "depth term" {
                let (eq, et) = errors(&r0, &t0, truth);
                start.n += 1;
                start.e_q.push(eq);
                start.e_t.push(et);
            }
            if truth_start && name == "both" {
                // the fit from the truth, for the frame's diag line below: a lower cost there
                // than the acquisition's says the search missed it, a higher one the cost
                let at = refiner.refine(&view(h, b), truth.rotation, truth.translation);
                let (eq, _) = errors(&at.r, &at.t, truth);
                println!(
                    "{}",
                    serde_json::json!({
                        "truth_start": name, "status": at.outcome.wire(), "e_q_deg": eq,
                        "e_t_m": (at.t - truth.translation).norm(),
                        "cost": fit_cost(&at, rc.outlier_sigmas),
                    })
                );
            }
            let t = std::time::Instant::now();
            let out = refiner.acquire(&view(h, b), r0, t0);
            acc.refine_us.push(t.elapsed().as_secs_f64() * 1e6);
            acc.n += 1;
            // the floor is what the refinement reaches: every frame's result, gated or not
            statuses[out.outcome.wire() as usize] += 1;
            let (eq, et) = errors(&out.r, &out.t, truth);
            acc.e_q.push(eq);
            acc.e_t.push(et);
            let close = eq < CONVERGED_DEG && (out.t - truth.translation).norm() < CONVERGED_M;
            acc.close += usize::from(close);
            if diag && name == "both" {
                // one line a frame for a study of the fit gate: verdict, error, each term's figures
                println!(
                    "{}",
                    serde_json::json!({
                        "diag": name, "status": out.outcome.wire(), "e_q_deg": eq, "e_t_m": (out.t - truth.translation).norm(),
                        "iterations": out.iterations, "last_step_chi2": out.last_step_chi2, "coarse": out.coarse, "starts": out.starts, "cost": fit_cost(&out, rc.outlier_sigmas),
                        "depth": term_json(&out.depth), "edges": term_json(&out.edges),
                        // rotation errors about the camera axes, rad: at the start and at the end
                        "start_rot": so3::log(&(truth.rotation * r0.inverse())).as_slice(),
                        "end_rot": so3::log(&(truth.rotation * out.r.inverse())).as_slice(),
                    })
                );
            }
            if out.is_refined() {
                acc.ok += 1;
                acc.ok_close += usize::from(close);
                acc.nees.push(nees(&out.r, &out.t, &out.covariance, truth));
            }
        }
        if name == "depth term" {
            start.report(&format!("start ({deg}° / {m} m)"));
        }
        acc.report(name);
        eprintln!("  fit gate verdicts by NAV_REFINE_* code: {statuses:?}");
    }
    Ok(())
}

fn pipeline(cfg: &PipelineConfig, manifest: &Manifest, recs: &[String]) -> anyhow::Result<()> {
    let diag = std::env::var_os("NAV_DIAG").is_some();
    // the network's error per frame (the refine-off run), beside the refined one in diag lines
    let mut network_e_q: Vec<f64> = Vec::new();
    for (name, on) in [
        ("network (refine off)", false),
        ("refined (refine on)", true),
    ] {
        let mut c = cfg.clone();
        c.refine.enabled = on;
        let mut p = Pipeline::new(&c, manifest)?;
        let mut acc = Acc::default();
        let mut only_refined = Acc::default();
        let mut axis = [0.0f64; 6];
        let mut reasons = [0u64; NAV_REFINE_REASON_SLOTS];
        let mut frame_index = 0usize;
        for rec in recs {
            p.reset();
            for (h, b, truth) in frames(Path::new(rec))? {
                let acc_index = frame_index;
                frame_index += 1;
                let pose = p.process(&h, &b)?.pose;
                if pose.flags & NAV_POSE_FLAG_VALID == 0 {
                    if !on {
                        network_e_q.push(f64::NAN);
                    }
                    continue;
                }
                let r = so3::rotation_from_row_major(&pose.r);
                let t = Vector3::from(pose.t);
                let (eq, et) = errors(&r, &t, &truth);
                if !on {
                    network_e_q.push(eq);
                } else if diag && let Some(out) = p.last_refinement() {
                    // one line a refined or tried frame, for studies of the fit gate
                    println!(
                        "{}",
                        serde_json::json!({
                            "diag": "pipeline", "rec": rec, "seq": pose.seq, "mode": pose.mode,
                            "status": pose.refine_status, "e_q_deg": eq, "nees": nees(&r, &t, &pose.covariance, &truth), "e_t_m": (t - truth.translation).norm(), "err_t_m": (t - truth.translation).as_slice(), "sigma": (0..6).map(|i| pose.covariance[i][i].sqrt()).collect::<Vec<f64>>(),
                            // the rotation error as a vector in the camera frame, °
                            "err_rot_deg": so3::log(&(truth.rotation * r.inverse())).map(f64::to_degrees).as_slice(),
                            "network_e_q_deg": network_e_q.get(acc_index).copied().unwrap_or(f64::NAN),
                            "iterations": pose.refine_iterations, "starts": out.starts, "coarse": out.coarse, "refine_us": pose.latency_us[NAV_STAGE_REFINE],
                            "depth": term_json(&out.depth), "edges": term_json(&out.edges),
                        })
                    );
                }
                acc.n += 1;
                acc.e_q.push(eq);
                acc.e_t.push(et);
                acc.nees.push(nees(&r, &t, &pose.covariance, &truth));
                acc.refine_us.push(pose.latency_us[NAV_STAGE_REFINE] as f64);
                acc.ok += usize::from(pose.flags & NAV_POSE_FLAG_REFINED != 0);
                let d = so3::log(&(truth.rotation * r.inverse()));
                let e = truth.translation - t;
                for k in 0..3 {
                    axis[k] += d[k] * d[k];
                    axis[k + 3] += e[k] * e[k];
                }
                if pose.flags & NAV_POSE_FLAG_REFINED != 0 {
                    let close = eq < CONVERGED_DEG && (t - truth.translation).norm() < CONVERGED_M;
                    only_refined.n += 1;
                    only_refined.ok += 1;
                    only_refined.close += usize::from(close);
                    only_refined.ok_close += usize::from(close);
                    only_refined.e_q.push(eq);
                    only_refined.e_t.push(et);
                    only_refined
                        .nees
                        .push(nees(&r, &t, &pose.covariance, &truth));
                }
                reasons[pose.refine_status as usize] += 1;
            }
        }
        acc.report(name);
        {
            let n = acc.n.max(1) as f64;
            eprintln!(
                "  RMS error per camera axis (valid poses): rotation x {:.3}° y {:.3}° z {:.3}°, translation x {:.2} y {:.2} z {:.2} mm",
                (axis[0] / n).sqrt().to_degrees(),
                (axis[1] / n).sqrt().to_degrees(),
                (axis[2] / n).sqrt().to_degrees(),
                (axis[3] / n).sqrt() * 1e3,
                (axis[4] / n).sqrt() * 1e3,
                (axis[5] / n).sqrt() * 1e3
            );
        }
        if on {
            only_refined.report("  of which refined");
            eprintln!("  refine outcomes by NAV_REFINE_* code: {reasons:?}");
        }
    }
    Ok(())
}
