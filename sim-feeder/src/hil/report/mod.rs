//! The HIL report: one self-contained `report.html` (plots inline as SVG, images inline as PNG
//! data URIs, no network and no other file needed) and the same plots as SVG files next to it.
//!
//! Order: a PASS/FAIL banner and a line of key figures, the notes, the criteria (or "no criteria
//! set"), the summary tables, the frame strip ([`strip`]: first frame, mode changes, worst
//! frames, with the true and estimated axes on the RGB image and the depth map in false
//! colour), then the plots: 3-D trajectory estimated vs true (CaDNET Fig. 9), x/y/z over time
//! (Fig. 10), translation and orientation error per frame (Figs. 13–14), error vs range (seed
//! 001 Fig. 6), mode timeline with rejections marked, latency histogram, NEES of the covariance
//! per frame.

mod campaign;
mod plots;
mod strip;

pub use campaign::write_campaign_report;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use plots::{
    Svg, error_vs_range, errors_per_frame, latency_histogram, mode_timeline, nees_per_frame,
    trajectory_3d, xyz_over_time,
};
pub(crate) use strip::FrameImages;

use crate::hil::CriterionResult;
use crate::recording::Recording;
use crate::score::{FrameRecord, Metrics, NEES_CHI2_6_95, NeesCovariance};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes `report.html` and `plots/*.svg` into `dir`. `pass` is the run's verdict (every
/// criterion held and nothing went wrong); the frame strip's images come from `recording` (the
/// one replayed: frame index = seq), none without it.
#[allow(clippy::too_many_arguments)] // the report's inputs, each from a different step of the run
pub(crate) fn write_report(
    dir: &Path,
    title: &str,
    recs: &[FrameRecord],
    m: &Metrics,
    criteria: &[CriterionResult],
    notes: &[String],
    pass: bool,
    recording: Option<&Recording>,
) -> std::io::Result<()> {
    let plots = plots(recs);
    std::fs::create_dir_all(dir.join("plots"))?;
    for (name, _, s) in &plots {
        std::fs::write(dir.join("plots").join(format!("{name}.svg")), s)?;
    }
    let seqs: Vec<u64> = strip::select(recs).0.iter().map(|p| p.seq).collect();
    let images = match recording {
        Some(rec) => strip::read_images(rec, &seqs),
        None => Err("no recording given".to_owned()),
    };
    let page = Page {
        title,
        recs,
        m,
        criteria,
        notes,
        pass,
        images: images.as_ref().map_err(String::as_str),
        plots: &plots,
    };
    std::fs::write(dir.join("report.html"), page.html())
}

/// Everything on the page.
struct Page<'a> {
    title: &'a str,
    recs: &'a [FrameRecord],
    m: &'a Metrics,
    criteria: &'a [CriterionResult],
    notes: &'a [String],
    pass: bool,
    images: Result<&'a BTreeMap<u64, FrameImages>, &'a str>,
    plots: &'a [(&'static str, &'static str, Svg)],
}

const STYLE: &str = "body{font-family:sans-serif;margin:24px auto;padding:0 16px;max-width:1000px;color:#222;line-height:1.4}\
h1{margin-bottom:8px} h2{margin-top:32px;border-bottom:1px solid #ddd}\
table{border-collapse:collapse} td,th{border:1px solid #bbb;padding:3px 8px;text-align:right} th{background:#eee}\
.pass{color:#070;font-weight:bold} .fail{color:#b00;font-weight:bold}\
.banner{padding:14px 20px;border-radius:6px;color:#fff;margin:12px 0}\
.banner b{font-size:40px;letter-spacing:2px;margin-right:18px;vertical-align:middle}\
.banner span{font-size:18px;vertical-align:middle}\
.banner.pass{background:#1b7f2a} .banner.fail{background:#c0261d}\
.keys{display:flex;flex-wrap:wrap;gap:8px;margin:8px 0 16px}\
.keys div{border:1px solid #ccc;border-radius:4px;padding:4px 10px;background:#fafafa}\
.keys div b{display:block;font-size:20px}\
.keys div small{color:#555}\
nav a{margin-right:14px}\
.plot svg{display:block;max-width:100%;height:auto}\
.caption{color:#333}\
svg.legend{display:block;width:520px;max-width:100%;height:auto;font-size:13px}\
.strip{display:flex;flex-direction:column;gap:18px}\
figure.frame{margin:0;border:1px solid #ccc;border-radius:4px;padding:8px}\
figure.frame figcaption{margin-bottom:6px} .why{color:#555;font-size:14px}\
.pair{display:flex;gap:12px;align-items:flex-start} .pair>div{flex:1;min-width:0}\
svg.rgb,img.depth{display:block;width:100%;height:auto;background:#000}\
img.depth{image-rendering:pixelated}\
svg.scale{display:block;width:100%;height:auto;font-size:11px}\
.axl{font-size:13px;font-weight:bold}\
.sub{color:#555;font-size:13px}";

impl Page<'_> {
    fn html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!doctype html><html><head><meta charset=\"utf-8\">\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
             <title>{t}</title><style>{STYLE}</style></head><body><h1>{t}</h1>",
            t = esc(self.title),
        );
        banner(&mut h, self.criteria, self.pass, self.notes);
        key_figures(&mut h, self.m);
        h.push_str(
            "<nav><a href=\"#criteria\">criteria</a><a href=\"#summary\">summary</a>\
             <a href=\"#frames\">frame strip</a><a href=\"#plots\">plots</a></nav>",
        );
        for n in self.notes {
            let _ = write!(h, "<p>{}</p>", esc(n));
        }
        criteria_table(&mut h, self.criteria);
        summary_table(&mut h, self.m);
        refinement_note(&mut h, self.m);
        range_table(&mut h, self.m);
        h.push_str(&strip::strip_html(self.recs, self.images));
        h.push_str("<h2 id=\"plots\">Plots</h2>");
        for (name, caption, s) in self.plots {
            let _ = write!(
                h,
                "<h3>{caption}</h3><div class=\"plot\" id=\"{name}\">{s}</div>"
            );
        }
        h.push_str("<p>Files: poses.csv, metrics.json, plots/*.svg, run.mcap (frames, truth and the node's output on one timeline, for Foxglove). Units: SI in files; mm and degrees here, labelled.</p></body></html>\n");
        h
    }
}

/// The plots in report order: (file name, caption, SVG).
fn plots(recs: &[FrameRecord]) -> [(&'static str, &'static str, Svg); 7] {
    [
        (
            "trajectory_3d",
            "3-D trajectory, estimated vs true",
            trajectory_3d(recs),
        ),
        ("xyz", "x, y, z over time", xyz_over_time(recs)),
        (
            "errors",
            "translation and orientation error per frame",
            errors_per_frame(recs),
        ),
        ("error_vs_range", "error vs range", error_vs_range(recs)),
        ("modes", "mode timeline", mode_timeline(recs)),
        ("latency", "latency histogram", latency_histogram(recs)),
        (
            "nees",
            "NEES of the covariance per frame",
            nees_per_frame(recs),
        ),
    ]
}

/// The big PASS/FAIL banner: what failed, or that nothing was checked.
fn banner(h: &mut String, criteria: &[CriterionResult], pass: bool, notes: &[String]) {
    let failed: Vec<&CriterionResult> = criteria.iter().filter(|c| !c.pass).collect();
    let pass = pass && failed.is_empty();
    let why = if !failed.is_empty() {
        let names: Vec<&str> = failed.iter().map(|c| c.name.as_str()).collect();
        format!(
            "{} of {} criteria failed: {}",
            failed.len(),
            criteria.len(),
            esc(&names.join(", "))
        )
    } else if !pass {
        match notes.iter().find(|n| n.starts_with("ERROR: ")) {
            Some(e) => format!("the run did not complete: {}", esc(&e["ERROR: ".len()..])),
            None => "the run did not complete (see the notes)".to_owned(),
        }
    } else if criteria.is_empty() {
        "no criteria set: the run completed, nothing was checked".to_owned()
    } else {
        format!("every criterion holds ({})", criteria.len())
    };
    let _ = write!(
        h,
        "<div class=\"banner {cls}\" id=\"verdict\"><b>{v}</b><span>{why}</span></div>",
        cls = if pass { "pass" } else { "fail" },
        v = if pass { "PASS" } else { "FAIL" },
    );
}

/// One line of the figures a reader wants first.
fn key_figures(h: &mut String, m: &Metrics) {
    let pose = |v: f64, f: &dyn Fn(f64) -> String| {
        if m.valid_frames == 0 || !v.is_finite() {
            "–".to_owned()
        } else {
            f(v)
        }
    };
    let figures: [(&str, String); 7] = [
        ("frames", m.frames.to_string()),
        ("valid", format!("{:.1} %", 100.0 * m.valid_fraction)),
        ("mean e_t", pose(m.e_t_mean, &|v| format!("{v:.4}"))),
        ("mean e_q", pose(m.e_q_mean_deg, &|v| format!("{v:.2}°"))),
        (
            "refined",
            m.refined_fraction
                .map_or("–".to_owned(), |f| format!("{:.1} %", 100.0 * f)),
        ),
        ("p99 latency", format!("{:.0} µs", m.latency_us.p99)),
        (
            "mean NEES",
            m.nees_mean.map_or("–".to_owned(), |v| format!("{v:.2}")),
        ),
    ];
    h.push_str("<div class=\"keys\" id=\"key-figures\">");
    for (k, v) in figures {
        let _ = write!(h, "<div><b>{v}</b><small>{k}</small></div>");
    }
    h.push_str("</div>");
}

/// The criteria and how the run did, or "No criteria set" when there are none.
fn criteria_table(h: &mut String, criteria: &[CriterionResult]) {
    h.push_str("<h2 id=\"criteria\">Criteria</h2>");
    if criteria.is_empty() {
        h.push_str("<p>No criteria set: nothing was checked against limits.</p>");
        return;
    }
    h.push_str("<table><tr><th>criterion</th><th>limit</th><th>measured</th><th>result</th></tr>");
    for c in criteria {
        let measured = match &c.undefined {
            Some(why) => format!("undefined ({})", esc(why)),
            // counts as counts, scores with the precision of the summary table
            None if c.value.fract() == 0.0 && c.value.abs() < 1e15 => format!("{}", c.value),
            None => format!("{:.6}", c.value),
        };
        let _ = write!(
            h,
            "<tr><td style=\"text-align:left\">{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>",
            esc(&c.name),
            c.limit,
            measured,
            if c.pass { "pass" } else { "fail" },
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    h.push_str("</table>");
}

fn summary_table(h: &mut String, m: &Metrics) {
    h.push_str("<h2 id=\"summary\">Summary</h2><table>");
    // the pose scores are over the valid frames: without one there is nothing to show
    let pose = |v: String| {
        if m.valid_frames == 0 {
            "no valid pose".to_owned()
        } else {
            v
        }
    };
    let rows: [(&str, String); 18] = [
        ("frames", m.frames.to_string()),
        (
            "valid frames",
            format!("{} ({:.1} %)", m.valid_frames, 100.0 * m.valid_fraction),
        ),
        ("SPEED score", pose(format!("{:.5}", m.speed_score))),
        ("SPEED+ score", pose(format!("{:.5}", m.speedplus_score))),
        ("mean e_t", pose(format!("{:.5}", m.e_t_mean))),
        (
            "orientation error mean / p95 / max (deg)",
            pose(format!(
                "{:.3} / {:.3} / {:.3}",
                m.e_q_mean_deg, m.e_q_p95_deg, m.e_q_max_deg
            )),
        ),
        (
            "translation RMSE (mm)",
            pose(format!("{:.2}", 1000.0 * m.rmse_m)),
        ),
        (
            "drift RSS x / y / z (mm)",
            pose(format!(
                "{:.1} / {:.1} / {:.1}",
                1000.0 * m.drift_rss_m[0],
                1000.0 * m.drift_rss_m[1],
                1000.0 * m.drift_rss_m[2]
            )),
        ),
        (
            "rejects (rate)",
            format!("{} ({:.2} %)", m.rejects, 100.0 * m.reject_rate),
        ),
        (
            "recomputes (per frame)",
            format!("{} ({:.3})", m.recomputes, m.recompute_rate),
        ),
        ("deadline misses", m.deadline_misses.to_string()),
        (
            "latency p50 / p99 / max (us)",
            format!(
                "{:.0} / {:.0} / {:.0}",
                m.latency_us.p50, m.latency_us.p99, m.latency_us.max
            ),
        ),
        ("frames ACQUIRING", m.modes[0].to_string()),
        ("frames TRACKING", m.modes[1].to_string()),
        ("frames COASTING", m.modes[2].to_string()),
        ("frames LOST", m.modes[3].to_string()),
        (
            "refined frames (of valid)",
            match m.refined_fraction {
                Some(f) => format!("{} ({:.1} %)", m.refined_frames, 100.0 * f),
                None => format!("{} (undefined: no valid frame)", m.refined_frames),
            },
        ),
        (
            "NEES mean / inside 95 % (frames)",
            match (m.nees_mean, m.nees_inside_95) {
                (Some(mean), Some(inside)) => {
                    format!("{mean:.2} / {:.1} % ({})", 100.0 * inside, m.nees_frames)
                }
                _ => "undefined: no valid frame with a usable covariance".to_owned(),
            },
        ),
    ];
    for (k, v) in rows {
        let _ = write!(
            h,
            "<tr><th style=\"text-align:left\">{k}</th><td>{v}</td></tr>"
        );
    }
    h.push_str("</table>");
}

/// What the refinement rows mean.
fn refinement_note(h: &mut String, m: &Metrics) {
    let part = match m.nees_covariance {
        NeesCovariance::Full => "its full 6×6 covariance Σ",
        NeesCovariance::Diagonal => "the diagonal of its covariance Σ (only that was known)",
    };
    let _ = write!(
        h,
        "<p>Refined frames are the valid poses the node refined against the target model (the \
         rest are the network's estimate). The NEES (normalised estimation error squared) \
         e<sup>T</sup>Σ<sup>-1</sup>e checks the covariance the node publishes against the true \
         error e = (log(R<sub>true</sub>R<sub>est</sub><sup>T</sup>) in rad, t<sub>true</sub> − \
         t<sub>est</sub> in m), with {part}, over the valid frames whose covariance is finite and \
         positive definite. A calibrated covariance gives a mean NEES near 6 (six degrees of \
         freedom) and about 95 % of frames inside χ²<sub>6</sub>'s 95 % quantile, \
         {NEES_CHI2_6_95:.2}; a mean well above 6 or fewer inside means the covariance is \
         overconfident (too small), a mean well below 6, too cautious.</p>"
    );
}

fn range_table(h: &mut String, m: &Metrics) {
    h.push_str("<h2>Errors by range</h2><table><tr><th>range (m)</th><th>frames</th><th>mean e_t</th><th>mean e_q (deg)</th></tr>");
    for b in &m.by_range {
        let _ = write!(
            h,
            "<tr><td>{:.1}–{:.1}</td><td>{}</td><td>{:.5}</td><td>{:.3}</td></tr>",
            b.range_min_m, b.range_max_m, b.frames, b.e_t_mean, b.e_q_mean_deg
        );
    }
    h.push_str("</table>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hil::Criteria;
    use crate::score::{RANGE_BIN_M, SpeedPlus, score};

    fn rec(seq: u64, refined: bool, var: f64) -> FrameRecord {
        let mut covariance = [[0.0; 6]; 6];
        for (k, c) in covariance.iter_mut().enumerate() {
            c[k] = var;
        }
        FrameRecord {
            seq,
            t_ns: seq * 200_000_000,
            mode: 1,
            valid: true,
            est_t: [0.01 * seq as f64, 0.0, 2.0],
            est_q: [1.0, 0.0, 0.0, 0.0],
            true_t: [0.0, 0.0, 2.0],
            true_q: [1.0, 0.0, 0.0, 0.0],
            latency_us: 900,
            rejected: false,
            recomputes: 0,
            refined,
            covariance,
        }
    }

    #[test]
    fn the_report_shows_refined_fraction_nees_and_what_they_mean() {
        let dir = tempfile::tempdir().unwrap();
        let recs: Vec<FrameRecord> = (0..8).map(|k| rec(k, k % 2 == 0, 1e-4)).collect();
        let m = score(&recs, SpeedPlus::default(), RANGE_BIN_M);
        let crit = Criteria {
            max_nees_mean: Some(8.0),
            ..Criteria::default()
        }
        .evaluate(&m);
        write_report(dir.path(), "t", &recs, &m, &crit, &[], true, None).unwrap();
        let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
        // NEES of frame k = k² (1 cm off per seq, 1 cm² variance): mean 17.5, 4 of 8 ≤ 12.59
        for needle in [
            "refined frames (of valid)</th><td>4 (50.0 %)",
            "NEES mean / inside 95 % (frames)</th><td>17.50 / 50.0 % (8)",
            "model (the rest are the network's estimate)",
            "mean NEES near 6 (six degrees of freedom)",
            "about 95 % of frames inside",
            "its full 6×6 covariance",
            "<div class=\"plot\" id=\"nees\"><svg",
        ] {
            assert!(html.contains(needle), "`{needle}` not in the report");
        }
        assert!(dir.path().join("plots/nees.svg").is_file());

        // no usable covariance: the rows and the criterion say undefined, the plot says why
        let unknown: Vec<FrameRecord> = (0..3).map(|k| rec(k, false, f64::NAN)).collect();
        let m = score(&unknown, SpeedPlus::default(), RANGE_BIN_M);
        let crit = Criteria {
            max_nees_mean: Some(8.0),
            ..Criteria::default()
        }
        .evaluate(&m);
        write_report(dir.path(), "t", &unknown, &m, &crit, &[], false, None).unwrap();
        let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
        for needle in [
            "undefined: no valid frame with a usable covariance",
            "<td>undefined (no valid pose with a finite, positive-definite covariance)</td><td class=\"fail\">FAIL",
            "<b>FAIL</b><span>1 of 2 criteria failed: max_nees_mean</span>",
            "NEES per frame: no valid frame",
        ] {
            assert!(html.contains(needle), "`{needle}` not in the report");
        }
    }

    /// What in `html` refers to anything outside the page: every `src=`, `href=` and CSS
    /// `url(…)` that is not a `data:` URI or an in-page `#anchor`, every `<link`, `<script`
    /// with a `src`, `@import`, and any `http:`, `https:` or `//` left once the data URIs and
    /// the SVG namespace declarations are taken out.
    fn external_references(html: &str) -> Vec<String> {
        let lower = html.to_ascii_lowercase();
        let mut bad = Vec::new();
        let snippet = |at: usize| lower[at..(at + 60).min(lower.len())].to_owned();
        for attr in ["src=", "href=", "url("] {
            for (at, _) in lower.match_indices(attr) {
                let v = lower[at + attr.len()..].trim_start_matches(['"', '\'', ' ']);
                if !(v.starts_with("data:") || v.starts_with('#')) {
                    bad.push(snippet(at));
                }
            }
        }
        for tag in [
            "<link", "<script", "@import", "<iframe", "<object", "<embed",
        ] {
            for (at, _) in lower.match_indices(tag) {
                bad.push(snippet(at));
            }
        }
        // data URIs run to their closing quote or parenthesis
        let mut rest = String::with_capacity(lower.len());
        let mut s = lower.as_str();
        while let Some(at) = s.find("data:") {
            rest.push_str(&s[..at]);
            s = &s[at..];
            let end = s.find(['"', '\'', ')']).unwrap_or(s.len());
            s = &s[end..];
        }
        rest.push_str(s);
        let rest = rest
            .replace("xmlns=\"http://www.w3.org/2000/svg\"", "")
            .replace("xmlns:xlink=\"http://www.w3.org/1999/xlink\"", "");
        for pat in ["http:", "https:", "//"] {
            for (at, _) in rest.match_indices(pat) {
                bad.push(rest[at.saturating_sub(20)..(at + 40).min(rest.len())].to_owned());
            }
        }
        bad
    }

    #[test]
    fn the_reference_check_finds_what_it_should() {
        assert!(
            external_references(
                "<a href=\"#frames\">x</a><img src=\"data:image/png;base64,ab//cd+/==\">\
             <svg xmlns=\"http://www.w3.org/2000/svg\"><rect fill=\"url(#g)\"/></svg>"
            )
            .is_empty()
        );
        for bad in [
            "<script src=\"a.js\"></script>",
            "<script>fetch('x')</script>",
            "<link rel=\"stylesheet\" href=\"s.css\">",
            "<img src=\"http://example.com/a.png\">",
            "<img src='b.png'>",
            "<a href=\"other.html\">",
            "<svg><image href=\"frame.png\"/></svg>",
            "<div style=\"background:url(x.png)\">",
            "<style>@import 'x.css';</style>",
            "see https:/example.com",
            "<p>//cdn.example.com/x</p>",
        ] {
            assert!(!external_references(bad).is_empty(), "`{bad}` not caught");
        }
    }

    /// A frame record with mode `mode` and an orientation error of `e_q_deg` about z.
    fn rec_mode(seq: u64, mode: u32, valid: bool, e_q_deg: f64) -> FrameRecord {
        let h = e_q_deg.to_radians() / 2.0;
        FrameRecord {
            mode,
            valid,
            est_q: [h.cos(), 0.0, 0.0, h.sin()],
            est_t: [0.0, 0.0, 2.0],
            ..rec(seq, false, 1e-4)
        }
    }

    /// 30 frames: ACQUIRING 0–2, TRACKING 3–11, COASTING 12–13, TRACKING 14–21, LOST 22,
    /// ACQUIRING 23–24, TRACKING 25–29; e_q 1° except larger on frames 5, 9, 17, 20, 27 and
    /// 28 (28 the sixth worst, so not shown), and a huge one on 13 (invalid: not ranked).
    fn synthetic_run() -> Vec<FrameRecord> {
        (0..30u64)
            .map(|k| {
                let mode = match k {
                    0..=2 | 23..=24 => 0,
                    12..=13 => 2,
                    22 => 3,
                    _ => 1,
                };
                let e_q = match k {
                    5 => 9.0,
                    9 => 7.0,
                    17 => 8.0,
                    20 => 10.0,
                    27 => 6.0,
                    28 => 5.0,
                    13 => 90.0,
                    _ => 1.0,
                };
                rec_mode(k, mode, mode == 1, e_q)
            })
            .collect()
    }

    #[test]
    fn the_strip_holds_the_first_frame_each_mode_change_and_the_five_worst() {
        use strip::Why::*;
        let recs = synthetic_run();
        let (picks, more) = strip::select(&recs);
        assert_eq!(more, 0);
        let got: Vec<(u64, Vec<strip::Why>)> = picks.into_iter().map(|p| (p.seq, p.why)).collect();
        assert_eq!(
            got,
            vec![
                (0, vec![First]),
                (3, vec![ModeChange { from: 0, to: 1 }]),
                (5, vec![Worst { rank: 2 }]),
                (9, vec![Worst { rank: 4 }]),
                (12, vec![ModeChange { from: 1, to: 2 }]),
                (14, vec![ModeChange { from: 2, to: 1 }]),
                (17, vec![Worst { rank: 3 }]),
                (20, vec![Worst { rank: 1 }]),
                (22, vec![ModeChange { from: 1, to: 3 }]),
                (23, vec![ModeChange { from: 3, to: 0 }]),
                (25, vec![ModeChange { from: 0, to: 1 }]),
                (27, vec![Worst { rank: 5 }]),
            ]
        );
        // a frame that is both a mode change and among the worst is shown once, with both reasons
        let mut recs = synthetic_run();
        recs[14] = rec_mode(14, 1, true, 50.0);
        let (picks, _) = strip::select(&recs);
        let p14: Vec<&strip::Pick> = picks.iter().filter(|p| p.seq == 14).collect();
        assert_eq!(p14.len(), 1);
        assert_eq!(
            p14[0].why,
            vec![ModeChange { from: 2, to: 1 }, Worst { rank: 1 }]
        );
        // a run that flaps: the mode changes are capped and the rest counted
        let flapping: Vec<FrameRecord> = (0..400u64)
            .map(|k| rec_mode(k, (k % 2) as u32 + 1, k % 2 == 0, 1.0))
            .collect();
        let (picks, more) = strip::select(&flapping);
        assert_eq!(more, 399 - strip::MAX_MODE_CHANGES);
        assert!(picks.len() <= 1 + strip::MAX_MODE_CHANGES + strip::WORST);
    }

    /// A tiny recording (RGB 48 × 32, depth 24 × 16) of `n` frames, the target 2 m ahead.
    fn tiny_recording(dir: &Path, n: u64) -> Recording {
        use crate::camera::CameraModel;
        use crate::recording::pose::Pose;
        use crate::recording::{RecordingInfo, RecordingWriter};
        let cam = CameraModel::from_fov(48, 32, 24, 16, 18.0).unwrap();
        let path = dir.join("tiny.mcap");
        let mut w = RecordingWriter::create(&path, cam, RecordingInfo::default(), true).unwrap();
        for k in 0..n {
            let rgb: Vec<u8> = (0..48 * 32 * 3)
                .map(|i| ((i + k as usize) % 251) as u8)
                .collect();
            // no depth on the left quarter, 1.8–2.2 m elsewhere
            let depth: Vec<f32> = (0..24 * 16)
                .map(|i| {
                    if i % 24 < 6 {
                        0.0
                    } else {
                        1.8 + 0.4 * (i % 24) as f32 / 24.0
                    }
                })
                .collect();
            let truth = Pose::from_wxyz([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 2.0]);
            w.write_frame(1 + k * 200_000_000, &rgb, &depth, Some(&truth))
                .unwrap();
        }
        let path = w.finish().unwrap();
        Recording::open(&path).unwrap()
    }

    fn report_html(
        dir: &Path,
        recs: &[FrameRecord],
        criteria: &[CriterionResult],
        notes: &[String],
        pass: bool,
        rec: Option<&Recording>,
    ) -> String {
        let m = score(recs, SpeedPlus::default(), RANGE_BIN_M);
        write_report(dir, "HIL run x", recs, &m, criteria, notes, pass, rec).unwrap();
        std::fs::read_to_string(dir.join("report.html")).unwrap()
    }

    #[test]
    fn the_report_is_one_self_contained_page_with_the_frames_it_should_show() {
        let dir = tempfile::tempdir().unwrap();
        let recs = synthetic_run();
        let rec = tiny_recording(dir.path(), recs.len() as u64);
        let html = report_html(dir.path(), &recs, &[], &[], true, Some(&rec));
        assert_eq!(external_references(&html), Vec::<String>::new());
        // the cards, in seq order, each with its RGB image (and axes) and depth map
        let shown: Vec<u64> = html
            .match_indices("<figure class=\"frame\" id=\"frame-")
            .map(|(at, pat)| {
                let s = &html[at + pat.len()..];
                s[..s.find('"').unwrap()].parse().unwrap()
            })
            .collect();
        assert_eq!(shown, [0, 3, 5, 9, 12, 14, 17, 20, 22, 23, 25, 27]);
        assert_eq!(
            html.matches("<image width=\"48\" height=\"32\" href=\"data:image/jpeg;base64,")
                .count(),
            12
        );
        assert_eq!(html.matches("<img class=\"depth\"").count(), 12);
        assert_eq!(html.matches("no depth</text>").count(), 12);
        assert!(html.contains(
            "seq 20</b> · TRACKING · valid · e<sub>t</sub> 0.0000 · e<sub>q</sub> 10.00°"
        ));
        assert!(html.contains("worst #1 (e_q + e_t) = 0.1745"));
        assert!(html.contains("mode COASTING → TRACKING"));
        assert!(html.contains("SPEED-style per-frame score"));
        // the true axes of every frame are drawn (solid, labelled), the estimate dashed
        assert!(html.contains("class=\"axl\">x</text>"));
        assert!(html.contains("stroke-dasharray=\"5 3\""));
        // the depth scale spans the valid depth: 1.8–2.2 m
        assert!(
            html.contains(">1.80</text>") && html.contains(">2.20</text>"),
            "depth scale"
        );
        // what comes first: the banner, then the key figures, then the rest
        let at = |s: &str| html.find(s).unwrap_or_else(|| panic!("`{s}` missing"));
        assert!(at("class=\"banner pass\"") < at("id=\"key-figures\""));
        assert!(at("id=\"key-figures\"") < at("id=\"criteria\""));
        for k in [
            "frames",
            "valid",
            "mean e_t",
            "mean e_q",
            "refined",
            "p99 latency",
            "mean NEES",
        ] {
            assert!(
                html.contains(&format!("<small>{k}</small>")),
                "key figure {k}"
            );
        }
        // with no recording the strip says so and the page is still written
        let html = report_html(dir.path(), &recs, &[], &[], true, None);
        assert!(html.contains("Images unavailable: no recording given."));
        assert_eq!(external_references(&html), Vec::<String>::new());
    }

    #[test]
    fn the_banner_says_pass_or_fail_and_no_criteria_is_said() {
        let dir = tempfile::tempdir().unwrap();
        let recs = synthetic_run();
        let html = report_html(dir.path(), &recs, &[], &[], true, None);
        assert!(html.contains(
            "<div class=\"banner pass\" id=\"verdict\"><b>PASS</b><span>no criteria set"
        ));
        assert!(html.contains("<p>No criteria set: nothing was checked against limits.</p>"));
        assert!(
            !html.contains("<th>criterion</th>"),
            "no empty criteria table"
        );

        let m = score(&recs, SpeedPlus::default(), RANGE_BIN_M);
        let holds = Criteria {
            max_e_q_deg: Some(45.0),
            ..Criteria::default()
        }
        .evaluate(&m);
        let html = report_html(dir.path(), &recs, &holds, &[], true, None);
        assert!(html.contains("<b>PASS</b><span>every criterion holds (2)</span>"));
        assert!(html.contains("<th>criterion</th>"));

        let fails = Criteria {
            max_e_q_deg: Some(0.5),
            ..Criteria::default()
        }
        .evaluate(&m);
        let html = report_html(dir.path(), &recs, &fails, &[], false, None);
        assert!(html.contains("<div class=\"banner fail\" id=\"verdict\"><b>FAIL</b><span>1 of 2 criteria failed: max_e_q_deg</span>"));

        // every criterion holds but the run broke off: FAIL, with why
        let notes = ["ERROR: node exited <signal 9>".to_owned()];
        let html = report_html(dir.path(), &recs, &holds, &notes, false, None);
        assert!(html.contains(
            "<b>FAIL</b><span>the run did not complete: node exited &lt;signal 9&gt;</span>"
        ));
    }

    #[test]
    fn a_long_flapping_run_with_rendered_earth_frames_stays_a_few_mb() {
        use crate::run::{PoseSource, RenderRun, SceneOptions};
        use crate::scenario::ScenarioKind;
        // 400 frames flapping between two modes: the strip is capped at 1 + 12 + 5 frames (fewer
        // where a worst frame is also a mode change), each
        // a rendered frame of the default camera over the Earth (the busiest background)
        let recs: Vec<FrameRecord> = (0..400u64)
            .map(|k| rec_mode(k, (k % 2) as u32 + 1, k % 2 == 0, (k % 7) as f64))
            .collect();
        let seqs: Vec<u64> = strip::select(&recs).0.iter().map(|p| p.seq).collect();
        assert!(
            seqs.len() > 1 + strip::MAX_MODE_CHANGES
                && seqs.len() <= 1 + strip::MAX_MODE_CHANGES + strip::WORST
        );
        let dir = tempfile::tempdir().unwrap();
        let source = PoseSource::Scenario {
            kind: ScenarioKind::ApproachEarth,
            seed: 3,
            frames: Some(seqs.len()),
            rate_hz: 10.0,
        };
        let path = RenderRun::new(&source, &SceneOptions::default())
            .unwrap()
            .render_to_recording(&dir.path().join("earth.mcap"), true, 2, true)
            .unwrap()
            .path;
        let rec = Recording::open(&path).unwrap();
        let rendered =
            strip::read_images(&rec, &(0..seqs.len() as u64).collect::<Vec<_>>()).unwrap();
        let images: BTreeMap<u64, FrameImages> = seqs
            .iter()
            .zip(rendered.into_values())
            .map(|(s, f)| (*s, f))
            .collect();
        let m = score(&recs, SpeedPlus::default(), RANGE_BIN_M);
        let plots = plots(&recs);
        let html = Page {
            title: "t",
            recs: &recs,
            m: &m,
            criteria: &[],
            notes: &[],
            pass: true,
            images: Ok(&images),
            plots: &plots,
        }
        .html();
        assert_eq!(html.matches("<figure class=\"frame\"").count(), seqs.len());
        assert!(html.contains("(the first 12; 387 more not shown)"));
        assert!(html.len() < 3_000_000, "{} bytes", html.len());
        assert_eq!(external_references(&html), Vec::<String>::new());
    }
}
