//! `--transport`: frames over iceoryx2 between two threads, send → receive.

use std::time::{Duration, Instant};

use nav_ipc::IpcConfig;
use nav_msgs::*;

use super::frames::FrameSet;
use super::measure::{Total, total};
use crate::config::Config;
use crate::sys::monotonic_ns;
use nav_pipeline::inference::pin_current_thread;

/// How the receiver waits for the next frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wake {
    /// Woken by the frames event, as the node is by default.
    Event,
    /// Spinning on the subscriber: the shared-memory hand-off alone.
    Poll,
    /// Polling the subscriber this long first, then the event: the node with `[timing] spin_us`.
    SpinThenEvent(Duration),
}

/// µs from a frame's send time to now.
fn since_us(t_ns: u64) -> u32 {
    (monotonic_ns().saturating_sub(t_ns) / 1000) as u32
}

/// Send → receive latency of default-geometry frames between two threads over iceoryx2, the
/// receiver (the calling thread, on its core) waiting as `wake` says, the sender pinned to
/// `sender_core` when given. The sender sends one frame every 2 ms.
pub fn transport(
    cfg: &Config,
    frames: usize,
    wake: Wake,
    sender_core: Option<usize>,
) -> anyhow::Result<Total> {
    fn fail(what: &str, e: impl std::error::Error + Send + Sync + 'static) -> anyhow::Error {
        anyhow::Error::new(e).context(format!("transport bench: {what} on `{NAV_FRAMES_SERVICE}`"))
    }
    // the sender paces one frame per 2 ms; the receiver waits that long and 10 s more
    const GAP: Duration = Duration::from_millis(2);
    let sent = frames + 10;
    let wait = GAP * sent as u32 + Duration::from_secs(10);
    let tag = match wake {
        Wake::Event => 0,
        Wake::Poll => 1,
        Wake::SpinThenEvent(_) => 2,
    };
    let ipc = IpcConfig::with_prefix(format!("nav_bench_{}_{tag}", std::process::id()));
    let set = FrameSet::synthetic(cfg, 1)?;
    let (h0, payload) = set.frames[0].clone();
    let node = ipc.node("nav-bench")?;
    let service = nav_ipc::frames(&node)?;
    let sub = service
        .subscriber_builder()
        .create()
        .map_err(|e| fail("subscriber", e))?;
    let listener = nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?;
    let ipc2 = ipc.clone();
    let sender = std::thread::spawn(move || -> anyhow::Result<()> {
        if let Some(c) = sender_core {
            anyhow::ensure!(
                pin_current_thread(c),
                "transport bench: cannot pin the sender to core {c} (--sender-core; this \
                 machine has {} cores)",
                std::thread::available_parallelism().map_or(0, |n| n.get())
            );
        }
        let node = ipc2.node("nav-bench-pub")?;
        let service = nav_ipc::frames(&node)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(payload.len())
            .create()
            .map_err(|e| fail("publisher", e))?;
        let notifier = nav_ipc::notifier(&node, NAV_FRAMES_SERVICE)?;
        std::thread::sleep(Duration::from_millis(50));
        for i in 0..sent {
            let s = publisher
                .loan_slice_uninit(payload.len())
                .map_err(|e| fail("loan", e))?;
            let mut s = s.write_from_slice(&payload);
            let mut h = h0;
            h.seq = i as u64;
            // the send time travels as the frame time (bench only): send → receive
            h.t_ns = monotonic_ns();
            *s.user_header_mut() = h;
            s.send().map_err(|e| fail("send", e))?;
            notifier.notify().map_err(|e| fail("notify", e))?;
            std::thread::sleep(GAP);
        }
        Ok(())
    });
    let mut lat = Vec::with_capacity(sent);
    let deadline = Instant::now() + wait;
    while lat.len() < sent && Instant::now() < deadline {
        match wake {
            Wake::Poll => std::hint::spin_loop(),
            Wake::Event => {
                let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
            }
            Wake::SpinThenEvent(spin) => {
                // as the node's loop: poll for the spin, then wait for the event
                let until = Instant::now() + spin;
                let mut came = false;
                while Instant::now() < until {
                    if let Some(s) = sub.receive().map_err(|e| fail("receive", e))? {
                        lat.push(since_us(s.user_header().t_ns));
                        came = true;
                        break;
                    }
                    std::hint::spin_loop();
                }
                if !came {
                    let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
                }
            }
        }
        // a sender that has stopped has put everything it sent in the queue: once that is
        // taken, do not wait out the deadline for one that stopped early (its error is
        // returned below)
        let stopped = sender.is_finished();
        while let Some(s) = sub.receive().map_err(|e| fail("receive", e))? {
            lat.push(since_us(s.user_header().t_ns));
        }
        if let Wake::SpinThenEvent(_) = wake {
            // after the frame, as the node does: the events of frames taken by the spin
            let _ = listener.try_wait(|_| {});
        }
        if stopped {
            break;
        }
    }
    sender
        .join()
        .map_err(|_| anyhow::anyhow!("sender thread panicked"))??;
    // every frame sent must arrive: a bench over part of them would hide the loss
    anyhow::ensure!(
        lat.len() == sent,
        "transport bench: {} of {sent} frames received on `{NAV_FRAMES_SERVICE}` within {} s",
        lat.len(),
        wait.as_secs()
    );
    let lat = lat.split_off(10);
    Ok(total(&lat))
}
