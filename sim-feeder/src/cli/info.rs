//! `sim-feeder info`: what a recording holds, optionally checked frame by frame.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use sim_feeder::recording::Recording;

#[derive(Args)]
pub(super) struct InfoArgs {
    /// Recording.
    recording: PathBuf,
    /// Also check the whole file: every CRC it carries (chunks, data section, summary), the
    /// record framing, and every frame (prints first and last times).
    #[arg(long)]
    verify: bool,
}

pub(super) fn run(a: InfoArgs) -> anyhow::Result<ExitCode> {
    let rec = Recording::open(&a.recording)?;
    let i = rec.info();
    let c = rec.camera();
    outln!("recording  {}", a.recording.display());
    outln!("frames     {}", rec.frame_count());
    outln!("source     {} `{}` seed {}", i.source, i.scenario, i.seed);
    outln!("rate       {} Hz", i.rate_hz);
    outln!("background {}", i.background);
    outln!("sun        {:?}", i.sun_dir);
    outln!("target     {}", i.target);
    outln!(
        "camera     rgb {}x{} fx {:.2} fy {:.2} cx {:.2} cy {:.2}; depth {}x{} ({:.1} deg horizontal)",
        c.rgb.width,
        c.rgb.height,
        c.rgb.fx,
        c.rgb.fy,
        c.rgb.cx,
        c.rgb.cy,
        c.depth.width,
        c.depth.height,
        c.rgb.hfov_deg()
    );
    for (k, v) in &i.extra {
        outln!("{k:<10} {v}");
    }
    if a.verify {
        verify(&rec)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Checks the CRCs and framing, then reads every frame; an error when the count differs from
/// the summary's.
fn verify(rec: &Recording) -> anyhow::Result<()> {
    let integrity = rec.verify_integrity()?;
    let said = |checked: bool| if checked { "matches" } else { "not stored" };
    outln!(
        "integrity  {} messages; chunk CRCs match; data-section CRC {}; summary CRC {}",
        integrity.messages,
        said(integrity.data_crc_checked),
        said(integrity.summary_crc_checked)
    );
    let (mut n, mut first, mut last, mut truth) = (0u64, None, 0u64, 0u64);
    for f in rec.frames()? {
        let f = f?;
        n += 1;
        first.get_or_insert(f.t_ns);
        last = f.t_ns;
        truth += f.truth.is_some() as u64;
    }
    outln!(
        "verified   {n} frames, {truth} with truth, t {} .. {} ns",
        first.unwrap_or(0),
        last
    );
    if n != rec.frame_count() {
        bail!(
            "summary says {} frames but {n} were read",
            rec.frame_count()
        );
    }
    Ok(())
}
