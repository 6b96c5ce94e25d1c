//! The HIL report: a self-contained `report.html` (plots inline as SVG, no network needed) and the
//! same plots as SVG files next to it.
//!
//! Plots: 3-D trajectory estimated vs true (CaDNET Fig. 9), x/y/z over time (Fig. 10),
//! translation and orientation error per frame (Figs. 13–14), error vs range (seed 001 Fig. 6),
//! mode timeline with rejections marked, latency histogram, NEES of the covariance per frame.

mod campaign;
mod plots;

pub use campaign::write_campaign_report;

use std::fmt::Write as _;
use std::path::Path;

use plots::{
    Svg, error_vs_range, errors_per_frame, latency_histogram, mode_timeline, nees_per_frame,
    trajectory_3d, xyz_over_time,
};

use crate::hil::CriterionResult;
use crate::score::{FrameRecord, Metrics, NEES_CHI2_6_95, NeesCovariance};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes `report.html` and `plots/*.svg` into `dir`.
pub(crate) fn write_report(
    dir: &Path,
    title: &str,
    recs: &[FrameRecord],
    m: &Metrics,
    criteria: &[CriterionResult],
    notes: &[String],
) -> std::io::Result<()> {
    let plots = plots(recs);
    std::fs::create_dir_all(dir.join("plots"))?;
    for (name, _, s) in &plots {
        std::fs::write(dir.join("plots").join(format!("{name}.svg")), s)?;
    }
    let pass = criteria.iter().all(|c| c.pass);
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{t}</title><style>\
         body{{font-family:sans-serif;margin:24px;max-width:1000px}} table{{border-collapse:collapse}}\
         td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}} th{{background:#eee}}\
         .pass{{color:#070;font-weight:bold}} .fail{{color:#b00;font-weight:bold}}</style></head><body>\
         <h1>{t}</h1><p class=\"{cls}\">{verdict}</p>",
        t = esc(title),
        cls = if pass { "pass" } else { "fail" },
        verdict = if pass {
            "PASS: every criterion holds"
        } else {
            "FAIL: see the criteria below"
        }
    );
    for n in notes {
        let _ = write!(h, "<p>{}</p>", esc(n));
    }
    criteria_table(&mut h, criteria);
    summary_table(&mut h, m);
    refinement_note(&mut h, m);
    range_table(&mut h, m);
    for (name, caption, s) in &plots {
        let _ = write!(h, "<h2>{caption}</h2><div id=\"{name}\">{s}</div>");
    }
    h.push_str("<p>Files: poses.csv, metrics.json, plots/*.svg. Units: SI in files; mm and degrees here, labelled.</p></body></html>\n");
    std::fs::write(dir.join("report.html"), h)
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

fn criteria_table(h: &mut String, criteria: &[CriterionResult]) {
    h.push_str("<h2>Criteria</h2><table><tr><th>criterion</th><th>limit</th><th>measured</th><th>result</th></tr>");
    for c in criteria {
        let measured = match &c.undefined {
            Some(why) => format!("undefined ({})", esc(why)),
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
    h.push_str("<h2>Summary</h2><table>");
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
        write_report(dir.path(), "t", &recs, &m, &crit, &[]).unwrap();
        let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
        // NEES of frame k = k² (1 cm off per seq, 1 cm² variance): mean 17.5, 4 of 8 ≤ 12.59
        for needle in [
            "refined frames (of valid)</th><td>4 (50.0 %)",
            "NEES mean / inside 95 % (frames)</th><td>17.50 / 50.0 % (8)",
            "model (the rest are the network's estimate)",
            "mean NEES near 6 (six degrees of freedom)",
            "about 95 % of frames inside",
            "its full 6×6 covariance",
            "<div id=\"nees\"><svg",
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
        write_report(dir.path(), "t", &unknown, &m, &crit, &[]).unwrap();
        let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
        for needle in [
            "undefined: no valid frame with a usable covariance",
            "<td>undefined (no valid pose with a finite, positive-definite covariance)</td><td class=\"fail\">FAIL",
            "FAIL: see the criteria below",
            "NEES per frame: no valid frame",
        ] {
            assert!(html.contains(needle), "`{needle}` not in the report");
        }
    }
}
