//! The state machine on frame times: modes, the sequence checks, the motion gate, coasting.

use super::*;

fn cfg() -> (TrackerConfig, GateConfig) {
    (
        TrackerConfig {
            acquire_frames: 2,
            max_consecutive_rejects: 3,
            max_gap_ms: 500.0,
            max_recomputes: 1,
        },
        GateConfig {
            tau_orth: 0.05,
            tau_det: 0.05,
            motion_gate: true,
            max_rate_deg_s: 30.0,
            max_speed_m_s: 0.5,
            motion_margin_deg: 5.0,
            motion_margin_m: 0.05,
        },
    )
}

const MS: u64 = 1_000_000;

#[test]
fn acquiring_tracking_coasting_lost_and_back() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    let r0 = Rotation3::identity();
    let t0 = Vector3::new(0.0, 0.0, 2.0);
    assert_eq!(tr.check_sequence(0, 0), Sequence::Ok);
    assert_eq!(tr.accept(0, r0, t0).mode, Mode::Acquiring);
    assert_eq!(tr.check_sequence(1, 100 * MS), Sequence::Ok);
    let r1 = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.01);
    let o = tr.accept(100 * MS, r1, t0 + Vector3::new(0.0, 0.0, -0.01));
    assert_eq!(
        (o.mode, o.flags),
        (Mode::Tracking, PoseFlags::VALID | PoseFlags::CONVERGED)
    );
    // coasting propagates at constant velocity, flagged invalid, with its age
    let c1 = tr.reject(200 * MS);
    assert_eq!(
        (c1.mode, c1.flags, c1.age_ns, c1.consecutive_rejects),
        (Mode::Coasting, PoseFlags::COASTED, 100 * MS, 1)
    );
    assert!((c1.t.z - 1.98).abs() < 1e-9);
    assert!((so3::angle_between(&c1.r, &r0) - 0.02).abs() < 1e-9);
    tr.reject(300 * MS);
    tr.reject(400 * MS);
    let lost = tr.reject(500 * MS);
    assert_eq!((lost.mode, lost.reset_state), (Mode::Lost, true));
    // after LOST the next accepted frame starts ACQUIRING again
    assert_eq!(tr.accept(600 * MS, r0, t0).mode, Mode::Acquiring);
}

#[test]
fn sequence_faults_gaps_and_regressions() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    assert_eq!(tr.check_sequence(5, 1000), Sequence::Ok);
    assert_eq!(
        tr.check_sequence(5, 2000),
        Sequence::Reject(FrameFault::SeqRepeat { seq: 5 })
    );
    assert_eq!(
        tr.check_sequence(6, 1000),
        Sequence::Reject(FrameFault::TimeRegression {
            t_ns: 1000,
            previous: 1000
        })
    );
    assert_eq!(tr.check_sequence(6, 2000), Sequence::Ok);
    assert_eq!(
        tr.check_sequence(7, 2000 + 600 * MS),
        Sequence::GapReset { gap_ns: 600 * MS }
    );
    assert_eq!(tr.mode(), Mode::Lost);
    assert_eq!(
        tr.check_sequence(2, 3_000 * MS),
        Sequence::Reject(FrameFault::SeqRegression {
            seq: 2,
            previous: 7
        })
    );
    // re-anchored: the next frame of the restarted stream is in order
    assert_eq!(tr.check_sequence(3, 3_100 * MS), Sequence::Ok);
    // after a reset command a feeder may start over from seq 0 and time 0
    tr.reset();
    assert_eq!(tr.check_sequence(0, 0), Sequence::Ok);
}

#[test]
fn motion_gate_bounds_rotation_and_translation_by_elapsed_time() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    let t0 = Vector3::new(0.0, 0.0, 2.0);
    tr.accept(0, Rotation3::identity(), t0);
    let small = Rotation3::from_axis_angle(&Vector3::y_axis(), 6f64.to_radians());
    assert_eq!(tr.motion_violation(100 * MS, &small, &t0), None); // 3 + 5 deg allowed
    let big = Rotation3::from_axis_angle(&Vector3::y_axis(), 40f64.to_radians());
    assert!(tr.motion_violation(100 * MS, &big, &t0).is_some());
    assert!(tr.motion_violation(100 * MS, &small, &(t0 * 1.2)).is_some());
    assert_eq!(tr.motion_violation(2_000 * MS, &big, &t0), None); // 60 + 5 deg after 2 s
}

#[test]
fn the_prediction_carries_the_last_pose_at_the_last_velocity() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    assert_eq!(tr.predict(0), None, "nothing to carry yet");
    let axis = Vector3::z_axis();
    let t0 = Vector3::new(0.0, 0.0, 2.0);
    tr.accept(0, Rotation3::identity(), t0);
    assert_eq!(tr.predict(100 * MS), Some((Rotation3::identity(), t0)));
    // 2° and 1 cm per 100 ms
    let r1 = Rotation3::from_axis_angle(&axis, 2f64.to_radians());
    let t1 = t0 + Vector3::new(0.01, 0.0, 0.0);
    tr.accept(100 * MS, r1, t1);
    let (r, t) = tr.predict(300 * MS).unwrap();
    let want = Rotation3::from_axis_angle(&axis, 6f64.to_radians());
    assert!(so3::angle_between(&r, &want) < 1e-9);
    assert!((t - (t0 + Vector3::new(0.03, 0.0, 0.0))).norm() < 1e-12);
    // coasting publishes the same prediction
    let o = tr.reject(300 * MS);
    assert_eq!((o.r, o.t), (r, t));
}

#[test]
fn an_anchor_is_carried_at_its_own_velocity_while_young_and_of_this_stream() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    assert_eq!(tr.anchor(), None, "nothing to keep yet");
    let axis = Vector3::z_axis();
    let t0 = Vector3::new(0.0, 0.0, 2.0);
    tr.accept(0, Rotation3::identity(), t0);
    // 2° and 1 cm per 100 ms
    let r1 = Rotation3::from_axis_angle(&axis, 2f64.to_radians());
    let t1 = t0 + Vector3::new(0.01, 0.0, 0.0);
    tr.accept(100 * MS, r1, t1);
    let a = tr.anchor().unwrap();
    // the same bits as the tracker's own prediction while nothing came after it
    assert_eq!(tr.carry(&a, 300 * MS, 0.5), tr.predict(300 * MS));
    // a wrong pose accepted after it moves the tracker, not the anchor
    let wrong = Rotation3::from_axis_angle(&Vector3::y_axis(), 11f64.to_radians());
    tr.accept(200 * MS, wrong, t1);
    let (r, t) = tr.carry(&a, 300 * MS, 0.5).unwrap();
    let want = Rotation3::from_axis_angle(&axis, 6f64.to_radians());
    assert!(so3::angle_between(&r, &want) < 1e-9);
    assert!((t - (t0 + Vector3::new(0.03, 0.0, 0.0))).norm() < 1e-12);
    assert!(so3::angle_between(&tr.predict(300 * MS).unwrap().0, &want) > 5f64.to_radians());
    // too old: 0.5 s after it is the last time it is carried
    assert!(tr.carry(&a, 600 * MS, 0.5).is_some());
    assert_eq!(tr.carry(&a, 601 * MS, 0.5), None);
    // a reset ends its stream
    tr.reset();
    tr.accept(300 * MS, r1, t1);
    assert_eq!(tr.carry(&a, 400 * MS, 0.5), None);
}

/// The refinement's starts by mode: the acquisition's until a refined pose or TRACKING, a second
/// start from the last refined pose only while tracking and while it is young, none after a reset
/// command.
#[test]
fn the_refinement_starts_follow_the_mode_and_the_last_refined_pose() {
    let (c, g) = cfg();
    let mut tr = Tracker::new(c, g);
    let (r, t) = (Rotation3::identity(), Vector3::new(0.0, 0.0, 2.0));
    let none = RefineStarts {
        acquire: true,
        from_track: None,
    };
    assert_eq!(tr.refine_starts(0, 0.5), none);
    // ACQUIRING, the network's pose published: still the acquisition's starts
    let o = tr.accept_published(0, r, t, false);
    assert!(!o.flags.contains(PoseFlags::REFINED));
    assert_eq!(tr.refine_starts(100 * MS, 0.5), none);
    // a refined pose while ACQUIRING: a plain refinement next, no second start yet
    let o = tr.accept_published(100 * MS, r, t, true);
    assert!(o.flags.contains(PoseFlags::REFINED) && o.mode == Mode::Tracking);
    let s = tr.refine_starts(200 * MS, 0.5);
    assert!(!s.acquire);
    assert_eq!(
        s.from_track,
        Some((r, t)),
        "tracking: the last refined pose"
    );
    // the network's pose published while tracking: the refined anchor stays, until it is old
    tr.accept_published(200 * MS, r, t + Vector3::new(0.0, 0.0, 0.01), false);
    assert_eq!(tr.refine_starts(300 * MS, 0.5).from_track, Some((r, t)));
    assert_eq!(
        tr.refine_starts(700 * MS, 0.5).from_track,
        None,
        "older than 0.5 s"
    );
    // the reset command forgets both
    tr.reset();
    assert_eq!(tr.refine_starts(800 * MS, 0.5), none);
}
