//! Variation profiles: named, seeded departures from the renderer's ideal world (harsh light,
//! plenoptic depth artefacts, lens and sensor effects, a target that differs from its mesh, a
//! camera that differs from its calibration), so that robustness is measured inside the project.
//!
//! A profile is a TOML file (`deploy/variations/NAME.toml`; the built-in ones are compiled in
//! from there, a user's own is read from its path): tables of keys, each a number or a range
//! `[lo, hi]`. Every run (or dataset frame) samples each range uniformly from its seed
//! ([`Profile::sample`]), so many runs of one profile cover it (domain randomisation). A key that
//! is absent leaves that part of the world as the nominal renderer has it; the `nominal` profile
//! has no keys and renders today's bytes exactly. Keys, their meaning and their limits are the
//! table [`KEYS`]; a bad file is refused naming the file, the key and the value.
//!
//! The sampled parameters ([`Sample`]) are recorded in the recording's metadata
//! (`variation`, `variation_sha256`, `variation.SECTION.KEY`) and applied by the renderer
//! ([`effects`], [`target`]).

pub(crate) mod effects;
pub(crate) mod scene;
pub(crate) mod target;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::rng::{Rng, derive_seed};

/// Streams of [`Sample::rng`], one per effect that draws beyond its keys.
pub(crate) mod stream {
    /// The sun's azimuth about the line of sight.
    pub const SUN: u64 = 1;
    /// The target's appendage, missing and moved parts.
    pub const TARGET: u64 = 2;
}

/// The built-in profiles: name and file text (the files of `deploy/variations/`).
pub const BUILTIN: [(&str, &str); 6] = [
    (
        "nominal",
        include_str!("../../../deploy/variations/nominal.toml"),
    ),
    (
        "harsh-light",
        include_str!("../../../deploy/variations/harsh-light.toml"),
    ),
    (
        "plenoptic",
        include_str!("../../../deploy/variations/plenoptic.toml"),
    ),
    (
        "optics",
        include_str!("../../../deploy/variations/optics.toml"),
    ),
    (
        "model-error",
        include_str!("../../../deploy/variations/model-error.toml"),
    ),
    (
        "miscalibrated",
        include_str!("../../../deploy/variations/miscalibrated.toml"),
    ),
];

/// One key of a profile: where it lives, the values it may take, what it does.
#[derive(Debug, Clone, Copy)]
pub struct KeySpec {
    /// `SECTION.KEY`.
    pub name: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// What it does (units).
    pub doc: &'static str,
}

const fn key(name: &'static str, min: f64, max: f64, doc: &'static str) -> KeySpec {
    KeySpec {
        name,
        min,
        max,
        doc,
    }
}

/// Every key a profile may hold.
pub const KEYS: [KeySpec; 39] = [
    // light
    key(
        "light.sun_phase_deg",
        0.0,
        175.0,
        "sun phase angle at the target: 0 lit from behind the camera, 90 a terminator across the target, 180 back-lit (the sun on the boresight); replaces the scenario's sun",
    ),
    key(
        "light.ambient",
        0.0,
        1.0,
        "fill light (Earth-shine, scatter) as a fraction of the sun; 0 gives hard shadows",
    ),
    key(
        "light.exposure_ev",
        -6.0,
        6.0,
        "exposure against nominal, EV (stops): -2 a quarter, +2 four times the light",
    ),
    key(
        "light.specular_gain",
        0.0,
        20.0,
        "factor on every material's specular reflectance (metal, blanket glints)",
    ),
    key(
        "light.shininess_gain",
        0.1,
        20.0,
        "factor on every material's specular exponent (sharper highlights)",
    ),
    key(
        "light.bloom",
        0.0,
        1.0,
        "share of the light above full scale that spills into the neighbourhood (saturation bloom)",
    ),
    key(
        "light.bloom_radius_px",
        0.5,
        30.0,
        "Gaussian sigma of the bloom, pixels (3 when not given)",
    ),
    key(
        "light.flare",
        0.0,
        1.0,
        "stray-light veil at the image edge nearest the sun, fraction of full scale at the edge",
    ),
    // sensor
    key(
        "sensor.gain",
        0.05,
        20.0,
        "analogue gain: the signal and its shot noise scale, the read noise does not",
    ),
    key(
        "sensor.read_noise_e",
        0.0,
        500.0,
        "read noise, electrons RMS (nominal 12)",
    ),
    key(
        "sensor.vignetting",
        0.0,
        0.95,
        "relative fall-off of the light at the image corners (quadratic in the radius)",
    ),
    // optics
    key(
        "optics.k1",
        -5.0,
        5.0,
        "Brown-Conrady radial distortion k1 (normalised coordinates)",
    ),
    key("optics.k2", -50.0, 50.0, "radial distortion k2"),
    key("optics.k3", -500.0, 500.0, "radial distortion k3"),
    key("optics.p1", -0.1, 0.1, "tangential distortion p1"),
    key("optics.p2", -0.1, 0.1, "tangential distortion p2"),
    key(
        "optics.defocus_px",
        0.0,
        10.0,
        "defocus blur, Gaussian sigma in RGB pixels",
    ),
    key(
        "optics.exposure_ms",
        0.0,
        500.0,
        "exposure time: motion blur from the relative rates over it, ms",
    ),
    // depth (plenoptic)
    key(
        "depth.sigma_gain",
        0.0,
        50.0,
        "factor on the range noise sigma(z) = k z^2",
    ),
    key(
        "depth.bias_per_m2",
        -0.1,
        0.1,
        "range-dependent bias b(z) = c z^2, m per m^2",
    ),
    key(
        "depth.flying_pixels",
        0.0,
        1.0,
        "probability that a pixel near a depth edge takes a mixed value between the two sides",
    ),
    key(
        "depth.flying_band_px",
        1.0,
        5.0,
        "width of the band of mixed pixels at a depth edge, depth pixels (1 when not given)",
    ),
    key(
        "depth.flying_tail_m",
        0.0,
        5.0,
        "how far behind an edge against empty space mixed values reach, m (0.3 when not given)",
    ),
    key(
        "depth.spurious",
        0.0,
        1.0,
        "share of texture-less pixels that get a false depth instead of a hole",
    ),
    key(
        "depth.spurious_sigma_rel",
        0.0,
        1.0,
        "relative spread of the false depths (0.1 when not given)",
    ),
    key(
        "depth.planes",
        2.0,
        100000.0,
        "virtual-depth planes: depth quantised uniformly in 1/z between planes_near_m and planes_far_m",
    ),
    key(
        "depth.planes_near_m",
        0.05,
        1000.0,
        "nearest virtual-depth plane, m (0.5 when not given)",
    ),
    key(
        "depth.planes_far_m",
        0.05,
        1000.0,
        "farthest virtual-depth plane, m (10 when not given)",
    ),
    // target (model error)
    key(
        "target.appendage",
        0.0,
        1.0,
        "probability of a part the node's model lacks: a boom with a panel at its end",
    ),
    key(
        "target.appendage_length",
        0.1,
        5.0,
        "its length, in bounding radii of the target (1 when not given)",
    ),
    key(
        "target.appendage_width",
        0.05,
        2.0,
        "the panel's width, in bounding radii (0.4 when not given)",
    ),
    key(
        "target.missing_part",
        0.0,
        1.0,
        "probability that one part (all faces of one material) is missing",
    ),
    key(
        "target.moved_part",
        0.0,
        1.0,
        "probability that one part (all faces of one material) is moved",
    ),
    key(
        "target.moved_part_m",
        0.0,
        1.0,
        "how far it is moved, m (0.01 when not given)",
    ),
    key(
        "target.albedo_gain",
        0.0,
        5.0,
        "factor on every material's albedo (another reflectance)",
    ),
    // calibration (the true camera against the one the recording declares)
    key(
        "calibration.focal_error",
        -0.5,
        0.5,
        "relative error of the focal length: the true fx, fy are (1 + e) times the declared",
    ),
    key(
        "calibration.principal_point_px",
        -50.0,
        50.0,
        "offset of the true principal point from the declared, RGB pixels (each axis its own draw)",
    ),
    key(
        "calibration.depth_offset_m",
        -0.5,
        0.5,
        "RGB-depth extrinsic: the depth camera's offset from the RGB camera, m (each axis its own draw)",
    ),
    key(
        "calibration.depth_scale",
        -0.5,
        0.5,
        "depth scale bias: measured depth is (1 + s) times the true",
    ),
];

/// Why a profile was refused.
#[derive(Debug, thiserror::Error)]
pub enum VariationError {
    /// The file could not be read.
    #[error("variation profile {path}: {message}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// Not a known built-in name and not a file.
    #[error(
        "variation `{0}`: not a built-in profile ({names}) and no such file",
        names = BUILTIN.map(|b| b.0).join(", ")
    )]
    Unknown(String),
    /// A key or value is wrong.
    #[error("variation profile {file}: {key}: {message}")]
    Bad {
        /// File (or built-in name).
        file: String,
        /// `SECTION.KEY`.
        key: String,
        /// What is wrong with the value.
        message: String,
    },
}

/// A loaded profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Its name (the file's `name`, else its stem).
    pub name: String,
    /// Where it came from: `built-in` or the file's path.
    pub source: String,
    /// sha256 of its text.
    pub sha256: String,
    /// Its keys (index into [`KEYS`]) and ranges, in [`KEYS`] order.
    ranges: Vec<(usize, [f64; 2])>,
}

/// Keys drawn once per axis (`KEY.x`, `KEY.y`, and `KEY.z` for three), each its own draw within
/// the key's range.
pub const PER_AXIS: [(&str, usize); 2] = [
    ("calibration.principal_point_px", 2),
    ("calibration.depth_offset_m", 3),
];

/// The parameters drawn for one run or frame: `SECTION.KEY` (or `SECTION.KEY.x` for a key of
/// [`PER_AXIS`]) → value, for the profile's keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sample {
    /// Profile name.
    pub profile: String,
    /// Values by name.
    pub values: BTreeMap<String, f64>,
    /// Seed of the draws that some effects take besides the keys (which part, which azimuth).
    pub seed: u64,
}

impl Sample {
    /// The value of `key` (`SECTION.KEY`), `None` when the profile leaves it nominal.
    pub fn get(&self, key: &str) -> Option<f64> {
        debug_assert!(KEYS.iter().any(|k| k.name == key), "unknown key {key}");
        self.values.get(key).copied()
    }

    /// The per-axis values of a [`PER_AXIS`] key (z is 0 for a two-axis key).
    pub fn axes(&self, key: &str) -> Option<[f64; 3]> {
        let at = |a: &str| self.values.get(&format!("{key}.{a}")).copied();
        Some([at("x")?, at("y")?, at("z").unwrap_or(0.0)])
    }

    /// Whether nothing departs from the nominal renderer.
    pub fn is_nominal(&self) -> bool {
        self.values.is_empty()
    }

    /// A generator for the draws of effect `stream` (separate from the keys' draws).
    pub fn rng(&self, stream: u64) -> Rng {
        Rng::new(derive_seed(self.seed, 0x7A41_0000 + stream))
    }
}

impl Profile {
    /// The `nominal` profile: no departure from the renderer.
    pub fn nominal() -> Self {
        Self::parse(BUILTIN[0].1, "nominal", "built-in").expect("the built-in nominal profile")
    }

    /// A built-in profile by name, or a profile file by path (`NAME|FILE`): a name that is not
    /// built in is read as a file.
    pub fn load(name_or_file: &str) -> Result<Self, VariationError> {
        if let Some((name, text)) = BUILTIN.iter().find(|b| b.0 == name_or_file) {
            return Self::parse(text, name, "built-in");
        }
        let path = Path::new(name_or_file);
        if !path.exists() {
            return Err(VariationError::Unknown(name_or_file.to_owned()));
        }
        let text = read_bounded(path, 1 << 20).map_err(|message| VariationError::Read {
            path: path.to_owned(),
            message,
        })?;
        let stem = path.file_stem().map_or_else(
            || "profile".to_owned(),
            |s| s.to_string_lossy().into_owned(),
        );
        Self::parse(&text, &stem, &path.display().to_string())
    }

    /// Parses profile text; `fallback_name` when it has no `name`, `source` for messages.
    pub fn parse(text: &str, fallback_name: &str, source: &str) -> Result<Self, VariationError> {
        let file = if source == "built-in" {
            format!("{fallback_name} (built-in)")
        } else {
            source.to_owned()
        };
        let bad = |key: &str, message: String| VariationError::Bad {
            file: file.clone(),
            key: key.to_owned(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| bad("(file)", e.to_string()))?;
        let mut name = fallback_name.to_owned();
        let mut found: BTreeMap<usize, [f64; 2]> = BTreeMap::new();
        for (section, value) in &table {
            match (section.as_str(), value) {
                ("name", toml::Value::String(s)) => {
                    if s.is_empty()
                        || !s
                            .chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
                    {
                        return Err(bad(
                            "name",
                            format!("`{s}` must be letters, digits, - and _ (it names folders)"),
                        ));
                    }
                    name = s.clone();
                }
                ("description", toml::Value::String(_)) => {}
                ("name" | "description", v) => {
                    return Err(bad(section, format!("{v} must be a string")));
                }
                (_, toml::Value::Table(keys)) => {
                    for (k, v) in keys {
                        let full = format!("{section}.{k}");
                        let index = KEYS.iter().position(|s| s.name == full).ok_or_else(|| {
                            bad(
                                &full,
                                "unknown key (see `sim-feeder variations --keys`)".to_owned(),
                            )
                        })?;
                        let spec = &KEYS[index];
                        let range = range_of(v).ok_or_else(|| {
                            bad(&full, format!("{v} must be a number or [lo, hi]"))
                        })?;
                        for x in range {
                            if !(x.is_finite() && x >= spec.min && x <= spec.max) {
                                return Err(bad(
                                    &full,
                                    format!(
                                        "{v} must lie within [{}, {}] ({})",
                                        spec.min, spec.max, spec.doc
                                    ),
                                ));
                            }
                        }
                        if range[0] > range[1] {
                            return Err(bad(&full, format!("{v}: lo above hi")));
                        }
                        found.insert(index, range);
                    }
                }
                (_, v) => {
                    return Err(bad(
                        section,
                        format!("{v}: unknown key (a profile has name, description and tables)"),
                    ));
                }
            }
        }
        let near = found
            .iter()
            .find(|(i, _)| KEYS[**i].name == "depth.planes_near_m");
        let far = found
            .iter()
            .find(|(i, _)| KEYS[**i].name == "depth.planes_far_m");
        if let (Some((_, n)), Some((_, f))) = (near, far)
            && n[1] >= f[0]
        {
            return Err(bad(
                "depth.planes_near_m",
                format!("{n:?} must lie below depth.planes_far_m {f:?}"),
            ));
        }
        Ok(Self {
            name,
            source: source.to_owned(),
            sha256: crate::files::sha256_hex(text.as_bytes()),
            ranges: found.into_iter().collect(),
        })
    }

    /// Whether the profile departs from the nominal renderer at all.
    pub fn is_nominal(&self) -> bool {
        self.ranges.is_empty()
    }

    /// Its keys and their ranges.
    pub fn ranges(&self) -> impl Iterator<Item = (&'static str, [f64; 2])> + '_ {
        self.ranges.iter().map(|(i, r)| (KEYS[*i].name, *r))
    }

    /// Draws every key's value from `seed`: each key from a stream of its own (adding a key to
    /// a profile does not change the others' draws).
    pub fn sample(&self, seed: u64) -> Sample {
        let seed = derive_seed(seed, 0x7A41_A710);
        let mut values = BTreeMap::new();
        for (i, [lo, hi]) in &self.ranges {
            let mut rng = Rng::new(derive_seed(seed, *i as u64));
            let mut draw = || if lo == hi { *lo } else { rng.range(*lo, *hi) };
            let name = KEYS[*i].name;
            match PER_AXIS.iter().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    for axis in ["x", "y", "z"].iter().take(*n) {
                        values.insert(format!("{name}.{axis}"), draw());
                    }
                }
                None => {
                    values.insert(name.to_owned(), draw());
                }
            }
        }
        Sample {
            profile: self.name.clone(),
            values,
            seed,
        }
    }

    /// The recording metadata of a run drawn from this profile: the profile, its sha256 and
    /// every sampled value.
    pub fn metadata(&self, sample: &Sample) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("variation".to_owned(), self.name.clone());
        m.insert("variation_source".to_owned(), self.source.clone());
        m.insert("variation_sha256".to_owned(), self.sha256.clone());
        for (k, v) in &sample.values {
            m.insert(format!("variation.{k}"), v.to_string());
        }
        m
    }
}

/// The text of `path`, refused past `limit` bytes (a profile is a few kB; `/dev/zero` is not one).
fn read_bounded(path: &Path, limit: u64) -> Result<String, String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut text = String::new();
    f.take(limit + 1)
        .read_to_string(&mut text)
        .map_err(|e| e.to_string())?;
    if text.len() as u64 > limit {
        return Err(format!("longer than {limit} bytes: not a profile"));
    }
    Ok(text)
}

/// A number or `[lo, hi]`.
fn range_of(v: &toml::Value) -> Option<[f64; 2]> {
    let num = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match v {
        toml::Value::Array(a) if a.len() == 2 => Some([num(&a[0])?, num(&a[1])?]),
        v => num(v).map(|x| [x, x]),
    }
}

/// A mix of profiles with fractions (`dataset --variation nominal:0.5,harsh-light:0.5`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mix {
    /// Profiles and their shares (summing to 1).
    pub parts: Vec<(Profile, f64)>,
}

impl Mix {
    /// `NAME|FILE[:FRACTION],…`; a single profile without a fraction is all of it. Fractions
    /// must be positive and add up to 1.
    pub fn parse(spec: &str) -> Result<Self, VariationError> {
        let bad = |message: String| VariationError::Bad {
            file: "--variation".to_owned(),
            key: spec.to_owned(),
            message,
        };
        let items: Vec<&str> = spec.split(',').map(str::trim).collect();
        let mut parts = Vec::new();
        for item in &items {
            let (name, frac) = match item.rsplit_once(':') {
                Some((n, f)) => {
                    let f: f64 = f
                        .parse()
                        .map_err(|_| bad(format!("fraction `{f}` of `{n}` is not a number")))?;
                    (n, f)
                }
                None if items.len() == 1 => (*item, 1.0),
                None => return Err(bad(format!("`{item}` needs a fraction (NAME:FRACTION)"))),
            };
            if !(f64::is_finite(frac) && frac > 0.0 && frac <= 1.0) {
                return Err(bad(format!(
                    "fraction {frac} of `{name}` must be in (0, 1]"
                )));
            }
            parts.push((Profile::load(name)?, frac));
        }
        let total: f64 = parts.iter().map(|p| p.1).sum();
        if (total - 1.0).abs() > 1e-6 {
            return Err(bad(format!("fractions add up to {total}, not 1")));
        }
        Ok(Self { parts })
    }

    /// All nominal.
    pub fn nominal() -> Self {
        Self {
            parts: vec![(Profile::nominal(), 1.0)],
        }
    }

    /// The profile of item `index` of a stream: a seeded draw per item, so the shares hold on
    /// average and the same seed and index give the same profile.
    pub fn pick(&self, seed: u64, index: u64) -> &Profile {
        if self.parts.len() == 1 {
            return &self.parts[0].0;
        }
        let u = crate::rng::unit_f32(crate::rng::mix64(derive_seed(seed, index))) as f64;
        let mut acc = 0.0;
        for (p, f) in &self.parts {
            acc += f;
            if u < acc {
                return p;
            }
        }
        &self.parts.last().expect("a mix has a part").0
    }
}

#[cfg(test)]
mod tests;
