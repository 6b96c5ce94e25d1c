//! Camera files: the sensor a user flies, for `render`, `dataset`, `hil` and `import`
//! (`--camera FILE`), and the `camera.toml` of an import folder.
//!
//! ```toml
//! name = "illum-18deg"      # optional, recorded with the data
//! [rgb]
//! width = 405
//! height = 281
//! hfov_deg = 18.0           # or all of fx, fy, cx, cy in pixels (DESIGN §4's pixel centres)
//! [depth]
//! width = 203               # the depth map covers the RGB image's field
//! height = 141
//! sigma_per_m2 = 0.005      # range noise σ = k·z² m along the ray (optional, 0.005)
//! ```
//! An import folder's `camera.toml` may leave the sizes out (the images give them; given, they
//! must match) and may keep the older flat form (`hfov_deg`, or `fx`, `fy`, `cx`, `cy` at the
//! top level). Every refusal names the file, the key and the value.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::camera::{CameraModel, DEFAULT_HFOV_DEG, Intrinsics};

/// Depth noise of the built-in sensor model, m per m².
pub const DEFAULT_DEPTH_SIGMA_PER_M2: f64 = 0.005;

/// A camera and its depth noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// RGB and depth geometry.
    pub camera: CameraModel,
    /// Range noise σ = k·z² along the ray, m per m².
    pub depth_sigma_per_m2: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            camera: CameraModel::default_camera(),
            depth_sigma_per_m2: DEFAULT_DEPTH_SIGMA_PER_M2,
        }
    }
}

/// Why a camera file is unusable.
#[derive(Debug, thiserror::Error)]
#[error("camera {path}: {message}")]
pub struct CameraFileError {
    /// File.
    pub path: PathBuf,
    /// What is wrong (key and value).
    pub message: String,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneToml {
    width: Option<u32>,
    height: Option<u32>,
    hfov_deg: Option<f64>,
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DepthToml {
    width: Option<u32>,
    height: Option<u32>,
    sigma_per_m2: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    #[allow(dead_code)] // read so that the key is allowed; recorded through the file's sha256
    name: Option<String>,
    // the flat form of import folders
    hfov_deg: Option<f64>,
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    rgb: Option<PlaneToml>,
    depth: Option<DepthToml>,
}

/// Sizes measured from the images of an import folder: RGB (w, h), depth (w, h).
pub type ImageSizes = ((u32, u32), (u32, u32));

/// Reads a camera file given with `--camera` (sizes and intrinsics required).
pub fn load(path: &Path) -> Result<CameraSpec, CameraFileError> {
    parse(path, None)
}

/// Reads a camera file for images of `sizes` (an import): sizes may be left out, and without
/// intrinsics the camera has DESIGN §4's field of view.
pub fn load_for_images(path: &Path, sizes: ImageSizes) -> Result<CameraSpec, CameraFileError> {
    parse(path, Some(sizes))
}

fn parse(path: &Path, images: Option<ImageSizes>) -> Result<CameraSpec, CameraFileError> {
    let err = |message: String| CameraFileError {
        path: path.to_owned(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let c: CameraToml = toml::from_str(&text).map_err(|e| err(e.message().to_owned()))?;
    let flat = PlaneToml {
        hfov_deg: c.hfov_deg,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        ..PlaneToml::default()
    };
    let has_intrinsics = |p: &PlaneToml| {
        p.hfov_deg.is_some() || [p.fx, p.fy, p.cx, p.cy].iter().any(Option::is_some)
    };
    let rgb = c.rgb.unwrap_or_default();
    if has_intrinsics(&flat) && has_intrinsics(&rgb) {
        return Err(err(
            "intrinsics given both at the top level and in [rgb]: keep one".into(),
        ));
    }
    // where the intrinsics are, and the key prefix that names them in errors
    let (plane, table) = if has_intrinsics(&flat) {
        (&flat, "")
    } else {
        (&rgb, "rgb.")
    };
    let depth = c.depth.unwrap_or_default();
    let size = |table: &str, key: &str, given: Option<u32>, image: Option<u32>| match (given, image)
    {
        (Some(g), Some(i)) if g != i => Err(err(format!(
            "{table}.{key} = {g}, but the images are {i} pixels {}",
            if key == "width" { "wide" } else { "high" }
        ))),
        (Some(g), _) => Ok(g),
        (None, Some(i)) => Ok(i),
        (None, None) => Err(err(format!("missing {table}.{key}"))),
    };
    let (img_rgb, img_depth) = match images {
        Some(((w, h), (dw, dh))) => ((Some(w), Some(h)), (Some(dw), Some(dh))),
        None => ((None, None), (None, None)),
    };
    let w = size("rgb", "width", rgb.width, img_rgb.0)?;
    let h = size("rgb", "height", rgb.height, img_rgb.1)?;
    let dw = size("depth", "width", depth.width, img_depth.0)?;
    let dh = size("depth", "height", depth.height, img_depth.1)?;
    let camera = match (plane.hfov_deg, plane.fx, plane.fy, plane.cx, plane.cy) {
        (Some(fov), None, None, None, None) => CameraModel::from_fov(w, h, dw, dh, fov),
        (None, Some(fx), Some(fy), Some(cx), Some(cy)) => CameraModel::with_depth_size(
            Intrinsics {
                width: w,
                height: h,
                fx,
                fy,
                cx,
                cy,
            },
            dw,
            dh,
        ),
        (None, None, None, None, None) if images.is_some() => {
            CameraModel::from_fov(w, h, dw, dh, DEFAULT_HFOV_DEG)
        }
        (None, None, None, None, None) => {
            return Err(err(format!(
                "missing {table}hfov_deg (or all of {table}fx, fy, cx, cy)"
            )));
        }
        (Some(fov), ..) => {
            return Err(err(format!(
                "{table}hfov_deg = {fov} and {table}fx/fy/cx/cy contradict each other: give one"
            )));
        }
        (None, fx, fy, cx, cy) => {
            let missing: Vec<&str> = [("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)]
                .into_iter()
                .filter(|(_, v)| v.is_none())
                .map(|(k, _)| k)
                .collect();
            return Err(err(format!(
                "missing {table}{} (fx, fy, cx and cy go together)",
                missing.join(", ")
            )));
        }
    }
    .map_err(|e| err(e.to_string()))?;
    let sigma = depth.sigma_per_m2.unwrap_or(DEFAULT_DEPTH_SIGMA_PER_M2);
    if !(sigma.is_finite() && (0.0..=1.0).contains(&sigma)) {
        return Err(err(format!(
            "depth.sigma_per_m2 = {sigma}: must lie within [0, 1]"
        )));
    }
    Ok(CameraSpec {
        camera,
        depth_sigma_per_m2: sigma,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("camera.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    const FULL: &str = "name = \"c\"\n[rgb]\nwidth = 405\nheight = 281\nhfov_deg = 18.0\n\
                        [depth]\nwidth = 203\nheight = 141\nsigma_per_m2 = 0.005\n";

    #[test]
    fn the_default_camera_as_a_file_is_the_default_camera() {
        let d = tempfile::tempdir().unwrap();
        assert_eq!(load(&file(d.path(), FULL)).unwrap(), CameraSpec::default());
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/cameras/default.toml");
        assert_eq!(load(&p).unwrap(), CameraSpec::default());
    }

    #[test]
    fn missing_and_contradictory_fields_are_named() {
        let d = tempfile::tempdir().unwrap();
        for (text, says) in [
            (FULL.replace("width = 203\n", ""), "missing depth.width"),
            (
                FULL.replace("hfov_deg = 18.0\n", ""),
                "missing rgb.hfov_deg",
            ),
            (
                FULL.replace("hfov_deg = 18.0\n", "hfov_deg = 18.0\nfx = 1000.0\n"),
                "rgb.hfov_deg = 18 and rgb.fx/fy/cx/cy contradict",
            ),
            (
                FULL.replace("hfov_deg = 18.0\n", "fx = 1000.0\nfy = 1000.0\n"),
                "missing rgb.cx, cy",
            ),
            (
                FULL.replace("hfov_deg = 18.0", "hfov_deg = 190.0"),
                "field of view 190",
            ),
            (
                FULL.replace("sigma_per_m2 = 0.005", "sigma_per_m2 = -1.0"),
                "depth.sigma_per_m2 = -1",
            ),
            (format!("{FULL}focus = 3\n"), "focus"),
        ] {
            let p = file(d.path(), &text);
            let e = load(&p).unwrap_err().to_string();
            assert!(
                e.contains(&p.display().to_string()) && e.contains(says),
                "{says}: {e}"
            );
        }
    }

    #[test]
    fn an_import_folder_file_takes_sizes_from_the_images_and_checks_given_ones() {
        let d = tempfile::tempdir().unwrap();
        let sizes = ((405, 281), (203, 141));
        let flat = file(d.path(), "hfov_deg = 18.0\n");
        assert_eq!(
            load_for_images(&flat, sizes).unwrap(),
            CameraSpec::default()
        );
        let e = load_for_images(&file(d.path(), FULL), ((640, 281), (203, 141)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("rgb.width = 405, but the images are 640"), "{e}");
    }
}
