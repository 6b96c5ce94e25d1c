//! The gates of a raw estimate (DESIGN §6): all finite, the SO(3) residuals of the rotation
//! block within their thresholds, then motion consistent with the last valid pose.

use nalgebra::{Rotation3, Vector3};

use crate::config::GateConfig;
use crate::so3;
use crate::tracker::Tracker;

/// Why an estimate failed its gates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateVerdict {
    /// SO(3) residuals out of bounds.
    So3 {
        /// ‖RᵀR − I‖_F.
        orth: f64,
        /// det R.
        det: f64,
    },
    /// Not finite.
    NotFinite,
    /// Moved too far since the last valid pose.
    Motion {
        /// Rotation, deg.
        rot_deg: f64,
        /// Translation, m.
        dist_m: f64,
    },
}

/// An estimate that passed the gates: the projected rotation and the translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted {
    /// Nearest rotation to the raw block (SVD).
    pub r: Rotation3<f64>,
    /// Translation, m.
    pub t: Vector3<f64>,
}

/// What the gates say of one raw estimate, with the residuals of its rotation block (published
/// whatever the verdict).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateResult {
    /// Accepted, or why not.
    pub verdict: Result<Accepted, GateVerdict>,
    /// ‖RᵀR − I‖_F of the raw block (infinite when not finite).
    pub orth: f64,
    /// det R of the raw block (NaN when not finite).
    pub det: f64,
}

/// Gates the 12-value head output `pose12` of a frame at `t_ns`.
#[inline(never)]
pub fn gate(pose12: &[f32; 12], cfg: &GateConfig, tracker: &Tracker, t_ns: u64) -> GateResult {
    let m = so3::rotation_from_head(pose12);
    let res = so3::residuals(&m);
    let t = Vector3::new(pose12[9] as f64, pose12[10] as f64, pose12[11] as f64);
    let (orth, det) = (res.orth, res.det);
    let verdict = if !res.finite || !t.iter().all(|v| v.is_finite()) {
        Err(GateVerdict::NotFinite)
    } else if orth > cfg.tau_orth || (det - 1.0).abs() > cfg.tau_det {
        Err(GateVerdict::So3 { orth, det })
    } else {
        let r = so3::project(&m);
        match tracker.motion_violation(t_ns, &r, &t) {
            Some((rot_deg, dist_m)) => Err(GateVerdict::Motion { rot_deg, dist_m }),
            None => Ok(Accepted { r, t }),
        }
    };
    GateResult { verdict, orth, det }
}
