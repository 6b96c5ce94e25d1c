//! The budget against a frame period, FLOPs from the manifest, the told peak.

use nav_pipeline::manifest::Manifest;
use serde::Serialize;

use super::measure::Report;

/// Per-frame budget against a period.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// Period, µs.
    pub period_us: f64,
    /// Per stage: its p99.9 as a fraction of the period.
    pub stage_fraction_p999: Vec<(&'static str, f64)>,
    /// Period minus the total p99.9, µs (negative: over budget).
    pub margin_p999_us: f64,
    /// Margin as a fraction of the period.
    pub margin_fraction: f64,
    /// The total p99.9 fits the period.
    pub holds: bool,
}

/// Achieved against told peak.
#[derive(Debug, Clone, Serialize)]
pub struct Peak {
    /// Told peak, GFLOP/s.
    pub peak_gflops: f64,
    /// RGB + depth backbone FLOPs over their summed medians, as a fraction of the peak.
    pub backbone_fraction: f64,
}

/// FLOPs per frame of a stage from the manifest (files named rgb, depth, recurrent).
pub fn stage_flops(m: &Manifest, stage: &str) -> u64 {
    let file = match stage {
        "rgb_backbone" => "rgb",
        "depth_backbone" => "depth",
        "recurrent" => "recurrent",
        _ => return 0,
    };
    m.files.get(file).map_or(0, |f| f.flops)
}

/// Bytes of the manifest's ONNX files.
pub fn model_bytes(m: &Manifest) -> u64 {
    let dir = m.path.parent().unwrap_or(std::path::Path::new("."));
    m.files
        .values()
        .filter_map(|f| std::fs::metadata(dir.join(&f.file)).ok())
        .map(|md| md.len())
        .sum()
}

/// The budget of `r` against `period_us`.
pub fn budget(r: &Report, period_us: f64) -> Budget {
    let margin = period_us - f64::from(r.total.p999_us);
    Budget {
        period_us,
        stage_fraction_p999: r
            .stages
            .iter()
            .map(|s| (s.name, f64::from(s.p999_us) / period_us))
            .collect(),
        margin_p999_us: margin,
        margin_fraction: margin / period_us,
        holds: margin >= 0.0,
    }
}

/// The told peak and the fraction of it the backbones reach at their median.
pub fn peak(r: &Report, peak_gflops: f64) -> Peak {
    let backbones: Vec<_> = r
        .stages
        .iter()
        .filter(|s| s.name.ends_with("_backbone"))
        .collect();
    let flops: u64 = backbones.iter().map(|s| s.flops).sum();
    let us: u32 = backbones.iter().map(|s| s.p50_us).sum();
    Peak {
        peak_gflops,
        backbone_fraction: flops as f64 / (f64::from(us.max(1)) * 1e3) / peak_gflops,
    }
}
