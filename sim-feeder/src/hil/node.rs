//! The node under test: started as a child process (and stopped with SIGINT) or attached to and
//! reset; its health read from `nav/health`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use iceoryx2::node::Node;
use iceoryx2::service::port_factory::PortFactory;
use nav_ipc::{HealthSubscriber, Ipc, IpcError};
use nav_msgs::*;

/// A nav-node the harness started, its stderr in `log`.
pub(super) struct NodeProcess {
    child: Child,
    log: PathBuf,
    bin: PathBuf,
    config: PathBuf,
    prefix: String,
}

impl NodeProcess {
    /// Starts `bin run --config config` on iceoryx2 prefix `prefix`, stderr into `log`.
    pub(super) fn spawn(
        bin: &Path,
        config: &Path,
        prefix: &str,
        log: PathBuf,
    ) -> anyhow::Result<Self> {
        let file = std::fs::File::create(&log).with_context(|| format!("{}", log.display()))?;
        Ok(Self {
            child: Self::start(bin, config, prefix, file)?,
            log,
            bin: bin.to_owned(),
            config: config.to_owned(),
            prefix: prefix.to_owned(),
        })
    }

    fn start(bin: &Path, config: &Path, prefix: &str, log: std::fs::File) -> anyhow::Result<Child> {
        Command::new(bin)
            .args(["run", "--config"])
            .arg(config)
            .env("NAV_IOX_PREFIX", prefix)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| {
                format!(
                    "starting {} (build it: cargo build --release -p nav-node)",
                    bin.display()
                )
            })
    }

    /// Kills the node (SIGKILL: no clean-up, as a crash or a watchdog would) and starts it again
    /// on the same prefix, its log appended; returns once it says READY.
    pub(super) fn kill_and_restart(
        &mut self,
        health: &HealthSubscriber,
        timeout: Duration,
    ) -> Result<(), String> {
        let _ = self.child.kill();
        let _ = self.child.wait();
        // what the dead node published is no news of the new one
        let mut stale = None;
        latest_health(health, &mut stale);
        let log = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.log)
            .map_err(|e| format!("{}: {e}", self.log.display()))?;
        self.child = Self::start(&self.bin, &self.config, &self.prefix, log)
            .map_err(|e| format!("{e:#}"))?;
        let mut h = None;
        self.wait_ready(health, timeout, &mut h)
    }

    /// Waits until the node's health says READY; the error says why it did not get there.
    pub(super) fn wait_ready(
        &mut self,
        health: &HealthSubscriber,
        timeout: Duration,
        last_health: &mut Option<NodeHealth>,
    ) -> Result<(), String> {
        let start = Instant::now();
        loop {
            latest_health(health, last_health);
            if last_health.is_some_and(|h| h.flags & NAV_HEALTH_FLAG_READY != 0) {
                return Ok(());
            }
            if let Ok(Some(st)) = self.child.try_wait() {
                return Err(format!(
                    "nav-node exited before it was ready ({st}); its log ends: {}",
                    self.log_tail()
                ));
            }
            if start.elapsed() > timeout {
                return Err(format!(
                    "nav-node not ready after {:.0} s; {}",
                    timeout.as_secs_f64(),
                    describe(last_health)
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// An error naming the exit status and the log's end once the node has exited.
    pub(super) fn check_running(&mut self) -> Result<(), String> {
        match self.child.try_wait() {
            Ok(Some(status)) => Err(format!(
                "nav-node exited ({status}); its log ends: {}",
                self.log_tail()
            )),
            _ => Ok(()),
        }
    }

    /// Stops the node (SIGINT, then SIGKILL after 5 s); an error when it exited unsuccessfully.
    pub(super) fn stop(self) -> Result<(), String> {
        let log = self.log.clone();
        match self.interrupt_and_wait() {
            Some(st) if !st.success() => {
                Err(format!("nav-node exited with {st} (log {})", log.display()))
            }
            _ => Ok(()),
        }
    }

    #[allow(unsafe_code)] // kill(2)
    fn interrupt_and_wait(mut self) -> Option<ExitStatus> {
        // SAFETY: kill(2) on our own child's pid (SIGINT: the node stops cleanly)
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(5)..].join(" | ")
    }
}

/// A subscriber to the node's health.
pub(super) fn health_subscriber(node: &Node<Ipc>) -> Result<HealthSubscriber, IpcError> {
    nav_ipc::health(node)?
        .subscriber_builder()
        .create()
        .map_err(nav_ipc::port_err(NAV_HEALTH_SERVICE, "subscriber"))
}

/// Keeps the newest health message in `last`.
pub(super) fn latest_health(sub: &HealthSubscriber, last: &mut Option<NodeHealth>) {
    while let Ok(Some(s)) = sub.receive() {
        *last = Some(*s.payload());
    }
}

/// The last health for an error message, with its mode by name (`None`: none received).
pub(super) fn describe(h: &Option<NodeHealth>) -> String {
    match h {
        None => "no health received from the node".into(),
        Some(h) => format!(
            "node's last health: mode {}, frames in {}, poses out {}, rejected {}, last seq {}",
            nav_msgs::codes::Mode::from_code(h.mode)
                .map_or_else(|| format!("{} (unknown)", h.mode), |m| m.to_string()),
            h.frames_in,
            h.poses_out,
            h.frames_rejected,
            h.last_seq
        ),
    }
}

/// Resets a running node to ACQUIRING over `nav/command`; its health as it answered.
pub(super) fn reset_attached(node: &Node<Ipc>, timeout: Duration) -> Result<NodeHealth, String> {
    command(node, NAV_COMMAND_RESET, "reset", timeout)
}

/// Asks a running node for its status over `nav/command` (fresher than the last periodic
/// health); `None` when it does not answer within `timeout`.
pub(super) fn status(node: &Node<Ipc>, timeout: Duration) -> Option<NodeHealth> {
    command(node, NAV_COMMAND_STATUS, "status", timeout).ok()
}

/// Sends `command` and returns the health of the answer.
fn command(
    node: &Node<Ipc>,
    command: u32,
    what: &str,
    timeout: Duration,
) -> Result<NodeHealth, String> {
    let service = nav_ipc::command(node).map_err(|e| format!("{:#}", anyhow::Error::from(e)))?;
    let client = service
        .client_builder()
        .create()
        .map_err(|e| format!("{NAV_COMMAND_SERVICE}: cannot create a client: {e}"))?;
    let notifier = nav_ipc::notifier(node, NAV_COMMAND_SERVICE).ok();
    let start = Instant::now();
    // A request reaches only the servers connected when it is sent: wait for the node's server
    // (a node started just now may still be loading its models), and ask again every second in
    // case the node restarted in between.
    let mut pending = None;
    let mut sent_at = start;
    let mut request_id = 0u64;
    while start.elapsed() < timeout {
        let stale = pending.is_none() || sent_at.elapsed() > Duration::from_secs(1);
        if stale && service.dynamic_config().number_of_servers() > 0 {
            request_id += 1;
            pending = Some(
                client
                    .send_copy(CommandRequest {
                        layout_version: NAV_LAYOUT_VERSION,
                        command,
                        request_id,
                    })
                    .map_err(|e| format!("{NAV_COMMAND_SERVICE}: cannot send the {what}: {e}"))?,
            );
            sent_at = Instant::now();
            if let Some(n) = &notifier {
                let _ = n.notify();
            }
        }
        if let Some(Ok(Some(r))) = pending.as_ref().map(|p| p.receive()) {
            return Ok(r.payload().health);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Err(format!(
        "no node answered the {what} command on {NAV_COMMAND_SERVICE} within {:.0} s",
        timeout.as_secs_f64()
    ))
}

/// A private iceoryx2 prefix for a node this process starts (one per run).
pub(super) fn private_prefix() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    // the trailing `-` keeps one prefix from being the start of another (`_1-` vs `_10-`)
    format!(
        "nav_hil_{}_{}-",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}
