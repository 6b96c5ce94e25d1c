//! Replay of frames into iceoryx2 shared memory on `nav/frames`.
//!
//! Each frame is written once, in place, into a sample loaned from the publisher's shared
//! memory (header into the user header, planes into the `[u8]` payload), sent, and announced on
//! the `nav/frames` event service. Pacing:
//! - `realtime`: the frames' exposure times drive the schedule (frame k goes out at
//!   start + t_k − t_0 on the monotonic clock); a subscriber that falls behind by more than its
//!   buffer loses the newest frame, as with a camera, and the loss is counted. The delay of each
//!   send against its schedule is the jitter reported.
//! - `max`: as fast as the slowest subscriber takes frames; nothing is lost.
//! - `lockstep`: the next frame goes out only after the pose with the same seq (and time) has
//!   arrived on `nav/pose`; no pose within the timeout is an error naming the seq.

use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::prelude::*;
use nav_ipc::{FrameLayout, IpcConfig, IpcError};
use nav_msgs::{FrameHeader, NAV_FRAME_FLAG_SIMULATED, NAV_FRAMES_SERVICE, NAV_POSE_SERVICE};

use crate::camera::CameraModel;
use crate::progress::Progress;
use crate::recording::{FrameIter, Recording, RecordingError};
use crate::stats::{Percentiles, percentiles};

/// How frames are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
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
    /// No progress output.
    pub quiet: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pace: Pace::Realtime,
            ipc: IpcConfig::default(),
            pose_timeout: Duration::from_secs(10),
            wait_for_subscriber: Duration::from_secs(10),
            max_frames: None,
            quiet: false,
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReplaySummary {
    /// Pacing used.
    pub pace: Pace,
    /// Frames sent.
    pub frames: u64,
    /// Frames no subscriber took (realtime pacing only; a full buffer drops the newest).
    pub undelivered: u64,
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
    /// The camera's frames do not fit a payload.
    #[error("camera {0}x{1} with depth {2}x{3} does not fit a frame payload")]
    Geometry(u32, u32, u32, u32),
    /// Nobody subscribed to the frames service in time.
    #[error(
        "no subscriber on `{NAV_FRAMES_SERVICE}` after {waited_s:.1} s (is nav-node running with the same iceoryx2 prefix?)"
    )]
    NoSubscriber {
        /// Seconds waited.
        waited_s: f64,
    },
    /// Loaning shared memory failed.
    #[error("frame seq {seq}: cannot loan a {bytes}-byte sample: {message}")]
    Loan {
        /// Frame.
        seq: u64,
        /// Size asked for.
        bytes: u32,
        /// Cause.
        message: String,
    },
    /// Sending failed (in max/lockstep pacing: a subscriber kept its buffer full past the timeout).
    #[error("frame seq {seq}: send failed: {message}")]
    Send {
        /// Frame.
        seq: u64,
        /// Cause.
        message: String,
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
    /// Receiving poses failed.
    #[error("lockstep: receiving from `{NAV_POSE_SERVICE}` failed: {0}")]
    Receive(String),
}

/// Time and sequence number of a frame a source produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameStamp {
    /// Sequence number.
    pub seq: u64,
    /// Exposure time, ns.
    pub t_ns: u64,
}

/// Something that produces frames to publish: a recording, or a renderer.
pub trait FrameSource {
    /// Camera of the frames.
    fn camera(&self) -> CameraModel;
    /// Frames it will produce (an upper bound for progress).
    fn len(&self) -> u64;
    /// True when it produces no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes the next frame's RGB (W × H × 3 bytes) and depth (W_d × H_d little-endian f32)
    /// into the destination slices, every byte; `None` after the last frame.
    fn write_next(
        &mut self,
        rgb: &mut [MaybeUninit<u8>],
        depth_le: &mut [MaybeUninit<u8>],
    ) -> Option<Result<FrameStamp, ReplayError>>;
}

/// Copies `src` into the front of uninitialised `dst`.
pub fn write_bytes(dst: &mut [MaybeUninit<u8>], src: &[u8]) {
    assert!(
        dst.len() >= src.len(),
        "destination {} < source {}",
        dst.len(),
        src.len()
    );
    // SAFETY: dst has room for src (checked), the regions cannot overlap (dst is exclusively
    // borrowed), and writing initialises the MaybeUninit bytes.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len()) }
}

/// Frames of a recording, in order, seq = index in the recording.
pub struct RecordingSource<'a> {
    camera: CameraModel,
    frames: u64,
    iter: FrameIter<'a>,
}

impl<'a> RecordingSource<'a> {
    /// A source over `recording`.
    pub fn new(recording: &'a Recording) -> Result<Self, RecordingError> {
        Ok(Self {
            camera: *recording.camera(),
            frames: recording.frame_count(),
            iter: recording.frames()?,
        })
    }
}

impl FrameSource for RecordingSource<'_> {
    fn camera(&self) -> CameraModel {
        self.camera
    }

    fn len(&self) -> u64 {
        self.frames
    }

    fn write_next(
        &mut self,
        rgb: &mut [MaybeUninit<u8>],
        depth_le: &mut [MaybeUninit<u8>],
    ) -> Option<Result<FrameStamp, ReplayError>> {
        Some(self.iter.next()?.map_err(ReplayError::from).map(|f| {
            write_bytes(rgb, f.rgb);
            write_bytes(depth_le, f.depth_le);
            FrameStamp {
                seq: f.index,
                t_ns: f.t_ns,
            }
        }))
    }
}

/// The payload layout and the header intrinsics `[fx, fy, cx, cy]` of frames from `cam`.
pub fn frame_layout(cam: &CameraModel) -> Result<(FrameLayout, [f32; 4]), ReplayError> {
    let layout = FrameLayout::new(
        cam.rgb.width,
        cam.rgb.height,
        cam.depth.width,
        cam.depth.height,
    )
    .ok_or(ReplayError::Geometry(
        cam.rgb.width,
        cam.rgb.height,
        cam.depth.width,
        cam.depth.height,
    ))?;
    let intrinsics = [
        cam.rgb.fx as f32,
        cam.rgb.fy as f32,
        cam.rgb.cx as f32,
        cam.rgb.cy as f32,
    ];
    Ok((layout, intrinsics))
}

/// The next frame of `source` as a node receives it, owned: the header replay would send and
/// the payload (planes at the layout's offsets, padding zero). For offline users of frames
/// (`nav-node bench`, tests); `None` after the last frame.
pub fn next_owned_frame(
    source: &mut dyn FrameSource,
) -> Option<Result<(FrameHeader, Vec<u8>), ReplayError>> {
    let (layout, intrinsics) = match frame_layout(&source.camera()) {
        Ok(l) => l,
        Err(e) => return Some(Err(e)),
    };
    let mut payload = vec![0u8; layout.payload_len as usize];
    let (rgb_len, depth_off, depth_len) = (
        layout.rgb.byte_len() as usize,
        layout.depth.offset as usize,
        layout.depth.byte_len() as usize,
    );
    let (rgb_part, rest) = payload.split_at_mut(rgb_len);
    let depth_part = &mut rest[depth_off - rgb_len..depth_off - rgb_len + depth_len];
    // SAFETY: `[u8]` and `[MaybeUninit<u8>]` have the same layout; the bytes are initialised
    // and a source only ever writes initialised bytes (it writes frame data into them).
    let (rgb_part, depth_part) = unsafe {
        (
            &mut *(rgb_part as *mut [u8] as *mut [MaybeUninit<u8>]),
            &mut *(depth_part as *mut [u8] as *mut [MaybeUninit<u8>]),
        )
    };
    let stamp = match source.write_next(rgb_part, depth_part)? {
        Ok(s) => s,
        Err(e) => return Some(Err(e)),
    };
    let header = layout.header(stamp.seq, stamp.t_ns, intrinsics, NAV_FRAME_FLAG_SIMULATED);
    Some(Ok((header, payload)))
}

/// What a lockstep replay tells its caller and asks of it while it runs (the HIL harness
/// collects the poses and watches the node process).
pub trait ReplayHooks {
    /// A pose answering a frame arrived.
    fn on_pose(&mut self, _pose: &nav_msgs::PoseEstimate) {}
    /// Called while waiting for a pose; an error ends the replay with it (e.g. the node died).
    fn check_peer(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// No hooks.
pub struct NoHooks;

impl ReplayHooks for NoHooks {}

/// Publishes every frame of `source` on `nav/frames` with the pacing of `opts`.
pub fn replay(
    source: &mut dyn FrameSource,
    opts: &ReplayOptions,
) -> Result<ReplaySummary, ReplayError> {
    replay_with(source, opts, &mut NoHooks)
}

/// [`replay`] with hooks.
pub fn replay_with(
    source: &mut dyn FrameSource,
    opts: &ReplayOptions,
    hooks: &mut dyn ReplayHooks,
) -> Result<ReplaySummary, ReplayError> {
    let (layout, intrinsics) = frame_layout(&source.camera())?;
    let node = opts.ipc.node("sim-feeder")?;
    let frames_service = nav_ipc::frames(&node)?;
    let timeout = opts.pose_timeout;
    let mut builder = frames_service
        .publisher_builder()
        .initial_max_slice_len(layout.payload_len as usize)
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
        .map_err(|e| nav_ipc::port_err(NAV_FRAMES_SERVICE, "publisher")(&e))?;
    let notifier = nav_ipc::notifier(&node, NAV_FRAMES_SERVICE)?;
    let lockstep = match opts.pace {
        Pace::Lockstep => {
            let sub = nav_ipc::pose(&node)?
                .subscriber_builder()
                .create()
                .map_err(|e| nav_ipc::port_err(NAV_POSE_SERVICE, "subscriber")(&e))?;
            // history of an earlier run is not an answer to this one
            while let Ok(Some(_)) = sub.receive() {}
            Some((sub, nav_ipc::listener(&node, NAV_POSE_SERVICE)?))
        }
        _ => None,
    };

    if !opts.wait_for_subscriber.is_zero() {
        let start = Instant::now();
        while frames_service.dynamic_config().number_of_subscribers() == 0 {
            if start.elapsed() > opts.wait_for_subscriber {
                return Err(ReplayError::NoSubscriber {
                    waited_s: start.elapsed().as_secs_f64(),
                });
            }
            if node.wait(Duration::from_millis(10)).is_err() {
                return Ok(empty_summary(opts.pace, true));
            }
        }
    }

    let total = opts
        .max_frames
        .map_or(source.len(), |m| m.min(source.len()));
    let mut progress = Progress::new("replay", total, opts.quiet);
    let mut jitter = Vec::new();
    let mut round_trip = Vec::new();
    let (mut sent, mut undelivered, mut interrupted) = (0u64, 0u64, false);
    let mut schedule: Option<(Instant, u64)> = None;
    let mut first_send = None;
    let mut last_send = Instant::now();
    let (rgb_len, depth_off, depth_len) = (
        layout.rgb.byte_len() as usize,
        layout.depth.offset as usize,
        layout.depth.byte_len() as usize,
    );
    while sent < total {
        if node.wait(Duration::ZERO).is_err() {
            interrupted = true;
            break;
        }
        let mut sample = publisher
            .loan_slice_uninit(layout.payload_len as usize)
            .map_err(|e| ReplayError::Loan {
                seq: sent,
                bytes: layout.payload_len,
                message: format!("{e:?}"),
            })?;
        let payload = sample.payload_mut();
        let (rgb_part, rest) = payload.split_at_mut(rgb_len);
        let (pad, rest) = rest.split_at_mut(depth_off - rgb_len);
        let (depth_part, tail) = rest.split_at_mut(depth_len);
        let Some(stamp) = source.write_next(rgb_part, depth_part) else {
            break;
        };
        let stamp = stamp?;
        pad.fill(MaybeUninit::new(0));
        tail.fill(MaybeUninit::new(0));
        *sample.user_header_mut() =
            layout.header(stamp.seq, stamp.t_ns, intrinsics, NAV_FRAME_FLAG_SIMULATED);
        // SAFETY: every byte of the payload was written above (planes by the source, padding here).
        let sample = unsafe { sample.assume_init() };

        if opts.pace == Pace::Realtime {
            let (t0_instant, t0_ns) = *schedule.get_or_insert((Instant::now(), stamp.t_ns));
            let due = t0_instant + Duration::from_nanos(stamp.t_ns.saturating_sub(t0_ns));
            sleep_until(due);
            let delivered = sample.send().map_err(|e| ReplayError::Send {
                seq: stamp.seq,
                message: format!("{e:?}"),
            })?;
            jitter.push(Instant::now().saturating_duration_since(due).as_secs_f64() * 1e6);
            if delivered == 0 {
                undelivered += 1;
            }
        } else {
            sample.send().map_err(|e| ReplayError::Send {
                seq: stamp.seq,
                message: format!("{e:?}"),
            })?;
        }
        let sent_at = Instant::now();
        first_send.get_or_insert(sent_at);
        last_send = sent_at;
        // a failed notify only costs the node a wake-up; frames are still in its buffer
        let _ = notifier.notify();
        sent += 1;
        progress.inc(1);

        if let Some((sub, listener)) = &lockstep {
            match wait_for_pose(&node, sub, listener, stamp, timeout, hooks)? {
                true => round_trip.push(sent_at.elapsed().as_secs_f64() * 1e6),
                false => {
                    interrupted = true;
                    break;
                }
            }
        }
    }
    progress.finish();
    let elapsed_s = first_send.map_or(0.0, |f| (last_send - f).as_secs_f64());
    Ok(ReplaySummary {
        pace: opts.pace,
        frames: sent,
        undelivered,
        elapsed_s,
        rate_hz: if elapsed_s > 0.0 {
            (sent.saturating_sub(1)) as f64 / elapsed_s
        } else {
            0.0
        },
        jitter_us: percentiles(&mut jitter),
        round_trip_us: percentiles(&mut round_trip),
        interrupted,
    })
}

fn empty_summary(pace: Pace, interrupted: bool) -> ReplaySummary {
    ReplaySummary {
        pace,
        frames: 0,
        undelivered: 0,
        elapsed_s: 0.0,
        rate_hz: 0.0,
        jitter_us: None,
        round_trip_us: None,
        interrupted,
    }
}

/// Sleeps until shortly before `due`, then yields until it passes (the kernel's sleep
/// overshoots by tens of µs; the final stretch is short enough not to hog a core).
fn sleep_until(due: Instant) {
    const SPIN: Duration = Duration::from_micros(300);
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        let left = due - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::thread::yield_now();
        }
    }
}

/// Waits for the pose answering `stamp`; `Ok(false)` when interrupted by a signal.
fn wait_for_pose(
    node: &Node<nav_ipc::Ipc>,
    sub: &iceoryx2::port::subscriber::Subscriber<nav_ipc::Ipc, nav_msgs::PoseEstimate, ()>,
    listener: &iceoryx2::port::listener::Listener<nav_ipc::Ipc>,
    stamp: FrameStamp,
    timeout: Duration,
    hooks: &mut dyn ReplayHooks,
) -> Result<bool, ReplayError> {
    let deadline = Instant::now() + timeout;
    let mut last: Option<(u64, u64)> = None;
    loop {
        while let Some(s) = sub
            .receive()
            .map_err(|e| ReplayError::Receive(format!("{e:?}")))?
        {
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
