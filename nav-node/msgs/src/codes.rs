//! The names of the wire's codes, one table per kind: each a field-less enum whose values are the
//! `NAV_*` constants, with the name that `poses.csv`, the run MCAP, the HIL report and the C
//! header (`nav_*_name`, generated from these tables by `nav-msgs-gen`) use for it. `Display`
//! writes the name, `FromStr` reads it back.

use super::*;

/// A name that is not one of its kind's codes'.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownName {
    /// The kind of code (`mode`, `reject reason`, …).
    pub kind: &'static str,
}

impl core::fmt::Display for UnknownName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "not the name of a {}", self.kind)
    }
}

impl core::error::Error for UnknownName {}

macro_rules! codes {
    ($(#[$doc:meta])* $vis:vis enum $name:ident: $int:ty, $kind:literal {
        $($(#[$vdoc:meta])* $variant:ident = $code:expr => $text:literal,)+
    }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u32)]
        $vis enum $name {
            $($(#[$vdoc])* $variant = $code as u32,)+
        }

        impl $name {
            /// Every code of the kind, in code order.
            pub const ALL: &'static [Self] = &[$(Self::$variant,)+];
            /// Their names, in the same order.
            pub const NAMES: &'static [&'static str] = &[$($text,)+];
            /// The kind of code, in words.
            pub const KIND: &'static str = $kind;

            /// The wire value.
            pub const fn code(self) -> $int {
                self as u32 as $int
            }

            /// The code of wire value `code`, `None` past the known ones.
            pub fn from_code(code: $int) -> Option<Self> {
                Self::ALL.iter().copied().find(|c| c.code() == code)
            }

            /// Its name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)+
                }
            }

            /// The name of wire value `code`, `unknown` past the known ones.
            pub fn name_of(code: $int) -> &'static str {
                Self::from_code(code).map_or("unknown", Self::name)
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl core::str::FromStr for $name {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                Self::ALL
                    .iter()
                    .copied()
                    .find(|c| c.name() == s)
                    .ok_or(UnknownName { kind: $kind })
            }
        }
    };
}

codes! {
    /// `mode` (`NAV_MODE_*`), named as `poses.csv` writes it.
    pub enum Mode: u32, "mode" {
        /// [`NAV_MODE_ACQUIRING`].
        Acquiring = NAV_MODE_ACQUIRING => "ACQUIRING",
        /// [`NAV_MODE_TRACKING`].
        Tracking = NAV_MODE_TRACKING => "TRACKING",
        /// [`NAV_MODE_COASTING`].
        Coasting = NAV_MODE_COASTING => "COASTING",
        /// [`NAV_MODE_LOST`].
        Lost = NAV_MODE_LOST => "LOST",
    }
}

codes! {
    /// `reject_reason` (`NAV_REJECT_*`).
    pub enum RejectReason: u32, "reject reason" {
        /// [`NAV_REJECT_NONE`].
        None = NAV_REJECT_NONE => "none",
        /// [`NAV_REJECT_LAYOUT_VERSION`].
        LayoutVersion = NAV_REJECT_LAYOUT_VERSION => "layout_version",
        /// [`NAV_REJECT_GEOMETRY`].
        Geometry = NAV_REJECT_GEOMETRY => "geometry",
        /// [`NAV_REJECT_PAYLOAD_SIZE`].
        PayloadSize = NAV_REJECT_PAYLOAD_SIZE => "payload_size",
        /// [`NAV_REJECT_SEQ_REPEAT`].
        SeqRepeat = NAV_REJECT_SEQ_REPEAT => "seq_repeat",
        /// [`NAV_REJECT_SEQ_REGRESSION`].
        SeqRegression = NAV_REJECT_SEQ_REGRESSION => "seq_regression",
        /// [`NAV_REJECT_TIME_REGRESSION`].
        TimeRegression = NAV_REJECT_TIME_REGRESSION => "time_regression",
        /// [`NAV_REJECT_DEPTH_NOT_FINITE`].
        DepthNotFinite = NAV_REJECT_DEPTH_NOT_FINITE => "depth_not_finite",
        /// [`NAV_REJECT_DEPTH_EMPTY`].
        DepthEmpty = NAV_REJECT_DEPTH_EMPTY => "depth_empty",
        /// [`NAV_REJECT_IMAGE_BLANK`].
        ImageBlank = NAV_REJECT_IMAGE_BLANK => "image_blank",
        /// [`NAV_REJECT_GATE_SO3`].
        GateSo3 = NAV_REJECT_GATE_SO3 => "gate_so3",
        /// [`NAV_REJECT_GATE_MOTION`].
        GateMotion = NAV_REJECT_GATE_MOTION => "gate_motion",
    }
}

codes! {
    /// `refine_status` (`NAV_REFINE_*`).
    pub enum RefineStatus: u32, "refine status" {
        /// [`NAV_REFINE_NOT_TRIED`].
        NotTried = NAV_REFINE_NOT_TRIED => "not_tried",
        /// [`NAV_REFINE_OK`].
        Ok = NAV_REFINE_OK => "ok",
        /// [`NAV_REFINE_FEW_DEPTH`].
        FewDepth = NAV_REFINE_FEW_DEPTH => "few_depth",
        /// [`NAV_REFINE_FEW_EDGES`].
        FewEdges = NAV_REFINE_FEW_EDGES => "few_edges",
        /// [`NAV_REFINE_RESIDUALS`].
        Residuals = NAV_REFINE_RESIDUALS => "residuals",
        /// [`NAV_REFINE_CORRECTION`].
        Correction = NAV_REFINE_CORRECTION => "correction",
        /// [`NAV_REFINE_NOT_CONVERGED`].
        NotConverged = NAV_REFINE_NOT_CONVERGED => "not_converged",
        /// [`NAV_REFINE_DEGENERATE`].
        Degenerate = NAV_REFINE_DEGENERATE => "degenerate",
    }
}

codes! {
    /// The slots of `latency_us` (`NAV_STAGE_*`).
    pub enum Stage: usize, "latency stage" {
        /// [`NAV_STAGE_VALIDATE`].
        Validate = NAV_STAGE_VALIDATE => "validate",
        /// [`NAV_STAGE_PREPROCESS`].
        Preprocess = NAV_STAGE_PREPROCESS => "preprocess",
        /// [`NAV_STAGE_RGB_BACKBONE`].
        RgbBackbone = NAV_STAGE_RGB_BACKBONE => "rgb_backbone",
        /// [`NAV_STAGE_DEPTH_BACKBONE`].
        DepthBackbone = NAV_STAGE_DEPTH_BACKBONE => "depth_backbone",
        /// [`NAV_STAGE_RECURRENT`].
        Recurrent = NAV_STAGE_RECURRENT => "recurrent",
        /// [`NAV_STAGE_GATE`].
        Gate = NAV_STAGE_GATE => "gate",
        /// [`NAV_STAGE_TOTAL`].
        Total = NAV_STAGE_TOTAL => "total",
        /// [`NAV_STAGE_REFINE`].
        Refine = NAV_STAGE_REFINE => "refine",
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    /// Every table covers its kind's codes from 0 without a gap, fits its slots, and reads back
    /// every name it writes.
    #[test]
    fn each_table_names_every_code_once_and_reads_its_names_back() {
        fn check<T: Copy + core::fmt::Display + core::str::FromStr + PartialEq + core::fmt::Debug>(
            all: &[T],
            code: impl Fn(T) -> usize,
            slots: usize,
        ) where
            T::Err: core::fmt::Debug,
        {
            assert!(all.len() <= slots);
            for (i, c) in all.iter().enumerate() {
                assert_eq!(code(*c), i, "{c:?}");
                assert_eq!(c.to_string().parse::<T>().unwrap(), *c);
            }
        }
        check(Mode::ALL, |c| c.code() as usize, 4);
        check(
            RejectReason::ALL,
            |c| c.code() as usize,
            NAV_REJECT_REASON_SLOTS,
        );
        check(
            RefineStatus::ALL,
            |c| c.code() as usize,
            NAV_REFINE_REASON_SLOTS,
        );
        check(Stage::ALL, |c| c.code(), NAV_STAGE_COUNT);
        assert_eq!(Stage::ALL.len(), NAV_STAGE_COUNT);
        assert_eq!(RefineStatus::ALL.len(), NAV_REFINE_REASON_SLOTS);
        assert_eq!(RejectReason::name_of(NAV_REJECT_GATE_MOTION), "gate_motion");
        assert_eq!(RefineStatus::name_of(99), "unknown");
        assert_eq!(Mode::NAMES, ["ACQUIRING", "TRACKING", "COASTING", "LOST"]);
        assert_eq!(RejectReason::NAMES.len(), RejectReason::ALL.len());
        assert_eq!(
            "DRIFTING".parse::<Mode>(),
            Err(UnknownName { kind: "mode" })
        );
    }
}
