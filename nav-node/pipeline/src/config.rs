//! The pipeline's part of the node configuration: frame geometry, content checks, gates, the
//! state machine's limits and the backbone threads. The node's TOML file holds these sections
//! beside its own (timing, services, logging, real-time settings), which the pipeline never sees.

use serde::Deserialize;

mod refine;

pub use refine::RefineConfig;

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
    /// RGB focal length along x, pixels: with `fy_px`, `cx_px` and `cy_px`, the camera the node
    /// flies; the model's `[camera]` must then be the same (`check` and `run` refuse otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx_px: Option<f64>,
    /// RGB focal length along y, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy_px: Option<f64>,
    /// RGB principal point x, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx_px: Option<f64>,
    /// RGB principal point y, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy_px: Option<f64>,
}

impl CameraConfig {
    /// fx, fy, cx, cy when the config gives them (all four, checked by `validate`).
    pub fn intrinsics(&self) -> Option<[f64; 4]> {
        match (self.fx_px, self.fy_px, self.cx_px, self.cy_px) {
            (Some(fx), Some(fy), Some(cx), Some(cy)) => Some([fx, fy, cx, cy]),
            _ => None,
        }
    }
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

/// Core ids `[threads] pin_cores` may name: below the size of a CPU set (`CPU_SETSIZE`).
pub const MAX_CORE_ID: usize = 1024;

/// The most threads `[threads] matmul` may ask for.
pub const MAX_MATMUL_THREADS: u32 = 16;

fn one() -> u32 {
    1
}

/// `[threads]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThreadsConfig {
    /// 1: backbones in sequence; 2: RGB and depth backbones on two threads.
    pub backbones: u32,
    /// Threads that share each matrix product of the three models (tract's multithreaded
    /// executor); 1: each model's products run on the thread that runs the model. Outputs are
    /// bit-identical for any value.
    #[serde(default = "one")]
    pub matmul: u32,
    /// Cores to pin the main and the second backbone thread to (empty: no pinning); the threads
    /// of `matmul` take them in turn.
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
    /// Refinement against the target model (off when the section is absent).
    #[serde(default)]
    pub refine: RefineConfig,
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
        let k = [
            ("camera.fx_px", self.camera.fx_px),
            ("camera.fy_px", self.camera.fy_px),
            ("camera.cx_px", self.camera.cx_px),
            ("camera.cy_px", self.camera.cy_px),
        ];
        let given = k.iter().filter(|(_, v)| v.is_some()).count();
        if given != 0 && given != 4 {
            let (key, _) = k.iter().find(|(_, v)| v.is_none()).expect("one is missing");
            return bad(
                key,
                "missing".into(),
                "fx_px, fy_px, cx_px and cy_px go together",
            );
        }
        for (key, v) in k {
            if let Some(v) = v {
                positive(key, v)?;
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
        if !(1..=MAX_MATMUL_THREADS).contains(&self.threads.matmul) {
            return bad(
                "threads.matmul",
                self.threads.matmul.to_string(),
                "must be 1..=16",
            );
        }
        self.refine.validate()?;
        if self.threads.pin_cores.len() > 2 {
            return bad(
                "threads.pin_cores",
                format!("{:?}", self.threads.pin_cores),
                "lists at most 2 cores",
            );
        }
        // a CPU set (cpu_set_t, what pinning hands the kernel) holds cores 0..1024: a larger id
        // panicked inside CPU_SET when the node pinned itself
        if self.threads.pin_cores.iter().any(|c| *c >= MAX_CORE_ID) {
            return bad(
                "threads.pin_cores",
                format!("{:?}", self.threads.pin_cores),
                "names a core id of 1024 or more: core ids must be below 1024 (a CPU set's size)",
            );
        }
        // the second backbone thread inherits the main thread's core when it has none of its
        // own, and the `matmul` threads take the listed cores in turn
        if self.threads.pin_cores.len() == 1
            && (self.threads.backbones == 2 || self.threads.matmul > 1)
        {
            return bad(
                "threads.pin_cores",
                format!("{:?}", self.threads.pin_cores),
                "lists one core for several threads (`threads.backbones` = 2 or `threads.matmul` \
                 > 1), which would all run on it: list a second core, or none, or run one thread",
            );
        }
        Ok(())
    }
}
