//! The node's one TOML configuration file, validated; every number carries its unit in its name.
//! The pipeline's sections (camera, validation, gate, tracker, threads) are nav-pipeline's
//! types; the rest (model, timing, services, real-time, logging) is the node's own.

use std::path::{Path, PathBuf};

use nav_pipeline::config::{
    CameraConfig, GateConfig, PipelineConfig, RefineConfig, ThreadsConfig, TrackerConfig,
    ValidationConfig, positive,
};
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
    /// sha256 of the target model the node is meant to fly against (the manifest's
    /// `[target] sha256`); given, a model folder with another target is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_sha256: Option<String>,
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
    /// Before each event wait, poll for a frame (and a command) this long, µs: the next frame
    /// is taken without the event's wake-up (tens of µs) when it comes within the spin. It
    /// keeps its core busy for that long after every frame; a spin of the frame period or more
    /// keeps it busy all the time, so give the node a core of its own (`pin_cores`). 0: no spin.
    #[serde(default)]
    pub spin_us: f64,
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
    /// Refinement against the target model (off when absent).
    #[serde(default)]
    pub refine: RefineConfig,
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

    /// The pipeline's part of this configuration.
    pub fn pipeline(&self) -> PipelineConfig {
        PipelineConfig {
            camera: self.camera,
            validation: self.validation,
            gate: self.gate,
            tracker: self.tracker,
            threads: self.threads.clone(),
            refine: self.refine,
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let value = |e: nav_pipeline::config::ValueError| ConfigError::Value {
            path: self.path.clone(),
            key: e.key,
            value: e.value,
            rule: e.rule,
        };
        self.pipeline().validate().map_err(value)?;
        if self.realtime.sched_fifo_priority > 99 {
            return Err(value(nav_pipeline::config::ValueError {
                key: "realtime.sched_fifo_priority",
                value: self.realtime.sched_fifo_priority.to_string(),
                rule: "must be 0 (normal scheduling) or 1..=99",
            }));
        }
        // an hour at most: these become Durations and timer arithmetic (1e308 ms would overflow
        // them), and a frame deadline of more than a minute is a typo
        for (key, v, most, rule) in [
            (
                "timing.deadline_ms",
                self.timing.deadline_ms,
                60_000.0,
                "must be a positive number of ms, at most 60000 (a minute)",
            ),
            (
                "timing.health_period_ms",
                self.timing.health_period_ms,
                HOUR_MS,
                AT_MOST_AN_HOUR,
            ),
            (
                "timing.input_stale_ms",
                self.timing.input_stale_ms,
                HOUR_MS,
                AT_MOST_AN_HOUR,
            ),
            (
                "logging.warn_interval_ms",
                self.logging.warn_interval_ms,
                HOUR_MS,
                AT_MOST_AN_HOUR,
            ),
        ] {
            positive(key, v).map_err(value)?;
            if v > most {
                return Err(value(nav_pipeline::config::ValueError {
                    key,
                    value: v.to_string(),
                    rule,
                }));
            }
        }
        let spin = self.timing.spin_us;
        if !(spin.is_finite() && (0.0..=1e6).contains(&spin)) {
            return Err(value(nav_pipeline::config::ValueError {
                key: "timing.spin_us",
                value: spin.to_string(),
                rule: "must be 0 (no spin) or a number of µs up to 1000000 (a second)",
            }));
        }
        check_log_level(&self.logging.level).map_err(value)?;
        Ok(())
    }
}

const HOUR_MS: f64 = 3_600_000.0;
const AT_MOST_AN_HOUR: &str = "must be a positive number of ms, at most 3600000 (an hour)";

/// Level names of a `tracing` filter.
const LEVELS: [&str; 6] = ["off", "error", "warn", "info", "debug", "trace"];

/// `logging.level`: a level, or comma-separated `LEVEL` and `TARGET=LEVEL` directives. A bare
/// word that is not a level would be taken by `tracing` as a target name, and the node would
/// log nothing else: refused.
fn check_log_level(level: &str) -> Result<(), nav_pipeline::config::ValueError> {
    let is_level = |l: &str| LEVELS.iter().any(|n| n.eq_ignore_ascii_case(l.trim()));
    let ok = !level.trim().is_empty()
        && level.split(',').all(|d| match d.split_once('=') {
            None => is_level(d),
            Some((target, l)) => {
                let t = target.trim();
                !t.is_empty() && !t.contains(char::is_whitespace) && is_level(l)
            }
        });
    if ok {
        Ok(())
    } else {
        Err(nav_pipeline::config::ValueError {
            key: "logging.level",
            value: format!("{level:?}"),
            rule: "must be off, error, warn, info, debug or trace, or directives like `info,nav_pipeline=debug`",
        })
    }
}

#[cfg(test)]
#[path = "config/tests.rs"] // also where fuzz-targets compiles this file from
mod tests;
