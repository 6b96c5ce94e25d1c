//! The estimator's modes and the pose flags as types; they become the wire's `u32` only when
//! the pose message is filled ([`Mode::wire`], [`PoseFlags::bits`]).

use nav_msgs::*;

/// Mode of the state machine (DESIGN §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After start, a reset command or LOST: the first estimates, not yet converged.
    Acquiring,
    /// The gate accepted this frame's estimate, after acquisition.
    Tracking,
    /// The gate rejected this frame: the last valid pose, propagated, flagged invalid.
    Coasting,
    /// Too many rejects, a gap or a sequence regression: the state was reset.
    Lost,
}

impl Mode {
    /// The `NAV_MODE_*` value of the wire contract.
    pub const fn wire(self) -> u32 {
        match self {
            Mode::Acquiring => NAV_MODE_ACQUIRING,
            Mode::Tracking => NAV_MODE_TRACKING,
            Mode::Coasting => NAV_MODE_COASTING,
            Mode::Lost => NAV_MODE_LOST,
        }
    }
}

/// Validity flags of a pose (`NAV_POSE_FLAG_*` of the wire contract).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PoseFlags(u32);

impl PoseFlags {
    /// No flag.
    pub const NONE: Self = Self(0);
    /// The pose is a gated estimate of this frame.
    pub const VALID: Self = Self(NAV_POSE_FLAG_VALID);
    /// Acquisition is over.
    pub const CONVERGED: Self = Self(NAV_POSE_FLAG_CONVERGED);
    /// Propagated from the last valid pose.
    pub const COASTED: Self = Self(NAV_POSE_FLAG_COASTED);
    /// Accepted on the recompute from a fresh state.
    pub const RECOMPUTED: Self = Self(NAV_POSE_FLAG_RECOMPUTED);
    /// The frame was refused before inference.
    pub const FRAME_REJECTED: Self = Self(NAV_POSE_FLAG_FRAME_REJECTED);
    /// Refined against the target model.
    pub const REFINED: Self = Self(NAV_POSE_FLAG_REFINED);

    /// The wire value.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// True when every flag of `other` is set.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }
}

impl std::ops::BitOr for PoseFlags {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        Self(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for PoseFlags {
    fn bitor_assign(&mut self, rhs: Self) {
        self.0 |= rhs.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn types_map_to_the_wire_values() {
        assert_eq!(
            [Mode::Acquiring, Mode::Tracking, Mode::Coasting, Mode::Lost].map(Mode::wire),
            [0, 1, 2, 3]
        );
        let f = PoseFlags::VALID | PoseFlags::CONVERGED;
        assert_eq!(f.bits(), NAV_POSE_FLAG_VALID | NAV_POSE_FLAG_CONVERGED);
        assert!(f.contains(PoseFlags::VALID) && !f.contains(PoseFlags::COASTED));
    }
}
