//! The pipeline's part of the node configuration: frame geometry, content checks, gates, the
//! state machine's limits and the backbone threads. The node's TOML file holds these sections
//! beside its own (timing, services, logging, real-time settings), which the pipeline never sees.

use serde::Deserialize;

/// A value out of its range: the dotted key, the value as written, and the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value} {rule}")]
pub struct ValueError {
    /// Key, dotted (`gate.tau_orth`).
    pub key: &'static str,
    /// Value as written.
    pub value: String,
    /// What it must be.
    pub rule: &'static str,
}

/// Why [`PipelineConfig::from_toml`] refused a text.
#[derive(Debug, thiserror::Error)]
pub enum FromTomlError {
    /// TOML syntax, an unknown key or a wrong type (the message names the key and line).
    #[error(transparent)]
    Parse(#[from] toml::de::Error),
    /// A value out of its range.
    #[error(transparent)]
    Value(#[from] ValueError),
}

/// Ok when `v` is a positive finite number, else the error for `key`.
pub fn positive(key: &'static str, v: f64) -> Result<(), ValueError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ValueError {
            key,
            value: v.to_string(),
            rule: "must be a positive number",
        })
    }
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

/// Everything the pipeline is built from besides the model manifest.
#[derive(Debug, Clone, Deserialize)]
pub struct PipelineConfig {
    /// Frame geometry.
    pub camera: CameraConfig,
    /// Frame content checks.
    pub validation: ValidationConfig,
    /// Gates.
    pub gate: GateConfig,
    /// State machine.
    pub tracker: TrackerConfig,
    /// Backbone threads.
    pub threads: ThreadsConfig,
}

impl PipelineConfig {
    /// The pipeline's sections of a node configuration file's text (other sections are
    /// ignored), validated: how an integrator embedding the pipeline reuses the node's file.
    pub fn from_toml(text: &str) -> Result<Self, FromTomlError> {
        let c: Self = toml::from_str(text)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value against its range; the first one out of it is the error.
    pub fn validate(&self) -> Result<(), ValueError> {
        let bad = |key, value: String, rule| Err(ValueError { key, value, rule });
        for (key, v) in [
            ("camera.rgb_width", self.camera.rgb_width),
            ("camera.rgb_height", self.camera.rgb_height),
            ("camera.depth_width", self.camera.depth_width),
            ("camera.depth_height", self.camera.depth_height),
        ] {
            if v == 0 || v > 8192 {
                return bad(key, v.to_string(), "must be 1..=8192 pixels");
            }
        }
        let f = self.validation.min_valid_depth_fraction;
        if !(0.0..=1.0).contains(&f) {
            return bad(
                "validation.min_valid_depth_fraction",
                f.to_string(),
                "must be in [0, 1]",
            );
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
                return bad(key, v.to_string(), "must be a number ≥ 0");
            }
        }
        if self.tracker.max_consecutive_rejects == 0 {
            return bad(
                "tracker.max_consecutive_rejects",
                "0".into(),
                "must be at least 1",
            );
        }
        if self.tracker.max_recomputes > 1 {
            return bad(
                "tracker.max_recomputes",
                self.tracker.max_recomputes.to_string(),
                "must be 0 or 1 (the recompute is from a fresh state; a second one would repeat it)",
            );
        }
        positive("tracker.max_gap_ms", self.tracker.max_gap_ms)?;
        if !matches!(self.threads.backbones, 1 | 2) {
            return bad(
                "threads.backbones",
                self.threads.backbones.to_string(),
                "must be 1 or 2",
            );
        }
        if self.threads.pin_cores.len() > 2 {
            return bad(
                "threads.pin_cores",
                format!("{:?}", self.threads.pin_cores),
                "lists at most 2 cores",
            );
        }
        Ok(())
    }
}
