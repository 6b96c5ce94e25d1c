//! Fault injection (feature `fault-injection`, never in a flight build): a deliberately
//! corrupted estimate, for tests of the gate, of the refinement's starts and for HIL fault
//! campaigns.

/// The raw rotation block of frames `first_seq..=last_seq` is scaled by 1.5, which fails the
/// SO(3) gate, or (`tilt_deg` not 0) turned by that angle about camera y, which passes it (a
/// network estimate that is wrong but valid); on the first attempt only, or on the recompute
/// too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectedFault {
    /// First frame hit.
    pub first_seq: u64,
    /// Last frame hit.
    pub last_seq: u64,
    /// Corrupt the recompute as well (the frame is then rejected).
    pub recompute_too: bool,
    /// 0: scale the block; otherwise turn it by this angle about camera y, deg.
    pub tilt_deg: f64,
}

impl InjectedFault {
    /// Corrupts `pose12` when frame `seq` (on its recompute when `recompute`) is hit.
    pub fn apply(&self, seq: u64, recompute: bool, pose12: &mut [f32; 12]) {
        if !(self.first_seq..=self.last_seq).contains(&seq) || (recompute && !self.recompute_too) {
            return;
        }
        if self.tilt_deg == 0.0 {
            for v in &mut pose12[..9] {
                *v *= 1.5;
            }
            return;
        }
        // R ← R_y(θ) R, row-major
        let (s, c) = self.tilt_deg.to_radians().sin_cos();
        let (s, c) = (s as f32, c as f32);
        for col in 0..3 {
            let (x, z) = (pose12[col], pose12[6 + col]);
            pose12[col] = c * x + s * z;
            pose12[6 + col] = -s * x + c * z;
        }
    }
}
