//! The node loop: iceoryx2 in, the [`NodeTask`], iceoryx2 out. Event-driven (a WaitSet on the
//! frames and command events, an interval for health); no busy spin.

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use nav_ipc::{IpcConfig, IpcError};
use nav_msgs::*;
use nav_pipeline::Pipeline;

use super::NodeTask;
use crate::config::{Config, Pacing};
use crate::sys::monotonic_ns;

/// An iceoryx2 error, kept as the source of ours.
type IoxSource = Box<dyn std::error::Error + Send + Sync>;

/// Why the node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Opening services failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The WaitSet failed.
    #[error("waitset: {what}")]
    WaitSet {
        /// What was being done.
        what: &'static str,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
    /// Publishing failed.
    #[error("{service}: cannot publish")]
    Publish {
        /// Service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
    /// Inference failed (tract).
    #[error(transparent)]
    Model(#[from] nav_pipeline::inference::ModelError),
}

fn waitset_err(what: &'static str) -> impl Fn(IoxSource) -> NodeError {
    move |source| NodeError::WaitSet { what, source }
}

fn publish_err(service: &'static str) -> impl Fn(IoxSource) -> NodeError {
    move |source| NodeError::Publish { service, source }
}

/// The iceoryx2 configuration for `cfg`, environment overriding the file.
pub fn ipc_config(cfg: &Config) -> IpcConfig {
    let env = IpcConfig::from_env();
    let nonempty = |s: &str| (!s.is_empty()).then(|| s.to_owned());
    IpcConfig {
        prefix: env.prefix.or(nonempty(&cfg.services.iox_prefix)),
        config_file: env
            .config_file
            .or(nonempty(&cfg.services.iox_config).map(Into::into)),
    }
}

/// [`ipc_config`], checked (`run` and `check` both refuse what iceoryx2 would): the error
/// names the setting it came from, the environment variable or the config key.
pub fn checked_ipc_config(cfg: &Config) -> anyhow::Result<IpcConfig> {
    let ipc = ipc_config(cfg);
    ipc.validate().map_err(|e| {
        let from_env = |var: &str| std::env::var(var).is_ok_and(|v| !v.is_empty());
        let source = match &e {
            nav_ipc::IpcError::Prefix(_) if from_env("NAV_IOX_PREFIX") => "NAV_IOX_PREFIX",
            nav_ipc::IpcError::Prefix(_) => "services.iox_prefix",
            _ if from_env("NAV_IOX_CONFIG") => "NAV_IOX_CONFIG",
            _ => "services.iox_config",
        };
        anyhow::Error::new(e).context(format!("config {}: {source}", cfg.path.display()))
    })?;
    Ok(ipc)
}

type Frames = iceoryx2::port::subscriber::Subscriber<nav_ipc::Ipc, [u8], FrameHeader>;
type FrameSample = iceoryx2::sample::Sample<nav_ipc::Ipc, [u8], FrameHeader>;
type Server = iceoryx2::port::server::Server<nav_ipc::Ipc, CommandRequest, (), CommandResponse, ()>;

/// The node's ports on its four services.
struct Ports {
    frames: Frames,
    frames_listener: iceoryx2::port::listener::Listener<nav_ipc::Ipc>,
    pose: Publisher<nav_ipc::Ipc, PoseEstimate, ()>,
    pose_notifier: iceoryx2::port::notifier::Notifier<nav_ipc::Ipc>,
    health: Publisher<nav_ipc::Ipc, NodeHealth, ()>,
    health_notifier: iceoryx2::port::notifier::Notifier<nav_ipc::Ipc>,
    server: Server,
    command_listener: iceoryx2::port::listener::Listener<nav_ipc::Ipc>,
}

impl Ports {
    fn open(node: &Node<nav_ipc::Ipc>, prefix: Option<&str>) -> Result<Self, IpcError> {
        let frames = nav_ipc::frames(node)?
            .subscriber_builder()
            .buffer_size(NAV_FRAMES_SUBSCRIBER_BUFFER)
            .create()
            .map_err(nav_ipc::port_err(NAV_FRAMES_SERVICE, "subscriber"))?;
        let pose_service = nav_ipc::pose(node)?;
        // one node per prefix: the pose service has room for one publisher
        if pose_service.dynamic_config().number_of_publishers() > 0 {
            return Err(IpcError::AlreadyServed {
                service: NAV_POSE_SERVICE,
                prefix: prefix.map(str::to_owned),
            });
        }
        let pose = pose_service
            .publisher_builder()
            .create()
            .map_err(nav_ipc::port_err(NAV_POSE_SERVICE, "publisher"))?;
        let health = nav_ipc::health(node)?
            .publisher_builder()
            .create()
            .map_err(nav_ipc::port_err(NAV_HEALTH_SERVICE, "publisher"))?;
        let server = nav_ipc::command(node)?
            .server_builder()
            .create()
            .map_err(nav_ipc::port_err(NAV_COMMAND_SERVICE, "server"))?;
        Ok(Self {
            frames,
            frames_listener: nav_ipc::listener(node, NAV_FRAMES_SERVICE)?,
            pose,
            pose_notifier: nav_ipc::notifier(node, NAV_POSE_SERVICE)?,
            health,
            health_notifier: nav_ipc::notifier(node, NAV_HEALTH_SERVICE)?,
            server,
            command_listener: nav_ipc::listener(node, NAV_COMMAND_SERVICE)?,
        })
    }

    /// Polls for a frame for up to `limit` (and, now and then, for a command): the frame, or
    /// whether a command came. Taking the frame here, not only seeing it, is what saves the
    /// wake-up: a second look costs as much again.
    fn spin_for_input(&self, limit: Duration) -> (Option<FrameSample>, bool) {
        let until = Instant::now() + limit;
        for k in 0u32.. {
            match self.frames.receive() {
                Ok(Some(s)) => return (Some(s), false),
                Ok(None) => {}
                Err(e) => {
                    tracing::warn!("{NAV_FRAMES_SERVICE}: receive failed: {e}");
                    return (None, false);
                }
            }
            if k % 256 == 255 && self.server.has_requests().unwrap_or(false) {
                return (None, true);
            }
            if Instant::now() >= until {
                break;
            }
            std::hint::spin_loop();
        }
        (None, false)
    }

    /// Frames: every one in lockstep, the newest in realtime (the older ones counted); `first`
    /// is one already taken.
    fn serve_frames(
        &self,
        task: &mut NodeTask,
        pacing: Pacing,
        mut first: Option<FrameSample>,
    ) -> Result<(), NodeError> {
        loop {
            let taken = match first.take() {
                Some(s) => Ok(Some(s)),
                None => self.frames.receive(),
            };
            let mut sample = match taken {
                Ok(Some(s)) => s,
                Ok(None) => return Ok(()),
                Err(e) => {
                    tracing::warn!("{NAV_FRAMES_SERVICE}: receive failed: {e}");
                    return Ok(());
                }
            };
            let received = Instant::now();
            let mut count = 1;
            if pacing == Pacing::Realtime {
                while let Ok(Some(newer)) = self.frames.receive() {
                    count += 1;
                    sample = newer;
                }
            }
            let header = *sample.user_header();
            let pose = task.on_frame(&header, sample.payload(), received, count)?;
            drop(sample);
            let total_us = self.publish_pose(pose, received)?;
            task.on_published(pose.seq, total_us);
        }
    }

    /// Publishes `pose` with its publish time and total latency; returns the latency, µs.
    fn publish_pose(&self, mut pose: PoseEstimate, received: Instant) -> Result<u32, NodeError> {
        let err = publish_err(NAV_POSE_SERVICE);
        let sample = self.pose.loan_uninit().map_err(|e| err(e.into()))?;
        let total_us = received.elapsed().as_micros().min(u32::MAX as u128) as u32;
        pose.latency_us[NAV_STAGE_TOTAL] = total_us;
        pose.publish_time_ns = monotonic_ns();
        sample
            .write_payload(pose)
            .send()
            .map_err(|e| err(e.into()))?;
        // a failed notify only costs a consumer a wake-up; the pose is in its buffer
        let _ = self.pose_notifier.notify();
        Ok(total_us)
    }

    /// Commands: each answered with the health at that moment.
    fn serve_commands(&self, task: &mut NodeTask) {
        loop {
            let req = match self.server.receive() {
                Ok(Some(r)) => r,
                Ok(None) => return,
                Err(e) => {
                    tracing::warn!("{NAV_COMMAND_SERVICE}: receive failed: {e}");
                    return;
                }
            };
            let resp = task.on_command(req.payload());
            if let Err(e) = req.send_copy(resp) {
                tracing::warn!("{NAV_COMMAND_SERVICE}: response failed: {e}");
            }
        }
    }

    fn publish_health(&self, h: NodeHealth) -> Result<(), NodeError> {
        self.health
            .send_copy(h)
            .map_err(|e| publish_err(NAV_HEALTH_SERVICE)(e.into()))?;
        let _ = self.health_notifier.notify();
        Ok(())
    }
}

/// One wait of the waitset (its events are the listeners' and the signals); true when a
/// signal asks the node to stop.
fn wait_stopped(
    waitset: &iceoryx2::waitset::WaitSet<nav_ipc::Ipc>,
    timeout: Duration,
) -> Result<bool, NodeError> {
    match waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout) {
        Ok(WaitSetRunResult::TerminationRequest) | Ok(WaitSetRunResult::Interrupt) => Ok(true),
        Ok(_) => Ok(false),
        Err(e) => Err(waitset_err("wait")(e.into())),
    }
}

/// Runs the node until SIGINT/SIGTERM.
pub fn run(cfg: &Config, pipeline: Pipeline) -> Result<(), NodeError> {
    let ipc = ipc_config(cfg);
    let node = ipc.node("nav-node")?;
    let ports = Ports::open(&node, ipc.prefix.as_deref())?;
    let waitset = WaitSetBuilder::new()
        .create::<nav_ipc::Ipc>()
        .map_err(|e| waitset_err("create")(e.into()))?;
    let _frames_guard = waitset
        .attach_notification(&ports.frames_listener)
        .map_err(|e| waitset_err("attach the frames listener")(e.into()))?;
    let _command_guard = waitset
        .attach_notification(&ports.command_listener)
        .map_err(|e| waitset_err("attach the command listener")(e.into()))?;
    let health_period = Duration::from_secs_f64(cfg.timing.health_period_ms / 1000.0);
    // commands from clients that do not notify are still served within this poll
    let poll = health_period.min(Duration::from_millis(100));
    let mut task = NodeTask::new(cfg, pipeline);
    let mut next_health = Instant::now();
    let allocations_at_ready = crate::sys::allocations();
    // a line every REPORT_EVERY frames: what a soak reads to see memory stay flat
    const REPORT_EVERY: u64 = 1000;
    let mut next_report = REPORT_EVERY;
    tracing::info!(
        pacing = ?cfg.timing.pacing,
        prefix = ipc.prefix.as_deref().unwrap_or("(iceoryx2 default)"),
        "nav-node ready: subscribed to {NAV_FRAMES_SERVICE}, publishing {NAV_POSE_SERVICE} and {NAV_HEALTH_SERVICE}, serving {NAV_COMMAND_SERVICE}"
    );
    let spin = Duration::from_secs_f64(cfg.timing.spin_us * 1e-6);
    loop {
        let timeout = next_health
            .saturating_duration_since(Instant::now())
            .min(poll);
        // `[timing] spin_us`: a frame that comes within the spin is served at once, without
        // the event's wake-up; the events are drained and the signals looked at after it
        let (first, command) = if spin.is_zero() {
            (None, false)
        } else {
            ports.spin_for_input(spin.min(timeout))
        };
        let spun = first.is_some() || command;
        if !spun && wait_stopped(&waitset, timeout)? {
            break;
        }
        if !spun {
            let _ = ports.frames_listener.try_wait(|_| {});
            let _ = ports.command_listener.try_wait(|_| {});
        }
        ports.serve_frames(&mut task, cfg.timing.pacing, first)?;
        ports.serve_commands(&mut task);
        if spun {
            let _ = ports.frames_listener.try_wait(|_| {});
            let _ = ports.command_listener.try_wait(|_| {});
            if wait_stopped(&waitset, Duration::ZERO)? {
                break;
            }
        }
        let c = task.counters();
        if c.frames_in >= next_report {
            tracing::info!(
                frames_in = c.frames_in,
                deadline_misses = c.deadline_misses,
                allocations_while_serving = crate::sys::allocations() - allocations_at_ready,
                peak_rss_kib = crate::sys::peak_rss_kib(),
                "nav-node serving"
            );
            next_report = c.frames_in - c.frames_in % REPORT_EVERY + REPORT_EVERY;
        }
        let now = Instant::now();
        if now >= next_health {
            ports.publish_health(task.on_health())?;
            while next_health <= now {
                next_health += health_period;
            }
        }
    }
    let c = task.counters();
    // what a soak reads: the counts, and the heap allocations made while serving
    let allocations = crate::sys::allocations() - allocations_at_ready;
    tracing::info!(
        frames_in = c.frames_in,
        poses_out = c.poses_out,
        rejected = c.frames_rejected,
        deadline_misses = c.deadline_misses,
        skipped_frames = c.skipped_frames,
        allocations_while_serving = allocations,
        peak_rss_kib = crate::sys::peak_rss_kib(),
        "nav-node stopping on signal"
    );
    Ok(())
}
