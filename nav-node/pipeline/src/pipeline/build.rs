//! Building the pipeline at start-up: the camera checked against the model's, the models
//! loaded, the refinement's target model read, the threads started; and why that can fail.

use crate::backbones::Backbones;
use crate::config::PipelineConfig;
use crate::frame::Geometry;
use crate::inference::{ModelError, Models, matmul_pool};
use crate::manifest::Manifest;
use crate::preprocess::{ContentLimits, RgbCoeffs};
use crate::recurrent::LstmState;
use crate::refine::model::{ModelFileError, TargetModel};
use crate::refine::{Grids, Refiner, network_covariance};
use crate::tracker::Tracker;

use super::Pipeline;

/// Why the pipeline could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The configured camera differs from the model's inputs.
    #[error("camera {what} {got:?} differs from the model's input {expected:?} ({manifest})")]
    Geometry {
        /// Manifest file.
        manifest: String,
        /// `rgb` or `depth`.
        what: &'static str,
        /// (height, width) of the config.
        got: (usize, usize),
        /// (height, width) of the model.
        expected: (usize, usize),
    },
    /// A model failed to load or run.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The second backbone thread could not start.
    #[error("backbone thread: cannot start it")]
    Thread(#[source] std::io::Error),
    /// The threads of `[threads] matmul` could not start.
    #[error("threads.matmul = {threads}: cannot start the matrix-product threads")]
    MatmulPool {
        /// Threads asked for.
        threads: u32,
        /// The OS's or rayon's error.
        #[source]
        source: std::io::Error,
    },
    /// Refinement is on but the manifest names no target model.
    #[error(
        "`refine.enabled` = true needs a target model: the manifest {manifest} has no [target] (make one with `sim-feeder target-model`)"
    )]
    NoTarget {
        /// Manifest file.
        manifest: String,
    },
    /// The config's camera is not the one the model was trained for.
    #[error(
        "camera: the config's {key} is {config}, the model's ([camera] of {manifest}) is {model}: \
         this model was trained for another camera"
    )]
    Camera {
        /// Manifest file.
        manifest: String,
        /// Key (`fx_px`, …).
        key: &'static str,
        /// Config value.
        config: String,
        /// Manifest value.
        model: String,
    },
    /// The target model file was refused.
    #[error(transparent)]
    Target(#[from] ModelFileError),
}

/// Refuses a config camera that differs from the model's `[camera]`: sizes, and intrinsics when
/// the config gives them (relative tolerance 1e-6, what survives the files' decimal round trip).
fn check_camera(c: &crate::config::CameraConfig, manifest: &Manifest) -> Result<(), PipelineError> {
    let mismatch = |key: &'static str, config: String, model: String| PipelineError::Camera {
        manifest: manifest.path.display().to_string(),
        key,
        config,
        model,
    };
    let Some(m) = &manifest.camera else {
        return match c.intrinsics() {
            Some(_) => Err(mismatch(
                "fx_px, fy_px, cx_px, cy_px",
                "given".into(),
                "not stated (no [camera])".into(),
            )),
            None => Ok(()),
        };
    };
    for (key, config, model) in [
        ("rgb_width", c.rgb_width, m.rgb_width),
        ("rgb_height", c.rgb_height, m.rgb_height),
        ("depth_width", c.depth_width, m.depth_width),
        ("depth_height", c.depth_height, m.depth_height),
    ] {
        if config != model {
            return Err(mismatch(key, config.to_string(), model.to_string()));
        }
    }
    if let Some(k) = c.intrinsics() {
        let model = [m.fx_px, m.fy_px, m.cx_px, m.cy_px];
        for ((key, config), model) in ["fx_px", "fy_px", "cx_px", "cy_px"]
            .into_iter()
            .zip(k)
            .zip(model)
        {
            if (config - model).abs() > 1e-6 * model.abs().max(1.0) {
                return Err(mismatch(key, config.to_string(), model.to_string()));
            }
        }
    }
    Ok(())
}

impl Pipeline {
    /// Builds the pipeline: checks geometry against the manifest, loads and warms up the models.
    pub fn new(cfg: &PipelineConfig, manifest: &Manifest) -> Result<Self, PipelineError> {
        let geo = Geometry {
            rgb_width: cfg.camera.rgb_width,
            rgb_height: cfg.camera.rgb_height,
            depth_width: cfg.camera.depth_width,
            depth_height: cfg.camera.depth_height,
            intrinsics: cfg.camera.intrinsics().map(|k| k.map(|v| v as f32)),
        };
        for (what, got, expected) in [
            (
                "rgb",
                (geo.rgb_height as usize, geo.rgb_width as usize),
                manifest.rgb_hw(),
            ),
            (
                "depth",
                (geo.depth_height as usize, geo.depth_width as usize),
                manifest.depth_hw(),
            ),
        ] {
            if got != expected {
                return Err(PipelineError::Geometry {
                    manifest: manifest.path.display().to_string(),
                    what,
                    got,
                    expected,
                });
            }
        }
        check_camera(&cfg.camera, manifest)?;
        let refiner = match (&manifest.target, cfg.refine.enabled) {
            (_, false) => None,
            (None, true) => {
                return Err(PipelineError::NoTarget {
                    manifest: manifest.path.display().to_string(),
                });
            }
            (Some(t), true) => {
                let model =
                    TargetModel::load(&manifest.resolve(&t.file), cfg.refine.crease_angle_deg)?;
                let grids = Grids {
                    rgb: (geo.rgb_width as usize, geo.rgb_height as usize),
                    depth: (geo.depth_width as usize, geo.depth_height as usize),
                };
                Some(Refiner::new(cfg.refine, model, grids))
            }
        };
        let network_covariance = network_covariance(&cfg.refine);
        let mut models = Models::load(manifest)?;
        let pool = matmul_pool(cfg.threads.matmul, &cfg.threads.pin_cores).map_err(|source| {
            PipelineError::MatmulPool {
                threads: cfg.threads.matmul,
                source,
            }
        })?;
        for stage in [&mut models.rgb, &mut models.depth, &mut models.recurrent] {
            stage.set_executor(pool.clone());
        }
        let state_len = manifest.state_len();
        let depth_pixels = geo.depth_width as f64 * geo.depth_height as f64;
        let mut p = Self {
            geometry: geo,
            limits: ContentLimits {
                min_valid_depth: (cfg.validation.min_valid_depth_fraction * depth_pixels).ceil()
                    as u32,
                blank_spread_dn: cfg.validation.blank_image_max_spread_dn,
                max_depth_m: cfg.validation.max_depth_m,
            },
            rgb_coeffs: RgbCoeffs::new(&manifest.normalisation.rgb),
            manifest: manifest.clone(),
            cfg: cfg.clone(),
            backbones: Backbones::new(
                models.rgb,
                models.depth,
                cfg.threads.backbones == 2,
                &cfg.threads.pin_cores,
            )
            .map_err(PipelineError::Thread)?,
            recurrent: models.recurrent,
            features: vec![0.0; manifest.features()],
            state: LstmState::zeros(state_len),
            zero: LstmState::zeros(state_len),
            next: LstmState::zeros(state_len),
            pose12: [0.0; 12],
            tracker: Tracker::new(cfg.tracker, cfg.gate),
            refiner,
            last_refinement: None,
            network_covariance,
            #[cfg(feature = "fault-injection")]
            fault: None,
        };
        p.warm_up()?;
        Ok(p)
    }
}
