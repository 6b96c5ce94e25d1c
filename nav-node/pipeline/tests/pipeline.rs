//! The pipeline on rendered frames with the committed flight model: determinism, the gate with
//! roll-back and recompute, the modes, and bad input (never a panic; everything counted).

use nav_msgs::*;
use nav_pipeline::fault::InjectedFault;
use nav_pipeline::{FrameResult, Mode, Pipeline, PipelineConfig, deterministic_part};
use sim_feeder::run::{PoseSource, RenderRun, RenderSource, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

mod common;

use common::{Frame, config};

fn pipeline(cfg: &PipelineConfig) -> Pipeline {
    Pipeline::new(cfg, &common::manifest()).unwrap()
}

/// What the node's health counts of a stream of results.
#[derive(Debug, Default)]
struct Counts {
    frames_rejected: u64,
    gate_rejects: u64,
    recomputes: u64,
    by_reason: [u64; NAV_REJECT_REASON_SLOTS],
}

impl Counts {
    fn add(&mut self, r: &FrameResult) {
        self.frames_rejected += u64::from(r.fault.is_some());
        self.gate_rejects += u64::from(r.gate_reject.is_some());
        self.recomputes += u64::from(r.pose.recompute_count);
        if r.pose.reject_reason != NAV_REJECT_NONE {
            self.by_reason[r.pose.reject_reason as usize] += 1;
        }
    }
}

fn frames(kind: ScenarioKind, seed: u64, n: usize) -> Vec<Frame> {
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind,
            seed,
            frames: Some(n),
            rate_hz: 10.0,
        },
        &SceneOptions::default(),
    )
    .unwrap();
    common::collect(&mut RenderSource::new(&run))
}

fn run_counted(p: &mut Pipeline, frames: &[Frame], counts: &mut Counts) -> Vec<PoseEstimate> {
    frames
        .iter()
        .map(|(h, b)| {
            let r = p.process(h, b).unwrap();
            counts.add(&r);
            deterministic_part(&r.pose)
        })
        .collect()
}

fn run_all(p: &mut Pipeline, frames: &[Frame]) -> Vec<PoseEstimate> {
    run_counted(p, frames, &mut Counts::default())
}

/// Threads of this process named as `[threads] matmul`'s pool names its workers (Linux).
fn matmul_threads() -> usize {
    std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter(|t| {
            let comm = std::fs::read_to_string(t.as_ref().unwrap().path().join("comm"));
            comm.is_ok_and(|c| c.starts_with("nav-matmul-"))
        })
        .count()
}

#[test]
fn same_frames_same_pose_stream_on_one_and_two_threads() {
    let f = frames(ScenarioKind::ApproachEarth, 21, 12);
    let mut cfg = config();
    let a = run_all(&mut pipeline(&cfg), &f);
    let b = run_all(&mut pipeline(&cfg), &f);
    cfg.threads.backbones = 2;
    let c = run_all(&mut pipeline(&cfg), &f);
    assert_eq!(a, b);
    assert_eq!(a, c, "two backbone threads changed the result");
    // `[threads] matmul`: tract's pool splits each large matrix product over its threads (3:
    // an uneven split), alone and beside the second backbone thread
    for (backbones, matmul) in [(1, 2), (1, 3), (2, 2)] {
        cfg.threads.backbones = backbones;
        cfg.threads.matmul = matmul;
        let mut p = pipeline(&cfg);
        // at least: the threads of the pool dropped before may not have exited yet
        assert!(
            matmul_threads() >= matmul as usize,
            "the pool's threads are running"
        );
        let d = run_all(&mut p, &f);
        assert_eq!(
            a, d,
            "{backbones} backbone thread(s) and {matmul} threads per matrix product changed the result"
        );
        drop(p);
    }
    assert!(
        a.iter().all(|p| p.flags & NAV_POSE_FLAG_VALID != 0),
        "rendered envelope frames are accepted"
    );
    assert_eq!(a[11].mode, NAV_MODE_TRACKING);
    assert_eq!(
        a[0].flags & NAV_POSE_FLAG_CONVERGED,
        0,
        "the first frames are flagged not converged"
    );
}

#[test]
fn a_gate_failure_rolls_back_recomputes_coasts_goes_lost_and_a_reset_reacquires() {
    let f = frames(ScenarioKind::Tumble, 22, 16);
    let cfg = config();
    let max_rejects = cfg.tracker.max_consecutive_rejects as u64;

    // frame 6's first attempt is corrupted: the recompute (fresh state) passes, the state rolls back
    let mut p = pipeline(&cfg);
    p.inject(Some(InjectedFault {
        first_seq: 6,
        last_seq: 6,
        recompute_too: false,
        tilt_deg: 0.0,
    }));
    let mut counts = Counts::default();
    let with_bad = run_counted(&mut p, &f, &mut counts);
    assert_eq!(counts.gate_rejects, 1);
    assert_eq!(counts.recomputes, 1);
    assert_eq!(
        with_bad[6].flags & (NAV_POSE_FLAG_VALID | NAV_POSE_FLAG_RECOMPUTED),
        NAV_POSE_FLAG_VALID | NAV_POSE_FLAG_RECOMPUTED
    );
    assert_eq!(with_bad[6].recompute_count, 1);
    // the next frame's output is what it would have been without the bad frame
    let mut q = pipeline(&cfg);
    let without: Vec<Frame> = f.iter().filter(|(h, _)| h.seq != 6).cloned().collect();
    let skipped = run_all(&mut q, &without);
    assert_eq!(with_bad[7].r, skipped[6].r, "state was not rolled back");
    assert_eq!(with_bad[7].t, skipped[6].t);
    let mut clean = pipeline(&cfg);
    let normal = run_all(&mut clean, &f);
    assert_ne!(
        with_bad[7].t, normal[7].t,
        "the test must tell rolled-back from untouched state"
    );

    // every attempt corrupted from frame 6 on: COASTING (invalid, aged) then LOST
    let mut p = pipeline(&cfg);
    p.inject(Some(InjectedFault {
        first_seq: 6,
        last_seq: u64::MAX,
        recompute_too: true,
        tilt_deg: 0.0,
    }));
    let mut counts = Counts::default();
    let out = run_counted(&mut p, &f[..(6 + max_rejects + 2) as usize], &mut counts);
    for k in 6..6 + max_rejects as usize {
        assert_eq!(out[k].mode, NAV_MODE_COASTING, "frame {k}");
        assert_eq!(out[k].flags & NAV_POSE_FLAG_VALID, 0);
        assert_ne!(out[k].flags & NAV_POSE_FLAG_COASTED, 0);
        assert_eq!(out[k].age_ns, f[k].0.t_ns - f[5].0.t_ns);
        assert_eq!(out[k].reject_reason, NAV_REJECT_GATE_SO3);
    }
    let lost = &out[6 + max_rejects as usize];
    assert_eq!(lost.mode, NAV_MODE_LOST);
    assert!(p.state().is_zero(), "LOST resets the LSTM state");
    assert_eq!(
        counts.by_reason[NAV_REJECT_GATE_SO3 as usize],
        max_rejects + 2
    );
    // a reset command brings ACQUIRING back
    p.inject(None);
    p.reset();
    assert_eq!(p.mode(), Mode::Acquiring);
    let r = p.process(&f[15].0, &f[15].1).unwrap().pose;
    assert_eq!(
        (r.mode, r.flags & NAV_POSE_FLAG_VALID),
        (NAV_MODE_ACQUIRING, NAV_POSE_FLAG_VALID)
    );
}

#[test]
fn bad_frames_are_rejected_counted_and_the_next_good_frame_is_processed() {
    let f = frames(ScenarioKind::Approach, 23, 19);
    let cfg = config();
    let mut p = pipeline(&cfg);
    let mut counts = Counts::default();
    for (h, b) in &f[..3] {
        p.process(h, b).unwrap();
    }
    let depth_at = |h: &FrameHeader, i: usize| h.depth.offset as usize + 4 * i;
    // each case takes the next rendered frame (its own seq and time) and breaks one thing
    let mut cases: Vec<(&str, FrameHeader, Vec<u8>, u32)> = Vec::new();
    let (mut h, b) = f[3].clone();
    h.rgb.width = 320;
    cases.push(("geometry", h, b, NAV_REJECT_GEOMETRY));
    let (mut h, b) = f[4].clone();
    h.layout_version = 7;
    cases.push(("layout version", h, b, NAV_REJECT_LAYOUT_VERSION));
    let (h, mut b) = f[5].clone();
    let i = depth_at(&h, 5000);
    b[i..i + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    cases.push(("NaN depth", h, b, NAV_REJECT_DEPTH_NOT_FINITE));
    let (h, mut b) = f[6].clone();
    for k in 0..(h.depth.width * h.depth.height) as usize {
        let o = depth_at(&h, k);
        b[o..o + 4].copy_from_slice(&0f32.to_le_bytes());
    }
    cases.push(("empty depth", h, b, NAV_REJECT_DEPTH_EMPTY));
    let (h, mut b) = f[7].clone();
    b[..h.rgb.byte_len() as usize].fill(0);
    cases.push(("all-black image", h, b, NAV_REJECT_IMAGE_BLANK));
    let (mut h, b) = f[8].clone();
    h.t_ns = f[1].0.t_ns;
    cases.push(("timestamp regression", h, b, NAV_REJECT_TIME_REGRESSION));
    let (mut h, b) = f[9].clone();
    h.seq = 7; // the last seq the node took
    cases.push(("repeated seq", h, b, NAV_REJECT_SEQ_REPEAT));
    let (h, b) = f[10].clone();
    cases.push((
        "short payload",
        h,
        b[..b.len() - 16].to_vec(),
        NAV_REJECT_PAYLOAD_SIZE,
    ));
    // a sensor of another camera (the config states the model's intrinsics)
    assert!(cfg.camera.intrinsics().is_some());
    let (mut h, b) = f[11].clone();
    h.fx *= 1.01;
    cases.push(("another camera's fx", h, b, NAV_REJECT_GEOMETRY));
    let mut seen = [0u64; 32];
    for (name, h, b, reason) in &cases {
        seen[*reason as usize] += 1;
        let r = p.process(h, b).unwrap();
        counts.add(&r);
        assert_eq!(r.fault.map(|f| f.reason()), Some(*reason), "{name}");
        assert_eq!(r.pose.reject_reason, *reason, "{name}");
        assert_ne!(r.pose.flags & NAV_POSE_FLAG_FRAME_REJECTED, 0, "{name}");
        assert_eq!(r.pose.flags & NAV_POSE_FLAG_VALID, 0, "{name}");
        assert_eq!(
            counts.by_reason[*reason as usize], seen[*reason as usize],
            "{name} counted once"
        );
    }
    assert_eq!(counts.frames_rejected, cases.len() as u64);
    // nine rejects in a row: past the limit, LOST
    assert_eq!(p.mode(), Mode::Lost);
    // a good frame is processed again, acquisition starts over
    let r = p.process(&f[12].0, &f[12].1).unwrap();
    assert!(r.fault.is_none());
    assert_eq!(
        (r.pose.mode, r.pose.flags & NAV_POSE_FLAG_VALID),
        (NAV_MODE_ACQUIRING, NAV_POSE_FLAG_VALID)
    );
    for (h, b) in &f[13..18] {
        p.process(h, b).unwrap();
    }
    assert_eq!(p.mode(), Mode::Tracking);
    // a sensor gap longer than max_gap_ms resets the state and acquisition starts over
    let mut gap = f[18].0;
    gap.t_ns += (cfg.tracker.max_gap_ms * 2e6) as u64;
    let r = p.process(&gap, &f[18].1).unwrap();
    assert_eq!(r.pose.mode, NAV_MODE_ACQUIRING);
    assert_eq!(r.pose.flags & NAV_POSE_FLAG_CONVERGED, 0);
}

/// Mean rotation error (deg) and normalised translation error of the valid poses of `poses`
/// against the truth of the frames rendered by `run`.
fn mean_errors(poses: &[PoseEstimate], run: &RenderRun) -> (f64, f64) {
    let (mut eq, mut et, mut n) = (0.0, 0.0, 0.0);
    for (p, s) in poses.iter().zip(&run.trajectory.samples) {
        if p.flags & NAV_POSE_FLAG_VALID == 0 {
            continue;
        }
        let r = nav_pipeline::so3::rotation_from_row_major(&p.r);
        eq += nav_pipeline::so3::angle_between(&r, &s.pose.rotation).to_degrees();
        et +=
            (nalgebra::Vector3::from(p.t) - s.pose.translation).norm() / s.pose.translation.norm();
        n += 1.0;
    }
    (eq / n, et / n)
}

#[test]
fn refinement_beats_the_network_on_every_scenario_and_flags_what_it_refined() {
    let mut off = config();
    off.refine.enabled = false;
    let on = config();
    assert!(on.refine.enabled, "the shipped configuration refines");
    let (mut net, mut refined) = (pipeline(&off), pipeline(&on));
    for kind in ScenarioKind::ALL {
        let run = RenderRun::new(
            &PoseSource::Scenario {
                kind,
                seed: 24,
                frames: Some(10),
                rate_hz: 10.0,
            },
            &SceneOptions::default(),
        )
        .unwrap();
        let f = common::collect(&mut RenderSource::new(&run));
        net.reset();
        refined.reset();
        let a = run_all(&mut net, &f);
        let b = run_all(&mut refined, &f);
        let (na, ra) = (mean_errors(&a, &run), mean_errors(&b, &run));
        assert!(
            ra.0 < na.0 && ra.1 < na.1,
            "{}: refined e_q {:.2}° e_t {:.4} vs network {:.2}° {:.4}",
            kind.name(),
            ra.0,
            ra.1,
            na.0,
            na.1
        );
        let n_refined = b
            .iter()
            .filter(|p| p.flags & NAV_POSE_FLAG_REFINED != 0)
            .count();
        assert!(n_refined >= 5, "{}: {n_refined} of 10 refined", kind.name());
        let one = on.refine.max_iterations + on.refine.contour_iterations;
        let mut acquisitions = 0;
        for (i, p) in b.iter().enumerate() {
            let refined = p.flags & NAV_POSE_FLAG_REFINED != 0;
            assert_eq!(refined, p.refine_status == NAV_REFINE_OK);
            // a tracked frame (the last pose refined, or tracking) never runs more iterations
            // than one start may, both starts together: the stage's worst case while tracking;
            // an acquisition runs its tilt hypotheses too, at most one start's each
            let tracked = i > 0
                && (b[i - 1].flags & NAV_POSE_FLAG_REFINED != 0
                    || b[i - 1].mode == NAV_MODE_TRACKING);
            let bound = if tracked { one } else { 5 * one };
            acquisitions += usize::from(!tracked && p.refine_iterations > one);
            assert!(
                p.refine_iterations <= bound,
                "{}: {} iterations in seq {} (tracked {tracked})",
                kind.name(),
                p.refine_iterations,
                p.seq
            );
            // a refined pose's covariance is its own, smaller than the network's in depth
            if refined {
                assert!(
                    p.covariance[5][5] < a[0].covariance[5][5],
                    "{:?}",
                    p.covariance[5]
                );
            }
            assert!(p.covariance[0][0] > 0.0 && p.covariance[0][0].is_finite());
        }
        // the first frame acquires: its hypotheses ran (more than one start's iterations)
        assert!(
            acquisitions >= 1,
            "{}: no acquisition ran its hypotheses",
            kind.name()
        );
        // the network's poses carry the network's covariance, never a refinement's
        assert!(a.iter().all(|p| p.refine_status == NAV_REFINE_NOT_TRIED && p.covariance == a[0].covariance));
    }
}

#[test]
fn frames_the_model_does_not_explain_are_not_refined_and_say_why() {
    let f = frames(ScenarioKind::Approach, 25, 8);
    let cfg = config();
    let mut p = pipeline(&cfg);
    for (h, b) in &f[..3] {
        p.process(h, b).unwrap();
    }
    // depth with no target in it: a far wall of valid depth where the target should be
    let (h, mut b) = f[3].clone();
    for k in 0..(h.depth.width * h.depth.height) as usize {
        let o = h.depth.offset as usize + 4 * k;
        b[o..o + 4].copy_from_slice(&3.5f32.to_le_bytes());
    }
    let r = p.process(&h, &b).unwrap().pose;
    if r.flags & NAV_POSE_FLAG_VALID != 0 {
        assert_eq!(r.flags & NAV_POSE_FLAG_REFINED, 0, "{r:?}");
        assert_eq!(r.refine_status, NAV_REFINE_FEW_DEPTH, "{r:?}");
    }
    // an image of the sky only (the depth still there): the edges are missing
    let (h, mut b) = f[4].clone();
    for (i, v) in b[..h.rgb.byte_len() as usize].iter_mut().enumerate() {
        *v = 20 + (i % 7) as u8; // not blank (that is a frame fault), but no target either
    }
    let r = p.process(&h, &b).unwrap().pose;
    if r.flags & NAV_POSE_FLAG_VALID != 0 {
        assert_eq!(r.flags & NAV_POSE_FLAG_REFINED, 0, "{r:?}");
        assert_ne!(r.refine_status, NAV_REFINE_OK, "{r:?}");
    }
    // a rejected frame is not refined: nothing to refine, an infinite covariance
    let (mut h, b) = f[5].clone();
    h.layout_version = 99;
    let r = p.process(&h, &b).unwrap().pose;
    assert_eq!(r.refine_status, NAV_REFINE_NOT_TRIED);
    assert!(r.covariance[0][0].is_infinite() && r.covariance[5][5].is_infinite());
    assert!(
        p.last_refinement().is_none(),
        "no refinement for a rejected frame"
    );
    // and the next good frame is refined again; what the refinement made of it is the pose's
    let r = p.process(&f[6].0, &f[6].1).unwrap().pose;
    assert_eq!(r.refine_status, NAV_REFINE_OK, "{r:?}");
    let out = p
        .last_refinement()
        .expect("the refinement of the last frame");
    assert_eq!(out.outcome.wire(), r.refine_status);
    assert_eq!(
        (out.depth.inliers, out.edges.inliers),
        (r.depth_inliers, r.edge_inliers)
    );
    assert!(out.depth.inliers <= out.depth.samples && out.edges.inliers <= out.edges.samples);
    assert!(out.last_step_chi2 < 1.0, "converged: {out:?}");
}

#[test]
fn refinement_without_a_target_model_is_refused_at_start_up() {
    let mut m = common::manifest();
    m.target = None;
    let e = Pipeline::new(&config(), &m).unwrap_err().to_string();
    assert!(
        e.contains("refine.enabled") && e.contains("[target]"),
        "{e}"
    );
}

/// A box of `w` × `h` × `d` m as a Wavefront OBJ, centred on the origin.
fn box_obj(path: &std::path::Path, [w, h, d]: [f64; 3]) {
    let mut s = String::new();
    for k in 0..8 {
        let x = if k & 1 == 0 { -w / 2.0 } else { w / 2.0 };
        let y = if k & 2 == 0 { -h / 2.0 } else { h / 2.0 };
        let z = if k & 4 == 0 { -d / 2.0 } else { d / 2.0 };
        s += &format!("v {x} {y} {z}\n");
    }
    // outward faces, vertices 1-based
    for f in [
        [1, 3, 4, 2],
        [5, 6, 8, 7],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 5, 7, 3],
        [2, 4, 8, 6],
    ] {
        s += &format!(
            "f {} {} {}\nf {} {} {}\n",
            f[0], f[1], f[2], f[0], f[2], f[3]
        );
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn frames_of_another_target_are_not_refined_and_the_network_pose_is_published() {
    // the flight model's refinement knows the built-in mock-up; frames of a plain box of about
    // its size (no wing, no dish: the network still gives valid poses on most frames) must
    // fail its fit gate, with a reason, not be bent onto the wrong model
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("box.obj");
    box_obj(&obj, [0.14, 0.09, 0.09]);
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind: ScenarioKind::Approach,
            seed: 27,
            frames: Some(20),
            rate_hz: 10.0,
        },
        &SceneOptions {
            mesh: Some((obj, 1.0)),
            ..SceneOptions::default()
        },
    )
    .unwrap();
    let f = common::collect(&mut RenderSource::new(&run));
    let cfg = config();
    let mut p = pipeline(&cfg);
    let (mut valid, mut refined) = (0, 0);
    let mut reasons = std::collections::BTreeMap::new();
    for (h, b) in &f {
        let r = p.process(h, b).unwrap().pose;
        if r.flags & NAV_POSE_FLAG_VALID != 0 {
            valid += 1;
            if r.flags & NAV_POSE_FLAG_REFINED != 0 {
                refined += 1;
            } else {
                // the network's pose, with a finite covariance of its own
                assert!(r.covariance[0][0].is_finite(), "{r:?}");
            }
        }
        *reasons.entry(r.refine_status).or_insert(0) += 1;
    }
    eprintln!("another target: {valid} valid, {refined} refined, refine_status counts {reasons:?}");
    // measured: 19 of 20 valid, none refined (6 too few depth inliers, 13 degenerate)
    assert!(
        valid >= 10,
        "the network gives too few valid poses to tell: {valid}"
    );
    assert!(
        refined == 0,
        "{refined} of {valid} valid poses refined onto the wrong model: {reasons:?}"
    );
    let failed: u32 = reasons
        .iter()
        .filter(|(s, _)| ![NAV_REFINE_NOT_TRIED, NAV_REFINE_OK].contains(s))
        .map(|(_, n)| n)
        .sum();
    assert!(
        failed as usize >= valid,
        "every valid pose's refinement failed with a reason: {reasons:?}"
    );
}

/// While tracking, a network estimate that is wrong but valid (turned about camera y, which the
/// SO(3) gate passes) can lead the refinement into another minimum that passes the fit gate
/// (with the hand-made model and an 11° turn, frame 13 ended 8.5° off with the last pose tried
/// only after a failure), or make it fail. The last refined pose carried to the frame is then
/// tried too (`second_start_deg`) and the better fit published, also after frames that were not
/// refined (with the flight model since 2026-12-24, frame 11 fails before the fault and frame 12
/// is not refined: each next frame starts again from frame 10's pose, `ANCHOR_MAX_AGE_S`). Each
/// frame hit is refined within 1.5° of the truth, or not refined at all (the network's pose
/// published with its own covariance), and most are refined. The turn is the fit gate's
/// correction limit less 3° for the network's own error: beyond it the truth may be further
/// from the estimate than the gate lets a refinement move (an 11° turn puts it 12.1–13.0° away),
/// and not refining is then the right outcome.
#[test]
fn a_wrong_but_valid_network_estimate_while_tracking_is_refined_from_the_last_pose_too() {
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind: ScenarioKind::ApproachEarth,
            seed: 22,
            frames: Some(16),
            rate_hz: 10.0,
        },
        &SceneOptions::default(),
    )
    .unwrap();
    let f = common::collect(&mut RenderSource::new(&run));
    let cfg = config();
    assert!(cfg.refine.second_start && cfg.refine.second_start_deg > 0.0);
    let tilt_deg = cfg.refine.max_correction_deg - 3.0;
    assert!(tilt_deg >= 8.0, "a fault of {tilt_deg}° tests too little");
    let mut p = pipeline(&cfg);
    let (first, last) = (12u64, 15u64);
    p.inject(Some(InjectedFault {
        first_seq: first,
        last_seq: last,
        recompute_too: true,
        tilt_deg: -tilt_deg,
    }));
    let poses = run_all(&mut p, &f);
    let mut refined = 0;
    for k in first..=last {
        let (pose, truth) = (&poses[k as usize], &run.trajectory.samples[k as usize]);
        assert_eq!(pose.mode, NAV_MODE_TRACKING, "seq {k}");
        let r = nav_pipeline::so3::rotation_from_row_major(&pose.r);
        let e = nav_pipeline::so3::angle_between(&r, &truth.pose.rotation).to_degrees();
        if pose.flags & NAV_POSE_FLAG_REFINED != 0 {
            refined += 1;
            assert!(
                e < 1.5,
                "seq {k}: refined {e:.2}° off ({} iterations)",
                pose.refine_iterations
            );
        } else {
            assert_ne!(pose.refine_status, NAV_REFINE_OK);
            let network = nav_pipeline::refine::network_covariance(&cfg.refine);
            assert_eq!(pose.covariance, network, "seq {k}");
        }
    }
    assert!(refined >= 3, "{refined} of 4 refined");
}
