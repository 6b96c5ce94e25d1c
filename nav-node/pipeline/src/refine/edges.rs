//! Locating the image edge of a model edge, per sample: the edge search stage.
//!
//! Moving edges (RAPiD-style search along the normal) rather than a distance transform of
//! detected edges: the search is done in the grey levels at the predicted edge, so it needs no
//! edge detector and its threshold, finds the sub-pixel position of the strongest step along the
//! model edge's normal, and ignores image edges of other directions (the Earth's texture behind
//! the target, the finish patterns on its faces) that a distance transform would attract.
//!
//! The outer contour in the depth map (the coarse stage of a far start, [`ContourSearch`]): the
//! image edge is where the depth map's last valid pixel along the normal gives way to the
//! background, σ one depth pixel.

use nav_geometry::grid_scale;

use super::view::FrameView;

/// Settings of the image term for one iteration.
#[derive(Debug, Clone, Copy)]
pub struct EdgeSearch {
    /// Search range either side, px.
    pub range_px: f64,
    /// Spacing of samples along a model edge, px.
    pub step_px: f64,
    /// Smallest grey step, DN.
    pub min_contrast: f64,
    /// σ of an edge position, px.
    pub sigma_px: f64,
    /// σ of an edge position at a crease (both of the edge's faces in view), px.
    pub crease_sigma_px: f64,
    /// Most samples per iteration.
    pub max_samples: usize,
    /// Where set, the target's outer contour alone is located, in the depth map's valid
    /// pixels, instead of every edge in the grey levels.
    pub contour: Option<ContourSearch>,
}

/// The outer contour's search in the depth map's valid pixels.
#[derive(Debug, Clone, Copy)]
pub struct ContourSearch {
    /// Search range either side, RGB px.
    pub range_px: f64,
}

/// The outer contour near `u` (RGB px) along `out`, the unit normal towards the background, as
/// the depth map sees it: the background gives no depth (too far for the sensor), so the
/// contour is where the last valid depth pixel along the line gives way to the background.
/// Depth has holes inside the target (where its surface has too little contrast), never
/// outside, so the last valid pixel is taken, not the first invalid one. Returns the signed
/// offset along `out`, RGB px; `None` when no valid pixel lies on the line or no background is
/// seen beyond the last one within `range_px`.
pub(super) fn contour_search(
    frame: &FrameView<'_>,
    u: (f64, f64),
    out: (f64, f64),
    range_px: f64,
) -> Option<f64> {
    const STEP_PX: f64 = 0.5;
    let (dw, dh) = (frame.depth.width as usize, frame.depth.height as usize);
    let sx = grid_scale(dw, frame.rgb.width as usize);
    let sy = grid_scale(dh, frame.rgb.height as usize);
    let steps = (range_px / STEP_PX).ceil() as i64;
    let valid = |s: f64| {
        let (x, y) = ((u.0 + s * out.0) * sx, (u.1 + s * out.1) * sy);
        if !(x >= -0.5 && y >= -0.5) {
            return false;
        }
        let (x, y) = ((x + 0.5) as i64 as usize, (y + 0.5) as i64 as usize);
        x < dw && y < dh && frame.depth_at(x, y) > 0.0
    };
    let last = (-steps..=steps)
        .rev()
        .map(|k| k as f64 * STEP_PX)
        .find(|s| valid(*s))?;
    // the contour lies between the last valid sample and the next, invalid one; a depth pixel
    // of background beyond it at least
    let beyond = range_px - last;
    if beyond < 1.0 / sx.min(sy) {
        return None;
    }
    Some(last + 0.5 * STEP_PX)
}

/// Half-length of the segment along the edge over which the grey profile is averaged, px: an
/// edge runs along the model edge, the finish's texture does not, so averaging along it keeps
/// the one and smooths the other.
const ALONG_PX: f64 = 1.5;

/// The three points whose grey levels make the profile at offset `off` along the normal `n`
/// from `u`: on the normal, and ±[`ALONG_PX`] along the edge's tangent.
#[inline(always)]
fn profile_points(u: (f64, f64), n: (f64, f64), off: f64) -> [(f64, f64); 3] {
    let (x, y) = (u.0 + off * n.0, u.1 + off * n.1);
    let (tx, ty) = (-n.1 * ALONG_PX, n.0 * ALONG_PX);
    [(x - tx, y - ty), (x, y), (x + tx, y + ty)]
}

/// Grey level at offset `off` along the normal `n` from `u`, averaged over the three
/// [`profile_points`].
fn profile(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), off: f64) -> Option<f64> {
    let [a, b, c] = profile_points(u, n, off);
    Some((frame.grey(a.0, a.1)? + frame.grey(b.0, b.1)? + frame.grey(c.0, c.1)?) / 3.0)
}

/// [`profile`] where [`profiles_inside`] holds for its offset: the same value.
#[inline(always)]
fn profile_inside(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), off: f64) -> f64 {
    let [a, b, c] = profile_points(u, n, off);
    (frame.grey_inside(a.0, a.1) + frame.grey_inside(b.0, b.1) + frame.grey_inside(c.0, c.1)) / 3.0
}

/// Whether every point [`profile`] reads for the offsets `lo` … `hi` lies where
/// [`FrameView::grey_inside`] may read it. Each coordinate of the [`profile_points`] is
/// monotonic in the offset (a product by a fixed factor, then fixed sums, each rounded
/// monotonically), so the extreme offsets bound all the others: checking their points is
/// checking every point.
fn profiles_inside(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), lo: f64, hi: f64) -> bool {
    let (w, h) = (frame.rgb.width as f64, frame.rgb.height as f64);
    [lo, hi].into_iter().all(|off| {
        profile_points(u, n, off)
            .into_iter()
            .all(|(a, b)| a >= 0.0 && b >= 0.0 && a < w - 1.0 && b < h - 1.0)
    })
}

/// `steps[k]`: the grey step |g(at(k)) − g(at(k − 1))|, `at(−1)` being `first`; `None` where
/// `grey` finds no grey level. Generic, so that the lookup is inlined and `Some` of the
/// unchecked one costs nothing.
#[inline(always)]
fn grey_steps(
    steps: &mut [f64],
    first: f64,
    at: impl Fn(usize) -> f64,
    grey: impl Fn(f64) -> Option<f64>,
) -> Option<()> {
    let mut prev = grey(first)?;
    for (k, g) in steps.iter_mut().enumerate() {
        let next = grey(at(k))?;
        *g = (next - prev).abs();
        prev = next;
    }
    Some(())
}

/// The sub-pixel offset along the normal of the grey step that best explains the model edge
/// near `u`: local maxima of the step above the contrast threshold, scored by strength and by
/// closeness (σ half the range), the best refined by a parabola. `None` when no step reaches
/// the contrast or the search leaves the image.
fn search(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), s: &EdgeSearch) -> Option<f64> {
    let half = (s.range_px.ceil() as i64).min(31);
    // grey levels at half-integer offsets −half−½ … half+½, steps between them at −half … half
    let first = -half as f64 - 0.5;
    let mut steps = [0.0f64; 63];
    let count = (2 * half + 1) as usize;
    let at = |k: usize| -half as f64 + k as i64 as f64 + 0.5;
    if profiles_inside(frame, u, n, first, at(count - 1)) {
        // the whole line inside the image (nearly every sample): no lookup can fail
        grey_steps(&mut steps[..count], first, at, |off| {
            Some(profile_inside(frame, u, n, off))
        })?;
    } else {
        grey_steps(&mut steps[..count], first, at, |off| {
            profile(frame, u, n, off)
        })?;
    }
    let spread = (0.5 * s.range_px).max(1.0);
    let mut best: Option<(usize, f64)> = None;
    for k in 0..count {
        let g = steps[k];
        let left = if k > 0 { steps[k - 1] } else { 0.0 };
        let right = if k + 1 < count { steps[k + 1] } else { 0.0 };
        if g < s.min_contrast || g < left || g < right {
            continue;
        }
        let off = k as i64 as f64 - half as f64;
        let score = g * (-0.5 * (off / spread).powi(2)).exp();
        if best.is_none_or(|(_, b)| score > b) {
            best = Some((k, score));
        }
    }
    let (k, _) = best?;
    let mut off = k as i64 as f64 - half as f64;
    if k > 0 && k + 1 < count {
        let (a, b, c) = (steps[k - 1], steps[k], steps[k + 1]);
        let d = a - 2.0 * b + c;
        if d.abs() > 1e-12 {
            off += (0.5 * (a - c) / d).clamp(-0.5, 0.5);
        }
    }
    Some(off)
}

/// Where the image edge of a model edge is, for one sample: the signed offset, px, along the
/// model edge's image normal from the sample's projection, or `None` when none is found.
pub trait EdgeFinder {
    /// The offset for model edge `edge` (index into the model's edges) at image point `u` with
    /// unit normal `n`.
    fn find(
        &mut self,
        frame: &FrameView<'_>,
        edge: usize,
        u: (f64, f64),
        n: (f64, f64),
        s: &EdgeSearch,
    ) -> Option<f64>;
}

/// The flight edge finder: the moving-edge search in the image's grey levels ([`search`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct GreySearch;

impl EdgeFinder for GreySearch {
    fn find(
        &mut self,
        frame: &FrameView<'_>,
        _edge: usize,
        u: (f64, f64),
        n: (f64, f64),
        s: &EdgeSearch,
    ) -> Option<f64> {
        search(frame, u, n, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a line the check finds inside the image, every checked lookup succeeds and the
    /// unchecked ones give its bits; random lines, on both sides of the check.
    #[test]
    fn a_line_inside_the_image_reads_the_same_grey_levels_unchecked() {
        let layout = nav_ipc::FrameLayout::new(61, 41, 31, 21).unwrap();
        let header = layout.header(0, 0, [100.0, 100.0, 30.0, 20.0], 0);
        let mut payload = vec![0u8; layout.payload_len as usize];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for b in payload[..header.rgb.stride as usize * 41].iter_mut() {
            *b = next() as u8;
        }
        let frame = FrameView::new(&header, &payload);
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..2000 {
            let u = (
                (next() % 6100) as f64 / 100.0 - 0.5,
                (next() % 4100) as f64 / 100.0 - 0.5,
            );
            let a = (next() % 6283) as f64 / 1000.0;
            let n = (a.cos(), a.sin());
            let half = (next() % 8) as f64;
            let (lo, hi) = (-half - 0.5, half + 0.5);
            let offs = (0..=2 * half as usize + 1).map(|k| lo + k as f64);
            if profiles_inside(&frame, u, n, lo, hi) {
                inside += 1;
                for off in offs {
                    let checked = profile(&frame, u, n, off).expect("inside the image");
                    assert_eq!(
                        profile_inside(&frame, u, n, off).to_bits(),
                        checked.to_bits()
                    );
                }
            } else {
                outside += 1;
            }
        }
        assert!(
            inside > 200 && outside > 200,
            "{inside} inside, {outside} outside"
        );
        // the last column is outside the unchecked lookup's domain (it has no right neighbour)
        let along_x = |x: f64| profiles_inside(&frame, (x, 20.0), (1.0, 0.0), -0.5, 0.5);
        assert!(!along_x(59.5) && along_x(58.5));
    }
}
