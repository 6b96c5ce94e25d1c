//! The node's one TOML configuration file, validated; every number carries its unit in its name.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a configuration was refused. Every variant names the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("config {path}: {message}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// TOML syntax, an unknown key or a wrong type.
    #[error("config {path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// Parser message (names the key and line).
        message: String,
    },
    /// A value is out of its range.
    #[error("config {path}: `{key}` = {value} {rule}")]
    Value {
        /// File.
        path: PathBuf,
        /// Key, dotted.
        key: &'static str,
        /// Value as written.
        value: String,
        /// What it must be.
        rule: &'static str,
    },
}

/// How frames are taken from the frames service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pacing {
    /// Take the newest frame, count the skipped ones.
    Realtime,
    /// Process every frame in order (HIL: the feeder waits for each pose).
    Lockstep,
}

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// `[model]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Model manifest (relative paths are relative to the config file).
    pub manifest: PathBuf,
}

/// `[camera]`: the frame geometry the node expects (checked against the model manifest).
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// RGB width, pixels.
    pub rgb_width: u32,
    /// RGB height, pixels.
    pub rgb_height: u32,
    /// Depth width, pixels.
    pub depth_width: u32,
    /// Depth height, pixels.
    pub depth_height: u32,
}

/// `[validation]`: frame content checks.
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationConfig {
    /// Smallest fraction of depth pixels with a measurement; below it the frame is rejected.
    pub min_valid_depth_fraction: f64,
    /// An RGB image whose pixel values all lie within this many DN is blank (e.g. all black).
    pub blank_image_max_spread_dn: u8,
    /// Largest plausible depth, m; larger values are treated as corrupt.
    pub max_depth_m: f32,
}

/// `[gate]`: SO(3) and motion-consistency gates (DESIGN §6).
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct GateConfig {
    /// Largest accepted ‖RᵀR − I‖_F of the raw estimate.
    pub tau_orth: f64,
    /// Largest accepted |det R − 1| of the raw estimate.
    pub tau_det: f64,
    /// Motion-consistency gate on.
    pub motion_gate: bool,
    /// Largest rotation rate since the last valid pose, deg/s.
    pub max_rate_deg_s: f64,
    /// Largest translation rate since the last valid pose, m/s.
    pub max_speed_m_s: f64,
    /// Allowance added to both motion bounds: rotation, deg.
    pub motion_margin_deg: f64,
    /// Allowance added to both motion bounds: translation, m.
    pub motion_margin_m: f64,
}

/// `[tracker]`: the state machine's limits.
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerConfig {
    /// Accepted frames flagged not converged after start, reset or LOST (ACQUIRING).
    pub acquire_frames: u32,
    /// Consecutive rejected frames after which the node goes LOST and resets.
    pub max_consecutive_rejects: u32,
    /// A gap between frame times longer than this means LOST, ms.
    pub max_gap_ms: f64,
    /// Recomputes tried after a rejection (each from a fresh LSTM state), 0 or 1.
    pub max_recomputes: u32,
}

/// `[timing]`.
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimingConfig {
    /// Frame pacing.
    pub pacing: Pacing,
    /// Per-frame budget from frame received to pose published, ms.
    pub deadline_ms: f64,
    /// Health publishing period, ms.
    pub health_period_ms: f64,
    /// No frame for this long sets the input-stale flag, ms.
    pub input_stale_ms: f64,
}

/// `[threads]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThreadsConfig {
    /// 1: backbones in sequence; 2: RGB and depth backbones on two threads.
    pub backbones: u32,
    /// Cores to pin the main and the second backbone thread to (empty: no pinning).
    #[serde(default)]
    pub pin_cores: Vec<usize>,
}

/// `[services]`.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ServicesConfig {
    /// iceoryx2 prefix ("" for iceoryx2's default); `NAV_IOX_PREFIX` overrides it.
    #[serde(default)]
    pub iox_prefix: String,
    /// iceoryx2 config file ("" for built-in defaults); `NAV_IOX_CONFIG` overrides it.
    #[serde(default)]
    pub iox_config: String,
}

/// `[logging]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoggingConfig {
    /// Output format.
    pub format: LogFormat,
    /// Level filter (`info`, `debug`, … or a tracing filter directive); `RUST_LOG` overrides it.
    pub level: String,
    /// Shortest interval between two warnings of the same kind, ms.
    pub warn_interval_ms: f64,
}

/// What the node does when a real-time setting is not permitted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OnFailure {
    /// Log a warning that says what was refused and how to permit it, and run without it.
    #[default]
    Warn,
    /// Refuse to start (exit code 1) with the same message.
    Stop,
}

/// `[realtime]`: process settings for a flight computer (all off by default).
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// Lock all current and future pages in memory (mlockall); needs `LimitMEMLOCK=infinity` or
    /// CAP_IPC_LOCK.
    #[serde(default)]
    pub mlockall: bool,
    /// SCHED_FIFO priority 1..=99 for the node's threads; 0 keeps the normal scheduler. Needs
    /// CAP_SYS_NICE or `LimitRTPRIO`.
    #[serde(default)]
    pub sched_fifo_priority: u32,
    /// When a setting (or the pinning of `[threads] pin_cores`) is not permitted.
    #[serde(default)]
    pub on_failure: OnFailure,
}

/// The whole configuration.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Model.
    pub model: ModelConfig,
    /// Frame geometry.
    pub camera: CameraConfig,
    /// Frame content checks.
    pub validation: ValidationConfig,
    /// Gates.
    pub gate: GateConfig,
    /// State machine.
    pub tracker: TrackerConfig,
    /// Timing.
    pub timing: TimingConfig,
    /// Threads.
    pub threads: ThreadsConfig,
    /// Services.
    #[serde(default)]
    pub services: ServicesConfig,
    /// Real-time process settings.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// Logging.
    pub logging: LoggingConfig,
    /// The file this was read from (not in the file).
    #[serde(skip)]
    pub path: PathBuf,
}

impl Config {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates `text` as if read from `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let mut c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        c.path = path.to_owned();
        c.validate()?;
        Ok(c)
    }

    /// The manifest path, resolved against the config file's folder (canonical when it exists).
    pub fn manifest_path(&self) -> PathBuf {
        let p = if self.model.manifest.is_absolute() {
            self.model.manifest.clone()
        } else {
            self.path
                .parent()
                .unwrap_or(Path::new("."))
                .join(&self.model.manifest)
        };
        std::fs::canonicalize(&p).unwrap_or(p)
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, value: String, rule| ConfigError::Value {
            path: self.path.clone(),
            key,
            value,
            rule,
        };
        let positive = |key, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, v.to_string(), "must be a positive number"))
            }
        };
        for (key, v) in [
            ("camera.rgb_width", self.camera.rgb_width),
            ("camera.rgb_height", self.camera.rgb_height),
            ("camera.depth_width", self.camera.depth_width),
            ("camera.depth_height", self.camera.depth_height),
        ] {
            if v == 0 || v > 8192 {
                return Err(bad(key, v.to_string(), "must be 1..=8192 pixels"));
            }
        }
        let f = self.validation.min_valid_depth_fraction;
        if !(0.0..=1.0).contains(&f) {
            return Err(bad(
                "validation.min_valid_depth_fraction",
                f.to_string(),
                "must be in [0, 1]",
            ));
        }
        positive("validation.max_depth_m", self.validation.max_depth_m as f64)?;
        positive("gate.tau_orth", self.gate.tau_orth)?;
        positive("gate.tau_det", self.gate.tau_det)?;
        positive("gate.max_rate_deg_s", self.gate.max_rate_deg_s)?;
        positive("gate.max_speed_m_s", self.gate.max_speed_m_s)?;
        for (key, v) in [
            ("gate.motion_margin_deg", self.gate.motion_margin_deg),
            ("gate.motion_margin_m", self.gate.motion_margin_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(key, v.to_string(), "must be a number ≥ 0"));
            }
        }
        if self.tracker.max_consecutive_rejects == 0 {
            return Err(bad(
                "tracker.max_consecutive_rejects",
                "0".into(),
                "must be at least 1",
            ));
        }
        if self.tracker.max_recomputes > 1 {
            return Err(bad(
                "tracker.max_recomputes",
                self.tracker.max_recomputes.to_string(),
                "must be 0 or 1 (the recompute is from a fresh state; a second one would repeat it)",
            ));
        }
        positive("tracker.max_gap_ms", self.tracker.max_gap_ms)?;
        if self.realtime.sched_fifo_priority > 99 {
            return Err(bad(
                "realtime.sched_fifo_priority",
                self.realtime.sched_fifo_priority.to_string(),
                "must be 0 (normal scheduling) or 1..=99",
            ));
        }
        positive("timing.deadline_ms", self.timing.deadline_ms)?;
        positive("timing.health_period_ms", self.timing.health_period_ms)?;
        positive("timing.input_stale_ms", self.timing.input_stale_ms)?;
        positive("logging.warn_interval_ms", self.logging.warn_interval_ms)?;
        if !matches!(self.threads.backbones, 1 | 2) {
            return Err(bad(
                "threads.backbones",
                self.threads.backbones.to_string(),
                "must be 1 or 2",
            ));
        }
        if self.threads.pin_cores.len() > 2 {
            return Err(bad(
                "threads.pin_cores",
                format!("{:?}", self.threads.pin_cores),
                "lists at most 2 cores",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_text() -> String {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/config/nav-node.toml"
        ))
        .unwrap()
    }

    #[test]
    fn the_default_config_is_valid_and_points_at_the_flight_model() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/config/nav-node.toml"
        ));
        let c = Config::load(path).unwrap();
        assert!(c.manifest_path().ends_with("models/flight/manifest.toml"));
        assert!(
            c.manifest_path().exists(),
            "{}",
            c.manifest_path().display()
        );
        assert_eq!((c.camera.rgb_width, c.camera.depth_height), (405, 141));
    }

    #[test]
    fn errors_name_the_file_key_and_value() {
        let p = Path::new("/etc/nav/x.toml");
        let t = default_text().replace("tau_orth = 0.25", "tau_orth = -1.0");
        let e = Config::parse(&t, p).unwrap_err().to_string();
        assert_eq!(
            e,
            "config /etc/nav/x.toml: `gate.tau_orth` = -1 must be a positive number"
        );
        let t = default_text().replace("backbones = 1", "backbones = 3");
        assert!(
            Config::parse(&t, p)
                .unwrap_err()
                .to_string()
                .contains("`threads.backbones` = 3")
        );
        let t = default_text().replace("[gate]", "[gate]\ntau_orthh = 1.0");
        let e = Config::parse(&t, p).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("tau_orthh"), "{e}");
        let e = Config::load(Path::new("/nonexistent/nav.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/nav.toml"), "{e}");
    }
}
