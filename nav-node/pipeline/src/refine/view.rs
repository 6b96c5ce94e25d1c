//! The frame as the refinement reads it: the payload's planes, the depth at a pixel and the
//! grey level (mean of R, G, B) at a sub-pixel point.

use nav_msgs::ImagePlane;

use super::raster::Pinhole;

/// (R + G + B) / 3 for every sum of three u8: the same divisions, done once (the edge search
/// takes four pixels for each of its many grey levels).
const GREY_OF_SUM: [f64; 766] = {
    let mut t = [0.0; 766];
    let mut i = 0;
    while i < 766 {
        t[i] = i as f64 / 3.0;
        i += 1;
    }
    t
};

/// The frame as the refinement reads it.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// The frame payload.
    pub payload: &'a [u8],
    /// RGB plane (u8 × 3).
    pub rgb: &'a ImagePlane,
    /// Depth plane (f32 LE metres, 0 = none).
    pub depth: &'a ImagePlane,
    /// RGB intrinsics (the frame header's).
    pub k: Pinhole,
}

impl<'a> FrameView<'a> {
    /// The frame of `header` with its payload, intrinsics from the header.
    pub fn new(header: &'a nav_msgs::FrameHeader, payload: &'a [u8]) -> Self {
        Self {
            payload,
            rgb: &header.rgb,
            depth: &header.depth,
            k: Pinhole {
                fx: header.fx as f64,
                fy: header.fy as f64,
                cx: header.cx as f64,
                cy: header.cy as f64,
                width: header.rgb.width as usize,
                height: header.rgb.height as usize,
            },
        }
    }

    /// Depth at pixel (x, y), m (0 = none).
    pub fn depth_at(&self, x: usize, y: usize) -> f32 {
        let o = self.depth.offset as usize + y * self.depth.stride as usize + x * 4;
        self.payload
            .get(o..o + 4)
            .map_or(0.0, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    #[inline(always)]
    fn grey_px(&self, x: usize, y: usize) -> f64 {
        let o = self.rgb.offset as usize + y * self.rgb.stride as usize + x * 3;
        match self.payload.get(o..o + 3) {
            Some(p) => GREY_OF_SUM[p[0] as usize + p[1] as usize + p[2] as usize],
            None => 0.0,
        }
    }

    /// Grey level (mean of R, G, B) at (x, y), bilinear; `None` outside the image. Always
    /// inlined, like [`Self::grey_px`]: the edge search calls it a dozen times per grey step it
    /// compares (1.3 % fewer instructions in the refinement, callgrind).
    #[inline(always)]
    pub(super) fn grey(&self, x: f64, y: f64) -> Option<f64> {
        let (w, h) = (self.rgb.width as f64, self.rgb.height as f64);
        if !(x >= 0.0 && y >= 0.0 && x <= w - 1.0 && y <= h - 1.0) {
            return None;
        }
        // x, y ≥ 0 here: truncation is the floor (and no libm call where the CPU has no
        // rounding instruction)
        let (x0, y0) = (x as i64 as usize, y as i64 as usize); // via i64: one instruction on x86-64
        let (x1, y1) = (
            (x0 + 1).min(self.rgb.width as usize - 1),
            (y0 + 1).min(self.rgb.height as usize - 1),
        );
        Some(self.bilinear(x, y, (x0, y0), (x1, y1)))
    }

    /// [`Self::grey`] where 0 ≤ x < width − 1 and 0 ≤ y < height − 1 (the caller has checked):
    /// no bounds to test and no neighbour to clamp, the same value.
    #[inline(always)]
    pub(super) fn grey_inside(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x as i64 as usize, y as i64 as usize);
        self.bilinear(x, y, (x0, y0), (x0 + 1, y0 + 1))
    }

    /// The grey level at (x, y) from the four pixels around it, (x0, y0) the one below-left.
    #[inline(always)]
    fn bilinear(&self, x: f64, y: f64, (x0, y0): (usize, usize), (x1, y1): (usize, usize)) -> f64 {
        let (fx, fy) = (x - x0 as i64 as f64, y - y0 as i64 as f64);
        let top = self.grey_px(x0, y0) * (1.0 - fx) + self.grey_px(x1, y0) * fx;
        let bottom = self.grey_px(x0, y1) * (1.0 - fx) + self.grey_px(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}
