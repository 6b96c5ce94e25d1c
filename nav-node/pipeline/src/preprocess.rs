//! The pixels into the backbones' input tensors, checked on the way (one pass over each plane):
//! a blank image, non-finite or implausible depth, and a map with too little depth are faults.

use nav_msgs::*;

use crate::frame::FrameFault;
use crate::manifest::{DepthNorm, RgbNorm};

/// Content checks of the pixels.
#[derive(Debug, Clone, Copy)]
pub struct ContentLimits {
    /// Pixels with depth needed.
    pub min_valid_depth: u32,
    /// Spread at or below which the RGB image is blank.
    pub blank_spread_dn: u8,
    /// Largest plausible depth, m.
    pub max_depth_m: f32,
}

/// Normalisation of the RGB plane, precomputed: one table per channel indexed by the sum of a
/// `downsample` × `downsample` block of u8 values, x = table[c][sum].
#[derive(Debug, Clone)]
pub struct RgbCoeffs {
    lut: [Vec<f32>; 3],
    downsample: usize,
}

impl RgbCoeffs {
    /// From the manifest's `scale`, `mean`, `std` and `downsample`:
    /// x = (mean of the block · scale − mean) / std.
    pub fn new(n: &RgbNorm) -> Self {
        let ds = n.downsample.max(1);
        let count = (ds * ds) as f64;
        let lut = std::array::from_fn(|c| {
            (0..=255 * ds * ds)
                .map(|sum| ((sum as f64 / count * n.scale - n.mean[c]) / n.std[c]) as f32)
                .collect()
        });
        Self {
            lut,
            downsample: ds,
        }
    }
}

/// Converts the RGB plane into the backbone's 1×3×h×w tensor (h, w the plane's size divided by
/// the downsampling); rejects a blank image.
#[inline(never)]
pub fn preprocess_rgb(
    payload: &[u8],
    p: &ImagePlane,
    k: &RgbCoeffs,
    limits: &ContentLimits,
    out: &mut [f32],
) -> Result<(), FrameFault> {
    let (w, h) = (p.width as usize, p.height as usize);
    let ds = k.downsample;
    let (ow, oh) = (w / ds, h / ds);
    let plane = ow * oh;
    let (r_out, rest) = out.split_at_mut(plane);
    let (g_out, b_out) = rest.split_at_mut(plane);
    let (r_lut, g_lut, b_lut) = (&k.lut[0][..], &k.lut[1][..], &k.lut[2][..]);
    let row_at = |y: usize| &payload[p.offset as usize + y * p.stride as usize..][..w * 3];
    // the spread over contiguous rows vectorises
    let (mut lo, mut hi) = (u8::MAX, u8::MIN);
    for y in 0..h {
        let row = row_at(y);
        lo = lo.min(row.iter().copied().min().unwrap_or(u8::MAX));
        hi = hi.max(row.iter().copied().max().unwrap_or(u8::MIN));
    }
    if hi.saturating_sub(lo) <= limits.blank_spread_dn {
        return Err(FrameFault::ImageBlank { min: lo, max: hi });
    }
    for oy in 0..oh {
        let o = oy * ow;
        let planes = r_out[o..o + ow]
            .iter_mut()
            .zip(&mut g_out[o..o + ow])
            .zip(&mut b_out[o..o + ow]);
        if ds == 1 {
            for (px, ((r, g), b)) in row_at(oy).chunks_exact(3).zip(planes) {
                *r = r_lut[px[0] as usize];
                *g = g_lut[px[1] as usize];
                *b = b_lut[px[2] as usize];
            }
        } else {
            let (a, c) = (row_at(2 * oy), row_at(2 * oy + 1));
            for ((top, bottom), ((r, g), b)) in a.chunks_exact(6).zip(c.chunks_exact(6)).zip(planes)
            {
                let sum = |ch: usize| {
                    top[ch] as usize
                        + top[ch + 3] as usize
                        + bottom[ch] as usize
                        + bottom[ch + 3] as usize
                };
                *r = r_lut[sum(0)];
                *g = g_lut[sum(1)];
                *b = b_lut[sum(2)];
            }
        }
    }
    Ok(())
}

/// Converts the depth plane into the backbone's 1×1×h×w tensor (the maximum of each
/// downsampling block; valid depths are > 0); rejects non-finite or implausible values and a
/// map with too little depth.
#[inline(never)]
pub fn preprocess_depth(
    payload: &[u8],
    p: &ImagePlane,
    n: &DepthNorm,
    limits: &ContentLimits,
    out: &mut [f32],
) -> Result<(), FrameFault> {
    let (w, h) = (p.width as usize, p.height as usize);
    let ds = n.downsample.max(1);
    let ow = w / ds;
    let (scale, invalid) = (n.scale as f32, n.invalid_value as f32);
    let oh = h / ds;
    let max = limits.max_depth_m;
    let plausible = |d: f32| d.is_finite() && (0.0..=max).contains(&d);
    let depth = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut valid = 0u32;
    // a pass over each row: its checks (branch-free, so they vectorise), then its block maxima
    // (in metres) into `out`, in the order of the pixels
    out.fill(0.0);
    for y in 0..h {
        let row = &payload[p.offset as usize + y * p.stride as usize..][..w * 4];
        let (mut ok, mut row_valid) = (true, 0u32);
        for b in row.chunks_exact(4) {
            let d = depth(b);
            ok &= plausible(d);
            row_valid += u32::from(d != NAV_DEPTH_INVALID);
        }
        if !ok {
            let (x, d) = row
                .chunks_exact(4)
                .map(depth)
                .enumerate()
                .find(|&(_, d)| !plausible(d))
                .expect("a pixel failed the check");
            return Err(FrameFault::DepthNotFinite {
                index: (y * w + x) as u32,
                value: d,
            });
        }
        valid += row_valid;
        let oy = y / ds;
        if oy < oh {
            // `ow` whole blocks; the remainder of the row is dropped
            for (o, block) in out[oy * ow..][..ow]
                .iter_mut()
                .zip(row.chunks_exact(4 * ds))
            {
                for b in block.chunks_exact(4) {
                    *o = o.max(depth(b));
                }
            }
        }
    }
    if valid < limits.min_valid_depth {
        return Err(FrameFault::DepthEmpty {
            valid,
            needed: limits.min_valid_depth,
        });
    }
    for v in out.iter_mut() {
        *v = if *v == NAV_DEPTH_INVALID {
            invalid
        } else {
            *v * scale
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests;
