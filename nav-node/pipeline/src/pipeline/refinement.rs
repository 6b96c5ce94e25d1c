//! The refinement of an accepted estimate as the pipeline runs it: which starts, how many
//! iterations each, which result is published. The starts follow the mode machine's
//! [`RefineStarts`]; the refinement itself is [`crate::refine`].

use nalgebra::{Rotation3, Vector3};

use crate::refine::{FrameView, Refined, Refiner, fit_cost};
use crate::so3;
use crate::tracker::RefineStarts;

/// Most iterations of a second start tried because the first passed but ended more than
/// `second_start_deg` from the last refined pose carried on (after a failure it gets all the
/// first left). From there a right start converges in a few; seeds 201–203: 5 kept 0.546° of
/// the 0.543° with no cap (0.564° with no such start), tracked frames' refine p99 2.6 ms
/// against 3.2 ms (2.3 ms with none; that session's VM). Since 2026-12-23 all five are
/// iterations of both terms ([`Refiner::refine_from_track`]): 0.538°.
pub const DISAGREEMENT_ITERATIONS: u32 = 5;

/// How old the last refined pose may be for a second start from it after frames that were not
/// refined, s. Within it, a constant-velocity prediction from a refined pose is off by less than
/// the refinement's basin (10°, 10 cm) even with a velocity error as large as the envelope's
/// largest rate and speed (10°/s, 0.1 m/s: 5° and 5 cm). Not tuned on any set.
pub const ANCHOR_MAX_AGE_S: f64 = 0.5;

/// The refinement of the network's estimate (r0, t0) on `frame`, from the starts the mode
/// machine allows, and the iterations all its starts took.
///
/// The first start is an acquisition or a plain refinement ([`RefineStarts::acquire`]). A
/// second start from the track ([`RefineStarts::from_track`]) is kept only when it passes the
/// fit gate and stays within the gate's correction limits of the network's estimate. It gets
/// what the first left of one refinement's iterations, so that a frame never costs more than
/// one start may (the stage's worst case); from the track it may converge in one, so any left
/// is tried. It is tried too when the first passes but ends further from that prediction than
/// `second_start_deg` (a network estimate several degrees off can lead the fit into another
/// minimum that fits about as well), and then the better fit is kept.
pub(super) fn refine_estimate(
    refiner: &mut Refiner,
    frame: &FrameView<'_>,
    (r0, t0): (Rotation3<f64>, Vector3<f64>),
    starts: RefineStarts,
) -> (Refined, u32) {
    let mut out = if starts.acquire {
        refiner.acquire(frame, r0, t0)
    } else {
        refiner.refine(frame, r0, t0)
    };
    let mut iterations = out.iterations;
    let left = refiner.frame_iterations().saturating_sub(iterations);
    let c = refiner.config();
    let disagrees = out.is_refined()
        && c.second_start_deg > 0.0
        && starts.from_track.is_some_and(|(rp, _)| {
            so3::angle_between(&out.r, &rp).to_degrees() > c.second_start_deg
        });
    if (!out.is_refined() || disagrees)
        && c.second_start
        && left > 0
        && let Some((rp, tp)) = starts.from_track
    {
        let limit = if disagrees {
            left.min(DISAGREEMENT_ITERATIONS)
        } else {
            left
        };
        let second = refiner.refine_from_track(frame, rp, tp, limit);
        iterations += second.iterations;
        let o = c.outlier_sigmas;
        if second.is_refined()
            && so3::angle_between(&second.r, &r0).to_degrees() <= c.max_correction_deg
            && (second.t - t0).norm() <= c.max_correction_m
            && (!disagrees || fit_cost(&second, o) < fit_cost(&out, o))
        {
            out = second;
        }
    }
    (out, iterations)
}
