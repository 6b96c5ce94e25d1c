//! # nav-ipc: the node's iceoryx2 services, opened the same way by every participant
//!
//! iceoryx2 services are created by whoever opens them first, with that opener's settings; a
//! later opener with different settings fails. So the feeder, the node, the HIL harness and the
//! Rust consumers open the services through this crate, with the QoS constants of `nav-msgs`
//! (`NAV_*_SUBSCRIBER_BUFFER`, …). It knows nothing of the node's internals.
//!
//! Parallel tests isolate themselves with [`IpcConfig::prefix`]: iceoryx2 puts every file it
//! creates under that prefix, so services of different prefixes never meet.
#![warn(missing_docs)]

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use nav_msgs::*;

/// iceoryx2 service type used by the node and its peers (inter-process).
pub type Ipc = ipc::Service;

/// An iceoryx2 error, kept as the source of ours.
pub type IoxSource = Box<dyn std::error::Error + Send + Sync>;

/// Why a service could not be opened. iceoryx2's own error is each variant's source.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The prefix is not a valid file name.
    #[error("iceoryx2 prefix {0:?} is not a valid file name (letters, digits, `_`, `-`, `.`)")]
    Prefix(String),
    /// The iceoryx2 configuration file is not a valid path.
    #[error("iceoryx2 config {0}: not a valid path")]
    ConfigPath(std::path::PathBuf),
    /// The iceoryx2 configuration file does not exist.
    #[error("iceoryx2 config {0}: no such file")]
    ConfigMissing(std::path::PathBuf),
    /// Another node already publishes on a service that has room for one publisher.
    #[error(
        "service `{service}` already has its publisher: another nav-node serves this iceoryx2 prefix{}; stop it, or give this node another prefix (services.iox_prefix or NAV_IOX_PREFIX)",
        match .prefix { Some(p) => format!(" ({p:?})"), None => " (the default)".to_owned() }
    )]
    AlreadyServed {
        /// Service name.
        service: &'static str,
        /// The prefix, `None` for iceoryx2's default.
        prefix: Option<String>,
    },
    /// The iceoryx2 configuration file could not be used.
    #[error("iceoryx2 config {path}: cannot use it")]
    ConfigFile {
        /// File.
        path: std::path::PathBuf,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
    /// The iceoryx2 node could not be created.
    #[error("iceoryx2 node `{name}`: cannot create it")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
    /// A service could not be opened or created, e.g. because it exists with other settings.
    #[error("service `{service}`: cannot open or create it")]
    Service {
        /// Service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
    /// A port (publisher, subscriber, notifier, listener, client, server) could not be created.
    #[error("service `{service}`: cannot create {port}")]
    Port {
        /// Service name.
        service: &'static str,
        /// Kind of port.
        port: &'static str,
        /// iceoryx2's error.
        #[source]
        source: IoxSource,
    },
}

/// Where the services live.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IpcConfig {
    /// iceoryx2 file prefix; `None` for iceoryx2's default (what deployments use).
    pub prefix: Option<String>,
    /// iceoryx2 configuration file; `None` for iceoryx2's built-in defaults.
    pub config_file: Option<std::path::PathBuf>,
}

impl IpcConfig {
    /// The prefix from `NAV_IOX_PREFIX` and the file from `NAV_IOX_CONFIG` when set.
    pub fn from_env() -> Self {
        let var = |k: &str| std::env::var(k).ok().filter(|s| !s.is_empty());
        Self {
            prefix: var("NAV_IOX_PREFIX"),
            config_file: var("NAV_IOX_CONFIG").map(Into::into),
        }
    }

    /// A configuration with only a prefix (what tests use to keep apart).
    pub fn with_prefix(prefix: impl Into<String>) -> Self {
        Self {
            prefix: Some(prefix.into()),
            config_file: None,
        }
    }

    /// Removes the files iceoryx2 left under this configuration's prefix in `/dev/shm` and in
    /// its root folder (a small management segment per prefix, the event sockets of nodes that
    /// did not close them); the number removed. Only for a private prefix that no live process
    /// uses any more (a test's, a HIL run's): without a prefix it removes nothing.
    pub fn remove_leftovers(&self) -> usize {
        let Some(prefix) = self.prefix.as_deref().filter(|p| !p.is_empty()) else {
            return 0;
        };
        let root = self
            .iceoryx2_config()
            .map(|c| c.global.root_path().to_string())
            .unwrap_or_else(|_| "/tmp/iceoryx2/".into());
        let mut removed = 0;
        for dir in ["/dev/shm", root.as_str()] {
            let Ok(entries) = std::fs::read_dir(dir) else {
                continue;
            };
            for e in entries.flatten() {
                // files and sockets; unlink(2) refuses folders
                if e.file_name().to_string_lossy().starts_with(prefix)
                    && std::fs::remove_file(e.path()).is_ok()
                {
                    removed += 1;
                }
            }
        }
        removed
    }

    /// Checks the prefix and the configuration file (present, and read by iceoryx2) without
    /// creating anything: what [`Self::node`] would refuse, refused now.
    pub fn validate(&self) -> Result<(), IpcError> {
        self.iceoryx2_config().map(drop)
    }

    fn iceoryx2_config(&self) -> Result<Config, IpcError> {
        let mut config = match &self.config_file {
            None => Config::default(),
            Some(path) if !path.is_file() => return Err(IpcError::ConfigMissing(path.clone())),
            Some(path) => {
                let text = path.to_string_lossy();
                let file = FilePath::new(text.as_bytes())
                    .map_err(|_| IpcError::ConfigPath(path.clone()))?;
                Config::from_file(&file).map_err(|e| IpcError::ConfigFile {
                    path: path.clone(),
                    source: e.into(),
                })?
            }
        };
        if let Some(prefix) = &self.prefix {
            config.global.prefix =
                FileName::new(prefix.as_bytes()).map_err(|_| IpcError::Prefix(prefix.clone()))?;
        }
        Ok(config)
    }

    /// Creates an iceoryx2 node named `name` in this configuration.
    ///
    /// Signal handling is left to iceoryx2 (SIGINT/SIGTERM end [`Node::wait`]).
    pub fn node(&self, name: &str) -> Result<Node<Ipc>, IpcError> {
        let config = self.iceoryx2_config()?;
        let node_err = |source: IoxSource| IpcError::Node {
            name: name.to_owned(),
            source,
        };
        let node_name: NodeName = name.try_into().map_err(|e| node_err(Box::new(e)))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| node_err(Box::new(e)))
    }
}

fn service_name(service: &'static str) -> Result<ServiceName, IpcError> {
    service.try_into().map_err(service_err(service))
}

fn service_err<E: std::error::Error + Send + Sync + 'static>(
    service: &'static str,
) -> impl Fn(E) -> IpcError {
    move |e| IpcError::Service {
        service,
        source: Box::new(e),
    }
}

/// The frames service: `[u8]` payload with a [`FrameHeader`] user header.
pub type FramesService = publish_subscribe::PortFactory<Ipc, [u8], FrameHeader>;
/// The pose service.
pub type PoseService = publish_subscribe::PortFactory<Ipc, PoseEstimate, ()>;
/// The health service.
pub type HealthService = publish_subscribe::PortFactory<Ipc, NodeHealth, ()>;
/// A subscriber of the health service.
pub type HealthSubscriber = iceoryx2::port::subscriber::Subscriber<Ipc, NodeHealth, ()>;
/// A subscriber of the pose service.
pub type PoseSubscriber = iceoryx2::port::subscriber::Subscriber<Ipc, PoseEstimate, ()>;
/// The command service.
pub type CommandService =
    request_response::PortFactory<Ipc, CommandRequest, (), CommandResponse, ()>;

/// Opens (or creates) [`NAV_FRAMES_SERVICE`].
pub fn frames(node: &Node<Ipc>) -> Result<FramesService, IpcError> {
    let err = service_err(NAV_FRAMES_SERVICE);
    node.service_builder(&service_name(NAV_FRAMES_SERVICE)?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .payload_alignment(
            Alignment::new(NAV_FRAME_PLANE_ALIGNMENT as usize).expect("power of two"),
        )
        .enable_safe_overflow(NAV_FRAMES_SAFE_OVERFLOW)
        .subscriber_max_buffer_size(NAV_FRAMES_SUBSCRIBER_BUFFER)
        .history_size(0)
        .max_publishers(NAV_FRAMES_MAX_PUBLISHERS)
        .max_subscribers(NAV_MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(err)
}

/// Opens (or creates) [`NAV_POSE_SERVICE`].
pub fn pose(node: &Node<Ipc>) -> Result<PoseService, IpcError> {
    let err = service_err(NAV_POSE_SERVICE);
    node.service_builder(&service_name(NAV_POSE_SERVICE)?)
        .publish_subscribe::<PoseEstimate>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(NAV_POSE_SUBSCRIBER_BUFFER)
        .history_size(1)
        .max_publishers(1)
        .max_subscribers(NAV_MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(err)
}

/// Opens (or creates) [`NAV_HEALTH_SERVICE`].
pub fn health(node: &Node<Ipc>) -> Result<HealthService, IpcError> {
    let err = service_err(NAV_HEALTH_SERVICE);
    node.service_builder(&service_name(NAV_HEALTH_SERVICE)?)
        .publish_subscribe::<NodeHealth>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(NAV_HEALTH_SUBSCRIBER_BUFFER)
        .history_size(1)
        .max_publishers(1)
        .max_subscribers(NAV_MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(err)
}

/// Opens (or creates) [`NAV_COMMAND_SERVICE`].
pub fn command(node: &Node<Ipc>) -> Result<CommandService, IpcError> {
    let err = service_err(NAV_COMMAND_SERVICE);
    node.service_builder(&service_name(NAV_COMMAND_SERVICE)?)
        .request_response::<CommandRequest, CommandResponse>()
        .max_servers(1)
        .max_clients(NAV_MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(err)
}

/// Opens (or creates) the event service that accompanies the publish-subscribe service
/// `service` (same name): publishers notify it after each send.
pub fn event(node: &Node<Ipc>, service: &'static str) -> Result<event::PortFactory<Ipc>, IpcError> {
    let err = service_err(service);
    node.service_builder(&service_name(service)?)
        .event()
        .max_notifiers(NAV_MAX_SUBSCRIBERS)
        .max_listeners(NAV_MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(err)
}

/// A notifier on the event service of `service`.
pub fn notifier(node: &Node<Ipc>, service: &'static str) -> Result<Notifier<Ipc>, IpcError> {
    event(node, service)?
        .notifier_builder()
        .create()
        .map_err(port_err(service, "notifier"))
}

/// A listener on the event service of `service`.
pub fn listener(node: &Node<Ipc>, service: &'static str) -> Result<Listener<Ipc>, IpcError> {
    event(node, service)?
        .listener_builder()
        .create()
        .map_err(port_err(service, "listener"))
}

/// Maps a port creation error of `service`, keeping it as the source.
pub fn port_err<E: std::error::Error + Send + Sync + 'static>(
    service: &'static str,
    port: &'static str,
) -> impl Fn(E) -> IpcError {
    move |e| IpcError::Port {
        service,
        port,
        source: Box::new(e),
    }
}

/// Where the planes of a frame of a given geometry sit in the `[u8]` payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameLayout {
    /// RGB plane (offset 0, tight rows).
    pub rgb: ImagePlane,
    /// Depth plane (after the RGB plane, aligned to [`NAV_FRAME_PLANE_ALIGNMENT`], tight rows).
    pub depth: ImagePlane,
    /// Payload length in bytes.
    pub payload_len: u32,
}

impl FrameLayout {
    /// The layout for an RGB image of `width` × `height` and a depth map of
    /// `depth_width` × `depth_height`; `None` when the payload would not fit in `u32`.
    pub fn new(width: u32, height: u32, depth_width: u32, depth_height: u32) -> Option<Self> {
        let align = NAV_FRAME_PLANE_ALIGNMENT as u64;
        let rgb_stride = width as u64 * 3;
        let rgb_len = rgb_stride * height as u64;
        let depth_offset = rgb_len.div_ceil(align) * align;
        let depth_stride = depth_width as u64 * 4;
        let end = depth_offset + depth_stride * depth_height as u64;
        let payload_len = end.div_ceil(align) * align;
        if payload_len > u32::MAX as u64 {
            return None;
        }
        Some(Self {
            rgb: ImagePlane {
                offset: 0,
                width,
                height,
                stride: rgb_stride as u32,
                format: NAV_PIXEL_FORMAT_RGB8,
                reserved: 0,
            },
            depth: ImagePlane {
                offset: depth_offset as u32,
                width: depth_width,
                height: depth_height,
                stride: depth_stride as u32,
                format: NAV_PIXEL_FORMAT_DEPTH_F32,
                reserved: 0,
            },
            payload_len: payload_len as u32,
        })
    }

    /// A frame header for this layout.
    pub fn header(&self, seq: u64, t_ns: u64, intrinsics: [f32; 4], flags: u32) -> FrameHeader {
        let [fx, fy, cx, cy] = intrinsics;
        FrameHeader {
            layout_version: NAV_LAYOUT_VERSION,
            flags,
            seq,
            t_ns,
            rgb: self.rgb,
            depth: self.depth,
            fx,
            fy,
            cx,
            cy,
            payload_len: self.payload_len,
            reserved: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_layout_aligns_the_depth_plane() {
        let l = FrameLayout::new(405, 281, 203, 141).unwrap();
        assert_eq!(l.rgb.byte_len(), 405 * 281 * 3);
        assert_eq!(l.depth.offset % NAV_FRAME_PLANE_ALIGNMENT, 0);
        assert!(l.depth.offset as u64 >= l.rgb.byte_len());
        assert!(l.payload_len as u64 >= l.depth.offset as u64 + l.depth.byte_len());
        assert_eq!(l.payload_len % NAV_FRAME_PLANE_ALIGNMENT, 0);
        assert!(FrameLayout::new(8192, 8192, 8192, 8192).is_some());
        assert!(FrameLayout::new(u32::MAX, 8192, 1, 1).is_none());
    }

    #[test]
    fn services_open_twice_with_the_same_settings() {
        // a second opener (another process in deployment) must find compatible settings
        let prefix = format!("nav_ipc_test_{}", std::process::id());
        let cfg = IpcConfig::with_prefix(prefix.clone());
        let a = cfg.node("ipc-test-a").unwrap();
        let b = cfg.node("ipc-test-b").unwrap();
        for node in [&a, &b] {
            frames(node).unwrap();
            pose(node).unwrap();
            health(node).unwrap();
            command(node).unwrap();
            event(node, NAV_POSE_SERVICE).unwrap();
        }
        assert!(IpcConfig::with_prefix("bad/prefix").node("x").is_err());
        drop((a, b));
        assert!(
            cfg.remove_leftovers() >= 1,
            "the management segment is left"
        );
        let left: Vec<_> = std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        assert_eq!(IpcConfig::default().remove_leftovers(), 0);
    }
}

#[cfg(test)]
mod deploy_config {
    use super::*;

    /// `deploy/iceoryx2/iceoryx2.toml` loads, carries the deployment's choices, and serves the
    /// contract's services (with its root path moved to a temporary folder for the test).
    #[test]
    fn the_deployment_iceoryx2_config_loads_and_serves_the_contract() {
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/iceoryx2/iceoryx2.toml"
        );
        let text = std::fs::read_to_string(file).unwrap();
        let c: Config = toml::from_str(&text).unwrap();
        assert_eq!(c.global.root_path().to_string(), "/run/iceoryx2/");
        assert_eq!(c.global.prefix.to_string(), "nav_");
        let dir = std::env::temp_dir().join(format!("nav_ipc_cfg_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let moved = dir.join("iceoryx2.toml");
        std::fs::write(
            &moved,
            text.replace("/run/iceoryx2/", &format!("{}/", dir.display())),
        )
        .unwrap();
        let ipc = IpcConfig {
            prefix: Some(format!("nav_ipc_cfg_{}_", std::process::id())),
            config_file: Some(moved),
        };
        let node = ipc.node("cfg-test").unwrap();
        frames(&node).unwrap();
        pose(&node).unwrap();
        health(&node).unwrap();
        command(&node).unwrap();
        drop(node);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
