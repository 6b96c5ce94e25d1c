//! `--histogram FILE.svg` (feature `histogram`): the distribution of the per-frame total
//! latency with p50, p99, p99.9 and the budget's period marked, drawn with plotters as the HIL
//! reports are.

use std::path::Path;

use nav_pipeline::manifest::Manifest;
use plotters::prelude::*;

use super::measure::Report;

const BINS: usize = 60;

/// Writes the histogram of `r` to `path`.
pub fn write_svg(path: &Path, r: &Report, manifest: &Manifest) -> Result<(), String> {
    let svg = histogram_svg(r, manifest)?;
    std::fs::write(path, svg.trim_end()).map_err(|e| e.to_string())
}

fn histogram_svg(r: &Report, manifest: &Manifest) -> Result<String, String> {
    let v = &r.samples;
    let lo = f64::from(v.iter().copied().min().unwrap_or(0));
    let hi = f64::from(v.iter().copied().max().unwrap_or(1)).max(lo + 1.0);
    let counts = nav_stats::bin_counts(v.iter().map(|&x| f64::from(x)), lo, hi, BINS);
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    let width = (hi - lo) / BINS as f64;
    let mut marks = vec![
        ("p50", f64::from(r.total.p50_us)),
        ("p99", f64::from(r.total.p99_us)),
        ("p99.9", f64::from(r.total.p999_us)),
    ];
    if let Some(b) = r.budget.as_ref().filter(|b| b.period_us <= hi) {
        marks.push(("period", b.period_us));
    }
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (720, 340)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let caption = format!(
            "nav-node bench: total latency per frame, {} frames, {} backbone thread(s), {}",
            r.frames, r.threads, manifest.name
        );
        let mut c = ChartBuilder::on(&root)
            .margin(10)
            .caption(caption, ("sans-serif", 13))
            .x_label_area_size(34)
            .y_label_area_size(44)
            .build_cartesian_2d(lo..hi, 0u64..top + top / 8 + 1)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .light_line_style(WHITE)
            .x_desc("frame received → pose, µs")
            .y_desc("frames per bin")
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(counts.iter().enumerate().map(|(i, &n)| {
            let x0 = lo + i as f64 * width;
            Rectangle::new([(x0, 0), (x0 + width * 0.95, n)], BLUE.mix(0.7).filled())
        }))
        .map_err(|e| e.to_string())?;
        let red = RGBColor(0xc2, 0x3b, 0x22);
        for (k, (name, us)) in marks.iter().enumerate() {
            c.draw_series(LineSeries::new([(*us, 0), (*us, top)], red.stroke_width(1)))
                .map_err(|e| e.to_string())?
                .label(format!("{name} {us:.0} µs"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 14, y)], red.stroke_width(1 + k as u32))
                });
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(s)
}
