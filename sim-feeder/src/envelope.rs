//! The operating envelope (DESIGN §9) as a file: range, lateral offsets, the attitude ranges of
//! R = Ry(α)·Rx(β)·Rz(γ), rates, backgrounds and the sun constraint.
//!
//! ```toml
//! range_m = [1.4, 2.6]              # distance along the boresight, nearest and farthest
//! lateral_x_over_z_max = 0.06       # |x| <= 0.06 z
//! lateral_y_over_z_max = 0.04       # |y| <= 0.04 z
//! alpha_deg = [0.0, 360.0]          # about the camera's y axis; [0, 360] = any
//! beta_deg = [-15.0, 15.0]          # about x
//! gamma_deg = [-15.0, 15.0]         # about z
//! rate_max_deg_s = 10.0             # relative angular rate
//! speed_max_m_s = 0.1               # relative speed
//! earth_fraction = 0.5              # share of training frames with the Earth behind (0 = black only)
//! sun_min_off_boresight_deg = 25.0  # the sun stays this far out of the field of view
//! ```
//! [`Envelope::default`] holds the built-in numbers (`deploy/envelopes/default.toml` is the same
//! file). Scenarios, `dataset`, the scoring's range bins and campaigns use it; recordings and
//! dataset manifests record it (with the file's sha256). Every key is required in a file, so a
//! file says everything it means; [`Envelope::load`] names the file, the key and the value of
//! anything it refuses, and [`Envelope::check_fits`] refuses an envelope in which the target
//! leaves the camera's image.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::camera::CameraModel;
use crate::pose::envelope_attitude;

/// The envelope of DESIGN §9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    /// Nearest and farthest range along the boresight, m.
    pub range_m: [f64; 2],
    /// Largest |x| / z.
    pub lateral_x_over_z_max: f64,
    /// Largest |y| / z.
    pub lateral_y_over_z_max: f64,
    /// α range, degrees; a span of 360 means any α.
    pub alpha_deg: [f64; 2],
    /// β range, degrees.
    pub beta_deg: [f64; 2],
    /// γ range, degrees.
    pub gamma_deg: [f64; 2],
    /// Largest relative angular rate, deg/s.
    pub rate_max_deg_s: f64,
    /// Largest relative speed, m/s.
    pub speed_max_m_s: f64,
    /// Share of training frames with the Earth behind the target (0: black only, 1: Earth only).
    pub earth_fraction: f64,
    /// Smallest angle between the sun and the boresight, degrees.
    pub sun_min_off_boresight_deg: f64,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            range_m: [1.4, 2.6],
            lateral_x_over_z_max: 0.06,
            lateral_y_over_z_max: 0.04,
            alpha_deg: [0.0, 360.0],
            beta_deg: [-15.0, 15.0],
            gamma_deg: [-15.0, 15.0],
            rate_max_deg_s: 10.0,
            speed_max_m_s: 0.1,
            earth_fraction: 0.5,
            sun_min_off_boresight_deg: 25.0,
        }
    }
}

/// Why an envelope is unusable; every variant names the file (`built-in` for the default).
#[derive(Debug, thiserror::Error)]
pub enum EnvelopeError {
    /// The file could not be read or parsed.
    #[error("envelope {path}: {message}")]
    Load {
        /// File.
        path: PathBuf,
        /// Cause (the TOML parser's message names the key).
        message: String,
    },
    /// A value is out of its range.
    #[error("envelope {path}: {key} = {value}: {rule}")]
    Value {
        /// File.
        path: PathBuf,
        /// Key.
        key: &'static str,
        /// Value given.
        value: String,
        /// What it must be.
        rule: String,
    },
    /// The target leaves the image somewhere in the envelope.
    #[error(
        "envelope {path}: at range_m min {z_m} m, the corner x = {x_sign}{x_max}·z, y = {y_sign}{y_max}·z \
         (lateral_x_over_z_max, lateral_y_over_z_max), attitude α {alpha:.0}° β {beta:.0}° γ {gamma:.0}°, \
         the target leaves the {side} of the {width}x{height} image by {by_px:.1} px: raise range_m's min or \
         lower the lateral limits (target radius {radius_m:.3} m)"
    )]
    LeavesImage {
        /// File.
        path: PathBuf,
        /// Nearest range, m.
        z_m: f64,
        /// `+` or `-`.
        x_sign: char,
        /// Lateral limit.
        x_max: f64,
        /// `+` or `-`.
        y_sign: char,
        /// Lateral limit.
        y_max: f64,
        /// Attitude where it does, degrees.
        alpha: f64,
        /// β, degrees.
        beta: f64,
        /// γ, degrees.
        gamma: f64,
        /// `left`, `right`, `top` or `bottom`.
        side: &'static str,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Pixels outside.
        by_px: f64,
        /// Largest distance of a vertex from the target origin, m.
        radius_m: f64,
    },
}

/// Largest attitude angle magnitude accepted for β and γ, degrees (the parametrisation's
/// gimbal lock is at 90°).
const TILT_LIMIT_DEG: f64 = 80.0;

impl Envelope {
    /// Reads and checks an envelope file.
    pub fn load(path: &Path) -> Result<Self, EnvelopeError> {
        let text = std::fs::read_to_string(path).map_err(|e| EnvelopeError::Load {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let e: Envelope = toml::from_str(&text).map_err(|e| EnvelopeError::Load {
            path: path.to_owned(),
            message: e.message().to_owned(),
        })?;
        e.validate(path)?;
        Ok(e)
    }

    /// Checks every value; `path` names the file in errors.
    pub fn validate(&self, path: &Path) -> Result<(), EnvelopeError> {
        let err = |key: &'static str, value: String, rule: &str| EnvelopeError::Value {
            path: path.to_owned(),
            key,
            value,
            rule: rule.to_owned(),
        };
        let pair = |key: &'static str, v: [f64; 2], lo: f64, hi: f64| {
            if !(v[0].is_finite() && v[1].is_finite()) {
                return Err(err(key, format!("{v:?}"), "must be finite numbers"));
            }
            if v[0] > v[1] {
                return Err(err(
                    key,
                    format!("{v:?}"),
                    &format!("min {} is greater than max {}", v[0], v[1]),
                ));
            }
            if v[0] < lo || v[1] > hi {
                return Err(err(
                    key,
                    format!("{v:?}"),
                    &format!("must lie within [{lo}, {hi}]"),
                ));
            }
            Ok(())
        };
        pair("range_m", self.range_m, 0.05, 1.0e4)?;
        pair("alpha_deg", self.alpha_deg, -360.0, 720.0)?;
        if self.alpha_deg[1] - self.alpha_deg[0] > 360.0 {
            return Err(err(
                "alpha_deg",
                format!("{:?}", self.alpha_deg),
                "spans more than 360 degrees",
            ));
        }
        pair("beta_deg", self.beta_deg, -TILT_LIMIT_DEG, TILT_LIMIT_DEG)?;
        pair("gamma_deg", self.gamma_deg, -TILT_LIMIT_DEG, TILT_LIMIT_DEG)?;
        let within = |key: &'static str, v: f64, lo: f64, hi: f64, rule: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(key, v.to_string(), rule))
            }
        };
        within(
            "lateral_x_over_z_max",
            self.lateral_x_over_z_max,
            0.0,
            1.0,
            "must lie within [0, 1]",
        )?;
        within(
            "lateral_y_over_z_max",
            self.lateral_y_over_z_max,
            0.0,
            1.0,
            "must lie within [0, 1]",
        )?;
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(key, v.to_string(), "must be a positive number"))
            }
        };
        positive("rate_max_deg_s", self.rate_max_deg_s)?;
        positive("speed_max_m_s", self.speed_max_m_s)?;
        within(
            "earth_fraction",
            self.earth_fraction,
            0.0,
            1.0,
            "must lie within [0, 1]",
        )?;
        // the sun is drawn outside this cone (and over the Earth's day side): past 150° the
        // cone leaves too little of the sphere to draw from
        within(
            "sun_min_off_boresight_deg",
            self.sun_min_off_boresight_deg,
            0.0,
            150.0,
            "must lie within [0, 150] degrees",
        )?;
        Ok(())
    }

    /// Nearest range, m.
    pub fn range_min_m(&self) -> f64 {
        self.range_m[0]
    }

    /// Farthest range, m.
    pub fn range_max_m(&self) -> f64 {
        self.range_m[1]
    }

    /// True when α may take any value.
    pub fn alpha_is_free(&self) -> bool {
        self.alpha_deg[1] - self.alpha_deg[0] >= 360.0
    }

    /// Width of the scoring's range bins, m: a sixth of the range span rounded to 1, 2 or 5
    /// times a power of ten (0.2 m for the default 1.4–2.6 m).
    pub fn range_bin_m(&self) -> f64 {
        let raw = (self.range_m[1] - self.range_m[0]) / 6.0;
        if raw.is_nan() || raw <= 0.0 {
            return crate::score::RANGE_BIN_M;
        }
        let p = 10f64.powf(raw.log10().floor());
        let m = raw / p;
        let nice = if m < 1.5 {
            1.0
        } else if m < 3.5 {
            2.0
        } else if m < 7.5 {
            5.0
        } else {
            10.0
        };
        // rounded to 12 significant digits so that 2 × 0.1 is 0.2
        let v = nice * p;
        let scale = 10f64.powi(12 - v.log10().ceil() as i32);
        (v * scale).round() / scale
    }

    /// Refuses an envelope in which the target (its vertices) leaves the image: at the nearest
    /// range, at each corner of the lateral limits, over a grid of attitudes spanning the
    /// envelope's (α every 15°, β and γ at their limits and middle).
    pub fn check_fits(
        &self,
        path: &Path,
        camera: &CameraModel,
        vertices: &[Vector3<f64>],
    ) -> Result<(), EnvelopeError> {
        let k = &camera.rgb;
        let z = self.range_min_m();
        let radius_m = vertices.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let steps = |r: [f64; 2], n: usize| -> Vec<f64> {
            (0..n)
                .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (n - 1).max(1) as f64)
                .collect()
        };
        let alphas = if self.alpha_is_free() {
            (0..24).map(|i| i as f64 * 15.0).collect()
        } else {
            steps(self.alpha_deg, 9)
        };
        let (betas, gammas) = (steps(self.beta_deg, 3), steps(self.gamma_deg, 3));
        // the worst case: pixels outside, side, corner signs, attitude
        struct Worst {
            by_px: f64,
            side: &'static str,
            signs: (char, char),
            attitude: [f64; 3],
        }
        let mut worst: Option<Worst> = None;
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            let t = Vector3::new(
                sx * self.lateral_x_over_z_max * z,
                sy * self.lateral_y_over_z_max * z,
                z,
            );
            for &a in &alphas {
                for &b in &betas {
                    for &g in &gammas {
                        let r = envelope_attitude(a.to_radians(), b.to_radians(), g.to_radians());
                        for v in vertices {
                            let p = r * v + t;
                            let outside = match k.project(&p) {
                                None => Some((f64::INFINITY, "front")),
                                Some((u, w)) => [
                                    (-0.5 - u, "left"),
                                    (u - (k.width as f64 - 0.5), "right"),
                                    (-0.5 - w, "top"),
                                    (w - (k.height as f64 - 0.5), "bottom"),
                                ]
                                .into_iter()
                                .filter(|(d, _)| *d > 0.0)
                                .max_by(|x, y| x.0.total_cmp(&y.0)),
                            };
                            if let Some((d, side)) = outside
                                && worst.as_ref().is_none_or(|w| d > w.by_px)
                            {
                                let sign = |s: f64| if s > 0.0 { '+' } else { '-' };
                                worst = Some(Worst {
                                    by_px: d,
                                    side,
                                    signs: (sign(sx), sign(sy)),
                                    attitude: [a, b, g],
                                });
                            }
                        }
                    }
                }
            }
        }
        match worst {
            None => Ok(()),
            Some(Worst {
                by_px,
                side,
                signs: (x_sign, y_sign),
                attitude: [alpha, beta, gamma],
            }) => Err(EnvelopeError::LeavesImage {
                path: path.to_owned(),
                z_m: z,
                x_sign,
                x_max: self.lateral_x_over_z_max,
                y_sign,
                y_max: self.lateral_y_over_z_max,
                alpha,
                beta,
                gamma,
                side,
                width: k.width,
                height: k.height,
                by_px,
                radius_m,
            }),
        }
    }

    /// The envelope as flat `key=value` metadata for a recording (`envelope_*` keys).
    pub fn metadata(&self, file: Option<&EnvelopeSource>) -> Vec<(String, String)> {
        let json = serde_json::to_string(self).expect("an envelope serialises");
        let mut v = vec![("envelope".to_owned(), json)];
        if let Some(f) = file {
            v.push(("envelope_file".into(), f.path.display().to_string()));
            v.push(("envelope_sha256".into(), f.sha256.clone()));
        }
        v
    }

    /// Reads back what [`Envelope::metadata`] wrote; `None` when a recording has none (made before
    /// envelope files) or it does not parse.
    pub fn from_metadata(extra: &std::collections::BTreeMap<String, String>) -> Option<Self> {
        extra
            .get("envelope")
            .and_then(|s| serde_json::from_str(s).ok())
    }
}

/// Where an envelope came from: the file and its sha256.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvelopeSource {
    /// File as given.
    pub path: PathBuf,
    /// sha256 of its bytes, hex.
    pub sha256: String,
}

/// Reads the envelope at `path` (checked) with its source, or the default with none.
pub fn load_or_default(
    path: Option<&Path>,
) -> Result<(Envelope, Option<EnvelopeSource>), EnvelopeError> {
    match path {
        None => Ok((Envelope::default(), None)),
        Some(p) => {
            let e = Envelope::load(p)?;
            let sha256 = crate::files::sha256_file(p).map_err(|err| EnvelopeError::Load {
                path: p.to_owned(),
                message: err.to_string(),
            })?;
            Ok((
                e,
                Some(EnvelopeSource {
                    path: p.to_owned(),
                    sha256,
                }),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn the_committed_default_file_is_the_built_in_envelope() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/envelopes/default.toml");
        assert_eq!(Envelope::load(&p).unwrap(), Envelope::default());
    }

    #[test]
    fn range_bins_are_round_numbers() {
        assert_eq!(Envelope::default().range_bin_m(), 0.2);
        let e = Envelope {
            range_m: [3.0, 6.0],
            ..Envelope::default()
        };
        assert_eq!(e.range_bin_m(), 0.5);
        let e = Envelope {
            range_m: [10.0, 40.0],
            ..Envelope::default()
        };
        assert_eq!(e.range_bin_m(), 5.0);
    }

    #[test]
    fn bad_values_are_named_with_file_key_and_value() {
        let dir = tempfile::tempdir().unwrap();
        let default = toml::to_string(&Envelope::default()).unwrap();
        for (from, to, key, says) in [
            (
                "range_m = [1.4, 2.6]",
                "range_m = [2.6, 1.4]",
                "range_m",
                "min 2.6 is greater than max 1.4",
            ),
            (
                "beta_deg = [-15.0, 15.0]",
                "beta_deg = [-95.0, 15.0]",
                "beta_deg",
                "within",
            ),
            (
                "speed_max_m_s = 0.1",
                "speed_max_m_s = -1.0",
                "speed_max_m_s",
                "positive",
            ),
            (
                "earth_fraction = 0.5",
                "earth_fraction = 1.5",
                "earth_fraction",
                "[0, 1]",
            ),
        ] {
            assert!(default.contains(from), "{default}");
            let p = write(dir.path(), "e.toml", &default.replace(from, to));
            let e = Envelope::load(&p).unwrap_err().to_string();
            assert!(
                e.contains(&p.display().to_string()) && e.contains(key) && e.contains(says),
                "{e}"
            );
        }
        // a missing key and an unknown one are named by the parser
        let p = write(
            dir.path(),
            "m.toml",
            &default.replace("speed_max_m_s = 0.1\n", ""),
        );
        let e = Envelope::load(&p).unwrap_err().to_string();
        assert!(e.contains("speed_max_m_s"), "{e}");
        let p = write(dir.path(), "u.toml", &format!("{default}range_km = 3\n"));
        let e = Envelope::load(&p).unwrap_err().to_string();
        assert!(e.contains("range_km"), "{e}");
        let e = Envelope::load(&dir.path().join("none.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.toml"), "{e}");
    }

    #[test]
    fn a_target_leaving_the_image_is_refused_naming_the_limit_and_the_corner() {
        let cam = CameraModel::default_camera();
        let mock = crate::target::mockup();
        let verts: Vec<_> = mock.triangles.iter().flat_map(|t| t.p).collect();
        let path = Path::new("e.toml");
        Envelope::default()
            .check_fits(path, &cam, &verts)
            .expect("the built-in envelope keeps the mock-up in the image");
        let near = Envelope {
            range_m: [0.8, 2.6],
            ..Envelope::default()
        };
        let e = near.check_fits(path, &cam, &verts).unwrap_err().to_string();
        assert!(
            e.contains("e.toml") && e.contains("range_m min 0.8 m") && e.contains("corner x = "),
            "{e}"
        );
        assert!(e.contains("leaves the"), "{e}");
    }
}
