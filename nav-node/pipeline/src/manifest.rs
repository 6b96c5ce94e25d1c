//! The model manifest (`models/<name>/manifest.toml`, DESIGN §8): files, shapes, normalisation.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

/// Why a manifest or its files were refused. Every variant names the file and the value.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// Unreadable file.
    #[error("model manifest {path}: cannot read it")]
    Read {
        /// File.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// Not a manifest: TOML syntax, a missing key or a wrong type.
    #[error("model manifest {path}: {error}")]
    Parse {
        /// File.
        path: PathBuf,
        /// The parser's error: it names the key and line, so it is the message.
        error: toml::de::Error,
    },
    /// A model file named by the manifest is missing.
    #[error("model {path}: file not found (named by {manifest})")]
    Missing {
        /// Model file.
        path: PathBuf,
        /// Manifest.
        manifest: PathBuf,
    },
    /// A model file's hash differs from the manifest's.
    #[error("model {path}: sha256 {actual} differs from the manifest's {expected}")]
    Hash {
        /// Model file.
        path: PathBuf,
        /// Manifest value.
        expected: String,
        /// Computed value.
        actual: String,
    },
    /// A stage the node needs is absent, or its tensors are not as the node needs them.
    #[error("model manifest {path}: {message}")]
    Layout {
        /// Manifest.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A tensor of a model's interface.
#[derive(Debug, Clone, Deserialize, PartialEq, Eq)]
pub struct TensorSpec {
    /// Name.
    pub name: String,
    /// Concrete shape.
    pub shape: Vec<usize>,
    /// Element type (`float32`).
    pub dtype: String,
}

/// One ONNX file.
#[derive(Debug, Clone, Deserialize)]
pub struct FileSpec {
    /// File name, relative to the manifest.
    pub file: String,
    /// sha256 of the file, hex.
    pub sha256: String,
    /// Golden vectors (`.npz`), relative to the manifest.
    #[serde(default)]
    pub golden: String,
    /// Parameters.
    #[serde(default)]
    pub parameters: u64,
    /// FLOPs of one run.
    #[serde(default)]
    pub flops: u64,
    /// Inputs in order.
    pub inputs: Vec<TensorSpec>,
    /// Outputs in order.
    pub outputs: Vec<TensorSpec>,
}

/// RGB normalisation: x = (u8 · scale − mean) / std per channel, after an optional
/// `downsample` × `downsample` mean of the u8 image (done by the node while it normalises).
#[derive(Debug, Clone, Deserialize)]
pub struct RgbNorm {
    /// (height, width) of the RGB plane the model expects in frames.
    #[serde(default)]
    pub image: Option<[usize; 2]>,
    /// Block size of the mean taken before normalising (1: none; 2: 2×2, remainder dropped).
    #[serde(default = "one")]
    pub downsample: usize,
    /// Multiplier of the u8 value.
    pub scale: f64,
    /// Per-channel mean.
    pub mean: [f64; 3],
    /// Per-channel standard deviation.
    pub std: [f64; 3],
}

/// Depth normalisation: x = metres · scale; no depth stays `invalid_value`; after an optional
/// `downsample` × `downsample` maximum (valid depths are > 0, so the max keeps a measurement
/// over the holes of its block).
#[derive(Debug, Clone, Deserialize)]
pub struct DepthNorm {
    /// (height, width) of the depth plane the model expects in frames.
    #[serde(default)]
    pub image: Option<[usize; 2]>,
    /// Block size of the maximum taken before scaling (1: none; 2: 2×2, remainder dropped).
    #[serde(default = "one")]
    pub downsample: usize,
    /// Multiplier of metres.
    pub scale: f64,
    /// Input value of a pixel without depth.
    pub invalid_value: f64,
}

fn one() -> usize {
    1
}

/// `[normalisation]`.
#[derive(Debug, Clone, Deserialize)]
pub struct Normalisation {
    /// RGB.
    pub rgb: RgbNorm,
    /// Depth.
    pub depth: DepthNorm,
}

/// `[target]`: the target model the refinement registers against (`sim-feeder target-model`).
#[derive(Debug, Clone, Deserialize)]
pub struct TargetSpec {
    /// PLY file, relative to the manifest.
    pub file: String,
    /// sha256 of the file, hex.
    pub sha256: String,
    /// Mesh name.
    #[serde(default)]
    pub mesh: String,
    /// Scale the mesh was written at.
    #[serde(default)]
    pub scale: f64,
    /// Vertices in the file.
    #[serde(default)]
    pub vertices: u64,
    /// Faces in the file.
    #[serde(default)]
    pub faces: u64,
}

/// `[camera]`: the camera the model was trained for (the dataset's; written by the training
/// recipe). Older manifests have none.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ManifestCamera {
    /// RGB width, pixels.
    pub rgb_width: u32,
    /// RGB height, pixels.
    pub rgb_height: u32,
    /// Depth width, pixels.
    pub depth_width: u32,
    /// Depth height, pixels.
    pub depth_height: u32,
    /// RGB focal length along x, pixels.
    pub fx_px: f64,
    /// RGB focal length along y, pixels.
    pub fy_px: f64,
    /// RGB principal point x, pixels.
    pub cx_px: f64,
    /// RGB principal point y, pixels.
    pub cy_px: f64,
    /// Depth noise σ = k·z² of the training data, m per m².
    #[serde(default)]
    pub depth_sigma_per_m2: Option<f64>,
}

/// A parsed manifest.
#[derive(Debug, Clone, Deserialize)]
pub struct Manifest {
    /// Model name.
    pub name: String,
    /// Head type (`rotmat12`).
    pub head: String,
    /// Total parameters.
    pub parameters: u64,
    /// Input normalisation.
    pub normalisation: Normalisation,
    /// Files by stage (`rgb`, `depth`, `recurrent`).
    pub files: BTreeMap<String, FileSpec>,
    /// The target model, when the manifest has one.
    #[serde(default)]
    pub target: Option<TargetSpec>,
    /// The camera the model was trained for, when the manifest says.
    #[serde(default)]
    pub camera: Option<ManifestCamera>,
    /// Evaluation results, as recorded.
    #[serde(default)]
    pub evaluation: toml::Table,
    /// Manifest path (not in the file).
    #[serde(skip)]
    pub path: PathBuf,
    /// First 8 bytes of the manifest's sha256, big-endian (the pose message's model id).
    #[serde(skip)]
    pub model_id: u64,
}

impl Manifest {
    /// Reads `path` and checks its layout (not the files; see [`Self::verify_files`]).
    pub fn load(path: &Path) -> Result<Self, ManifestError> {
        let bytes = std::fs::read(path).map_err(|source| ManifestError::Read {
            path: path.to_owned(),
            source,
        })?;
        let text = String::from_utf8_lossy(&bytes);
        let mut m: Manifest = toml::from_str(&text).map_err(|error| ManifestError::Parse {
            path: path.to_owned(),
            error,
        })?;
        m.path = path.to_owned();
        let digest = Sha256::digest(&bytes);
        m.model_id = u64::from_be_bytes(digest[..8].try_into().expect("8 bytes"));
        m.check_layout()?;
        Ok(m)
    }

    fn layout_err(&self, message: String) -> ManifestError {
        ManifestError::Layout {
            path: self.path.clone(),
            message,
        }
    }

    fn check_layout(&self) -> Result<(), ManifestError> {
        if self.head != "rotmat12" {
            return Err(self.layout_err(format!(
                "head `{}` is not supported (the node reads rotmat12)",
                self.head
            )));
        }
        let counts = [("rgb", 1, 1), ("depth", 1, 1), ("recurrent", 3, 3)];
        for (stage, ins, outs) in counts {
            let f = self
                .files
                .get(stage)
                .ok_or_else(|| self.layout_err(format!("no [files.{stage}]")))?;
            if f.inputs.len() != ins || f.outputs.len() != outs {
                return Err(self.layout_err(format!(
                    "files.{stage} has {} inputs and {} outputs, the node needs {ins} and {outs}",
                    f.inputs.len(),
                    f.outputs.len()
                )));
            }
            for t in f.inputs.iter().chain(&f.outputs) {
                if t.dtype != "float32" {
                    return Err(self.layout_err(format!(
                        "files.{stage}: tensor `{}` is {}, not float32",
                        t.name, t.dtype
                    )));
                }
            }
        }
        let rgb = &self.files["rgb"];
        let depth = &self.files["depth"];
        let rec = &self.files["recurrent"];
        let rgb_shape = &rgb.inputs[0].shape;
        let depth_shape = &depth.inputs[0].shape;
        if rgb_shape.len() != 4 || rgb_shape[0] != 1 || rgb_shape[1] != 3 {
            return Err(self.layout_err(format!(
                "files.rgb input `{}` is {rgb_shape:?}, not 1x3xHxW",
                rgb.inputs[0].name
            )));
        }
        if depth_shape.len() != 4 || depth_shape[0] != 1 || depth_shape[1] != 1 {
            return Err(self.layout_err(format!(
                "files.depth input `{}` is {depth_shape:?}, not 1x1xHxW",
                depth.inputs[0].name
            )));
        }
        let features = self.features();
        if rec.inputs[0].shape != [1, features] {
            return Err(self.layout_err(format!(
                "files.recurrent input `{}` is {:?}, but the backbones give 1x{features} features",
                rec.inputs[0].name, rec.inputs[0].shape
            )));
        }
        for (what, ds, image, shape) in [
            (
                "rgb",
                self.normalisation.rgb.downsample,
                self.normalisation.rgb.image,
                rgb_shape,
            ),
            (
                "depth",
                self.normalisation.depth.downsample,
                self.normalisation.depth.image,
                depth_shape,
            ),
        ] {
            if !matches!(ds, 1 | 2) {
                return Err(self.layout_err(format!(
                    "normalisation.{what}.downsample = {ds}, the node supports 1 and 2"
                )));
            }
            if ds != 1 && image.is_none() {
                return Err(self.layout_err(format!(
                    "normalisation.{what}: downsample {ds} needs `image = [height, width]`"
                )));
            }
            if let Some([h, w]) = image
                && (h / ds, w / ds) != (shape[2], shape[3])
            {
                return Err(self.layout_err(format!(
                    "normalisation.{what}: a {h}x{w} image downsampled by {ds} is not the model input {shape:?}"
                )));
            }
        }
        let h = &rec.inputs[1].shape;
        if h.len() != 3
            || rec.inputs[2].shape != *h
            || rec.outputs[1].shape != *h
            || rec.outputs[2].shape != *h
        {
            return Err(self.layout_err(format!(
                "files.recurrent state tensors differ in shape (h {h:?})"
            )));
        }
        if rec.outputs[0].shape != [1, 12] {
            return Err(self.layout_err(format!(
                "files.recurrent output `{}` is {:?}, not 1x12",
                rec.outputs[0].name, rec.outputs[0].shape
            )));
        }
        Ok(())
    }

    /// Width of the concatenated backbone features.
    pub fn features(&self) -> usize {
        let last = |s: &str| {
            self.files[s].outputs[0]
                .shape
                .iter()
                .skip(1)
                .product::<usize>()
        };
        last("rgb") + last("depth")
    }

    /// Elements of the LSTM state (h or c).
    pub fn state_len(&self) -> usize {
        self.files["recurrent"].inputs[1].shape.iter().product()
    }

    /// (height, width) of the RGB plane frames must carry.
    pub fn rgb_hw(&self) -> (usize, usize) {
        let n = &self.normalisation.rgb;
        let s = &self.files["rgb"].inputs[0].shape;
        n.image
            .map_or((s[2] * n.downsample, s[3] * n.downsample), |[h, w]| (h, w))
    }

    /// (height, width) of the depth plane frames must carry.
    pub fn depth_hw(&self) -> (usize, usize) {
        let n = &self.normalisation.depth;
        let s = &self.files["depth"].inputs[0].shape;
        n.image
            .map_or((s[2] * n.downsample, s[3] * n.downsample), |[h, w]| (h, w))
    }

    /// Path of a file named by the manifest.
    pub fn resolve(&self, file: &str) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(file)
    }

    /// Checks that every file the manifest names (models, target) exists and matches its
    /// sha256.
    pub fn verify_files(&self) -> Result<(), ManifestError> {
        let target = self.target.iter().map(|t| (&t.file, &t.sha256));
        for (file, sha256) in self
            .files
            .values()
            .map(|s| (&s.file, &s.sha256))
            .chain(target)
        {
            let path = self.resolve(file);
            let bytes = std::fs::read(&path).map_err(|_| ManifestError::Missing {
                path: path.clone(),
                manifest: self.path.clone(),
            })?;
            let actual = hex(&Sha256::digest(&bytes));
            if &actual != sha256 {
                return Err(ManifestError::Hash {
                    path,
                    expected: sha256.clone(),
                    actual,
                });
            }
        }
        Ok(())
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
