//! The live view (`sim-feeder view`, `sim-feeder hil --view`): a running node's frames, poses and
//! health served to Foxglove over a WebSocket, in the topics of [`crate::foxglove_out`] (the
//! same as `run.mcap`; the truth is not on the wire, so `/truth/pose` and `target_true` stay
//! empty).
//!
//! The view never slows the node. In lockstep and `max` pacing the feeder waits until every
//! subscriber of `nav/frames` has room (a buffer of `NAV_FRAMES_SUBSCRIBER_BUFFER` frames), so
//! the view's loop takes every sample as it comes (woken by the frames' event, at most 5 ms
//! late), copies only the newest into a buffer of its own and lets go of the sample at once; the
//! images go out at most `rate_hz` times a second, the newest frame each time, and every frame
//! not sent is counted as dropped (printed periodically and at the end). Poses and health go out
//! as they come. Sending is the Foxglove SDK's: each client has a bounded queue that drops its
//! oldest messages when the client is slow, so a slow client never blocks the loop.
//!
//! A frame whose header does not fit its payload (or the contract's formats) is counted as
//! malformed and not shown; the view never trusts the wire to index memory.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, WebSocketServer, WebSocketServerHandle};
use iceoryx2::prelude::*;
use nav_ipc::{IpcConfig, IpcError};
use nav_msgs::*;
use serde::Serialize;

use crate::camera::{CameraModel, Intrinsics};
use crate::foxglove_out::{FoxgloveOut, Images};

/// Default host of the view's WebSocket.
pub const DEFAULT_HOST: &str = "127.0.0.1";
/// Default port (Foxglove's usual one).
pub const DEFAULT_PORT: u16 = 8765;
/// Default most images per second.
pub const DEFAULT_RATE_HZ: f64 = 10.0;
/// Messages each client may have queued before its oldest are dropped.
const CLIENT_BACKLOG: usize = 64;
/// The longest the loop sleeps between two looks at its subscribers.
const POLL: Duration = Duration::from_millis(5);

/// Why the view could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The WebSocket could not listen.
    #[error(
        "cannot serve the live view on {addr}: {cause} (is another view running? pass another --port, or 0 for a free one)"
    )]
    Bind {
        /// `host:port` asked for.
        addr: String,
        /// The SDK's error.
        cause: foxglove::FoxgloveError,
    },
    /// No node serves the prefix.
    #[error(
        "no nav-node on iceoryx2 prefix {prefix:?}: {missing} not found after {waited_s:.1} s (start the node with the same prefix: NAV_IOX_PREFIX or --iox-prefix)"
    )]
    NoNode {
        /// The prefix.
        prefix: String,
        /// Services missing, comma-separated.
        missing: String,
        /// Seconds waited.
        waited_s: f64,
    },
    /// Opening the services failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Looking for the services failed.
    #[error("service `{service}`: cannot look it up")]
    Lookup {
        /// Service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: nav_ipc::IoxSource,
    },
    /// A signal or a stop came before the node's services were found.
    #[error("the view was stopped before it found the node's services")]
    Stopped,
    /// The view's thread ended without a result.
    #[error("the view's thread panicked")]
    Panicked,
}

/// Counts subscriptions (a client subscribing to a topic), for [`ViewServer::wait_for_client`].
struct Subscriptions(AtomicUsize);

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
    fn on_unsubscribe(&self, _client: Client, _channel: ChannelView) {
        let _ = self
            .0
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1));
    }
}

/// The view's WebSocket server and its channels.
pub struct ViewServer {
    handle: Option<WebSocketServerHandle>,
    out: FoxgloveOut,
    host: String,
    port: u16,
    subscriptions: Arc<Subscriptions>,
    _context: Arc<Context>,
}

impl fmt::Debug for ViewServer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ViewServer")
            .field("host", &self.host)
            .field("port", &self.port)
            .finish_non_exhaustive()
    }
}

impl ViewServer {
    /// Listens on `host:port` (0: a free port, see [`Self::port`]) and creates the channels.
    pub fn start(host: &str, port: u16) -> Result<Self, ViewError> {
        let context = Context::new();
        let subscriptions = Arc::new(Subscriptions(AtomicUsize::new(0)));
        // channels first: a client that connects at once sees every topic
        let out = FoxgloveOut::new(&context);
        let handle = WebSocketServer::new()
            .name("sim-feeder view")
            .bind(host, port)
            .context(&context)
            .message_backlog_size(CLIENT_BACKLOG)
            .listener(subscriptions.clone())
            .start_blocking()
            .map_err(|cause| ViewError::Bind {
                addr: format!("{host}:{port}"),
                cause,
            })?;
        Ok(Self {
            port: handle.port(),
            handle: Some(handle),
            out,
            host: host.to_owned(),
            subscriptions,
            _context: context,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// `ws://host:port`.
    pub fn url(&self) -> String {
        format!("ws://{}:{}", self.host, self.port)
    }

    /// The channels.
    pub fn out(&self) -> &FoxgloveOut {
        &self.out
    }

    /// Waits up to `timeout` until a client has subscribed to a topic (then a moment longer, for
    /// the rest of its subscriptions); whether one has.
    pub fn wait_for_client(&self, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.subscriptions.0.load(Ordering::SeqCst) == 0 {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(200));
        true
    }

    /// Stops the server, waiting for its tasks.
    pub fn stop(mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

/// Settings of the view's loop.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    /// Where the node's services live.
    pub ipc: IpcConfig,
    /// Most images per second.
    pub rate_hz: f64,
    /// Longest wait for the node's services to appear.
    pub wait_for_node: Duration,
    /// How often to print the counts (`None`: only at the end).
    pub report_every: Option<Duration>,
}

/// What the view did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ViewStats {
    /// Frames received.
    pub frames_received: u64,
    /// Frames whose images were sent.
    pub frames_sent: u64,
    /// Frames not sent (a newer one came, or the rate limit).
    pub frames_dropped: u64,
    /// Frames whose header does not fit the payload.
    pub frames_malformed: u64,
    /// Poses received (and sent).
    pub poses: u64,
    /// Health messages received (and sent).
    pub health: u64,
}

impl fmt::Display for ViewStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} frames received, {} sent, {} dropped (a newer frame or the rate limit), {} malformed; {} poses, {} health messages",
            self.frames_received,
            self.frames_sent,
            self.frames_dropped,
            self.frames_malformed,
            self.poses,
            self.health
        )
    }
}

type FrameSubscriber = iceoryx2::port::subscriber::Subscriber<nav_ipc::Ipc, [u8], FrameHeader>;

/// The view's iceoryx2 ports. Fields drop in order, the node last.
struct Ports {
    frames: FrameSubscriber,
    frames_listener: iceoryx2::port::listener::Listener<nav_ipc::Ipc>,
    pose: nav_ipc::PoseSubscriber,
    health: nav_ipc::HealthSubscriber,
    node: Node<nav_ipc::Ipc>,
}

impl Ports {
    /// Waits for the node's services (without creating any) and for its health publisher (not
    /// just services a feeder or a dead node left), then subscribes; `Ok(None)` when a signal or
    /// `stop` came first.
    fn open(opts: &ViewOptions, stop: &AtomicBool) -> Result<Option<Self>, ViewError> {
        let node = opts.ipc.node("sim-feeder-view")?;
        let services = [NAV_FRAMES_SERVICE, NAV_POSE_SERVICE, NAV_HEALTH_SERVICE];
        let start = Instant::now();
        let mut health_service = None;
        loop {
            let mut missing = Vec::new();
            for service in services {
                let name: ServiceName = service.try_into().map_err(|e| ViewError::Lookup {
                    service,
                    source: Box::new(e),
                })?;
                let exists = nav_ipc::Ipc::does_exist(
                    &name,
                    node.config(),
                    MessagingPattern::PublishSubscribe,
                )
                .map_err(|e| ViewError::Lookup {
                    service,
                    source: Box::new(e),
                })?;
                if !exists {
                    missing.push(service);
                }
            }
            if missing.is_empty() {
                let service = match health_service.take() {
                    Some(s) => s,
                    None => nav_ipc::health(&node)?,
                };
                if service.dynamic_config().number_of_publishers() > 0 {
                    break;
                }
                health_service = Some(service);
                missing.push("a publisher on nav/health (the node's)");
            }
            if start.elapsed() >= opts.wait_for_node {
                return Err(ViewError::NoNode {
                    prefix: node.config().global.prefix.to_string(),
                    missing: missing.join(", "),
                    waited_s: start.elapsed().as_secs_f64(),
                });
            }
            if stop.load(Ordering::SeqCst) || node.wait(Duration::from_millis(20)).is_err() {
                return Ok(None);
            }
        }
        let frames = nav_ipc::frames(&node)?
            .subscriber_builder()
            .buffer_size(NAV_FRAMES_SUBSCRIBER_BUFFER)
            .create()
            .map_err(nav_ipc::port_err(NAV_FRAMES_SERVICE, "subscriber"))?;
        let pose = nav_ipc::pose(&node)?
            .subscriber_builder()
            .create()
            .map_err(nav_ipc::port_err(NAV_POSE_SERVICE, "subscriber"))?;
        let health = nav_ipc::health(&node)?
            .subscriber_builder()
            .create()
            .map_err(nav_ipc::port_err(NAV_HEALTH_SERVICE, "subscriber"))?;
        Ok(Some(Self {
            frames,
            frames_listener: nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?,
            pose,
            health,
            node,
        }))
    }
}

/// The newest frame not yet sent, in a buffer of the view's own.
#[derive(Default)]
struct Pending {
    header: Option<FrameHeader>,
    camera: Option<CameraModel>,
    payload: Vec<u8>,
}

/// The camera a frame header describes, when its planes fit `payload_len` bytes and follow the
/// contract's formats.
fn frame_camera(h: &FrameHeader, payload_len: usize) -> Option<CameraModel> {
    let fits = |p: &ImagePlane, format: u32, bytes_per_pixel: u64| {
        p.format == format
            && p.width > 0
            && p.height > 0
            && p.stride as u64 >= p.width as u64 * bytes_per_pixel
            && p.offset as u64 + p.byte_len() <= payload_len as u64
    };
    if h.layout_version != NAV_LAYOUT_VERSION
        || !fits(&h.rgb, NAV_PIXEL_FORMAT_RGB8, 3)
        || !fits(&h.depth, NAV_PIXEL_FORMAT_DEPTH_F32, 4)
    {
        return None;
    }
    let rgb = Intrinsics {
        width: h.rgb.width,
        height: h.rgb.height,
        fx: h.fx as f64,
        fy: h.fy as f64,
        cx: h.cx as f64,
        cy: h.cy as f64,
    };
    CameraModel::with_depth_size(rgb, h.depth.width, h.depth.height).ok()
}

/// Runs the view on `server` until SIGINT/SIGTERM or `stop`; `ready` is called once it is
/// subscribed to the node's services.
pub fn run_view(
    server: &ViewServer,
    opts: &ViewOptions,
    stop: &AtomicBool,
    ready: &mut dyn FnMut(),
) -> Result<ViewStats, ViewError> {
    let Some(ports) = Ports::open(opts, stop)? else {
        return Ok(ViewStats::default());
    };
    ready();
    let out = server.out();
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz.max(1e-3));
    let mut stats = ViewStats::default();
    let mut pending = Pending::default();
    let mut last_image: Option<Instant> = None;
    let mut last_t_ns = 0u64;
    let mut last_report = (Instant::now(), stats);
    loop {
        // asked to stop: one more pass takes what has arrived (the run's last pose)
        let stopping = stop.load(Ordering::SeqCst) || ports.node.wait(Duration::ZERO).is_err();
        // every frame is taken at once; only the newest is kept
        while let Ok(Some(sample)) = ports.frames.receive() {
            stats.frames_received += 1;
            let h = *sample.user_header();
            let payload = sample.payload();
            let Some(camera) = frame_camera(&h, payload.len()) else {
                stats.frames_malformed += 1;
                continue;
            };
            if pending.header.is_some() {
                stats.frames_dropped += 1;
            }
            pending.header = Some(h);
            pending.camera = Some(camera);
            pending.payload.clear();
            pending.payload.extend_from_slice(payload);
            last_t_ns = h.t_ns;
        }
        while let Ok(Some(s)) = ports.pose.receive() {
            stats.poses += 1;
            out.log_pose(s.payload());
        }
        while let Ok(Some(s)) = ports.health.receive() {
            stats.health += 1;
            let h = s.payload();
            let at = if h.last_t_ns > 0 {
                h.last_t_ns
            } else {
                last_t_ns
            };
            out.log_health(h, at);
        }
        let due = stopping || last_image.is_none_or(|t| t.elapsed() >= period);
        if due && let (Some(h), Some(camera)) = (pending.header.take(), pending.camera.take()) {
            let plane =
                |p: &ImagePlane| &pending.payload[p.offset as usize..][..p.byte_len() as usize];
            out.log_images(&Images {
                t_ns: h.t_ns,
                camera: &camera,
                rgb: plane(&h.rgb),
                rgb_step: h.rgb.stride,
                depth_le: plane(&h.depth),
                depth_step: h.depth.stride,
            });
            stats.frames_sent += 1;
            last_image = Some(Instant::now());
        }
        if let Some(every) = opts.report_every
            && last_report.0.elapsed() >= every
        {
            if stats != last_report.1 {
                eprintln!("view: {stats}");
            }
            last_report = (Instant::now(), stats);
        }
        if stopping {
            break;
        }
        // woken by the feeder's notification of a frame; poses and health at most POLL late
        let _ = ports.frames_listener.timed_wait(|_| {}, POLL);
    }
    Ok(stats)
}

/// The view in a thread of its own (`hil --view`).
pub struct ViewThread {
    stop: Arc<AtomicBool>,
    join: std::thread::JoinHandle<Result<ViewStats, ViewError>>,
}

impl ViewThread {
    /// Starts [`run_view`] in a thread; returns once it is subscribed (or failed).
    pub fn start(server: Arc<ViewServer>, opts: ViewOptions) -> Result<Self, ViewError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let join = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("view".into())
                .spawn(move || {
                    let mut ready = || {
                        let _ = tx.send(());
                    };
                    run_view(&server, &opts, &stop, &mut ready)
                })
                .expect("spawning a thread")
        };
        let thread = Self { stop, join };
        // the sender is gone without a message when the thread ended early
        if rx.recv().is_err() {
            return Err(thread.stop().err().unwrap_or(ViewError::Stopped));
        }
        Ok(thread)
    }

    /// Stops the loop and returns what it did.
    pub fn stop(self) -> Result<ViewStats, ViewError> {
        self.stop.store(true, Ordering::SeqCst);
        self.join.join().map_err(|_| ViewError::Panicked)?
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_that_does_not_fit_its_payload_is_malformed() {
        let layout = nav_ipc::FrameLayout::new(405, 281, 203, 141).unwrap();
        let h = layout.header(3, 7, [1266.0, 1266.0, 202.0, 140.0], 0);
        let len = layout.payload_len as usize;
        let cam = frame_camera(&h, len).expect("a contract frame");
        assert_eq!((cam.rgb.width, cam.depth.height), (405, 141));
        assert!((cam.depth.fx - 1266.0 * 202.0 / 404.0).abs() < 1e-9);
        let end = (h.depth.offset as u64 + h.depth.byte_len()) as usize;
        assert!(frame_camera(&h, end).is_some());
        assert!(frame_camera(&h, end - 1).is_none(), "payload too short");
        let mut bad = h;
        bad.depth.offset = u32::MAX;
        assert!(frame_camera(&bad, len).is_none(), "plane past the end");
        let mut bad = h;
        bad.rgb.stride = 10;
        assert!(
            frame_camera(&bad, len).is_none(),
            "rows shorter than a row of pixels"
        );
        let mut bad = h;
        bad.rgb.format = NAV_PIXEL_FORMAT_DEPTH_F32;
        assert!(frame_camera(&bad, len).is_none(), "wrong format");
        let mut bad = h;
        bad.fx = f32::NAN;
        assert!(frame_camera(&bad, len).is_none(), "unusable intrinsics");
        let mut bad = h;
        bad.layout_version += 1;
        assert!(frame_camera(&bad, len).is_none(), "another layout");
    }
}
