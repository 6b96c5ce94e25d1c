//! The report's frame strip: the first frame, each mode change and the five worst frames, each
//! with its RGB image (the true and the estimated target axes projected onto it) and its depth
//! map in false colour, inline as PNG data URIs so the report stays one self-contained file.
//!
//! "Worst" is the SPEED-style per-frame score e_q (rad) + e_t over the valid frames (the frames
//! the scores are over). Mode changes are capped ([`MAX_MODE_CHANGES`]) so a run that flaps
//! between modes still gives a report of a few MB.

use std::fmt::Write as _;

use base64::Engine as _;
use image::{ImageFormat, RgbImage};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::camera::Intrinsics;
use crate::recording::Recording;
use crate::score::{FrameRecord, errors};

/// How many of the worst frames are shown.
pub(super) const WORST: usize = 5;
/// At most this many mode changes are shown (the first ones); the rest are counted.
pub(super) const MAX_MODE_CHANGES: usize = 12;
/// Length of the projected target axes, m: a little beyond the mock-up (bounding radius 0.12 m),
/// and inside the view at the envelope's near end (1.4 m: 0.44 m across).
pub(super) const AXIS_LENGTH_M: f64 = 0.15;
/// JPEG quality of the RGB images (sensor noise makes them large as PNG: ~240 KB a frame).
const JPEG_QUALITY: u8 = 85;
/// Images wider than this are downscaled for the page, pixels.
const MAX_IMAGE_WIDTH: u32 = 480;

/// Why a frame is in the strip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Why {
    /// The run's first frame.
    First,
    /// The mode changed from the previous frame's (`NAV_MODE_*`).
    ModeChange { from: u32, to: u32 },
    /// One of the worst frames, rank 1 = the worst.
    Worst { rank: usize },
}

impl Why {
    fn text(&self) -> String {
        match *self {
            Why::First => "first frame".to_owned(),
            Why::ModeChange { from, to } => format!("mode {} → {}", mode(from), mode(to)),
            Why::Worst { rank } => format!("worst #{rank} (e_q + e_t)"),
        }
    }
}

/// A frame of the strip: its index in the records and why it is there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Pick {
    /// Index into the records.
    pub(super) index: usize,
    /// Frame seq.
    pub(super) seq: u64,
    /// Every reason, in the order first, mode change, worst.
    pub(super) why: Vec<Why>,
}

/// The strip's frames, deduplicated and in seq order, and how many mode changes were left out.
pub(super) fn select(recs: &[FrameRecord]) -> (Vec<Pick>, usize) {
    let mut picks: std::collections::BTreeMap<usize, Vec<Why>> = Default::default();
    if !recs.is_empty() {
        picks.entry(0).or_default().push(Why::First);
    }
    let mut changes = 0usize;
    for (k, w) in recs.windows(2).enumerate() {
        if w[0].mode != w[1].mode {
            changes += 1;
            if changes <= MAX_MODE_CHANGES {
                picks.entry(k + 1).or_default().push(Why::ModeChange {
                    from: w[0].mode,
                    to: w[1].mode,
                });
            }
        }
    }
    let mut scored: Vec<(usize, f64)> = recs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.valid)
        .map(|(k, r)| {
            let (e_t, e_q) = errors(r);
            (k, e_q + e_t)
        })
        .filter(|(_, s)| s.is_finite())
        .collect();
    // worst first; equal scores in seq order
    scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    for (rank, (k, _)) in scored.iter().take(WORST).enumerate() {
        picks
            .entry(*k)
            .or_default()
            .push(Why::Worst { rank: rank + 1 });
    }
    let mut out: Vec<Pick> = picks
        .into_iter()
        .map(|(index, why)| Pick {
            index,
            seq: recs[index].seq,
            why,
        })
        .collect();
    out.sort_by_key(|p| (p.seq, p.index));
    (out, changes.saturating_sub(MAX_MODE_CHANGES))
}

fn mode(m: u32) -> &'static str {
    nav_msgs::codes::Mode::name_of(m)
}

/// One frame's pixels for the strip (owned, so tests can make them without a recording).
#[derive(Debug, Clone)]
pub(crate) struct FrameImages {
    /// RGB intrinsics (and size).
    pub(crate) rgb_k: Intrinsics,
    /// RGB bytes, W × H × 3, row-major.
    pub(crate) rgb: Vec<u8>,
    /// Depth map size (width, height).
    pub(crate) depth_size: (u32, u32),
    /// Depth, metres, 0 = no depth.
    pub(crate) depth: Vec<f32>,
}

/// The images of the frames with these seqs, read from the recording in one pass (frame index =
/// seq, as the harness replays them); seqs the recording lacks are left out.
pub(super) fn read_images(
    rec: &Recording,
    seqs: &[u64],
) -> Result<std::collections::BTreeMap<u64, FrameImages>, String> {
    let cam = rec.camera();
    let mut out = std::collections::BTreeMap::new();
    let Some(&last) = seqs.iter().max() else {
        return Ok(out);
    };
    for f in rec.frames().map_err(|e| e.to_string())? {
        let f = f.map_err(|e| e.to_string())?;
        if seqs.contains(&f.index) {
            out.insert(
                f.index,
                FrameImages {
                    rgb_k: cam.rgb,
                    rgb: f.rgb.to_vec(),
                    depth_size: (cam.depth.width, cam.depth.height),
                    depth: f.depth(),
                },
            );
        }
        if f.index >= last {
            break;
        }
    }
    Ok(out)
}

fn png_data_uri(img: &RgbImage) -> Result<String, String> {
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(data_uri("image/png", buf.get_ref()))
}

fn jpeg_data_uri(img: &RgbImage) -> Result<String, String> {
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, JPEG_QUALITY)
        .encode_image(img)
        .map_err(|e| e.to_string())?;
    Ok(data_uri("image/jpeg", &buf))
}

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// Downscales an image wider than [`MAX_IMAGE_WIDTH`] (the page shows it at most that wide).
fn fit(img: RgbImage) -> RgbImage {
    if img.width() <= MAX_IMAGE_WIDTH {
        return img;
    }
    let h = (u64::from(img.height()) * u64::from(MAX_IMAGE_WIDTH) / u64::from(img.width())).max(1);
    image::imageops::resize(
        &img,
        MAX_IMAGE_WIDTH,
        h as u32,
        image::imageops::FilterType::Triangle,
    )
}

/// Viridis at a few stops (from matplotlib), interpolated linearly: 0 = near, 1 = far.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// The colour of "no depth" (0, negative or not finite): grey, outside the colour map.
pub(super) const NO_DEPTH: [u8; 3] = [128, 128, 128];

fn viridis(x: f64) -> [u8; 3] {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p = x * (VIRIDIS.len() - 1) as f64;
    let k = (p.floor() as usize).min(VIRIDIS.len() - 2);
    let f = p - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    std::array::from_fn(|i| {
        (f64::from(a[i]) + f * (f64::from(b[i]) - f64::from(a[i]))).round() as u8
    })
}

fn has_depth(d: f32) -> bool {
    d.is_finite() && d > 0.0
}

/// The depth range of the strip's colour scale, m: the 1st to 99th percentile of the valid
/// depth over all its frames (one scale, so the frames compare), rounded out to 0.1 m.
pub(super) fn depth_range<'a>(maps: impl Iterator<Item = &'a [f32]>) -> (f64, f64) {
    let mut v: Vec<f32> = maps
        .flat_map(|m| m.iter().copied().filter(|d| has_depth(*d)))
        .collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f32::total_cmp);
    let at = |q: f64| f64::from(v[((v.len() - 1) as f64 * q).round() as usize]);
    let lo = (at(0.01) * 10.0).floor() / 10.0;
    let hi = ((at(0.99) * 10.0).ceil() / 10.0).max(lo + 0.1);
    (lo, hi)
}

fn depth_image(f: &FrameImages, (lo, hi): (f64, f64)) -> Option<RgbImage> {
    let (w, h) = f.depth_size;
    let mut img = RgbImage::new(w, h);
    if f.depth.len() != img.width() as usize * img.height() as usize {
        return None;
    }
    for (p, d) in img.pixels_mut().zip(&f.depth) {
        p.0 = if has_depth(*d) {
            viridis((f64::from(*d) - lo) / (hi - lo))
        } else {
            NO_DEPTH
        };
    }
    Some(img)
}

/// Round tick values from `lo` to `hi` (both ends included when round), at most 6.
pub(super) fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    let step = [0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
        .into_iter()
        .find(|s| span / s <= 5.0 + 1e-9)
        .unwrap_or(span / 5.0);
    let first = (lo / step - 1e-9).ceil() as i64;
    (first..)
        .map(|k| k as f64 * step)
        .take_while(|v| *v <= hi + 1e-9)
        .collect()
}

/// The colour scale under each depth map: a gradient from `lo` to `hi` m and the no-depth swatch.
fn depth_scale(id: &str, (lo, hi): (f64, f64)) -> String {
    let mut s = format!(
        "<svg class=\"scale\" viewBox=\"0 0 400 34\" role=\"img\" aria-label=\"depth colour scale\">\
         <defs><linearGradient id=\"{id}\">"
    );
    for (k, c) in VIRIDIS.iter().enumerate() {
        let _ = write!(
            s,
            "<stop offset=\"{:.3}\" stop-color=\"rgb({},{},{})\"/>",
            k as f64 / (VIRIDIS.len() - 1) as f64,
            c[0],
            c[1],
            c[2]
        );
    }
    let _ = write!(
        s,
        "</linearGradient></defs><rect x=\"4\" y=\"2\" width=\"260\" height=\"12\" fill=\"url(#{id})\" stroke=\"#444\" stroke-width=\"0.5\"/>"
    );
    for v in ticks(lo, hi) {
        let x = 4.0 + 260.0 * (v - lo) / (hi - lo);
        let anchor = if v - lo < 1e-9 {
            "start"
        } else if hi - v < 1e-9 {
            "end"
        } else {
            "middle"
        };
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"14\" x2=\"{x:.1}\" y2=\"18\" stroke=\"#444\"/>\
             <text x=\"{x:.1}\" y=\"30\" text-anchor=\"{anchor}\">{v:.2}</text>"
        );
    }
    let _ = write!(
        s,
        "<rect x=\"290\" y=\"2\" width=\"16\" height=\"12\" fill=\"rgb({},{},{})\" stroke=\"#444\" stroke-width=\"0.5\"/>\
         <text x=\"312\" y=\"12\">no depth</text><text x=\"312\" y=\"30\">depth, m</text></svg>",
        NO_DEPTH[0], NO_DEPTH[1], NO_DEPTH[2]
    );
    s
}

/// Axis colours: x, y, z.
pub(super) const AXIS_COLOURS: [&str; 3] = ["#ff3b3b", "#3bff4e", "#3ba8ff"];

/// The target's axes (origin, x, y, z ends, camera frame) of a pose, or `None` when it is no
/// usable pose (not finite, not a rotation, or the origin behind the camera).
fn axes(q: [f64; 4], t: [f64; 3]) -> Option<[Vector3<f64>; 4]> {
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(q.iter().chain(&t).all(|v| v.is_finite()) && (norm - 1.0).abs() < 0.1 && t[2] > 1e-3) {
        return None;
    }
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let o = Vector3::from(t);
    Some([
        o,
        o + r * Vector3::x() * AXIS_LENGTH_M,
        o + r * Vector3::y() * AXIS_LENGTH_M,
        o + r * Vector3::z() * AXIS_LENGTH_M,
    ])
}

/// SVG lines of projected axes (pixel centres at integer coordinates, DESIGN §4 / camera.rs:
/// pixel u spans u − ½ … u + ½, so the image's left edge is at −½: SVG x = u + ½).
fn axes_svg(k: &Intrinsics, pts: &[Vector3<f64>; 4], dashed: bool, labels: bool) -> String {
    let mut s = String::new();
    let Some((u0, v0)) = k.project(&pts[0]) else {
        return s;
    };
    // the truth a wide translucent band, the estimate a thin dashed line: one on the other, both show
    let style = if dashed {
        " stroke-width=\"1.6\" stroke-dasharray=\"5 3\""
    } else {
        " stroke-width=\"4\" stroke-opacity=\"0.55\""
    };
    for (axis, p) in pts[1..].iter().enumerate() {
        // an end behind the camera: that axis is not drawn
        let Some((u, v)) = k.project(p).filter(|_| p.z > 1e-3) else {
            continue;
        };
        let _ = write!(
            s,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\"{style} stroke-linecap=\"round\"/>",
            u0 + 0.5,
            v0 + 0.5,
            u + 0.5,
            v + 0.5,
            AXIS_COLOURS[axis]
        );
        if labels {
            let _ = write!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{}\" class=\"axl\">{}</text>",
                u + 3.5,
                v - 1.5,
                AXIS_COLOURS[axis],
                ["x", "y", "z"][axis]
            );
        }
    }
    s
}

/// The strip as HTML: caption, legend, one card per frame.
pub(super) fn strip_html(
    recs: &[FrameRecord],
    images: Result<&std::collections::BTreeMap<u64, FrameImages>, &str>,
) -> String {
    let (picks, more_changes) = select(recs);
    let mut h = String::from("<h2 id=\"frames\">Frame strip</h2>");
    let _ = write!(
        h,
        "<p class=\"caption\">The first frame, each mode change{more} and the {WORST} worst frames \
         by the SPEED-style per-frame score e<sub>q</sub> (rad) + e<sub>t</sub> over the valid \
         frames, in seq order. On the RGB image: the target's axes, {AXIS_LENGTH_M} m long, \
         projected with the recording's intrinsics: true as a wide solid band, estimated as a thin \
         dashed line; x red, y green, z blue. Depth in false colour on one scale for the \
         whole strip; grey is no depth.</p>",
        more = if more_changes > 0 {
            format!(" (the first {MAX_MODE_CHANGES}; {more_changes} more not shown)")
        } else {
            String::new()
        },
    );
    h.push_str(&legend());
    if picks.is_empty() {
        h.push_str("<p>No frame to show: no pose was collected.</p>");
        return h;
    }
    let images = match images {
        Ok(i) => Some(i),
        Err(why) => {
            let _ = write!(h, "<p>Images unavailable: {}.</p>", super::esc(why));
            None
        }
    };
    let range = depth_range(
        images
            .into_iter()
            .flat_map(|m| m.values().map(|f| f.depth.as_slice())),
    );
    h.push_str("<div class=\"strip\">");
    for p in &picks {
        let r = &recs[p.index];
        frame_card(&mut h, r, p, images.and_then(|m| m.get(&p.seq)), range);
    }
    h.push_str("</div>");
    h
}

fn legend() -> String {
    let mut s = String::from(
        "<svg class=\"legend\" viewBox=\"0 0 520 22\" role=\"img\" aria-label=\"axes legend\">",
    );
    s.push_str("<rect width=\"520\" height=\"22\" fill=\"#000\"/>");
    for (k, (name, style)) in [
        ("true", " stroke-width=\"4\" stroke-opacity=\"0.55\""),
        (
            "estimated",
            " stroke-width=\"1.6\" stroke-dasharray=\"5 3\"",
        ),
    ]
    .iter()
    .enumerate()
    {
        let x0 = 8.0 + 130.0 * k as f64;
        let _ = write!(
            s,
            "<line x1=\"{x0}\" y1=\"11\" x2=\"{}\" y2=\"11\" stroke=\"#fff\"{style}/>\
             <text x=\"{}\" y=\"15\" fill=\"#fff\">{name}</text>",
            x0 + 34.0,
            x0 + 40.0
        );
    }
    for (a, (c, name)) in AXIS_COLOURS.iter().zip(["x", "y", "z"]).enumerate() {
        let x0 = 290.0 + 70.0 * a as f64;
        let _ = write!(
            s,
            "<line x1=\"{x0}\" y1=\"11\" x2=\"{}\" y2=\"11\" stroke=\"{c}\" stroke-width=\"3\"/>\
             <text x=\"{}\" y=\"15\" fill=\"#fff\">{name} axis</text>",
            x0 + 16.0,
            x0 + 21.0
        );
    }
    s.push_str("</svg>");
    s
}

fn frame_card(
    h: &mut String,
    r: &FrameRecord,
    p: &Pick,
    img: Option<&FrameImages>,
    range: (f64, f64),
) {
    let (e_t, e_q) = errors(r);
    let why: Vec<String> = p
        .why
        .iter()
        .map(|w| match w {
            Why::Worst { .. } => format!("{} = {:.4}", w.text(), e_q + e_t),
            _ => w.text(),
        })
        .collect();
    let _ = write!(
        h,
        "<figure class=\"frame\" id=\"frame-{seq}\"><figcaption><b>seq {seq}</b> · {mode} · {valid}{refined} · \
         e<sub>t</sub> {e_t} · e<sub>q</sub> {e_q}<br><span class=\"why\">{why}</span></figcaption><div class=\"pair\">",
        seq = r.seq,
        mode = mode(r.mode),
        valid = if r.valid { "valid" } else { "invalid" },
        refined = if r.refined { ", refined" } else { "" },
        e_t = if e_t.is_finite() {
            format!("{e_t:.4}")
        } else {
            "–".to_owned()
        },
        e_q = if e_q.is_finite() {
            format!("{:.2}°", e_q.to_degrees())
        } else {
            "–".to_owned()
        },
        why = why.join("; "),
    );
    let Some(img) = img else {
        h.push_str("<p>no image for this frame in the recording</p></div></figure>");
        return;
    };
    let k = img.rgb_k;
    match RgbImage::from_raw(k.width, k.height, img.rgb.clone())
        .ok_or_else(|| "RGB size does not match the intrinsics".to_owned())
        .and_then(|i| jpeg_data_uri(&fit(i)))
    {
        Ok(uri) => {
            let _ = write!(
                h,
                "<div><svg class=\"rgb\" viewBox=\"0 0 {w} {ht}\" role=\"img\" aria-label=\"RGB image seq {seq}\">\
                 <image width=\"{w}\" height=\"{ht}\" href=\"{uri}\"/>",
                w = k.width,
                ht = k.height,
                seq = r.seq,
            );
            if let Some(a) = axes(r.true_q, r.true_t) {
                h.push_str(&axes_svg(&k, &a, false, true));
            }
            let est = axes(r.est_q, r.est_t);
            if let Some(a) = est {
                h.push_str(&axes_svg(&k, &a, true, false));
            }
            let _ = write!(
                h,
                "</svg><div class=\"sub\">RGB {}×{}{}</div></div>",
                k.width,
                k.height,
                if est.is_none() {
                    " · no estimate to draw"
                } else if !r.valid {
                    " · estimate flagged invalid"
                } else {
                    ""
                }
            );
        }
        Err(e) => {
            let _ = write!(h, "<p>RGB image failed: {}</p>", super::esc(&e));
        }
    }
    let (dw, dh) = img.depth_size;
    match depth_image(img, range)
        .ok_or_else(|| "depth size does not match".to_owned())
        .and_then(|i| png_data_uri(&fit(i)))
    {
        Ok(uri) => {
            let _ = write!(
                h,
                "<div><img class=\"depth\" alt=\"depth seq {seq}\" width=\"{dw}\" height=\"{dh}\" src=\"{uri}\">{scale}\
                 <div class=\"sub\">depth {dw}×{dh}</div></div>",
                seq = r.seq,
                scale = depth_scale(&format!("dscale-{}", r.seq), range),
            );
        }
        Err(e) => {
            let _ = write!(h, "<p>depth map failed: {}</p>", super::esc(&e));
        }
    }
    h.push_str("</div></figure>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_no_depth_is_outside_the_map() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(2.0), VIRIDIS[8]);
        for k in 0..=100 {
            assert_ne!(viridis(f64::from(k) / 100.0), NO_DEPTH);
        }
        let (lo, hi) = depth_range([[0.0f32, 1.43, 2.0, f32::NAN, 1.9].as_slice()].into_iter());
        assert_eq!((lo, hi), (1.4, 2.0));
        let round = |v: Vec<f64>| -> Vec<String> { v.iter().map(|x| format!("{x:.2}")).collect() };
        assert_eq!(round(ticks(1.4, 2.0)), ["1.40", "1.60", "1.80", "2.00"]);
        assert_eq!(
            round(ticks(2.2, 2.7)),
            ["2.20", "2.30", "2.40", "2.50", "2.60", "2.70"]
        );
        assert_eq!(
            round(ticks(0.0, 1.0)),
            ["0.00", "0.20", "0.40", "0.60", "0.80", "1.00"]
        );
    }

    #[test]
    fn the_optical_axis_projects_to_the_principal_point_plus_half_a_pixel() {
        let k = crate::camera::CameraModel::default_camera().rgb;
        let a = axes([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 2.0]).unwrap();
        let s = axes_svg(&k, &a, false, false);
        // origin at (202, 140) → SVG (202.5, 140.5); the z axis points straight away: same point
        assert!(s.contains("x1=\"202.5\" y1=\"140.5\""), "{s}");
        assert!(
            s.contains("x2=\"202.5\" y2=\"140.5\" stroke=\"#3ba8ff\""),
            "{s}"
        );
        // +x to the right, +y down
        let fx = k.fx;
        let xe = 202.0 + fx * AXIS_LENGTH_M / 2.0 + 0.5;
        assert!(s.contains(&format!("x2=\"{xe:.1}\" y2=\"140.5\"")), "{s}");
        assert!(axes([0.0; 4], [0.0, 0.0, 2.0]).is_none());
        assert!(axes([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -2.0]).is_none());
    }
}
