//! The text report.

use nav_pipeline::manifest::Manifest;

use super::measure::Report;

/// Prints `report` as the table engineers read.
pub fn print_report(report: &Report, manifest: &Manifest) {
    outln!(
        "nav-node bench: {} frames, {} backbone thread(s), {} thread(s) per matrix product, model {}",
        report.frames,
        report.threads,
        report.matmul_threads,
        manifest.path.display()
    );
    outln!(
        "  frames: {}, {} pass(es); {} valid poses, {} frames rejected, {} gate rejects",
        report.source,
        report.passes,
        report.valid_poses,
        report.rejected_frames,
        report.gate_rejects
    );
    outln!(
        "  {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "stage",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "MFLOP",
        "GFLOP/s"
    );
    for s in &report.stages {
        let (mflop, rate) = if s.flops > 0 {
            (
                format!("{:.1}", s.flops as f64 / 1e6),
                format!("{:.1}", s.gflops_at_p50),
            )
        } else {
            (String::new(), String::new())
        };
        outln!(
            "  {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
            s.name,
            s.p50_us,
            s.p99_us,
            s.p999_us,
            s.max_us,
            mflop,
            rate
        );
    }
    let t = &report.total;
    outln!(
        "  {:<16} {:>8} {:>8} {:>8} {:>8}",
        "total",
        t.p50_us,
        t.p99_us,
        t.p999_us,
        t.max_us
    );
    let split = &report.refine_split;
    if split.acquisitions > 0 {
        outln!(
            "  refine on the {} acquisition(s) ({:.1} % of frames; the bench resets at each pass): \
             p50 {} µs, max {} µs; on the other frames p50 {}, p99 {}, p99.9 {}, max {} µs",
            split.acquisitions,
            100.0 * split.acquisitions as f64 / report.frames.max(1) as f64,
            split.acquisition.p50_us,
            split.acquisition.max_us,
            split.other.p50_us,
            split.other.p99_us,
            split.other.p999_us,
            split.other.max_us
        );
    }
    let spin = format!(
        "spin {} µs, then event wake-up",
        report.transport_spin_us.unwrap_or(0.0)
    );
    if report.transport.is_some() {
        let sender = match (report.transport_receiver_core, report.transport_sender_core) {
            (Some(r), Some(s)) if r == s => format!(
                "on core {s}, the receiver's (the figures include the two threads' hand-over \
                 on one core)"
            ),
            (_, Some(s)) => format!("on core {s}"),
            _ => "not pinned".to_string(),
        };
        let receiver = report
            .transport_receiver_core
            .map_or("not pinned".to_string(), |r| format!("on core {r}"));
        outln!("  transport: receiver {receiver}, sender {sender}");
    }
    for (t, how) in [
        (&report.transport, "event wake-up"),
        (&report.transport_polling, "receiver spinning"),
        (&report.transport_spin, spin.as_str()),
    ] {
        if let Some(t) = t {
            outln!(
                "  {:<16} {:>8} {:>8} {:>8} {:>8}   send → receive, {how}",
                "transport",
                t.p50_us,
                t.p99_us,
                t.p999_us,
                t.max_us
            );
        }
    }
    outln!(
        "  CPU {:.0} µs per frame (all threads), peak RSS {:.1} MiB ({:.1} MiB of it the bench's \
         frames), model files {:.2} MB",
        report.cpu_us_per_frame,
        report.peak_rss_kib as f64 / 1024.0,
        report.frames_bytes as f64 / 1048576.0,
        report.model_bytes as f64 / 1e6
    );
    if let Some(p) = &report.peak {
        outln!(
            "  backbones reach {:.1} % of the told peak of {} GFLOP/s",
            100.0 * p.backbone_fraction,
            p.peak_gflops
        );
    }
    if let Some(nodes) = &report.nodes {
        outln!("  nodes (tract's optimised graphs, zero inputs; those ≥ 2 % of their stage):");
        outln!(
            "    {:<10} {:>8} {:>6}  {:<18} {:<44} detail",
            "model",
            "p50 µs",
            "share",
            "operator",
            "node"
        );
        for n in nodes.iter().filter(|n| n.share >= 0.02) {
            outln!(
                "    {:<10} {:>8.1} {:>5.1}%  {:<18} {:<44} {}",
                n.stage,
                n.p50_us,
                100.0 * n.share,
                n.op,
                n.node,
                n.detail
            );
        }
    }
    if let Some(b) = &report.budget {
        let stages: Vec<String> = b
            .stage_fraction_p999
            .iter()
            .filter(|(_, f)| *f >= 0.001)
            .map(|(n, f)| format!("{n} {:.1} %", 100.0 * f))
            .collect();
        outln!(
            "  budget: period {:.1} ms; p99.9 per stage: {}; margin {:.0} µs ({:.0} %): {}",
            b.period_us / 1e3,
            stages.join(", "),
            b.margin_p999_us,
            100.0 * b.margin_fraction,
            if b.holds { "holds" } else { "DOES NOT HOLD" }
        );
    }
}
