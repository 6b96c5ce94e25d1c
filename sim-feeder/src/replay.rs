//! Replay of frames into iceoryx2 shared memory on `nav/frames`.
//!
//! Each frame is written once, in place, into a sample loaned from the publisher's shared
//! memory (header into the user header, planes into the `[u8]` payload), sent, and announced on
//! the `nav/frames` event service. Pacing:
//! - `realtime`: the frames' exposure times drive the schedule (frame k goes out at
//!   start + t_k − t_0 on the monotonic clock); a subscriber that falls behind by more than its
//!   buffer loses the newest frame, as with a camera, and the loss is counted. The delay of each
//!   send against its schedule is the jitter reported.
//! - `max`: as fast as the slowest subscriber takes frames; nothing is lost. A subscriber makes
//!   its side of the connection to a new publisher on its first receive, and until then
//!   iceoryx2 drops a frame that does not fit its buffer instead of blocking: such a frame is
//!   sent again, from a copy, until the subscriber takes it (see `redeliver`).
//! - `lockstep`: the next frame goes out only after the pose with the same seq (and time) has
//!   arrived on `nav/pose`; no pose within the timeout is an error naming the seq.

use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

pub use nav_recording::source::{LoopedSource, RecordingSource};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut::SampleMut;
use nav_ipc::{FrameLayout, IpcConfig, IpcError};
use nav_msgs::{FrameHeader, NAV_FRAME_FLAG_SIMULATED, NAV_FRAMES_SERVICE, NAV_POSE_SERVICE};
use nav_recording::source::{
    FrameSource, FrameStamp, PlaneBuf, SourceError, check_planes, frame_layout,
};
use serde::Serialize;

use crate::progress::Progress;
use crate::recording::RecordingError;
use crate::score::Percentiles;

/// How frames are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pace {
    /// Frame timestamps drive the schedule.
    Realtime,
    /// Each frame waits for the pose of the one before.
    Lockstep,
    /// As fast as the subscribers take them.
    Max,
}

/// Replay settings.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Pacing.
    pub pace: Pace,
    /// Where the services live.
    pub ipc: IpcConfig,
    /// Lockstep: longest wait for a pose; max/lockstep: longest wait for a full subscriber.
    pub pose_timeout: Duration,
    /// Longest wait for a first subscriber before sending (zero: do not wait).
    pub wait_for_subscriber: Duration,
    /// Stop after this many frames.
    pub max_frames: Option<u64>,
    /// Realtime: the longest a frame may be due after the one before; a longer gap ends the
    /// replay with an error (a recording whose times jump would otherwise wait for ever).
    pub max_gap: Duration,
    /// No progress output.
    pub quiet: bool,
}

/// Default [`ReplayOptions::max_gap`]: 100 frame periods at 10 Hz.
pub const DEFAULT_MAX_GAP: Duration = Duration::from_secs(10);

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pace: Pace::Realtime,
            ipc: IpcConfig::default(),
            pose_timeout: Duration::from_secs(10),
            wait_for_subscriber: Duration::from_secs(10),
            max_frames: None,
            max_gap: DEFAULT_MAX_GAP,
            quiet: false,
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// Pacing used.
    pub pace: Pace,
    /// Frames sent.
    pub frames: u64,
    /// Frames no subscriber took: in realtime pacing a full buffer drops the newest; in max
    /// and lockstep pacing a frame goes to nobody only when no subscriber is there at all.
    pub undelivered: u64,
    /// Max pacing: frames sent again because they reached none of the subscribers there (one
    /// that had not yet made its side of the connection).
    pub resent: u64,
    /// Wall time from the first send to the last, s.
    pub elapsed_s: f64,
    /// Frames per second achieved.
    pub rate_hz: f64,
    /// Realtime: delay of each send against its schedule, µs.
    pub jitter_us: Option<Percentiles>,
    /// Lockstep: time from a frame's send to its pose, µs.
    pub round_trip_us: Option<Percentiles>,
    /// Stopped early by SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// Why a replay stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Opening the services failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Reading the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The source could not give a frame.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// Nobody subscribed to the frames service in time.
    #[error(
        "no subscriber on `{NAV_FRAMES_SERVICE}` after {waited_s:.1} s (is nav-node running with the same iceoryx2 prefix?)"
    )]
    NoSubscriber {
        /// Seconds waited.
        waited_s: f64,
    },
    /// Loaning shared memory failed.
    #[error("frame seq {seq}: cannot loan a {bytes}-byte sample")]
    Loan {
        /// Frame.
        seq: u64,
        /// Size asked for.
        bytes: u32,
        /// iceoryx2's error.
        #[source]
        source: nav_ipc::IoxSource,
    },
    /// Sending failed (in max/lockstep pacing: a subscriber kept its buffer full past the timeout).
    #[error("frame seq {seq}: send failed")]
    Send {
        /// Frame.
        seq: u64,
        /// iceoryx2's error.
        #[source]
        source: nav_ipc::IoxSource,
    },
    /// Max pacing: a frame reached none of the subscribers there, again and again.
    #[error(
        "max pace: frame seq {seq} reached none of the {subscribers} subscriber(s) on `{NAV_FRAMES_SERVICE}` within {waited_s:.1} s (a subscriber that never receives never connects)"
    )]
    NotTaken {
        /// Frame.
        seq: u64,
        /// Subscribers the service counted.
        subscribers: usize,
        /// Seconds it was tried.
        waited_s: f64,
    },
    /// Lockstep: no pose for the frame in time.
    #[error(
        "lockstep: no pose for frame seq {seq} (t_ns {t_ns}) within {timeout_s:.1} s; last pose received: {last}"
    )]
    PoseTimeout {
        /// Frame.
        seq: u64,
        /// Its time.
        t_ns: u64,
        /// Timeout, s.
        timeout_s: f64,
        /// Description of the last pose seen.
        last: String,
    },
    /// The peer (the node) failed while a frame waited for its pose.
    #[error("lockstep: waiting for the pose of frame seq {seq}: {message}")]
    Peer {
        /// Frame.
        seq: u64,
        /// What the hook saw.
        message: String,
    },
    /// Realtime: a frame is due too long after the one before.
    #[error(
        "realtime: frame seq {seq} (t_ns {t_ns}) is due {gap_s:.3} s after the previous frame, more than the {limit_s:.3} s allowed (--max-gap-s)"
    )]
    Gap {
        /// Frame.
        seq: u64,
        /// Its time.
        t_ns: u64,
        /// Gap to the previous frame, s.
        gap_s: f64,
        /// The limit, s.
        limit_s: f64,
    },
    /// Receiving poses failed.
    #[error("lockstep: receiving from `{NAV_POSE_SERVICE}` failed")]
    Receive(#[source] nav_ipc::IoxSource),
}

/// What a lockstep replay tells its caller and asks of it while it runs (the HIL harness
/// collects the poses and watches the node process).
pub(crate) trait ReplayHooks {
    /// A pose answering a frame arrived.
    fn on_pose(&mut self, _pose: &nav_msgs::PoseEstimate) {}
    /// Called while waiting for a pose; an error ends the replay with it (e.g. the node died).
    fn check_peer(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// Called after each send; `Ok(false)`: no answer is to be waited for (the harness killed
    /// the node after it), an error ends the replay with it.
    fn after_send(&mut self, _stamp: FrameStamp) -> Result<bool, String> {
        Ok(true)
    }
}

/// No hooks.
struct NoHooks;

impl ReplayHooks for NoHooks {}

/// Publishes every frame of `source` on `nav/frames` with the pacing of `opts`.
pub fn replay(
    source: &mut dyn FrameSource,
    opts: &ReplayOptions,
) -> Result<ReplaySummary, ReplayError> {
    replay_with(source, opts, &mut NoHooks)
}

/// [`replay`] with hooks.
pub(crate) fn replay_with(
    source: &mut dyn FrameSource,
    opts: &ReplayOptions,
    hooks: &mut dyn ReplayHooks,
) -> Result<ReplaySummary, ReplayError> {
    let (layout, intrinsics) = frame_layout(&source.camera())?;
    let ports = Ports::open(opts, layout.payload_len as usize)?;
    if !ports.await_subscriber(opts.wait_for_subscriber)? {
        return Ok(empty_summary(opts.pace, true));
    }
    let total = opts
        .max_frames
        .map_or(source.len(), |m| m.min(source.len()));
    let mut progress = Progress::new("replay", total, opts.quiet);
    let mut tally = Tally::new(opts.pace, opts.max_gap);
    // max pace: the frame being sent, to send again should it reach nobody (`redeliver`)
    let mut copy = Vec::new();
    while tally.sent < total {
        if ports.node.wait(Duration::ZERO).is_err() {
            tally.interrupted = true;
            break;
        }
        let Some((sample, stamp)) =
            fill_sample(&ports.publisher, &layout, intrinsics, tally.sent, source)?
        else {
            break;
        };
        let header = *sample.user_header();
        if opts.pace == Pace::Max {
            copy.clear();
            copy.extend_from_slice(sample.payload());
        }
        let interrupted = || ports.node.wait(Duration::ZERO).is_err();
        let Some((sent_at, delivered)) = tally.send(sample, stamp, &interrupted)? else {
            tally.interrupted = true;
            break;
        };
        if delivered == 0 && opts.pace != Pace::Realtime {
            let again = match opts.pace {
                Pace::Max => redeliver(&ports, &copy, header, opts.pose_timeout, &interrupted)?,
                _ => Redelivery::NoSubscriber,
            };
            match again {
                Redelivery::Taken => tally.resent += 1,
                Redelivery::NoSubscriber => tally.undelivered += 1,
                Redelivery::Interrupted => {
                    tally.interrupted = true;
                    break;
                }
            }
        }
        // a failed notify only costs the node a wake-up; frames are still in its buffer
        let _ = ports.notifier.notify();
        progress.inc(1);
        let answer_expected = hooks
            .after_send(stamp)
            .map_err(|message| ReplayError::Peer {
                seq: stamp.seq,
                message,
            })?;
        if let Some((sub, listener)) = ports.lockstep.as_ref().filter(|_| answer_expected) {
            match wait_for_pose(&ports.node, sub, listener, stamp, opts.pose_timeout, hooks)? {
                true => tally.round_trip.push(sent_at.elapsed().as_secs_f64() * 1e6),
                false => {
                    tally.interrupted = true;
                    break;
                }
            }
        }
    }
    progress.finish();
    Ok(tally.summary())
}

/// The publisher of frames: the header in the user header, the planes in the payload.
type FramePublisher = Publisher<nav_ipc::Ipc, [u8], FrameHeader>;

/// A frame written into shared memory, ready to send.
type FrameSample = SampleMut<nav_ipc::Ipc, [u8], FrameHeader>;

/// The ports of a replay. Fields drop in order, the node last.
struct Ports {
    /// Lockstep: the pose subscriber and the listener its notifications wake.
    lockstep: Option<(nav_ipc::PoseSubscriber, Listener<nav_ipc::Ipc>)>,
    notifier: Notifier<nav_ipc::Ipc>,
    publisher: FramePublisher,
    frames_service: nav_ipc::FramesService,
    node: Node<nav_ipc::Ipc>,
}

impl Ports {
    /// Opens the frames publisher (backpressure after the pacing), its notifier and, in
    /// lockstep, the pose subscriber.
    fn open(opts: &ReplayOptions, payload_len: usize) -> Result<Self, ReplayError> {
        let node = opts.ipc.node("sim-feeder")?;
        let frames_service = nav_ipc::frames(&node)?;
        let timeout = opts.pose_timeout;
        let mut builder = frames_service
            .publisher_builder()
            .initial_max_slice_len(payload_len)
            .allocation_strategy(AllocationStrategy::Static);
        builder = match opts.pace {
            Pace::Realtime => builder.backpressure_strategy(BackpressureStrategy::DiscardData),
            Pace::Max | Pace::Lockstep => builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                    if info.elapsed_time > timeout {
                        BackpressureAction::DiscardDataAndFail
                    } else {
                        BackpressureAction::Retry
                    }
                }),
        };
        let publisher = builder
            .create()
            .map_err(nav_ipc::port_err(NAV_FRAMES_SERVICE, "publisher"))?;
        let notifier = nav_ipc::notifier(&node, NAV_FRAMES_SERVICE)?;
        let lockstep = match opts.pace {
            Pace::Lockstep => {
                let sub = nav_ipc::pose(&node)?
                    .subscriber_builder()
                    .create()
                    .map_err(nav_ipc::port_err(NAV_POSE_SERVICE, "subscriber"))?;
                // history of an earlier run is not an answer to this one
                while let Ok(Some(_)) = sub.receive() {}
                Some((sub, nav_ipc::listener(&node, NAV_POSE_SERVICE)?))
            }
            _ => None,
        };
        Ok(Self {
            lockstep,
            notifier,
            publisher,
            frames_service,
            node,
        })
    }

    /// Waits up to `wait` (zero: not at all) for a first subscriber; `Ok(false)` when a signal
    /// came first.
    fn await_subscriber(&self, wait: Duration) -> Result<bool, ReplayError> {
        if wait.is_zero() {
            return Ok(true);
        }
        let start = Instant::now();
        while self.frames_service.dynamic_config().number_of_subscribers() == 0 {
            if start.elapsed() > wait {
                return Err(ReplayError::NoSubscriber {
                    waited_s: start.elapsed().as_secs_f64(),
                });
            }
            if self.node.wait(Duration::from_millis(10)).is_err() {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// Loans a sample for frame `seq` and has `source` write the next frame into it, in place;
/// `None` when the source has no more frames.
fn fill_sample(
    publisher: &FramePublisher,
    layout: &FrameLayout,
    intrinsics: [f32; 4],
    seq: u64,
    source: &mut dyn FrameSource,
) -> Result<Option<(FrameSample, FrameStamp)>, ReplayError> {
    let (rgb_len, depth_off, depth_len) = (
        layout.rgb.byte_len() as usize,
        layout.depth.offset as usize,
        layout.depth.byte_len() as usize,
    );
    let mut sample = publisher
        .loan_slice_uninit(layout.payload_len as usize)
        .map_err(|e| ReplayError::Loan {
            seq,
            bytes: layout.payload_len,
            source: e.into(),
        })?;
    let payload = sample.payload_mut();
    let (rgb_part, rest) = payload.split_at_mut(rgb_len);
    let (pad, rest) = rest.split_at_mut(depth_off - rgb_len);
    let (depth_part, tail) = rest.split_at_mut(depth_len);
    let (mut rgb, mut depth) = (PlaneBuf::new(rgb_part), PlaneBuf::new(depth_part));
    let Some(stamp) = source.write_next(&mut rgb, &mut depth) else {
        return Ok(None);
    };
    let stamp = stamp?;
    // `finish` initialises what the source left; a short write is an error all the same
    check_planes(
        stamp.seq,
        (rgb.finish(), rgb_len),
        (depth.finish(), depth_len),
    )?;
    pad.fill(MaybeUninit::new(0));
    tail.fill(MaybeUninit::new(0));
    *sample.user_header_mut() =
        layout.header(stamp.seq, stamp.t_ns, intrinsics, NAV_FRAME_FLAG_SIMULATED);
    // SAFETY: every byte of the payload is initialised: the planes by `PlaneBuf::finish`
    // (which zeroes whatever the source did not write), the padding just above.
    #[allow(unsafe_code)]
    let sample = unsafe { sample.assume_init() };
    Ok(Some((sample, stamp)))
}

/// What the send loop counts and measures.
struct Tally {
    pace: Pace,
    max_gap: Duration,
    previous_t_ns: Option<u64>,
    sent: u64,
    undelivered: u64,
    resent: u64,
    interrupted: bool,
    jitter: Vec<f64>,
    round_trip: Vec<f64>,
    /// Realtime: the first frame's send time and exposure time.
    schedule: Option<(Instant, u64)>,
    first_send: Option<Instant>,
    last_send: Instant,
}

impl Tally {
    fn new(pace: Pace, max_gap: Duration) -> Self {
        Self {
            pace,
            max_gap,
            previous_t_ns: None,
            sent: 0,
            undelivered: 0,
            resent: 0,
            interrupted: false,
            jitter: Vec::new(),
            round_trip: Vec::new(),
            schedule: None,
            first_send: None,
            last_send: Instant::now(),
        }
    }

    /// Sends `sample` (realtime: at its scheduled time, measuring the delay and counting a
    /// frame nobody took); returns when, and to how many subscribers, or `None` when
    /// `interrupted` said so while it waited.
    fn send(
        &mut self,
        sample: FrameSample,
        stamp: FrameStamp,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<Option<(Instant, usize)>, ReplayError> {
        let send_err = |e: iceoryx2::port::SendError| ReplayError::Send {
            seq: stamp.seq,
            source: e.into(),
        };
        let delivered;
        if self.pace == Pace::Realtime {
            let gap_ns = self
                .previous_t_ns
                .map_or(0, |p| stamp.t_ns.saturating_sub(p));
            if Duration::from_nanos(gap_ns) > self.max_gap {
                return Err(ReplayError::Gap {
                    seq: stamp.seq,
                    t_ns: stamp.t_ns,
                    gap_s: gap_ns as f64 * 1e-9,
                    limit_s: self.max_gap.as_secs_f64(),
                });
            }
            self.previous_t_ns = Some(stamp.t_ns);
            let (t0_instant, t0_ns) = *self.schedule.get_or_insert((Instant::now(), stamp.t_ns));
            // every gap is bounded above, so the schedule stays within reach of an Instant
            let due = t0_instant + Duration::from_nanos(stamp.t_ns.saturating_sub(t0_ns));
            if !sleep_until(due, interrupted) {
                return Ok(None);
            }
            delivered = sample.send().map_err(send_err)?;
            self.jitter
                .push(Instant::now().saturating_duration_since(due).as_secs_f64() * 1e6);
            if delivered == 0 {
                self.undelivered += 1;
            }
        } else {
            delivered = sample.send().map_err(send_err)?;
        }
        let sent_at = Instant::now();
        self.first_send.get_or_insert(sent_at);
        self.last_send = sent_at;
        self.sent += 1;
        Ok(Some((sent_at, delivered)))
    }

    fn summary(mut self) -> ReplaySummary {
        let elapsed_s = self
            .first_send
            .map_or(0.0, |f| (self.last_send - f).as_secs_f64());
        ReplaySummary {
            pace: self.pace,
            frames: self.sent,
            undelivered: self.undelivered,
            resent: self.resent,
            elapsed_s,
            rate_hz: if elapsed_s > 0.0 {
                (self.sent.saturating_sub(1)) as f64 / elapsed_s
            } else {
                0.0
            },
            jitter_us: Percentiles::of(&mut self.jitter),
            round_trip_us: Percentiles::of(&mut self.round_trip),
            interrupted: self.interrupted,
        }
    }
}

fn empty_summary(pace: Pace, interrupted: bool) -> ReplaySummary {
    ReplaySummary {
        pace,
        frames: 0,
        undelivered: 0,
        resent: 0,
        elapsed_s: 0.0,
        rate_hz: 0.0,
        jitter_us: None,
        round_trip_us: None,
        interrupted,
    }
}

/// Sleeps until shortly before `due`, then yields until it passes (the kernel's sleep
/// overshoots by tens of µs; the final stretch is short enough not to hog a core). Sleeps in
/// slices of at most 100 ms, asking `interrupted` between them: `false` when it said so.
fn sleep_until(due: Instant, interrupted: &dyn Fn() -> bool) -> bool {
    const SPIN: Duration = Duration::from_micros(300);
    const SLICE: Duration = Duration::from_millis(100);
    loop {
        let now = Instant::now();
        if now >= due {
            return true;
        }
        let left = due - now;
        if left > SPIN {
            std::thread::sleep((left - SPIN).min(SLICE));
            if left > SLICE && interrupted() {
                return false;
            }
        } else {
            std::thread::yield_now();
        }
    }
}

/// What became of a frame, sent at max pace, that reached no subscriber.
enum Redelivery {
    /// Sent again, and a subscriber took it.
    Taken,
    /// No subscriber is there: the frame is undelivered, as in realtime pacing.
    NoSubscriber,
    /// A signal came first.
    Interrupted,
}

/// Max pace: sends a frame (`payload` and `header`, copied before its first send) that reached
/// none of the subscribers there again, every millisecond, until one takes it. A subscriber
/// makes its side of the connection to a new publisher on its first receive; until then
/// iceoryx2 keeps what fits the subscriber's buffer and drops the rest rather than block, so a
/// subscriber slow to start (a node still loading its models, a loaded machine) would lose
/// frames otherwise. One that takes none within `timeout` is an error naming the frame.
fn redeliver(
    ports: &Ports,
    payload: &[u8],
    header: FrameHeader,
    timeout: Duration,
    interrupted: &dyn Fn() -> bool,
) -> Result<Redelivery, ReplayError> {
    let start = Instant::now();
    loop {
        let subscribers = ports
            .frames_service
            .dynamic_config()
            .number_of_subscribers();
        if subscribers == 0 {
            return Ok(Redelivery::NoSubscriber);
        }
        if start.elapsed() > timeout {
            return Err(ReplayError::NotTaken {
                seq: header.seq,
                subscribers,
                waited_s: start.elapsed().as_secs_f64(),
            });
        }
        // the subscriber connects when it next receives: wake it, give it the time
        let _ = ports.notifier.notify();
        if !sleep_until(Instant::now() + Duration::from_millis(1), interrupted) || interrupted() {
            return Ok(Redelivery::Interrupted);
        }
        let sample = ports
            .publisher
            .loan_slice_uninit(payload.len())
            .map_err(|e| ReplayError::Loan {
                seq: header.seq,
                bytes: header.payload_len,
                source: e.into(),
            })?;
        let mut sample = sample.write_from_slice(payload);
        *sample.user_header_mut() = header;
        let delivered = sample.send().map_err(|e| ReplayError::Send {
            seq: header.seq,
            source: e.into(),
        })?;
        if delivered > 0 {
            return Ok(Redelivery::Taken);
        }
    }
}

/// Waits for the pose answering `stamp`; `Ok(false)` when interrupted by a signal.
fn wait_for_pose(
    node: &Node<nav_ipc::Ipc>,
    sub: &nav_ipc::PoseSubscriber,
    listener: &Listener<nav_ipc::Ipc>,
    stamp: FrameStamp,
    timeout: Duration,
    hooks: &mut dyn ReplayHooks,
) -> Result<bool, ReplayError> {
    let deadline = Instant::now() + timeout;
    let mut last: Option<(u64, u64)> = None;
    loop {
        while let Some(s) = sub.receive().map_err(|e| ReplayError::Receive(e.into()))? {
            let p = s.payload();
            last = Some((p.seq, p.t_ns));
            if p.seq == stamp.seq && p.t_ns == stamp.t_ns {
                hooks.on_pose(p);
                return Ok(true);
            }
        }
        hooks.check_peer().map_err(|message| ReplayError::Peer {
            seq: stamp.seq,
            message,
        })?;
        let now = Instant::now();
        if now >= deadline {
            return Err(ReplayError::PoseTimeout {
                seq: stamp.seq,
                t_ns: stamp.t_ns,
                timeout_s: timeout.as_secs_f64(),
                last: last.map_or("none".into(), |(s, t)| format!("seq {s} t_ns {t}")),
            });
        }
        // woken by the node's notification; the short cap also serves publishers that do not notify
        let _ = listener.timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(20)));
        if node.wait(Duration::ZERO).is_err() {
            return Ok(false);
        }
    }
}
