//! The report's plots, each an SVG document as a string (a failed plot becomes a line of HTML
//! saying why, so the rest of the report is still written).

use plotters::coord::CoordTranslate;
use plotters::prelude::*;

use crate::score::{FrameRecord, NEES_CHI2_6_95, errors, nees};

/// Font of the plots' captions and of their labels: the page shows a plot about its own size
/// (900 px wide in a 1000 px page), so these are about the sizes on screen.
const CAPTION: (&str, u32) = ("sans-serif", 19);
const LABEL: (&str, u32) = ("sans-serif", 16);

/// Tick labels of a seq axis: whole numbers.
fn seq_label(v: &f64) -> String {
    format!("{v:.0}")
}

/// Tick labels of a log axis: only 1, 2 and 5 times a power of ten (the others crowd together).
fn log_label(v: &f64) -> String {
    let m = v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0].iter().any(|k| (m - k).abs() < 1e-6) {
        format!("{v}")
    } else {
        String::new()
    }
}

/// An SVG document.
pub(super) type Svg = String;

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

/// The truth as a black line and the valid estimates as blue dots, both in the legend.
fn true_and_estimated<'a, DB, CT>(
    c: &mut ChartContext<'a, DB, CT>,
    truth: impl IntoIterator<Item = CT::From>,
    estimated: impl IntoIterator<Item = CT::From>,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
    CT::From: Clone + 'static,
{
    c.draw_series(LineSeries::new(truth, BLACK.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label("true")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
    c.draw_series(
        estimated
            .into_iter()
            .map(|p| Circle::new(p, 2, BLUE.filled())),
    )
    .map_err(|e| e.to_string())?
    .label("estimated (valid)")
    .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
    Ok(())
}

pub(super) fn xyz_over_time(recs: &[FrameRecord]) -> Svg {
    let t0 = recs.first().map_or(0, |r| r.t_ns);
    svg(900, 640, |root| {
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
                .x_label_area_size(34)
                .y_label_area_size(72)
                .caption(
                    format!("{axis} (m) over time (s); line: true, dots: estimated (valid)"),
                    CAPTION,
                )
                .build_cartesian_2d(t_lo..t_hi, lo..hi)
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .label_style(LABEL)
                .axis_desc_style(LABEL)
                .light_line_style(WHITE)
                .y_labels(6)
                .draw()
                .map_err(|e| e.to_string())?;
            true_and_estimated(
                &mut c,
                recs.iter().map(|r| (t_s(r, t0), r.true_t[k])),
                recs.iter()
                    .filter(|r| r.valid)
                    .map(|r| (t_s(r, t0), r.est_t[k])),
            )?;
            // no legend box (it would hide data): the caption says which is which
        }
        Ok(())
    })
}

pub(super) fn trajectory_3d(recs: &[FrameRecord]) -> Svg {
    svg(900, 640, |root| {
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
                CAPTION,
            )
            .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
            .map_err(|e| e.to_string())?;
        c.with_projection(|mut p| {
            p.yaw = 0.6;
            p.pitch = 0.35;
            p.scale = 0.85;
            p.into_matrix()
        });
        c.configure_axes()
            .label_style(LABEL)
            .draw()
            .map_err(|e| e.to_string())?;
        true_and_estimated(
            &mut c,
            recs.iter().map(|r| (r.true_t[0], r.true_t[2], r.true_t[1])),
            recs.iter()
                .filter(|r| r.valid)
                .map(|r| (r.est_t[0], r.est_t[2], r.est_t[1])),
        )?;
        c.configure_series_labels()
            .label_font(LABEL)
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

pub(super) fn errors_per_frame(recs: &[FrameRecord]) -> Svg {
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
                .x_label_area_size(34)
                .y_label_area_size(72)
                .caption(title, CAPTION)
                .build_cartesian_2d(s0..s1, 0.0..hi.max(1e-6))
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .label_style(LABEL)
                .axis_desc_style(LABEL)
                .light_line_style(WHITE)
                .x_desc("seq")
                .x_label_formatter(&seq_label)
                .y_labels(6)
                .x_label_formatter(&seq_label)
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

pub(super) fn error_vs_range(recs: &[FrameRecord]) -> Svg {
    svg(900, 420, |root| {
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
            .x_label_area_size(40)
            .y_label_area_size(72)
            .caption(
                "orientation error (deg, blue) and 100 x e_t (red) vs range (m)",
                CAPTION,
            )
            .build_cartesian_2d(r0..r1, 0.0..hi_q.max(1e-6))
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .label_style(LABEL)
            .axis_desc_style(LABEL)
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

pub(super) fn mode_timeline(recs: &[FrameRecord]) -> Svg {
    svg(900, 200, |root| {
        let (s0, s1) = range_of(recs.iter().map(|r| r.seq as f64));
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(100)
            .caption("mode per frame (red: rejected)", CAPTION)
            .build_cartesian_2d(s0..s1, -0.5f64..3.5f64)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .label_style(LABEL)
            .axis_desc_style(LABEL)
            .light_line_style(WHITE)
            .x_desc("seq")
            .x_label_formatter(&seq_label)
            .y_labels(4)
            .y_label_formatter(&|v| {
                u32::try_from(v.round() as usize)
                    .ok()
                    .and_then(nav_msgs::codes::Mode::from_code)
                    .map_or("", |m| m.name())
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

pub(super) fn latency_histogram(recs: &[FrameRecord]) -> Svg {
    svg(900, 360, |root| {
        // 41 bins of a whole number of µs from 0, the largest latency in the last
        let max = recs.iter().map(|r| r.latency_us).max().unwrap_or(1).max(1);
        let bins = 40u32;
        let width = max.div_ceil(bins).max(1);
        let counts = nav_stats::bin_counts(
            recs.iter().map(|r| f64::from(r.latency_us)),
            0.0,
            f64::from(width * (bins + 1)),
            bins as usize + 1,
        );
        let top = counts.iter().copied().max().unwrap_or(1) as u32;
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .caption("latency frame received -> pose published (us)", CAPTION)
            .build_cartesian_2d(0u32..(width * (bins + 1)), 0u32..top + 1)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .label_style(LABEL)
            .axis_desc_style(LABEL)
            .light_line_style(WHITE)
            .x_desc("us")
            .y_desc("frames")
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(counts.iter().enumerate().map(|(i, n)| {
            Rectangle::new(
                [(i as u32 * width, 0), ((i as u32 + 1) * width, *n as u32)],
                BLUE.mix(0.7).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// NEES per valid frame with a usable covariance (log y; red: refined, blue: not), with 6 (the
/// mean of a calibrated covariance) and χ²₆'s 95 % quantile as lines.
pub(super) fn nees_per_frame(recs: &[FrameRecord]) -> Svg {
    svg(900, 320, |root| {
        let pts: Vec<(f64, f64, bool)> = recs
            .iter()
            .filter(|r| r.valid)
            .filter_map(|r| nees(r).map(|v| (r.seq as f64, v, r.refined)))
            .collect();
        let (s0, s1) = range_of(recs.iter().map(|r| r.seq as f64));
        // a NEES of 0 (an exact estimate) sits on the bottom edge
        let positive = || pts.iter().map(|p| p.1).filter(|v| *v > 0.0);
        let lo = positive().fold(1.0f64, f64::min) / 2.0;
        let hi = pts.iter().map(|p| p.1).fold(NEES_CHI2_6_95, f64::max) * 2.0;
        let caption = if pts.is_empty() {
            "NEES per frame: no valid frame with a finite, positive-definite covariance"
        } else {
            "NEES per frame (log; red: refined, blue: not; lines: 6 and the chi2(6) 95 % quantile)"
        };
        let mut c = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(72)
            .caption(caption, CAPTION)
            .build_cartesian_2d(s0..s1, (lo..hi).log_scale())
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .label_style(LABEL)
            .axis_desc_style(LABEL)
            .light_line_style(WHITE)
            .x_desc("seq")
            .x_label_formatter(&seq_label)
            .y_desc("NEES")
            .y_label_formatter(&log_label)
            .draw()
            .map_err(|e| e.to_string())?;
        for (level, color) in [(6.0, BLACK), (NEES_CHI2_6_95, RED)] {
            c.draw_series(LineSeries::new(
                [(s0, level), (s1, level)],
                color.mix(0.6).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        }
        c.draw_series(pts.iter().map(|&(seq, v, refined)| {
            let color = if refined { RED } else { BLUE };
            Circle::new((seq, v.max(lo)), 2, color.filled())
        }))
        .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Colours of the profiles in [`error_vs_sigma`], in the table's order (then again).
const PROFILE_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(188, 189, 34),
];

/// (claimed 1-σ, error) of a valid frame: rotation in degrees (√(cov_rx + cov_ry + cov_rz)
/// against the angle between estimate and truth), translation in metres (√(cov_tx + cov_ty +
/// cov_tz) against ‖t − t*‖); `None` for a σ that is not finite and positive or an error that
/// is not finite.
pub(super) fn sigma_and_error(r: &FrameRecord) -> Option<[(f64, f64); 2]> {
    if !r.valid {
        return None;
    }
    let sigma = |k: usize| {
        (r.covariance[k][k] + r.covariance[k + 1][k + 1] + r.covariance[k + 2][k + 2]).sqrt()
    };
    let (sr, st) = (sigma(0).to_degrees(), sigma(3));
    let e_q = errors(r).1.to_degrees();
    let e_t = (0..3)
        .map(|k| (r.est_t[k] - r.true_t[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let ok = |s: f64, e: f64| s.is_finite() && s > 0.0 && e.is_finite();
    (ok(sr, e_q) && ok(st, e_t)).then_some([(sr, e_q), (st, e_t)])
}

/// Error against claimed σ per profile, log-log: rotation (deg) on the left, translation (m)
/// on the right, valid frames only, a colour per profile (legend), with y = x (the error as
/// large as the σ the node claims) and y = 3x (three times). Frames that fall on one pixel of
/// one profile are drawn once (a campaign has thousands); an exact estimate sits on the bottom
/// edge.
pub(super) fn error_vs_sigma(profiles: &[(&str, &[FrameRecord])]) -> Svg {
    svg(900, 460, |root| {
        let pts: Vec<Vec<[(f64, f64); 2]>> = profiles
            .iter()
            .map(|(_, recs)| recs.iter().filter_map(sigma_and_error).collect())
            .collect();
        let parts = root.split_evenly((1, 2));
        for (k, area) in parts.iter().enumerate() {
            let all = || pts.iter().flatten().map(|p| p[k]);
            // one range for both axes, so that y = x is the diagonal
            let positive = || all().flat_map(|(s, e)| [s, e]).filter(|v| *v > 0.0);
            let lo = positive().fold(f64::INFINITY, f64::min);
            let hi = positive().fold(0.0f64, f64::max);
            let (lo, hi) = if lo.is_finite() && hi > 0.0 {
                (lo / 2.0, hi * 2.0)
            } else {
                (1e-3, 1.0)
            };
            let (title, unit) = if k == 0 {
                ("rotation error vs claimed 1-sigma (deg)", "deg")
            } else {
                ("translation error vs claimed sigma_t (m)", "m")
            };
            let mut c = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .caption(title, CAPTION)
                .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .label_style(LABEL)
                .axis_desc_style(LABEL)
                .light_line_style(WHITE)
                .x_desc(format!("claimed sigma ({unit})"))
                .y_desc(format!("error ({unit})"))
                .x_label_formatter(&log_label)
                .y_label_formatter(&log_label)
                .draw()
                .map_err(|e| e.to_string())?;
            for (factor, colour, label) in [
                (1.0, BLACK, "y = x"),
                (3.0, RGBColor(120, 120, 120), "y = 3x"),
            ] {
                // y = factor·x across the panel, as far as it stays inside
                c.draw_series(LineSeries::new(
                    [(lo, lo * factor), (hi / factor, hi)],
                    colour.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            }
            // about one bin per pixel of a 400 px panel
            let per_decade = 400.0 / (hi / lo).log10().max(1e-9);
            let bin = |v: f64| (v.max(lo).log10() * per_decade).round() as i64;
            for (i, (name, _)) in profiles.iter().enumerate() {
                let colour = PROFILE_COLOURS[i % PROFILE_COLOURS.len()];
                let mut seen = std::collections::HashSet::new();
                let drawn: Vec<(f64, f64)> = pts[i]
                    .iter()
                    .map(|p| p[k])
                    .filter(|&(s, e)| seen.insert((bin(s), bin(e))))
                    .map(|(s, e)| (s, e.max(lo)))
                    .collect();
                c.draw_series(
                    drawn
                        .iter()
                        .map(|&p| Circle::new(p, 2, colour.mix(0.8).filled())),
                )
                .map_err(|e| e.to_string())?
                .label(format!("{name} ({} frames)", pts[i].len()))
                .legend(move |(x, y)| Circle::new((x + 8, y), 3, colour.filled()));
            }
            if k == 0 {
                // lower right: below y = x, where a calibrated covariance puts few frames
                c.configure_series_labels()
                    .label_font(LABEL)
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_labelled_at_1_2_and_5_only() {
        let labels: Vec<String> = [0.5, 0.7, 1.0, 3.0, 6.0, 9.0, 10.0, 20.0, 50.0, 70.0]
            .iter()
            .map(log_label)
            .collect();
        assert_eq!(labels, ["0.5", "", "1", "", "", "", "10", "20", "50", ""]);
        assert_eq!(seq_label(&15.0), "15");
    }
}
