//! `frame-probe`: subscribes to nav/frames, checks and hashes every frame, optionally answers
//! with a pose per frame (lockstep). Prints one line per frame:
//! `seq t_ns rgb_fnv depth_fnv` (hex), then `done N` — or `error: …` and exit code 1.
//!
//! Usage: `frame-probe --prefix P --frames N [--echo] [--timeout-s S] [--delay-ms D]
//! [--connect-late-ms L]`
//!
//! `--connect-late-ms L`: once a publisher is on the service, waits L ms before the first
//! receive, the call in which a subscriber makes its side of the connection (a node slow to
//! start, a loaded machine).

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use iceoryx2::prelude::PortFactory;
use nav_ipc::{FrameLayout, IpcConfig};
use nav_msgs::*;

struct Args {
    prefix: String,
    frames: u64,
    echo: bool,
    timeout: Duration,
    delay: Duration,
    connect_late: Option<Duration>,
}

fn args() -> anyhow::Result<Args> {
    let mut a = Args {
        prefix: String::new(),
        frames: 0,
        echo: false,
        timeout: Duration::from_secs(30),
        delay: Duration::ZERO,
        connect_late: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut val = || it.next().with_context(|| format!("{k} needs a value"));
        match k.as_str() {
            "--prefix" => a.prefix = val()?,
            "--frames" => a.frames = val()?.parse()?,
            "--echo" => a.echo = true,
            "--timeout-s" => a.timeout = Duration::from_secs_f64(val()?.parse()?),
            "--delay-ms" => a.delay = Duration::from_millis(val()?.parse()?),
            "--connect-late-ms" => {
                a.connect_late = Some(Duration::from_millis(val()?.parse()?));
            }
            other => bail!("unknown argument {other}"),
        }
    }
    Ok(a)
}

fn main() {
    if let Err(e) = run() {
        println!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    let a = args()?;
    let node = IpcConfig::with_prefix(a.prefix.clone()).node("frame-probe")?;
    let frames = nav_ipc::frames(&node)?;
    let sub = frames.subscriber_builder().create().context("subscriber")?;
    let listener = nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?;
    let (pose_pub, pose_notifier) = if a.echo {
        let p = nav_ipc::pose(&node)?
            .publisher_builder()
            .create()
            .context("pose publisher")?;
        (Some(p), Some(nav_ipc::notifier(&node, NAV_POSE_SERVICE)?))
    } else {
        (None, None)
    };
    println!("ready");
    let deadline = Instant::now() + a.timeout;
    if let Some(late) = a.connect_late {
        while frames.dynamic_config().number_of_publishers() == 0 {
            if Instant::now() > deadline {
                bail!("timed out waiting for a publisher");
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(late);
    }
    let mut got = 0u64;
    let mut last_seq: Option<u64> = None;
    while got < a.frames {
        if Instant::now() > deadline {
            bail!("timed out after {got} of {} frames", a.frames);
        }
        let Some(sample) = sub.receive().context("receive")? else {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(50));
            continue;
        };
        let h = *sample.user_header();
        let payload = sample.payload();
        check_header(&h, payload.len())?;
        if let Some(prev) = last_seq
            && h.seq != prev + 1
        {
            bail!(
                "frame seq {} follows {prev}: a frame was lost or reordered",
                h.seq
            );
        }
        last_seq = Some(h.seq);
        let rgb = &payload[h.rgb.offset as usize..][..h.rgb.byte_len() as usize];
        let depth = &payload[h.depth.offset as usize..][..h.depth.byte_len() as usize];
        println!(
            "{} {} {:016x} {:016x}",
            h.seq,
            h.t_ns,
            nav_e2e::fnv1a(rgb),
            nav_e2e::fnv1a(depth)
        );
        drop(sample);
        got += 1;
        std::thread::sleep(a.delay);
        if let (Some(p), Some(n)) = (&pose_pub, &pose_notifier) {
            let pose = PoseEstimate {
                layout_version: NAV_LAYOUT_VERSION,
                seq: h.seq,
                t_ns: h.t_ns,
                ..PoseEstimate::default()
            };
            p.send_copy(pose).context("pose send")?;
            n.notify().context("pose notify")?;
        }
    }
    println!("done {got}");
    Ok(())
}

fn check_header(h: &FrameHeader, payload_len: usize) -> anyhow::Result<()> {
    if h.layout_version != NAV_LAYOUT_VERSION {
        bail!(
            "seq {}: layout_version {} != {NAV_LAYOUT_VERSION}",
            h.seq,
            h.layout_version
        );
    }
    let expect = FrameLayout::new(h.rgb.width, h.rgb.height, h.depth.width, h.depth.height)
        .context("geometry does not fit a payload")?;
    if (h.rgb, h.depth, h.payload_len) != (expect.rgb, expect.depth, expect.payload_len) {
        bail!(
            "seq {}: planes {:?} / {:?} differ from the contract's layout {:?}",
            h.seq,
            h.rgb,
            h.depth,
            expect
        );
    }
    if h.payload_len as usize != payload_len {
        bail!(
            "seq {}: header says {} payload bytes, sample has {payload_len}",
            h.seq,
            h.payload_len
        );
    }
    if h.flags & NAV_FRAME_FLAG_SIMULATED == 0 || !(h.fx > 0.0 && h.fy > 0.0) {
        bail!(
            "seq {}: flags {:#x} fx {} fy {}",
            h.seq,
            h.flags,
            h.fx,
            h.fy
        );
    }
    Ok(())
}
