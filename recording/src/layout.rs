//! The recording layout: topics, schemas, the metadata record and its fields.

use std::collections::BTreeMap;

/// Topic of the RGB images.
pub const TOPIC_RGB: &str = "/camera/rgb";
/// Topic of the depth maps.
pub const TOPIC_DEPTH: &str = "/camera/depth";
/// Topic of the RGB calibration.
pub const TOPIC_RGB_CALIBRATION: &str = "/camera/rgb/calibration";
/// Topic of the depth calibration.
pub const TOPIC_DEPTH_CALIBRATION: &str = "/camera/depth/calibration";
/// Topic of the ground-truth pose.
pub const TOPIC_TRUTH: &str = "/truth/pose";
/// Name of the metadata record with the scenario description.
pub const METADATA_NAME: &str = "nav.recording";
/// Frame id of images and poses.
pub const CAMERA_FRAME_ID: &str = "camera";
/// Version of this recording layout (metadata key `format_version`).
pub const FORMAT_VERSION: u32 = 1;

/// Description of a recording, stored as its metadata record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingInfo {
    /// `scenario`, `trajectory` or `import`.
    pub source: String,
    /// Scenario name, or the trajectory / folder name.
    pub scenario: String,
    /// Seed of the scenario and of the sensor noise.
    pub seed: u64,
    /// Nominal frame rate, Hz.
    pub rate_hz: f64,
    /// `black`, `earth` or `unknown`.
    pub background: String,
    /// Unit vector towards the sun, camera frame (zeros when unknown).
    pub sun_dir: [f64; 3],
    /// Target model name.
    pub target: String,
    /// Further key = value pairs (sensor and depth model, import details).
    pub extra: BTreeMap<String, String>,
}

impl RecordingInfo {
    #[cfg(feature = "writer")]
    pub(crate) fn to_map(&self, frames: u64) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        m.insert("format_version".into(), FORMAT_VERSION.to_string());
        m.insert(
            "generator".into(),
            format!("sim-feeder {}", env!("CARGO_PKG_VERSION")),
        );
        m.insert("source".into(), self.source.clone());
        m.insert("scenario".into(), self.scenario.clone());
        m.insert("seed".into(), self.seed.to_string());
        m.insert("frames".into(), frames.to_string());
        m.insert("rate_hz".into(), self.rate_hz.to_string());
        m.insert("background".into(), self.background.clone());
        m.insert(
            "sun_dir".into(),
            format!(
                "{},{},{}",
                self.sun_dir[0], self.sun_dir[1], self.sun_dir[2]
            ),
        );
        m.insert("target".into(), self.target.clone());
        m.insert(
            "nav_layout_version".into(),
            nav_msgs::NAV_LAYOUT_VERSION.to_string(),
        );
        m
    }

    pub(crate) fn from_map(mut m: BTreeMap<String, String>) -> Self {
        let mut take = |k: &str| m.remove(k).unwrap_or_default();
        let sun: Vec<f64> = take("sun_dir")
            .split(',')
            .filter_map(|s| s.parse().ok())
            .collect();
        let info = Self {
            source: take("source"),
            scenario: take("scenario"),
            seed: take("seed").parse().unwrap_or(0),
            rate_hz: take("rate_hz").parse().unwrap_or(0.0),
            background: take("background"),
            sun_dir: if sun.len() == 3 {
                [sun[0], sun[1], sun[2]]
            } else {
                [0.0; 3]
            },
            target: take("target"),
            extra: BTreeMap::new(),
        };
        for k in [
            "format_version",
            "generator",
            "frames",
            "nav_layout_version",
        ] {
            m.remove(k);
        }
        Self { extra: m, ..info }
    }
}
