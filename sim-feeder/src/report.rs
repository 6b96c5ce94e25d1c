//! The HIL report: a self-contained `report.html` (plots inline as SVG, no network needed) and the
//! same plots as SVG files next to it.
//!
//! Plots: 3-D trajectory estimated vs true (CaDNET Fig. 9), x/y/z over time (Fig. 10),
//! translation and orientation error per frame (Figs. 13–14), error vs range (seed 001 Fig. 6),
//! mode timeline with rejections marked, latency histogram.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use crate::score::{FrameRecord, MODE_NAMES, Metrics, errors};

/// One criterion and how the run did against it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CriterionResult {
    /// Name, as the flag (`max_e_t`, …).
    pub name: String,
    /// Limit.
    pub limit: f64,
    /// Measured value.
    pub value: f64,
    /// Whether it held.
    pub pass: bool,
}

type Svg = String;

/// (seq, e_t, e_q in degrees) of a valid frame.
type FrameErrors = (u64, f64, f64);

fn t_s(r: &FrameRecord, t0: u64) -> f64 {
    (r.t_ns - t0) as f64 * 1e-9
}

fn range_of(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

fn svg(
    w: u32,
    h: u32,
    draw: impl FnOnce(DrawingArea<SVGBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Svg {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        if let Err(e) = root
            .fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| draw(root.clone()))
        {
            return format!("<p>plot failed: {e}</p>");
        }
        let _ = root.present();
    }
    s
}

fn xyz_over_time(recs: &[FrameRecord]) -> Svg {
    let t0 = recs.first().map_or(0, |r| r.t_ns);
    svg(900, 560, |root| {
        let parts = root.split_evenly((3, 1));
        for (k, area) in parts.iter().enumerate() {
            let axis = ["x", "y", "z"][k];
            let (lo, hi) = range_of(
                recs.iter()
                    .flat_map(|r| [r.true_t[k], if r.valid { r.est_t[k] } else { f64::NAN }]),
            );
            let (t_lo, t_hi) = range_of(recs.iter().map(|r| t_s(r, t0)));
            let mut c = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(60)
                .caption(format!("{axis} (m) over time (s)"), ("sans-serif", 14))
                .build_cartesian_2d(t_lo..t_hi, lo..hi)
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .light_line_style(WHITE)
                .draw()
                .map_err(|e| e.to_string())?;
            c.draw_series(LineSeries::new(
                recs.iter().map(|r| (t_s(r, t0), r.true_t[k])),
                BLACK.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label("true")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
            c.draw_series(
                recs.iter()
                    .filter(|r| r.valid)
                    .map(|r| Circle::new((t_s(r, t0), r.est_t[k]), 2, BLUE.filled())),
            )
            .map_err(|e| e.to_string())?
            .label("estimated (valid)")
            .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

fn trajectory_3d(recs: &[FrameRecord]) -> Svg {
    svg(640, 520, |root| {
        let all = || {
            recs.iter()
                .flat_map(|r| [r.true_t, r.est_t])
                .filter(|p| p.iter().all(|v| v.is_finite()))
        };
        let (x0, x1) = range_of(all().map(|p| p[0]));
        let (y0, y1) = range_of(all().map(|p| p[1]));
        let (z0, z1) = range_of(all().map(|p| p[2]));
        let mut c = ChartBuilder::on(&root)
            .margin(10)
            .caption(
                "target position in the camera frame, m (axes: x right, z up, y into the page)",
                ("sans-serif", 14),
            )
            .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
            .map_err(|e| e.to_string())?;
        c.with_projection(|mut p| {
            p.yaw = 0.6;
            p.pitch = 0.35;
            p.scale = 0.85;
            p.into_matrix()
        });
        c.configure_axes().draw().map_err(|e| e.to_string())?;
        c.draw_series(LineSeries::new(
            recs.iter().map(|r| (r.true_t[0], r.true_t[2], r.true_t[1])),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label("true")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
        c.draw_series(
            recs.iter()
                .filter(|r| r.valid)
                .map(|r| Circle::new((r.est_t[0], r.est_t[2], r.est_t[1]), 2, BLUE.filled())),
        )
        .map_err(|e| e.to_string())?
        .label("estimated (valid)")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
        c.configure_series_labels()
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn errors_per_frame(recs: &[FrameRecord]) -> Svg {
    svg(900, 420, |root| {
        let parts = root.split_evenly((2, 1));
        let valid: Vec<FrameErrors> = recs
            .iter()
            .filter(|r| r.valid)
            .map(|r| {
                let (e_t, e_q) = errors(r);
                (r.seq, e_t, e_q.to_degrees())
            })
            .collect();
        let (s0, s1) = range_of(recs.iter().map(|r| r.seq as f64));
        for (k, area) in parts.iter().enumerate() {
            let (title, pick): (&str, fn(&FrameErrors) -> f64) = if k == 0 {
                ("translation error e_t (normalised) per frame", |v| v.1)
            } else {
                ("orientation error (deg) per frame", |v| v.2)
            };
            let (_, hi) = range_of(valid.iter().map(pick));
            let mut c = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(60)
                .caption(title, ("sans-serif", 14))
                .build_cartesian_2d(s0..s1, 0.0..hi.max(1e-6))
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .light_line_style(WHITE)
                .x_desc("seq")
                .draw()
                .map_err(|e| e.to_string())?;
            c.draw_series(LineSeries::new(
                valid.iter().map(|v| (v.0 as f64, pick(v))),
                RED.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

fn error_vs_range(recs: &[FrameRecord]) -> Svg {
    svg(640, 360, |root| {
        let pts: Vec<(f64, f64, f64)> = recs
            .iter()
            .filter(|r| r.valid)
            .map(|r| {
                let (e_t, e_q) = errors(r);
                let z = (r.true_t[0].powi(2) + r.true_t[1].powi(2) + r.true_t[2].powi(2)).sqrt();
                (z, e_t, e_q.to_degrees())
            })
            .collect();
        let (r0, r1) = range_of(pts.iter().map(|p| p.0));
        let (_, hi_q) = range_of(pts.iter().map(|p| p.2));
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .caption(
                "orientation error (deg, blue) and 100 x e_t (red) vs range (m)",
                ("sans-serif", 14),
            )
            .build_cartesian_2d(r0..r1, 0.0..hi_q.max(1e-6))
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .light_line_style(WHITE)
            .x_desc("range (m)")
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.0, p.2), 2, BLUE.filled())),
        )
        .map_err(|e| e.to_string())?;
        c.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.0, 100.0 * p.1), 2, RED.filled())),
        )
        .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn mode_timeline(recs: &[FrameRecord]) -> Svg {
    svg(900, 200, |root| {
        let (s0, s1) = range_of(recs.iter().map(|r| r.seq as f64));
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(24)
            .y_label_area_size(90)
            .caption("mode per frame (red: rejected)", ("sans-serif", 14))
            .build_cartesian_2d(s0..s1, -0.5f64..3.5f64)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .light_line_style(WHITE)
            .y_labels(4)
            .y_label_formatter(&|v| {
                MODE_NAMES
                    .get(v.round() as usize)
                    .copied()
                    .unwrap_or("")
                    .to_string()
            })
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(recs.iter().map(|r| {
            let color = if r.rejected { RED } else { BLUE };
            Rectangle::new(
                [
                    (r.seq as f64 - 0.45, r.mode as f64 - 0.3),
                    (r.seq as f64 + 0.45, r.mode as f64 + 0.3),
                ],
                color.filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn latency_histogram(recs: &[FrameRecord]) -> Svg {
    svg(640, 320, |root| {
        let lat: Vec<u32> = recs.iter().map(|r| r.latency_us).collect();
        let max = lat.iter().copied().max().unwrap_or(1).max(1);
        let bins = 40u32;
        let width = max.div_ceil(bins).max(1);
        let mut counts = vec![0u32; bins as usize + 1];
        for l in &lat {
            counts[(l / width) as usize] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1);
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .caption(
                "latency frame received -> pose published (us)",
                ("sans-serif", 14),
            )
            .build_cartesian_2d(0u32..(width * (bins + 1)), 0u32..top + 1)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .light_line_style(WHITE)
            .x_desc("us")
            .y_desc("frames")
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(counts.iter().enumerate().map(|(i, n)| {
            Rectangle::new(
                [(i as u32 * width, 0), ((i as u32 + 1) * width, *n)],
                BLUE.mix(0.7).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes `report.html` and `plots/*.svg` into `dir`.
pub fn write_report(
    dir: &Path,
    title: &str,
    recs: &[FrameRecord],
    m: &Metrics,
    criteria: &[CriterionResult],
    notes: &[String],
) -> std::io::Result<()> {
    let plots = [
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
    ];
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
    h.push_str("<h2>Criteria</h2><table><tr><th>criterion</th><th>limit</th><th>measured</th><th>result</th></tr>");
    for c in criteria {
        let _ = write!(
            h,
            "<tr><td style=\"text-align:left\">{}</td><td>{}</td><td>{:.6}</td><td class=\"{}\">{}</td></tr>",
            esc(&c.name),
            c.limit,
            c.value,
            if c.pass { "pass" } else { "fail" },
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    h.push_str("</table><h2>Summary</h2><table>");
    let rows: [(&str, String); 16] = [
        ("frames", m.frames.to_string()),
        (
            "valid frames",
            format!("{} ({:.1} %)", m.valid_frames, 100.0 * m.valid_fraction),
        ),
        ("SPEED score", format!("{:.5}", m.speed_score)),
        ("SPEED+ score", format!("{:.5}", m.speedplus_score)),
        ("mean e_t", format!("{:.5}", m.e_t_mean)),
        (
            "orientation error mean / p95 / max (deg)",
            format!(
                "{:.3} / {:.3} / {:.3}",
                m.e_q_mean_deg, m.e_q_p95_deg, m.e_q_max_deg
            ),
        ),
        ("translation RMSE (mm)", format!("{:.2}", 1000.0 * m.rmse_m)),
        (
            "drift RSS x / y / z (mm)",
            format!(
                "{:.1} / {:.1} / {:.1}",
                1000.0 * m.drift_rss_m[0],
                1000.0 * m.drift_rss_m[1],
                1000.0 * m.drift_rss_m[2]
            ),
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
    ];
    for (k, v) in rows {
        let _ = write!(
            h,
            "<tr><th style=\"text-align:left\">{k}</th><td>{v}</td></tr>"
        );
    }
    h.push_str("</table><h2>Errors by range</h2><table><tr><th>range (m)</th><th>frames</th><th>mean e_t</th><th>mean e_q (deg)</th></tr>");
    for b in &m.by_range {
        let _ = write!(
            h,
            "<tr><td>{:.1}–{:.1}</td><td>{}</td><td>{:.5}</td><td>{:.3}</td></tr>",
            b.range_min_m, b.range_max_m, b.frames, b.e_t_mean, b.e_q_mean_deg
        );
    }
    h.push_str("</table>");
    for (name, caption, s) in &plots {
        let _ = write!(h, "<h2>{caption}</h2><div id=\"{name}\">{s}</div>");
    }
    h.push_str("<p>Files: poses.csv, metrics.json, plots/*.svg. Units: SI in files; mm and degrees here, labelled.</p></body></html>\n");
    std::fs::write(dir.join("report.html"), h)
}
