//! Frame checks: the header against the expected geometry and the wire contract ([`check_header`]);
//! the pixels are checked while they are converted ([`crate::preprocess`]).
//!
//! A fault names what was wrong and the values; it is a small `Copy` value, formatted only when
//! logged, so rejecting a frame allocates nothing.

use nav_msgs::*;

/// Which image plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// RGB.
    Rgb,
    /// Depth.
    Depth,
}

impl std::fmt::Display for Plane {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Plane::Rgb => "rgb",
            Plane::Depth => "depth",
        })
    }
}

/// Why a frame was rejected before inference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameFault {
    /// `layout_version` is not ours.
    LayoutVersion {
        /// Value in the header.
        got: u32,
    },
    /// Plane size or format differs from the expected geometry.
    Geometry {
        /// Plane.
        plane: Plane,
        /// (width, height, format) in the header.
        got: (u32, u32, u32),
        /// Expected.
        expected: (u32, u32, u32),
    },
    /// The planes do not fit the payload, overlap, or are misaligned.
    Payload {
        /// Plane (or the payload as a whole when `None`).
        plane: Option<Plane>,
        /// Bytes needed.
        needed: u64,
        /// Bytes available (payload length, or the offset for alignment faults).
        got: u64,
    },
    /// The same seq as the frame before.
    SeqRepeat {
        /// Seq.
        seq: u64,
    },
    /// A seq lower than the frame before (sensor restart): the node resets.
    SeqRegression {
        /// Seq.
        seq: u64,
        /// Previous seq.
        previous: u64,
    },
    /// Exposure time not after the frame before.
    TimeRegression {
        /// Time.
        t_ns: u64,
        /// Previous time.
        previous: u64,
    },
    /// A depth value is NaN, infinite, negative or implausibly large.
    DepthNotFinite {
        /// Pixel index.
        index: u32,
        /// Value.
        value: f32,
    },
    /// Too few depth pixels carry a measurement.
    DepthEmpty {
        /// Pixels with depth.
        valid: u32,
        /// Pixels needed.
        needed: u32,
    },
    /// The RGB image is blank.
    ImageBlank {
        /// Smallest value.
        min: u8,
        /// Largest value.
        max: u8,
    },
    /// The header's intrinsics are not finite, or a focal length is not positive (camera
    /// geometry: `NAV_REJECT_GEOMETRY`).
    Intrinsics {
        /// fx, fy, cx, cy as sent.
        k: [f32; 4],
    },
    /// The header's intrinsics are not the configured camera's (`[camera] fx_px`…: the camera
    /// the model was trained for; `NAV_REJECT_GEOMETRY`).
    IntrinsicsDiffer {
        /// `fx`, `fy`, `cx` or `cy`.
        key: &'static str,
        /// Value in the header.
        got: f32,
        /// The config's value.
        expected: f32,
    },
}

impl FrameFault {
    /// The `NAV_REJECT_*` code of this fault.
    pub fn reason(&self) -> u32 {
        match self {
            FrameFault::LayoutVersion { .. } => NAV_REJECT_LAYOUT_VERSION,
            FrameFault::Geometry { .. }
            | FrameFault::Intrinsics { .. }
            | FrameFault::IntrinsicsDiffer { .. } => NAV_REJECT_GEOMETRY,
            FrameFault::Payload { .. } => NAV_REJECT_PAYLOAD_SIZE,
            FrameFault::SeqRepeat { .. } => NAV_REJECT_SEQ_REPEAT,
            FrameFault::SeqRegression { .. } => NAV_REJECT_SEQ_REGRESSION,
            FrameFault::TimeRegression { .. } => NAV_REJECT_TIME_REGRESSION,
            FrameFault::DepthNotFinite { .. } => NAV_REJECT_DEPTH_NOT_FINITE,
            FrameFault::DepthEmpty { .. } => NAV_REJECT_DEPTH_EMPTY,
            FrameFault::ImageBlank { .. } => NAV_REJECT_IMAGE_BLANK,
        }
    }
}

impl std::fmt::Display for FrameFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            FrameFault::LayoutVersion { got } => write!(
                f,
                "layout_version {got}, this node reads {NAV_LAYOUT_VERSION}"
            ),
            FrameFault::Geometry {
                plane,
                got,
                expected,
            } => write!(
                f,
                "{plane} plane {}x{} format {}, the model needs {}x{} format {}",
                got.0, got.1, got.2, expected.0, expected.1, expected.2
            ),
            FrameFault::Payload {
                plane: Some(p),
                needed,
                got,
            } => {
                write!(
                    f,
                    "{p} plane needs bytes up to {needed} (aligned), payload/offset gives {got}"
                )
            }
            FrameFault::Payload {
                plane: None,
                needed,
                got,
            } => {
                write!(
                    f,
                    "header payload_len {needed} but the sample carries {got} bytes"
                )
            }
            FrameFault::SeqRepeat { seq } => write!(f, "seq {seq} repeats the previous frame's"),
            FrameFault::SeqRegression { seq, previous } => {
                write!(f, "seq {seq} after {previous}: sequence regression")
            }
            FrameFault::TimeRegression { t_ns, previous } => {
                write!(f, "t_ns {t_ns} is not after the previous {previous}")
            }
            FrameFault::DepthNotFinite { index, value } => {
                write!(f, "depth pixel {index} is {value}")
            }
            FrameFault::DepthEmpty { valid, needed } => write!(
                f,
                "only {valid} depth pixels valid, at least {needed} needed"
            ),
            FrameFault::Intrinsics { k } => write!(
                f,
                "intrinsics fx {} fy {} cx {} cy {}: not finite, or a focal length not positive",
                k[0], k[1], k[2], k[3]
            ),
            FrameFault::IntrinsicsDiffer { key, got, expected } => write!(
                f,
                "intrinsics {key} {got} px, the configured camera's is {expected} px ([camera] {key}_px)"
            ),
            FrameFault::ImageBlank { min, max } => {
                write!(f, "rgb image is blank (all values in {min}..={max})")
            }
        }
    }
}

/// Relative difference between a frame's intrinsics and the configured ones that still counts as
/// the same camera: far above f32 rounding of a decimal value (6e-8), far below a calibration
/// change (0.01 px of a 1 278 px focal length is 8e-6).
pub const INTRINSICS_REL_TOLERANCE: f32 = 1e-6;

/// Geometry the node expects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// RGB width.
    pub rgb_width: u32,
    /// RGB height.
    pub rgb_height: u32,
    /// Depth width.
    pub depth_width: u32,
    /// Depth height.
    pub depth_height: u32,
    /// fx, fy, cx, cy every frame must carry (the config's `[camera]`, when it gives them).
    pub intrinsics: Option<[f32; 4]>,
}

fn plane_end(p: &ImagePlane, bpp: u64) -> u64 {
    if p.height == 0 {
        return p.offset as u64;
    }
    p.offset as u64 + p.stride as u64 * (p.height as u64 - 1) + p.width as u64 * bpp
}

/// Checks a header and its payload length against `geo` and the wire contract.
#[inline(never)]
pub fn check_header(h: &FrameHeader, payload_len: usize, geo: &Geometry) -> Result<(), FrameFault> {
    if h.layout_version != NAV_LAYOUT_VERSION {
        return Err(FrameFault::LayoutVersion {
            got: h.layout_version,
        });
    }
    let planes = [
        (
            Plane::Rgb,
            &h.rgb,
            (geo.rgb_width, geo.rgb_height, NAV_PIXEL_FORMAT_RGB8),
            3u64,
        ),
        (
            Plane::Depth,
            &h.depth,
            (
                geo.depth_width,
                geo.depth_height,
                NAV_PIXEL_FORMAT_DEPTH_F32,
            ),
            4u64,
        ),
    ];
    for (plane, p, expected, _) in planes {
        let got = (p.width, p.height, p.format);
        if got != expected {
            return Err(FrameFault::Geometry {
                plane,
                got,
                expected,
            });
        }
    }
    if h.payload_len as usize != payload_len {
        return Err(FrameFault::Payload {
            plane: None,
            needed: h.payload_len as u64,
            got: payload_len as u64,
        });
    }
    for (plane, p, _, bpp) in planes {
        let row = p.width as u64 * bpp;
        if (p.stride as u64) < row {
            return Err(FrameFault::Payload {
                plane: Some(plane),
                needed: row,
                got: p.stride as u64,
            });
        }
        let end = plane_end(p, bpp);
        if end > payload_len as u64 {
            return Err(FrameFault::Payload {
                plane: Some(plane),
                needed: end,
                got: payload_len as u64,
            });
        }
    }
    // f32 reads need 4-byte alignment of the depth plane and its rows
    if !h.depth.offset.is_multiple_of(4) || !h.depth.stride.is_multiple_of(4) {
        return Err(FrameFault::Payload {
            plane: Some(Plane::Depth),
            needed: (h.depth.offset as u64).div_ceil(4) * 4,
            got: h.depth.offset as u64,
        });
    }
    let (a0, a1) = (h.rgb.offset as u64, plane_end(&h.rgb, 3));
    let (b0, b1) = (h.depth.offset as u64, plane_end(&h.depth, 4));
    if a0 < b1 && b0 < a1 {
        return Err(FrameFault::Payload {
            plane: Some(Plane::Depth),
            needed: a1,
            got: b0,
        });
    }
    let k = [h.fx, h.fy, h.cx, h.cy];
    if !k.iter().all(|v| v.is_finite()) || h.fx <= 0.0 || h.fy <= 0.0 {
        return Err(FrameFault::Intrinsics { k });
    }
    if let Some(want) = geo.intrinsics {
        for ((key, got), expected) in ["fx", "fy", "cx", "cy"].into_iter().zip(k).zip(want) {
            if (got - expected).abs() > INTRINSICS_REL_TOLERANCE * expected.abs().max(1.0) {
                return Err(FrameFault::IntrinsicsDiffer { key, got, expected });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests;
