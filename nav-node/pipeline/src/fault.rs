//! Fault injection (feature `fault-injection`, never in a flight build): a deliberately
//! corrupted estimate, for tests of the gate and for HIL fault campaigns.

/// The raw rotation block of frames `first_seq..=last_seq` is scaled by 1.5, which fails the
/// SO(3) gate; on the first attempt only, or on the recompute too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectedFault {
    /// First frame hit.
    pub first_seq: u64,
    /// Last frame hit.
    pub last_seq: u64,
    /// Corrupt the recompute as well (the frame is then rejected).
    pub recompute_too: bool,
}

impl InjectedFault {
    /// Corrupts `pose12` when frame `seq` (on its recompute when `recompute`) is hit.
    pub fn apply(&self, seq: u64, recompute: bool, pose12: &mut [f32; 12]) {
        if (self.first_seq..=self.last_seq).contains(&seq) && (!recompute || self.recompute_too) {
            for v in &mut pose12[..9] {
                *v *= 1.5;
            }
        }
    }
}
