//! Training data for `models/`: single frames sampled over the envelope and whole sequences for
//! the LSTM, rendered by the same renderer as recordings.
//!
//! Layout under the output folder:
//! ```text
//! manifest.json                 command, seeds, counts, camera, envelope; written last
//! singles/labels.csv            one row per frame (columns: LABEL_COLUMNS)
//! singles/rgb/000000.png        RGB8
//! singles/depth/000000.npy      float32 H_d × W_d, metres, 0 = no depth
//! sequences/0000/labels.csv     one row per frame of sequence 0000
//! sequences/0000/rgb/0000.png
//! sequences/0000/depth/0000.npy
//! ```
//! Labels are in our convention (DESIGN §4: x_C = R x_R + t, q = quaternion of R, the 12-value
//! head `r11 r21 r31 r12 … r33 tX tY tZ`) plus SPEED-style fields: `q_vbs2tango` is the
//! quaternion of Rᵀ and `r_Vo2To_vbs` is t. The same seed gives the same files; a folder
//! without `manifest.json` is incomplete.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::sync_channel;

use nalgebra::Vector3;
use serde::Serialize;

use crate::background::Background;
use crate::camera::CameraModel;
use crate::camera_file::{self, CameraSpec};
use crate::envelope::{self, Envelope, EnvelopeError, EnvelopeSource};
use crate::mesh::{Mesh, MeshError};
use crate::pose::{Pose, envelope_attitude};
use crate::progress::Progress;
use crate::render::{DepthModel, Renderer, Scene, SensorModel};
use crate::rng::{Rng, derive_seed};
use crate::scenario::{self, DEFAULT_RATE_HZ, ScenarioKind, envelope_angles, lighting_for};
use crate::target;
use crate::variation::effects::FrameMotion;
use crate::variation::scene::apply_to_scene;
use crate::variation::{Mix, Profile};

/// Columns of every `labels.csv`.
pub const LABEL_COLUMNS: [&str; 38] = [
    "index",
    "t_s",
    "rgb",
    "depth",
    "background",
    "x",
    "y",
    "z",
    "qw",
    "qx",
    "qy",
    "qz",
    "r11",
    "r21",
    "r31",
    "r12",
    "r22",
    "r32",
    "r13",
    "r23",
    "r33",
    "q_vbs2tango_w",
    "q_vbs2tango_x",
    "q_vbs2tango_y",
    "q_vbs2tango_z",
    "r_Vo2To_vbs_x",
    "r_Vo2To_vbs_y",
    "r_Vo2To_vbs_z",
    "alpha_deg",
    "beta_deg",
    "gamma_deg",
    "sun_x",
    "sun_y",
    "sun_z",
    "range_m",
    "depth_valid_fraction",
    "scenario",
    "variation",
];

/// What to generate.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetSpec {
    /// Single frames.
    pub singles: usize,
    /// Sequences.
    pub sequences: usize,
    /// Frames per sequence.
    pub sequence_length: usize,
    /// Sequence frame rate, Hz.
    pub rate_hz: f64,
    /// Master seed; every frame's seed derives from it.
    pub seed: u64,
    /// Fraction of single frames with the Earth behind the target; `None`: the envelope's.
    pub earth_fraction: Option<f64>,
    /// Variation profiles and their shares: each single frame and each sequence draws one
    /// (by its index, from the master seed), then its parameters from its own seed.
    #[serde(serialize_with = "mix_json")]
    pub variation: Mix,
}

fn mix_json<S: serde::Serializer>(m: &Mix, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(m.parts.len()))?;
    for (p, f) in &m.parts {
        seq.serialize_element(&serde_json::json!({
            "profile": p.name,
            "source": p.source,
            "sha256": p.sha256,
            "fraction": f,
        }))?;
    }
    seq.end()
}

/// The target, camera and envelope of a dataset (the built-in ones where `None`).
#[derive(Debug, Clone, Default)]
pub struct DatasetScene {
    /// Wavefront OBJ and its scale instead of the built-in mock-up.
    pub mesh: Option<(PathBuf, f64)>,
    /// Camera file ([`crate::camera_file`]).
    pub camera: Option<PathBuf>,
    /// Envelope file ([`crate::envelope`]).
    pub envelope: Option<PathBuf>,
}

impl Default for DatasetSpec {
    fn default() -> Self {
        Self {
            singles: 10_000,
            sequences: 300,
            sequence_length: 40,
            rate_hz: DEFAULT_RATE_HZ,
            seed: 1,
            earth_fraction: None,
            variation: Mix::nominal(),
        }
    }
}

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// File system error.
    #[error("dataset {path}: {message}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// A complete dataset is already there.
    #[error("dataset {0} already holds a manifest.json (remove it or pass --force)")]
    Exists(PathBuf),
    /// Nothing to do.
    #[error("dataset: nothing to generate (singles and sequences are both 0)")]
    Empty,
    /// The mesh was refused.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The camera file was refused.
    #[error(transparent)]
    Camera(#[from] camera_file::CameraFileError),
    /// The envelope file was refused, or the target leaves the image in it.
    #[error(transparent)]
    Envelope(#[from] EnvelopeError),
    /// `--earth-fraction` is not in [0, 1].
    #[error("dataset: --earth-fraction {0} must lie within [0, 1]")]
    EarthFraction(f64),
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> DatasetError {
    DatasetError::Io {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// One frame to render.
#[derive(Debug, Clone)]
struct Job {
    dir: PathBuf,
    stem: String,
    index: usize,
    t_s: f64,
    pose: Pose,
    background: Background,
    sun: Vector3<f64>,
    seed: u64,
    frame_index: u64,
    scenario: &'static str,
    /// Its variation profile (drawn from with `seed`).
    variation: Profile,
    /// The target's relative motion, for a profile's motion blur.
    motion: FrameMotion,
}

/// A single frame drawn uniformly over the envelope (DESIGN §9).
fn single_job(spec: &DatasetSpec, env: &Envelope, earth: f64, root: &Path, i: usize) -> Job {
    let mut rng = Rng::new(derive_seed(spec.seed, 0x51_0000_0000 + i as u64));
    let z = rng.range(env.range_min_m(), env.range_max_m());
    let x = rng.range(-env.lateral_x_over_z_max, env.lateral_x_over_z_max) * z;
    let y = rng.range(-env.lateral_y_over_z_max, env.lateral_y_over_z_max) * z;
    let rad = |r: [f64; 2]| (r[0].to_radians(), r[1].to_radians());
    let (a_lo, a_hi) = if env.alpha_is_free() {
        (0.0, std::f64::consts::TAU)
    } else {
        rad(env.alpha_deg)
    };
    let (b_lo, b_hi) = rad(env.beta_deg);
    let (g_lo, g_hi) = rad(env.gamma_deg);
    let r = envelope_attitude(
        rng.range(a_lo, a_hi),
        rng.range(b_lo, b_hi),
        rng.range(g_lo, g_hi),
    );
    let background: Background = if rng.uniform() < earth {
        Background::Earth(scenario::random_earth(&mut rng))
    } else {
        Background::Black
    };
    let sun = scenario::random_sun(&mut rng, &background, env.sun_min_off_boresight_deg);
    let seed = rng.next_u64();
    // a velocity for motion blur: any direction, up to the envelope's speed (a separate stream,
    // so the frames of a nominal dataset stay as they were)
    let mut mrng = Rng::new(derive_seed(seed, 0x0B1A));
    let velocity = Vector3::from(mrng.unit_vector()) * mrng.range(0.0, env.speed_max_m_s);
    Job {
        dir: root.join("singles"),
        stem: format!("{i:06}"),
        index: i,
        t_s: 0.0,
        pose: Pose::new(r, Vector3::new(x, y, z)),
        background,
        sun,
        seed,
        frame_index: 0,
        scenario: "single",
        variation: spec.variation.pick(spec.seed, i as u64).clone(),
        motion: FrameMotion {
            position: Vector3::new(x, y, z),
            velocity,
        },
    }
}

/// The frames of sequence `j`: the built-in scenarios in turn, each with its own seed.
fn sequence_jobs(spec: &DatasetSpec, env: &Envelope, root: &Path, j: usize) -> Vec<Job> {
    let kind = ScenarioKind::ALL[j % ScenarioKind::ALL.len()];
    let seed = derive_seed(spec.seed, 0x5E_0000_0000 + j as u64);
    let mut s = scenario::build(kind, seed, spec.sequence_length, spec.rate_hz, env);
    // half the non-Earth scenarios get the Earth too, so both backgrounds are in every kind
    // (unless the envelope has no Earth: then approach-earth is the only one with it)
    if matches!(s.background, Background::Black)
        && (j / ScenarioKind::ALL.len()) % 2 == 1
        && env.earth_fraction > 0.0
    {
        let mut rng = Rng::new(seed);
        s.background = Background::Earth(scenario::random_earth(&mut rng));
        let sun = scenario::random_sun(&mut rng, &s.background, env.sun_min_off_boresight_deg);
        s.lighting = lighting_for(sun, &s.background);
    }
    let dir = root.join("sequences").join(format!("{j:04}"));
    let variation = spec
        .variation
        .pick(derive_seed(spec.seed, 0x5E), j as u64)
        .clone();
    let samples = &s.trajectory.samples;
    samples
        .iter()
        .enumerate()
        .map(|(k, smp)| Job {
            dir: dir.clone(),
            stem: format!("{k:04}"),
            index: k,
            t_s: smp.t_s,
            pose: smp.pose,
            background: s.background,
            sun: s.lighting.sun_dir,
            seed,
            frame_index: k as u64,
            scenario: kind.name(),
            variation: variation.clone(),
            motion: FrameMotion::at(samples, k),
        })
        .collect()
}

/// Manifest written at the end.
#[derive(Debug, Serialize)]
struct Manifest<'a> {
    generator: String,
    command: Vec<String>,
    spec: &'a DatasetSpec,
    camera: CameraModel,
    camera_file: Option<FileRef>,
    depth_sigma_per_m2: f64,
    target: TargetRef,
    envelope: serde_json::Value,
    conventions: &'static str,
    label_columns: Vec<&'static str>,
    singles_dir: &'static str,
    sequences_dir: &'static str,
    sequences: Vec<SequenceEntry>,
    frames_total: usize,
    depth_valid_fraction_mean: f64,
}

/// A file the dataset was made from.
#[derive(Debug, Serialize)]
struct FileRef {
    path: String,
    sha256: String,
}

/// The target the dataset shows.
#[derive(Debug, Serialize)]
struct TargetRef {
    /// Mesh name (the OBJ's file name, or the built-in mock-up's).
    name: String,
    /// The OBJ given, `None` for the built-in mock-up.
    mesh: Option<FileRef>,
    /// Scale applied to its vertices.
    scale: f64,
}

fn file_ref(path: &Path) -> Result<FileRef, DatasetError> {
    Ok(FileRef {
        path: path.display().to_string(),
        sha256: crate::files::sha256_file(path).map_err(|e| io_err(path, e))?,
    })
}

#[derive(Debug, Serialize)]
struct SequenceEntry {
    dir: String,
    scenario: &'static str,
    seed: u64,
    frames: usize,
    background: &'static str,
    variation: String,
}

/// Result of rendering one job.
struct Rendered {
    row: Vec<String>,
    valid_fraction: f64,
}

fn render_job(
    renderer: &mut Renderer,
    base: &Scene,
    job: &Job,
    rgb: &mut [u8],
    depth: &mut [f32],
) -> Result<Rendered, DatasetError> {
    let mut scene = base.clone();
    scene.background = job.background;
    scene.lighting = lighting_for(job.sun, &job.background);
    scene.seed = job.seed;
    let sample = job.variation.sample(job.seed);
    // what the draws did to the target follows from the frame's seed; the labels name the profile
    let _ = apply_to_scene(&mut scene, &sample);
    renderer.render_moving(
        &scene,
        &job.pose,
        Some(&job.motion),
        job.t_s,
        job.frame_index,
        rgb,
        depth,
    );
    let sun = scene.lighting.sun_dir;
    let scene = &scene;
    let cam = scene.camera;
    let rgb_rel = format!("rgb/{}.png", job.stem);
    let depth_rel = format!("depth/{}.npy", job.stem);
    let rgb_path = job.dir.join(&rgb_rel);
    let png = std::fs::File::create(&rgb_path).map_err(|e| io_err(&rgb_path, e))?;
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        std::io::BufWriter::new(png),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    );
    image::ImageEncoder::write_image(
        enc,
        rgb,
        cam.rgb.width,
        cam.rgb.height,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| io_err(&rgb_path, e))?;
    let depth_path = job.dir.join(&depth_rel);
    let arr = ndarray::ArrayView2::from_shape(
        (cam.depth.height as usize, cam.depth.width as usize),
        &*depth,
    )
    .expect("depth buffer matches the camera");
    ndarray_npy::write_npy(&depth_path, &arr).map_err(|e| io_err(&depth_path, e))?;
    let valid = depth.iter().filter(|&&d| d > 0.0).count();
    let p = &job.pose;
    let q = p.wxyz();
    // SPEED-style: quaternion of Rᵀ (the conjugate), translation t
    let qs = [q[0], -q[1], -q[2], -q[3]];
    let (a, b, g) = envelope_angles(&p.rotation);
    let t = p.translation;
    let mut row = vec![
        job.index.to_string(),
        job.t_s.to_string(),
        rgb_rel,
        depth_rel,
        job.background.name().to_string(),
    ];
    row.extend([t.x, t.y, t.z].iter().map(f64::to_string));
    row.extend(q.iter().map(f64::to_string));
    row.extend(p.head12()[..9].iter().map(f64::to_string));
    row.extend(qs.iter().map(f64::to_string));
    row.extend([t.x, t.y, t.z].iter().map(f64::to_string));
    row.extend(
        [a.to_degrees(), b.to_degrees(), g.to_degrees()]
            .iter()
            .map(f64::to_string),
    );
    row.extend([sun.x, sun.y, sun.z].iter().map(f64::to_string));
    row.push(t.norm().to_string());
    let valid_fraction = valid as f64 / depth.len() as f64;
    row.push(valid_fraction.to_string());
    row.push(job.scenario.to_string());
    row.push(job.variation.name.clone());
    debug_assert_eq!(row.len(), LABEL_COLUMNS.len());
    Ok(Rendered {
        row,
        valid_fraction,
    })
}

/// The manifest's `envelope`: every key of the envelope, the attitude convention, the
/// singles' Earth share used, and the file with its sha256 (`null` for the built-in one).
fn envelope_json(env: &Envelope, source: Option<&EnvelopeSource>, earth: f64) -> serde_json::Value {
    let mut v = serde_json::to_value(env).expect("an envelope serialises");
    let o = v.as_object_mut().expect("an envelope is a table");
    o.insert(
        "attitude".into(),
        "R = Ry(alpha) Rx(beta) Rz(gamma) about the camera axes, degrees".into(),
    );
    o.insert("singles_earth_fraction".into(), earth.into());
    o.insert(
        "file".into(),
        source.map_or(serde_json::Value::Null, |s| {
            s.path.display().to_string().into()
        }),
    );
    o.insert(
        "sha256".into(),
        source.map_or(serde_json::Value::Null, |s| s.sha256.clone().into()),
    );
    v
}

/// Writes the dataset; returns the number of frames.
///
/// Everything is checked before anything is written: the mesh loads, the camera and envelope
/// files are valid, and the target stays inside the image over the envelope.
pub fn write_dataset(
    root: &Path,
    spec: &DatasetSpec,
    inputs: &DatasetScene,
    threads: usize,
    overwrite: bool,
    quiet: bool,
) -> Result<usize, DatasetError> {
    if spec.singles == 0 && spec.sequences == 0 {
        return Err(DatasetError::Empty);
    }
    let mesh = match &inputs.mesh {
        Some((path, scale)) => Mesh::load_obj(path, *scale)?,
        None => target::mockup(),
    };
    let target = TargetRef {
        name: mesh.name.clone(),
        mesh: inputs.mesh.as_ref().map(|(p, _)| file_ref(p)).transpose()?,
        scale: inputs.mesh.as_ref().map_or(1.0, |(_, s)| *s),
    };
    let cam: CameraSpec = match &inputs.camera {
        Some(p) => camera_file::load(p)?,
        None => CameraSpec::default(),
    };
    let camera_ref = inputs.camera.as_deref().map(file_ref).transpose()?;
    let (env, env_source): (Envelope, Option<EnvelopeSource>) =
        envelope::load_or_default(inputs.envelope.as_deref())?;
    let env_path = inputs
        .envelope
        .clone()
        .unwrap_or_else(|| PathBuf::from("built-in"));
    let vertices: Vec<Vector3<f64>> = mesh.triangles.iter().flat_map(|t| t.p).collect();
    env.check_fits(&env_path, &cam.camera, &vertices)?;
    let earth = spec.earth_fraction.unwrap_or(env.earth_fraction);
    if !(0.0..=1.0).contains(&earth) {
        return Err(DatasetError::EarthFraction(earth));
    }
    let manifest_path = root.join("manifest.json");
    if manifest_path.exists() && !overwrite {
        return Err(DatasetError::Exists(root.to_owned()));
    }
    let _ = std::fs::remove_file(&manifest_path);
    let mut groups: Vec<(PathBuf, Vec<Job>)> = Vec::new();
    if spec.singles > 0 {
        groups.push((
            root.join("singles"),
            (0..spec.singles)
                .map(|i| single_job(spec, &env, earth, root, i))
                .collect(),
        ));
    }
    let mut entries = Vec::new();
    for j in 0..spec.sequences {
        let jobs = sequence_jobs(spec, &env, root, j);
        entries.push(SequenceEntry {
            dir: format!("sequences/{j:04}"),
            scenario: jobs[0].scenario,
            seed: jobs[0].seed,
            frames: jobs.len(),
            background: jobs[0].background.name(),
            variation: jobs[0].variation.name.clone(),
        });
        groups.push((jobs[0].dir.clone(), jobs));
    }
    for (dir, _) in &groups {
        for sub in ["rgb", "depth"] {
            let d = dir.join(sub);
            std::fs::create_dir_all(&d).map_err(|e| io_err(&d, e))?;
        }
    }
    let camera = cam.camera;
    let base = Scene {
        mesh: Arc::new(mesh),
        camera,
        lighting: lighting_for(Vector3::z(), &Background::Black),
        background: Background::Black,
        sensor: SensorModel::default(),
        depth: DepthModel {
            sigma_per_m2: cam.depth_sigma_per_m2 as f32,
            ..DepthModel::default()
        },
        seed: 0,
        variation: crate::variation::Sample::default(),
    };
    let all: Vec<(usize, &Job)> = groups
        .iter()
        .enumerate()
        .flat_map(|(g, (_, jobs))| jobs.iter().map(move |j| (g, j)))
        .collect();
    let total = all.len();
    let threads = threads.clamp(1, 16).min(total);
    let mut progress = Progress::new("dataset", total as u64, quiet);
    let mut rows: Vec<Vec<Vec<String>>> = groups
        .iter()
        .map(|(_, j)| Vec::with_capacity(j.len()))
        .collect();
    let mut valid_sum = 0.0;
    std::thread::scope(|scope| -> Result<(), DatasetError> {
        let receivers: Vec<_> = (0..threads)
            .map(|w| {
                let (tx, rx) = sync_channel::<Result<Rendered, DatasetError>>(4);
                let (all, base) = (&all, &base);
                scope.spawn(move || {
                    let mut renderer = Renderer::new(base.camera);
                    let mut rgb = vec![0u8; base.camera.rgb.pixels() * 3];
                    let mut depth = vec![0f32; base.camera.depth.pixels()];
                    for (_, job) in all.iter().skip(w).step_by(threads) {
                        let r = render_job(&mut renderer, base, job, &mut rgb, &mut depth);
                        let failed = r.is_err();
                        if tx.send(r).is_err() || failed {
                            return;
                        }
                    }
                });
                rx
            })
            .collect();
        for (i, (g, _)) in all.iter().enumerate() {
            let r = receivers[i % threads]
                .recv()
                .expect("dataset worker stopped early")?;
            valid_sum += r.valid_fraction;
            rows[*g].push(r.row);
            progress.inc(1);
        }
        Ok(())
    })?;
    progress.finish();
    for ((dir, _), rows) in groups.iter().zip(&rows) {
        let path = dir.join("labels.csv");
        let mut w = csv::Writer::from_path(&path).map_err(|e| io_err(&path, e))?;
        w.write_record(LABEL_COLUMNS)
            .map_err(|e| io_err(&path, e))?;
        for r in rows {
            w.write_record(r).map_err(|e| io_err(&path, e))?;
        }
        w.flush().map_err(|e| io_err(&path, e))?;
    }
    let manifest = Manifest {
        generator: format!("sim-feeder {}", env!("CARGO_PKG_VERSION")),
        command: std::env::args().collect(),
        spec,
        camera,
        camera_file: camera_ref,
        depth_sigma_per_m2: cam.depth_sigma_per_m2,
        target,
        envelope: envelope_json(&env, env_source.as_ref(), earth),
        conventions: "x_C = R x_R + t; q = Hamilton (w, x, y, z) of R; r11..r33 = R column by column (12-value head order); \
                      q_vbs2tango = quaternion of R^T; r_Vo2To_vbs = t; depth metres along +Z, 0 = no depth",
        label_columns: LABEL_COLUMNS.to_vec(),
        singles_dir: "singles",
        sequences_dir: "sequences",
        sequences: entries,
        frames_total: total,
        depth_valid_fraction_mean: valid_sum / total as f64,
    };
    let partial = root.join("manifest.json.partial");
    let mut f = std::fs::File::create(&partial).map_err(|e| io_err(&partial, e))?;
    f.write_all(
        serde_json::to_string_pretty(&manifest)
            .expect("manifest serialises")
            .as_bytes(),
    )
    .and_then(|_| f.sync_all())
    .map_err(|e| io_err(&partial, e))?;
    std::fs::rename(&partial, &manifest_path).map_err(|e| io_err(&manifest_path, e))?;
    Ok(total)
}
