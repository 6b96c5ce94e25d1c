//! Import of a folder of images, depth maps and poses into a recording.
//!
//! Folder layout:
//! ```text
//! poses.csv     t_s,x,y,z,qw,qx,qy,qz,rgb,depth   (trajectory columns of DESIGN §9, plus the
//!               two file names relative to the folder; extra columns are ignored)
//! camera.toml   optional ([`crate::camera_file`]; `--camera FILE` instead): `hfov_deg = 18.0`,
//!               or `fx`, `fy`, `cx`, `cy` of the RGB image in pixels, flat or in `[rgb]`; sizes
//!               may be left out (the images give them); without it the camera has DESIGN §4's
//!               18° field of view, centred
//! <rgb files>   PNG, 8-bit RGB (RGBA drops alpha, grey is replicated), all one size
//! <depth files> `.npy` float32 or float64 H × W in metres, or 16-bit PNG in millimetres;
//!               0 = no depth; all one size. NaN or ±inf become 0 and are counted.
//! ```
//! The poses are the ground truth of the recording.

use std::path::{Path, PathBuf};

use crate::camera::{CameraModel, DEFAULT_HFOV_DEG};
use crate::camera_file;
use crate::progress::Progress;
use crate::recording::{RecordingError, RecordingInfo, RecordingWriter};
use crate::trajectory::{
    TrajectoryColumns, TrajectoryError, check_time_order, csv_error, csv_reader,
};

/// Why an import failed; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The poses file was refused.
    #[error(transparent)]
    Poses(#[from] TrajectoryError),
    /// Writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// `poses.csv` lacks a file column.
    #[error("import {path}: missing column `{column}`")]
    MissingColumn {
        /// poses.csv.
        path: PathBuf,
        /// Column.
        column: &'static str,
    },
    /// An image or depth file could not be read.
    #[error("import {path}: {message}")]
    File {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// A file's size differs from the first one's.
    #[error("import {path}: {what} is {got_w}x{got_h}, the first one was {w}x{h}")]
    Size {
        /// File.
        path: PathBuf,
        /// `image` or `depth map`.
        what: &'static str,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// Expected width.
        w: usize,
        /// Expected height.
        h: usize,
    },
    /// A negative depth.
    #[error("import {path}: depth {value} m at pixel ({x}, {y}) is negative")]
    NegativeDepth {
        /// File.
        path: PathBuf,
        /// Value.
        value: f32,
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
    /// camera.toml is unusable.
    #[error("import {path}: {message}")]
    Camera {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// No rows.
    #[error("import {0}: no frames")]
    Empty(PathBuf),
}

/// What an import did.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    /// Frames written.
    pub frames: u64,
    /// Non-finite depth values written as 0 (no depth).
    pub non_finite_depth: u64,
    /// Camera used.
    pub camera: CameraModel,
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> ImportError {
    ImportError::File {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<u8>), ImportError> {
    let img = image::open(path).map_err(|e| file_err(path, e))?;
    let rgb = img.to_rgb8();
    Ok((rgb.width() as usize, rgb.height() as usize, rgb.into_raw()))
}

fn read_depth(path: &Path) -> Result<(usize, usize, Vec<f32>), ImportError> {
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if is_npy {
        let as_f32: Result<ndarray::Array2<f32>, _> = ndarray_npy::read_npy(path);
        let arr = match as_f32 {
            Ok(a) => a,
            Err(_) => ndarray_npy::read_npy::<_, ndarray::Array2<f64>>(path)
                .map_err(|e| file_err(path, format!("not a 2-D float32/float64 .npy: {e}")))?
                .mapv(|v| v as f32),
        };
        let (h, w) = arr.dim();
        Ok((w, h, arr.iter().copied().collect()))
    } else {
        let img = image::open(path).map_err(|e| file_err(path, e))?;
        let luma = match img {
            image::DynamicImage::ImageLuma16(l) => l,
            other => {
                return Err(file_err(
                    path,
                    format!(
                        "depth PNG must be 16-bit grey (millimetres), found {:?}",
                        other.color()
                    ),
                ));
            }
        };
        let (w, h) = (luma.width() as usize, luma.height() as usize);
        Ok((
            w,
            h,
            luma.into_raw()
                .into_iter()
                .map(|mm| mm as f32 / 1000.0)
                .collect(),
        ))
    }
}

fn read_camera(
    dir: &Path,
    file: Option<&Path>,
    w: usize,
    h: usize,
    dw: usize,
    dh: usize,
) -> Result<CameraModel, ImportError> {
    let folder_file = dir.join("camera.toml");
    let path = file.unwrap_or(&folder_file);
    let cam_err = |message: String| ImportError::Camera {
        path: path.to_owned(),
        message,
    };
    let (w32, h32, dw32, dh32) = (w as u32, h as u32, dw as u32, dh as u32);
    if file.is_none() && !folder_file.exists() {
        return CameraModel::from_fov(w32, h32, dw32, dh32, DEFAULT_HFOV_DEG)
            .map_err(|e| cam_err(e.to_string()));
    }
    camera_file::load_for_images(path, ((w32, h32), (dw32, dh32)))
        .map(|c| c.camera)
        .map_err(|e| cam_err(e.message))
}

/// Imports `dir` into a recording at `out`.
pub fn import_folder(
    dir: &Path,
    out: &Path,
    camera: Option<&Path>,
    overwrite: bool,
    quiet: bool,
) -> Result<ImportSummary, ImportError> {
    let poses = dir.join("poses.csv");
    let (mut reader, header) = csv_reader(&poses)?;
    let cols = TrajectoryColumns::find(&poses, &header)?;
    let col = |name: &'static str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or(ImportError::MissingColumn {
                path: poses.clone(),
                column: name,
            })
    };
    let (rgb_col, depth_col) = (col("rgb")?, col("depth")?);
    let mut rows = Vec::new();
    let mut previous = None;
    for row in reader.records() {
        let row = row.map_err(|e| csv_error(&poses, &e))?;
        let line = row.position().map(|p| p.line()).unwrap_or(0);
        let s = cols.parse(&poses, line, &row)?;
        check_time_order(&poses, line, s.t_s, previous)?;
        previous = Some(s.t_s);
        rows.push((s, dir.join(&row[rgb_col]), dir.join(&row[depth_col])));
    }
    if rows.is_empty() {
        return Err(ImportError::Empty(poses));
    }
    let (w, h, first_rgb) = read_rgb(&rows[0].1)?;
    let (dw, dh, _) = read_depth(&rows[0].2)?;
    let camera = read_camera(dir, camera, w, h, dw, dh)?;
    let name = dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let rate = if rows.len() > 1 {
        (rows.len() - 1) as f64 / (rows[rows.len() - 1].0.t_s - rows[0].0.t_s)
    } else {
        0.0
    };
    let mut info = RecordingInfo {
        source: "import".into(),
        scenario: name,
        rate_hz: rate,
        background: "unknown".into(),
        target: "unknown".into(),
        ..RecordingInfo::default()
    };
    info.extra
        .insert("import_dir".into(), dir.display().to_string());
    let mut writer = RecordingWriter::create(out, camera, info, overwrite)?;
    let mut progress = Progress::new("import", rows.len() as u64, quiet);
    let mut non_finite = 0u64;
    let mut first = Some(first_rgb);
    for (s, rgb_path, depth_path) in &rows {
        let rgb = match first.take() {
            Some(r) => r,
            None => {
                let (rw, rh, r) = read_rgb(rgb_path)?;
                if (rw, rh) != (w, h) {
                    return Err(ImportError::Size {
                        path: rgb_path.clone(),
                        what: "image",
                        got_w: rw,
                        got_h: rh,
                        w,
                        h,
                    });
                }
                r
            }
        };
        let (ddw, ddh, mut depth) = read_depth(depth_path)?;
        if (ddw, ddh) != (dw, dh) {
            return Err(ImportError::Size {
                path: depth_path.clone(),
                what: "depth map",
                got_w: ddw,
                got_h: ddh,
                w: dw,
                h: dh,
            });
        }
        for (i, d) in depth.iter_mut().enumerate() {
            if !d.is_finite() {
                *d = nav_msgs::NAV_DEPTH_INVALID;
                non_finite += 1;
            } else if *d < 0.0 {
                return Err(ImportError::NegativeDepth {
                    path: depth_path.clone(),
                    value: *d,
                    x: i % dw,
                    y: i / dw,
                });
            }
        }
        writer.write_frame(s.t_ns(), &rgb, &depth, Some(&s.pose))?;
        progress.inc(1);
    }
    progress.finish();
    let frames = writer.frames();
    writer.finish()?;
    Ok(ImportSummary {
        frames,
        non_finite_depth: non_finite,
        camera,
    })
}
