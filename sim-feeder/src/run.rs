//! A render run: a scene plus a trajectory, rendered to a recording or straight into shared
//! memory ([`RenderSource`]).
//!
//! Frames are independent (noise is seeded per frame), so several worker threads render them
//! and the writer takes them back in order: the bytes do not depend on the thread count.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::Instant;

use nalgebra::Vector3;

use crate::background::Background;
use crate::camera::CameraModel;
use crate::envelope::{Envelope, EnvelopeError, EnvelopeSource};
use crate::mesh::{Mesh, MeshError};
use crate::progress::Progress;
use crate::recording::source::{FrameSource, FrameStamp, PlaneBuf, SourceError};
use crate::recording::{RecordingError, RecordingInfo, RecordingWriter};
use crate::render::{DepthModel, Renderer, Scene, SensorModel};
use crate::scenario::{self, DEFAULT_RATE_HZ, ScenarioKind, lighting_for};
use crate::target;
use crate::trajectory::{Trajectory, TrajectoryError};
use crate::variation::effects::FrameMotion;

/// Default sun for a trajectory file without `--sun`: from behind the camera, upper left.
pub(crate) const DEFAULT_SUN: [f64; 3] = [-0.4, -0.5, -0.77];

/// Where the poses come from.
#[derive(Debug, Clone)]
pub enum PoseSource {
    /// A built-in scenario.
    Scenario {
        /// Which.
        kind: ScenarioKind,
        /// Seed.
        seed: u64,
        /// Frames (default per scenario).
        frames: Option<usize>,
        /// Frame rate, Hz.
        rate_hz: f64,
    },
    /// A trajectory CSV.
    Trajectory {
        /// File.
        path: PathBuf,
        /// Use only the first N rows.
        frames: Option<usize>,
        /// Seed of the sensor noise.
        seed: u64,
    },
}

/// Options that override a scenario's own choices.
#[derive(Debug, Clone, Default)]
pub struct SceneOptions {
    /// Camera (default: DESIGN §4's).
    pub camera: Option<CameraModel>,
    /// Camera file it came from (recorded with its sha256) and its depth noise, m per m².
    pub camera_file: Option<(PathBuf, f64)>,
    /// Envelope the scenarios are drawn in (default: the built-in one) and the file it came
    /// from; with a file, the target must stay inside the image over it.
    pub envelope: Option<(Envelope, EnvelopeSource)>,
    /// `black` or `earth` instead of the scenario's.
    pub background: Option<BackgroundChoice>,
    /// Sun direction, camera frame, towards the sun.
    pub sun: Option<[f64; 3]>,
    /// User mesh and its scale.
    pub mesh: Option<(PathBuf, f64)>,
    /// Turn sensor noise off (RGB and depth).
    pub no_noise: bool,
    /// Gaussian blur σ, pixels.
    pub blur_px: f32,
    /// Variation profile the run samples from its seed (`None`: nominal).
    pub variation: Option<crate::variation::Profile>,
}

impl SceneOptions {
    /// Takes the camera from a camera file and the envelope from an envelope file, where given
    /// (each checked; errors name the file, key and value).
    pub fn with_files(
        mut self,
        camera: Option<&Path>,
        envelope: Option<&Path>,
    ) -> anyhow::Result<Self> {
        if let Some(p) = camera {
            let spec = crate::camera_file::load(p)?;
            self.camera = Some(spec.camera);
            self.camera_file = Some((p.to_owned(), spec.depth_sigma_per_m2));
        }
        if let (env, Some(src)) = crate::envelope::load_or_default(envelope)? {
            self.envelope = Some((env, src));
        }
        Ok(self)
    }
}

/// Background chosen on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackgroundChoice {
    /// Black space.
    Black,
    /// The Earth.
    Earth,
}

/// Why a run could not be set up or rendered.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The trajectory file was refused.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The mesh was refused.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The envelope was refused (the target leaves the image in it).
    #[error(transparent)]
    Envelope(#[from] EnvelopeError),
    /// A camera or mesh file could not be read again for its sha256.
    #[error("{path}: {message}")]
    Unreadable {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// Writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The sun direction is unusable.
    #[error("sun direction {0:?} is not a finite non-zero vector")]
    Sun([f64; 3]),
    /// The frame rate is unusable.
    #[error("frame rate {0} Hz is not a positive finite number")]
    Rate(f64),
    /// Zero frames asked for.
    #[error("--frames must be at least 1")]
    NoFrames,
    /// SIGINT or SIGTERM arrived ([`crate::signal`]); the partial file was removed.
    #[error("interrupted after {frames} of {total} frames; {path} was not written")]
    Interrupted {
        /// The recording that was being written.
        path: std::path::PathBuf,
        /// Frames written.
        frames: usize,
        /// Frames asked for.
        total: usize,
    },
}

/// A scene and the poses to render it at.
#[derive(Debug, Clone)]
pub struct RenderRun {
    /// Scene.
    pub scene: Scene,
    /// Poses.
    pub trajectory: Trajectory,
    /// Metadata for the recording.
    pub info: RecordingInfo,
}

/// The poses of a run and what its source chose for the scene.
struct Poses {
    trajectory: Trajectory,
    background: Background,
    sun: Vector3<f64>,
    seed: u64,
    /// Scenario name or trajectory file stem.
    name: String,
    /// `scenario` or `trajectory`.
    kind: &'static str,
    rate_hz: f64,
}

impl Poses {
    /// A built-in scenario: its poses, background and sun.
    fn scenario(
        kind: ScenarioKind,
        seed: u64,
        frames: Option<usize>,
        rate_hz: f64,
        env: &Envelope,
    ) -> Result<Self, RunError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(RunError::Rate(rate_hz));
        }
        let n = frames.unwrap_or(kind.default_frames());
        if n == 0 {
            return Err(RunError::NoFrames);
        }
        let s = scenario::build(kind, seed, n, rate_hz, env);
        Ok(Self {
            trajectory: s.trajectory,
            background: s.background,
            sun: s.lighting.sun_dir,
            seed,
            name: s.name,
            kind: "scenario",
            rate_hz,
        })
    }

    /// A trajectory file (its first `frames` rows): black background, [`DEFAULT_SUN`], the rate
    /// of its mean frame interval.
    fn trajectory(path: &Path, frames: Option<usize>, seed: u64) -> Result<Self, RunError> {
        let mut t = Trajectory::read_csv(path)?;
        if let Some(n) = frames {
            if n == 0 {
                return Err(RunError::NoFrames);
            }
            t.samples.truncate(n);
        }
        let rate_hz = if t.len() > 1 {
            (t.len() - 1) as f64 / (t.samples[t.len() - 1].t_s - t.samples[0].t_s)
        } else {
            DEFAULT_RATE_HZ
        };
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Self {
            trajectory: t,
            background: Background::Black,
            sun: Vector3::from(DEFAULT_SUN).normalize(),
            seed,
            name,
            kind: "trajectory",
            rate_hz,
        })
    }

    /// Puts the background asked for in place of the source's. An Earth where there was none
    /// is drawn from the seed; a scenario then also gets a new sun, over the Earth's day side.
    fn override_background(&mut self, choice: BackgroundChoice, sun_min_off_boresight_deg: f64) {
        let background = std::mem::replace(&mut self.background, Background::Black);
        self.background = match (choice, background) {
            (BackgroundChoice::Black, _) => Background::Black,
            (BackgroundChoice::Earth, Background::Earth(e)) => Background::Earth(e),
            (BackgroundChoice::Earth, Background::Black) => {
                let mut rng = crate::rng::Rng::new(self.seed ^ 0xEA27);
                let earth = Background::Earth(scenario::random_earth(&mut rng));
                if self.kind == "scenario" {
                    // the scenario's sun may be over the night side of this Earth
                    self.sun = scenario::random_sun(&mut rng, &earth, sun_min_off_boresight_deg);
                }
                earth
            }
        };
    }
}

/// The sun asked for (normalised), else `default`.
fn sun_override(sun: Option<[f64; 3]>, default: Vector3<f64>) -> Result<Vector3<f64>, RunError> {
    match sun {
        None => Ok(default),
        Some(s) => {
            let v = Vector3::from(s);
            if !(v.iter().all(|c| c.is_finite()) && v.norm() > 1e-9) {
                return Err(RunError::Sun(s));
            }
            Ok(v.normalize())
        }
    }
}

/// The recording's metadata: the source, the scene and every sensor parameter, so that a
/// recording says how it was made.
fn recording_info(
    poses: &Poses,
    target: &str,
    mesh_scale: f64,
    sensor: &SensorModel,
    depth: &DepthModel,
) -> RecordingInfo {
    let sun = poses.sun;
    let mut info = RecordingInfo {
        source: poses.kind.into(),
        scenario: poses.name.clone(),
        seed: poses.seed,
        rate_hz: poses.rate_hz,
        background: poses.background.name().into(),
        sun_dir: [sun.x, sun.y, sun.z],
        target: target.to_owned(),
        extra: Default::default(),
    };
    info.extra
        .insert("mesh_scale".into(), mesh_scale.to_string());
    put_sensor_metadata(&mut info, sensor, depth);
    if let Background::Earth(e) = &poses.background {
        info.extra.insert(
            "earth_nadir".into(),
            format!("{},{},{}", e.nadir.x, e.nadir.y, e.nadir.z),
        );
        info.extra
            .insert("earth_altitude_km".into(), e.altitude_km.to_string());
    }
    info
}

/// The sensor and depth model's keys of the metadata (as rendered: after a variation's changes).
fn put_sensor_metadata(info: &mut RecordingInfo, sensor: &SensorModel, depth: &DepthModel) {
    for (k, v) in [
        ("sensor_noise", sensor.noise.to_string()),
        ("sensor_full_well_e", sensor.full_well_e.to_string()),
        ("sensor_read_noise_e", sensor.read_noise_e.to_string()),
        ("blur_sigma_px", sensor.blur_sigma_px.to_string()),
        ("depth_noise", depth.noise.to_string()),
        ("depth_sigma_per_m2", depth.sigma_per_m2.to_string()),
        ("depth_holes", depth.holes.to_string()),
    ] {
        info.extra.insert(k.into(), v);
    }
}

impl RenderRun {
    /// Sets up a run from a pose source and overrides.
    pub fn new(source: &PoseSource, opts: &SceneOptions) -> Result<Self, RunError> {
        let camera = opts.camera.unwrap_or_else(CameraModel::default_camera);
        let (mesh, mesh_scale) = match &opts.mesh {
            Some((path, scale)) => (Mesh::load_obj(path, *scale)?, *scale),
            None => (target::mockup(), 1.0),
        };
        let mut poses = match source {
            PoseSource::Scenario {
                kind,
                seed,
                frames,
                rate_hz,
            } => {
                let env = opts
                    .envelope
                    .as_ref()
                    .map_or_else(Envelope::default, |(e, _)| e.clone());
                if let Some((e, src)) = &opts.envelope {
                    let vertices: Vec<_> = mesh.triangles.iter().flat_map(|t| t.p).collect();
                    e.check_fits(&src.path, &camera, &vertices)?;
                }
                Poses::scenario(*kind, *seed, *frames, *rate_hz, &env)?
            }
            PoseSource::Trajectory { path, frames, seed } => {
                Poses::trajectory(path, *frames, *seed)?
            }
        };
        if let Some(choice) = opts.background {
            let sun_off = opts
                .envelope
                .as_ref()
                .map_or(Envelope::default().sun_min_off_boresight_deg, |(e, _)| {
                    e.sun_min_off_boresight_deg
                });
            poses.override_background(choice, sun_off);
        }
        poses.sun = sun_override(opts.sun, poses.sun)?;
        let mut sensor = SensorModel::default();
        let mut depth = DepthModel::default();
        if let Some((_, sigma)) = &opts.camera_file {
            depth.sigma_per_m2 = *sigma as f32;
        }
        sensor.blur_sigma_px = opts.blur_px.max(0.0);
        if opts.no_noise {
            sensor.noise = false;
            depth.noise = false;
        }
        let mut info = recording_info(&poses, &mesh.name, mesh_scale, &sensor, &depth);
        // the envelope of a scenario (a trajectory file has its own poses)
        if matches!(source, PoseSource::Scenario { .. }) {
            let (env, src) = match &opts.envelope {
                Some((e, s)) => (e.clone(), Some(s)),
                None => (Envelope::default(), None),
            };
            info.extra.extend(env.metadata(src));
        }
        let sha = |path: &PathBuf| {
            crate::files::sha256_file(path).map_err(|e| RunError::Unreadable {
                path: path.clone(),
                message: e.to_string(),
            })
        };
        if let Some((path, _)) = &opts.camera_file {
            info.extra
                .insert("camera_file".into(), path.display().to_string());
            info.extra.insert("camera_sha256".into(), sha(path)?);
        }
        if let Some((path, _)) = &opts.mesh {
            info.extra.insert("mesh_sha256".into(), sha(path)?);
        }
        let mut scene = Scene {
            mesh: Arc::new(mesh),
            camera,
            lighting: lighting_for(poses.sun, &poses.background),
            background: poses.background,
            sensor,
            depth,
            seed: poses.seed,
            variation: Default::default(),
        };
        // the variation: drawn from the run's seed, recorded with every value drawn
        let profile = opts
            .variation
            .clone()
            .unwrap_or_else(crate::variation::Profile::nominal);
        let sample = profile.sample(poses.seed);
        let drawn = crate::variation::scene::apply_to_scene(&mut scene, &sample);
        info.extra.extend(profile.metadata(&sample));
        info.extra.extend(drawn);
        if !sample.is_nominal() {
            let s = scene.lighting.sun_dir;
            info.sun_dir = [s.x, s.y, s.z];
            put_sensor_metadata(&mut info, &scene.sensor, &scene.depth);
        }
        Ok(Self {
            scene,
            trajectory: poses.trajectory,
            info,
        })
    }

    /// Renders frame `index` into owned buffers.
    fn render_owned(&self, renderer: &mut Renderer, index: usize) -> (Vec<u8>, Vec<f32>) {
        let mut rgb = vec![0u8; self.scene.camera.rgb.pixels() * 3];
        let mut depth = vec![0f32; self.scene.camera.depth.pixels()];
        let s = &self.trajectory.samples[index];
        renderer.render_moving(
            &self.scene,
            &s.pose,
            self.motion(index).as_ref(),
            s.t_s,
            index as u64,
            &mut rgb,
            &mut depth,
        );
        (rgb, depth)
    }

    /// The target's motion at frame `index` from its neighbours (central difference; one-sided
    /// at the ends), when the variation blurs with it.
    fn motion(&self, index: usize) -> Option<FrameMotion> {
        self.scene.variation.get("optics.exposure_ms")?;
        Some(FrameMotion::at(&self.trajectory.samples, index))
    }

    /// Renders every frame into a recording at `path`, on `threads` threads.
    pub fn render_to_recording(
        &self,
        path: &Path,
        overwrite: bool,
        threads: usize,
        quiet: bool,
    ) -> Result<RenderSummary, RunError> {
        let start = Instant::now();
        let mut writer =
            RecordingWriter::create(path, self.scene.camera, self.info.clone(), overwrite)?;
        let n = self.trajectory.len();
        let mut progress = Progress::new("render", n as u64, quiet);
        let threads = threads.clamp(1, 16).min(n.max(1));
        std::thread::scope(|scope| -> Result<(), RunError> {
            let receivers: Vec<Receiver<(Vec<u8>, Vec<f32>)>> = (0..threads)
                .map(|w| {
                    let (tx, rx) = sync_channel(2);
                    scope.spawn(move || {
                        let mut renderer = Renderer::new(self.scene.camera);
                        for i in (w..n).step_by(threads) {
                            if tx.send(self.render_owned(&mut renderer, i)).is_err() {
                                return; // the writer stopped on an error
                            }
                        }
                    });
                    rx
                })
                .collect();
            for i in 0..n {
                if crate::signal::interrupted() {
                    // dropping the receivers stops the workers; dropping the writer removes
                    // the partial file
                    return Err(RunError::Interrupted {
                        path: path.to_owned(),
                        frames: i,
                        total: n,
                    });
                }
                let (rgb, depth) = receivers[i % threads]
                    .recv()
                    .expect("render worker finished early");
                let s = &self.trajectory.samples[i];
                writer.write_frame(s.t_ns(), &rgb, &depth, Some(&s.pose))?;
                progress.inc(1);
            }
            Ok(())
        })?;
        progress.finish();
        let path = writer.finish()?;
        let elapsed_s = start.elapsed().as_secs_f64();
        Ok(RenderSummary {
            path,
            frames: n as u64,
            elapsed_s,
            frames_per_s: n as f64 / elapsed_s.max(1e-9),
            threads,
        })
    }
}

/// What a render did.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// Recording written.
    pub path: PathBuf,
    /// Frames.
    pub frames: u64,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// Throughput.
    pub frames_per_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Frames rendered on demand straight into the destination (shared memory on replay).
pub struct RenderSource<'a> {
    run: &'a RenderRun,
    renderer: Renderer,
    next: usize,
    scratch_depth: Vec<f32>,
}

impl<'a> RenderSource<'a> {
    /// A source rendering `run` frame by frame.
    pub fn new(run: &'a RenderRun) -> Self {
        Self {
            run,
            renderer: Renderer::new(run.scene.camera),
            next: 0,
            scratch_depth: vec![0.0; run.scene.camera.depth.pixels()],
        }
    }
}

impl FrameSource for RenderSource<'_> {
    fn camera(&self) -> CameraModel {
        self.run.scene.camera
    }

    fn len(&self) -> u64 {
        self.run.trajectory.len() as u64
    }

    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>> {
        let i = self.next;
        let s = self.run.trajectory.samples.get(i)?;
        self.next += 1;
        self.renderer.render_moving(
            &self.run.scene,
            &s.pose,
            self.run.motion(i).as_ref(),
            s.t_s,
            i as u64,
            rgb.init_mut(),
            &mut self.scratch_depth,
        );
        // the depth plane is 4-byte aligned in shared memory, but stay correct if it is not
        for (dst, d) in depth_le
            .init_mut()
            .chunks_exact_mut(4)
            .zip(&self.scratch_depth)
        {
            dst.copy_from_slice(&d.to_le_bytes());
        }
        Some(Ok(FrameStamp {
            seq: i as u64,
            t_ns: s.t_ns(),
        }))
    }
}
