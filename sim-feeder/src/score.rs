//! The one scoring module (DESIGN §10): used by `sim-feeder hil`, `sim-feeder score` and the
//! reports.
//!
//! Per frame: e_t = ‖t − t*‖ / ‖t*‖ (normalised translation error) and e_q = the angle between
//! the estimated and true rotations (rad; the sign of a quaternion does not matter). Scores:
//! SPEED = mean(e_q + e_t); SPEED+ = mean(e_q⁺ + e_t⁺), where an error below its threshold
//! counts as zero (defaults 0.002173 and 0.169°, [`DEFAULT_SPEEDPLUS_E_T`] and
//! [`DEFAULT_SPEEDPLUS_E_Q_DEG`]); translation RMSE; per-axis drift as the root-sum-square of
//! the errors along each axis (CaDNET Table IV); orientation error mean / p95 / max; errors
//! binned by range; counts per mode; reject and recompute rates; latency p50 / p99 / max.
//! Pose scores are over valid frames only, with their count. Percentiles are nearest rank, from
//! `nav-stats`.
//!
//! The refinement and the covariance: the fraction of valid frames the node flagged refined, and
//! the calibration of its covariance Σ (6×6: a small rotation vector δθ in the camera frame with
//! R_true = exp([δθ]×)·R_est, rad², then t, m²) by the normalised estimation error squared
//! NEES = eᵀ Σ⁻¹ e, e = (log(R_true·R_estᵀ), t_true − t_est), over the valid frames whose Σ is
//! finite and positive definite ([`nees`]). For a calibrated Σ the NEES follows χ² with 6 degrees
//! of freedom: mean 6, and 95 % of frames at or below [`NEES_CHI2_6_95`].
//!
//! Hazards ([`is_hazardous`]): what matters most to a guidance filter is a pose the node
//! published VALID that is wrong, or wrong by more than its own covariance says: e_q above
//! [`HAZARD_E_Q_DEG`], e_t above [`HAZARD_E_T`], or the NEES of the covariance's diagonal
//! ([`nees_diagonal`], 6 dof) above [`HAZARD_NEES`]. The diagonal, not the full matrix, so that
//! the count from a `poses.csv` (which carries only the diagonal) is the count of the run. An
//! invalid pose is never hazardous (the filter is told not to use it). A valid pose whose
//! diagonal is not finite and positive has no NEES: it is hazardous only by its errors (the node
//! publishes a finite covariance with every valid pose, so such a pose is a file from before
//! the refinement or a broken node; the per-profile table counts those frames apart). A valid
//! pose with a non-finite estimate (NaN error) is hazardous.

use std::path::Path;

use nalgebra::{Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};
use nav_msgs::codes;
use serde::{Deserialize, Serialize};

/// Reading back what serde_json wrote for a NaN (`null`): scores without a valid frame.
pub(crate) mod nan_json {
    use serde::{Deserialize, Deserializer};

    /// A number, or NaN for `null`.
    pub(crate) fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// Three numbers, each NaN for `null`.
    pub(crate) fn f64s<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        let v = <[Option<f64>; 3]>::deserialize(d)?;
        Ok(v.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// Default SPEED+ translation threshold: a normalised e_t below it counts as zero.
pub const DEFAULT_SPEEDPLUS_E_T: f64 = 0.002173;

/// Default SPEED+ orientation threshold, degrees: an e_q below it counts as zero.
pub const DEFAULT_SPEEDPLUS_E_Q_DEG: f64 = 0.169;

/// The 95 % quantile of χ² with 6 degrees of freedom: a calibrated covariance has about 95 % of
/// the frames' NEES at or below it.
pub const NEES_CHI2_6_95: f64 = 12.591587243743977;

/// A VALID pose with an orientation error above this, degrees, is hazardous ([`is_hazardous`]).
pub const HAZARD_E_Q_DEG: f64 = 5.0;

/// A VALID pose with a normalised translation error e_t above this is hazardous.
pub const HAZARD_E_T: f64 = 0.05;

/// A VALID pose whose NEES from its covariance's diagonal (6 dof) is above this is hazardous:
/// about χ²₆'s 99.9 % quantile (22.46), so a calibrated covariance has about one such frame in a
/// thousand.
pub const HAZARD_NEES: f64 = 22.5;

/// Columns of `poses.csv` (DESIGN §11's, then the refinement's: `refined` and the covariance's
/// diagonal, rad² then m²).
pub(crate) const POSES_COLUMNS: [&str; 26] = [
    "seq",
    "t_ns",
    "mode",
    "valid",
    "est_x",
    "est_y",
    "est_z",
    "est_qw",
    "est_qx",
    "est_qy",
    "est_qz",
    "true_x",
    "true_y",
    "true_z",
    "true_qw",
    "true_qx",
    "true_qy",
    "true_qz",
    "latency_us",
    "refined",
    "cov_rx",
    "cov_ry",
    "cov_rz",
    "cov_tx",
    "cov_ty",
    "cov_tz",
];

/// The columns every `poses.csv` has (DESIGN §11); files written before the refinement end there.
const POSES_COLUMNS_V1: usize = 19;

/// The name of a mode as `poses.csv` writes it (the wire's table, [`nav_msgs::codes::Mode`]),
/// `UNKNOWN` past the known ones.
pub(crate) fn mode_name(mode: u32) -> &'static str {
    codes::Mode::from_code(mode).map_or("UNKNOWN", codes::Mode::name)
}

/// One frame: the node's pose and the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRecord {
    /// Frame seq.
    pub seq: u64,
    /// Exposure time, ns.
    pub t_ns: u64,
    /// `NAV_MODE_*`.
    pub mode: u32,
    /// The node flagged the pose valid.
    pub valid: bool,
    /// Estimated t, m.
    pub est_t: [f64; 3],
    /// Estimated q (w, x, y, z).
    pub est_q: [f64; 4],
    /// True t, m.
    pub true_t: [f64; 3],
    /// True q (w, x, y, z).
    pub true_q: [f64; 4],
    /// Frame received → pose published, µs.
    pub latency_us: u32,
    /// The frame or its estimate was rejected (frame fault or gate, after recompute).
    pub rejected: bool,
    /// Recomputes for this frame.
    pub recomputes: u32,
    /// The node flagged the pose refined against the target model (`NAV_POSE_FLAG_REFINED`).
    pub refined: bool,
    /// The node's covariance, row-major 6×6: δθ (rad², camera frame, R_true = exp([δθ]×)·R_est),
    /// then t (m²). +∞ on the diagonal for an invalid pose; read back from `poses.csv` only the
    /// diagonal is known (off-diagonal 0), NaN for a file without it.
    pub covariance: [[f64; 6]; 6],
}

/// A valid frame for tests: the truth at 2 m on the boresight turned `e_q_deg` about z, the
/// estimate at identity `dz` m farther, σ² `var_r` rad² and `var_t` m² on every axis, refined on
/// even seqs.
#[cfg(test)]
pub(crate) fn test_frame(seq: u64, e_q_deg: f64, dz: f64, var_r: f64, var_t: f64) -> FrameRecord {
    let q = UnitQuaternion::from_scaled_axis(Vector3::z() * e_q_deg.to_radians());
    let c = q.coords;
    let mut covariance = [[0.0; 6]; 6];
    for (k, row) in covariance.iter_mut().enumerate() {
        row[k] = if k < 3 { var_r } else { var_t };
    }
    FrameRecord {
        seq,
        t_ns: seq * 100_000_000,
        mode: 1,
        valid: true,
        est_t: [0.0, 0.0, 2.0 + dz],
        est_q: [1.0, 0.0, 0.0, 0.0],
        true_t: [0.0, 0.0, 2.0],
        true_q: [c[3], c[0], c[1], c[2]],
        latency_us: 1000,
        rejected: false,
        recomputes: 0,
        refined: seq.is_multiple_of(2),
        covariance,
    }
}

/// Which part of the covariance the NEES used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NeesCovariance {
    /// The full 6×6 matrix (a HIL run, from the node's poses).
    #[default]
    Full,
    /// Its diagonal only (`sim-feeder score` from a `poses.csv`, which carries the diagonal).
    Diagonal,
}

/// Thresholds of SPEED+.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedPlus {
    /// Normalised translation error below which it counts as zero.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_t: f64,
    /// Orientation error below which it counts as zero, degrees.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_q_deg: f64,
}

impl Default for SpeedPlus {
    fn default() -> Self {
        Self {
            e_t: DEFAULT_SPEEDPLUS_E_T,
            e_q_deg: DEFAULT_SPEEDPLUS_E_Q_DEG,
        }
    }
}

/// p50, p99 and maximum of a sample, in the sample's unit: the latency in `metrics.json`, the
/// jitter and round trip of a replay. Nearest rank ([`nav_stats`]), so each is a measured value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Percentiles {
    /// Median.
    #[serde(deserialize_with = "nan_json::f64")]
    pub p50: f64,
    /// 99th percentile.
    #[serde(deserialize_with = "nan_json::f64")]
    pub p99: f64,
    /// Maximum.
    #[serde(deserialize_with = "nan_json::f64")]
    pub max: f64,
}

impl Percentiles {
    /// The percentiles of `samples` (sorted in place); `None` when empty.
    pub(crate) fn of(samples: &mut [f64]) -> Option<Self> {
        nav_stats::Summary::of(samples).map(|s| Self {
            p50: s.p50,
            p99: s.p99,
            max: s.max,
        })
    }
}

/// Errors of the valid frames in one range bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeBin {
    /// Lower edge of the true range, m.
    #[serde(deserialize_with = "nan_json::f64")]
    pub range_min_m: f64,
    /// Upper edge, m.
    #[serde(deserialize_with = "nan_json::f64")]
    pub range_max_m: f64,
    /// Valid frames in the bin.
    pub frames: u64,
    /// Mean e_t.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_t_mean: f64,
    /// Mean orientation error, degrees.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_q_mean_deg: f64,
}

/// Scores of a run. The keys of DESIGN §11's `metrics.json` come first. The pose scores
/// (SPEED, e_t, e_q, RMSE, drift) are over the valid frames: without one they are NaN, written
/// as `null` in `metrics.json` and shown as "no valid pose", never as a perfect 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Frames (poses received).
    pub frames: u64,
    /// Frames flagged valid (the pose scores are over these).
    pub valid_frames: u64,
    /// SPEED score, mean of e_q (rad) + e_t.
    #[serde(deserialize_with = "nan_json::f64")]
    pub speed_score: f64,
    /// SPEED+ score.
    #[serde(deserialize_with = "nan_json::f64")]
    pub speedplus_score: f64,
    /// Mean normalised translation error.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_t_mean: f64,
    /// Mean orientation error, degrees.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_q_mean_deg: f64,
    /// 95th percentile orientation error, degrees.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_q_p95_deg: f64,
    /// Translation RMSE, m.
    #[serde(deserialize_with = "nan_json::f64")]
    pub rmse_m: f64,
    /// Root-sum-square of the errors along x, y, z, m.
    #[serde(deserialize_with = "nan_json::f64s")]
    pub drift_rss_m: [f64; 3],
    /// Frames rejected (frame faults and gate rejections after recompute).
    pub rejects: u64,
    /// Recomputes.
    pub recomputes: u64,
    /// Frames over the node's deadline (from its health; 0 when not known).
    pub deadline_misses: u64,
    /// Latency, µs.
    pub latency_us: Percentiles,
    /// Largest orientation error, degrees.
    #[serde(deserialize_with = "nan_json::f64")]
    pub e_q_max_deg: f64,
    /// Fraction of frames flagged valid.
    #[serde(deserialize_with = "nan_json::f64")]
    pub valid_fraction: f64,
    /// Fraction of frames rejected.
    #[serde(deserialize_with = "nan_json::f64")]
    pub reject_rate: f64,
    /// Recomputes per frame.
    #[serde(deserialize_with = "nan_json::f64")]
    pub recompute_rate: f64,
    /// Frames per mode (ACQUIRING, TRACKING, COASTING, LOST).
    pub modes: [u64; 4],
    /// Errors by true range.
    pub by_range: Vec<RangeBin>,
    /// SPEED+ thresholds used.
    pub speedplus_thresholds: SpeedPlus,
    /// Valid frames flagged refined.
    pub refined_frames: u64,
    /// `refined_frames` over `valid_frames`; `None` (null) without a valid frame.
    pub refined_fraction: Option<f64>,
    /// Mean NEES (6 degrees of freedom; near 6 when the covariance is calibrated) over the valid
    /// frames with a finite, positive-definite covariance; `None` (null) without one.
    pub nees_mean: Option<f64>,
    /// Fraction of those frames with NEES ≤ [`NEES_CHI2_6_95`] (about 0.95 when calibrated);
    /// `None` (null) without one.
    pub nees_inside_95: Option<f64>,
    /// Frames the NEES is over.
    pub nees_frames: u64,
    /// Whether the NEES used the full covariance or only its diagonal.
    pub nees_covariance: NeesCovariance,
    /// Hazardous frames ([`is_hazardous`]): published VALID while e_q > [`HAZARD_E_Q_DEG`],
    /// e_t > [`HAZARD_E_T`] or the diagonal NEES > [`HAZARD_NEES`]. 0 in files from before it.
    #[serde(default)]
    pub hazardous_frames: u64,
}

/// e_t and e_q (rad) of one record.
pub(crate) fn errors(r: &FrameRecord) -> (f64, f64) {
    let dt = Vector3::from(r.est_t) - Vector3::from(r.true_t);
    let e_t = dt.norm() / Vector3::from(r.true_t).norm();
    let q = |v: [f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]));
    let (a, b) = (q(r.est_q), q(r.true_q));
    // |<a, b>| makes the sign of either quaternion irrelevant
    let dot = (a.coords.dot(&b.coords)).abs().min(1.0);
    (e_t, 2.0 * dot.acos())
}

/// The pose error e = (log(R_true·R_estᵀ) (rad, camera frame), t_true − t_est (m)) of a record:
/// the δθ of its covariance, so R_true = exp([δθ]×)·R_est.
pub(crate) fn pose_error(r: &FrameRecord) -> Vector6<f64> {
    let q = |v: [f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]));
    // scaled_axis takes the shorter way round, so the sign of either quaternion does not matter
    let rot = (q(r.true_q) * q(r.est_q).inverse()).scaled_axis();
    let dt = Vector3::from(r.true_t) - Vector3::from(r.est_t);
    Vector6::new(rot.x, rot.y, rot.z, dt.x, dt.y, dt.z)
}

/// NEES = eᵀ Σ⁻¹ e of a record ([`pose_error`], its covariance Σ); `None` when Σ has a
/// non-finite entry or is not positive definite (then it is no covariance to check, and has no
/// inverse or an indefinite one). Σ's symmetric part is used.
pub fn nees(r: &FrameRecord) -> Option<f64> {
    if !r.covariance.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    let m = Matrix6::from_fn(|i, j| r.covariance[i][j]);
    let chol = ((m + m.transpose()) * 0.5).cholesky()?;
    let e = pose_error(r);
    let v = e.dot(&chol.solve(&e));
    v.is_finite().then_some(v)
}

/// NEES = Σ eᵢ² / Σᵢᵢ from the covariance's diagonal only ([`pose_error`]; 6 dof); `None` when
/// a diagonal entry is not finite and positive. The hazard test's NEES ([`is_hazardous`]): a
/// `poses.csv` gives the same value as the run.
pub fn nees_diagonal(r: &FrameRecord) -> Option<f64> {
    let e = pose_error(r);
    let mut sum = 0.0;
    for k in 0..6 {
        let var = r.covariance[k][k];
        if !(var.is_finite() && var > 0.0) {
            return None;
        }
        sum += e[k] * e[k] / var;
    }
    sum.is_finite().then_some(sum)
}

/// Whether a frame is hazardous to a guidance filter: published VALID while its orientation
/// error is above [`HAZARD_E_Q_DEG`], its e_t above [`HAZARD_E_T`], or its diagonal NEES
/// ([`nees_diagonal`]) above [`HAZARD_NEES`]. An error that is not a number (a non-finite
/// estimate) counts as above; an undefined NEES (a diagonal not finite and positive) does not.
pub fn is_hazardous(r: &FrameRecord) -> bool {
    if !r.valid {
        return false;
    }
    let (e_t, e_q) = errors(r);
    let above = |v: f64, limit: f64| v.is_nan() || v > limit;
    above(e_q.to_degrees(), HAZARD_E_Q_DEG)
        || above(e_t, HAZARD_E_T)
        || nees_diagonal(r).is_some_and(|v| v > HAZARD_NEES)
}

/// Mean; NaN (null in JSON, "no valid pose" in tables) of nothing.
fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Width of the range bins of the reports and metrics.json, m (the envelope spans 1.4–2.6 m).
pub const RANGE_BIN_M: f64 = 0.2;

/// Scores `records` (any order). Range bins are `bin_m` wide from 0.
pub fn score(records: &[FrameRecord], plus: SpeedPlus, bin_m: f64) -> Metrics {
    let valid: Vec<&FrameRecord> = records.iter().filter(|r| r.valid).collect();
    let (mut et, mut eq, mut etp, mut eqp) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut sq = 0.0;
    let mut drift = [0.0f64; 3];
    let plus_q = plus.e_q_deg.to_radians();
    for r in &valid {
        let (e_t, e_q) = errors(r);
        et.push(e_t);
        eq.push(e_q);
        etp.push(if e_t < plus.e_t { 0.0 } else { e_t });
        eqp.push(if e_q < plus_q { 0.0 } else { e_q });
        for (k, d) in drift.iter_mut().enumerate() {
            let e = r.est_t[k] - r.true_t[k];
            *d += e * e;
            sq += e * e;
        }
    }
    let mut eq_sorted = eq.clone();
    eq_sorted.sort_by(f64::total_cmp);
    let mut lat: Vec<f64> = records.iter().map(|r| r.latency_us as f64).collect();
    let n = records.len().max(1) as f64;
    let mut modes = [0u64; 4];
    for r in records {
        if let Some(m) = modes.get_mut(r.mode as usize) {
            *m += 1;
        }
    }
    let mut bins: Vec<RangeBin> = Vec::new();
    if bin_m > 0.0 {
        let mut by: std::collections::BTreeMap<i64, (u64, f64, f64)> = Default::default();
        for (i, r) in valid.iter().enumerate() {
            let z = Vector3::from(r.true_t).norm();
            let e = by.entry((z / bin_m).floor() as i64).or_default();
            e.0 += 1;
            e.1 += et[i];
            e.2 += eq[i];
        }
        for (k, (c, st, sq_)) in by {
            bins.push(RangeBin {
                range_min_m: k as f64 * bin_m,
                range_max_m: (k + 1) as f64 * bin_m,
                frames: c,
                e_t_mean: st / c as f64,
                e_q_mean_deg: (sq_ / c as f64).to_degrees(),
            });
        }
    }
    let rejects = records.iter().filter(|r| r.rejected).count() as u64;
    let recomputes = records.iter().map(|r| r.recomputes as u64).sum();
    let sum_plus: Vec<f64> = etp.iter().zip(&eqp).map(|(a, b)| a + b).collect();
    let sum: Vec<f64> = et.iter().zip(&eq).map(|(a, b)| a + b).collect();
    let refined = valid.iter().filter(|r| r.refined).count() as u64;
    let nees: Vec<f64> = valid.iter().filter_map(|r| nees(r)).collect();
    let of_nees = |v: f64| (!nees.is_empty()).then_some(v);
    Metrics {
        frames: records.len() as u64,
        valid_frames: valid.len() as u64,
        speed_score: mean(&sum),
        speedplus_score: mean(&sum_plus),
        e_t_mean: mean(&et),
        e_q_mean_deg: mean(&eq).to_degrees(),
        e_q_p95_deg: if eq_sorted.is_empty() {
            f64::NAN
        } else {
            nav_stats::percentile_sorted(&eq_sorted, 0.95).to_degrees()
        },
        rmse_m: if valid.is_empty() {
            f64::NAN
        } else {
            (sq / valid.len() as f64).sqrt()
        },
        drift_rss_m: if valid.is_empty() {
            [f64::NAN; 3]
        } else {
            drift.map(f64::sqrt)
        },
        rejects,
        recomputes,
        deadline_misses: 0,
        latency_us: Percentiles::of(&mut lat).unwrap_or_default(),
        e_q_max_deg: eq_sorted.last().copied().unwrap_or(f64::NAN).to_degrees(),
        valid_fraction: valid.len() as f64 / n,
        reject_rate: rejects as f64 / n,
        recompute_rate: recomputes as f64 / n,
        modes,
        by_range: bins,
        speedplus_thresholds: plus,
        refined_frames: refined,
        refined_fraction: (!valid.is_empty()).then(|| refined as f64 / valid.len() as f64),
        nees_mean: of_nees(mean(&nees)),
        nees_inside_95: of_nees(
            nees.iter().filter(|&&v| v <= NEES_CHI2_6_95).count() as f64 / nees.len() as f64,
        ),
        nees_frames: nees.len() as u64,
        nees_covariance: NeesCovariance::Full,
        hazardous_frames: valid.iter().filter(|r| is_hazardous(r)).count() as u64,
    }
}

/// Writes `poses.csv`: the header, then a row per record, every number as Rust displays it
/// (shortest form that reads back the same), `\n` after each line.
pub(crate) fn write_poses_csv(path: &Path, records: &[FrameRecord]) -> std::io::Result<()> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_path(path)?;
    w.write_record(POSES_COLUMNS)?;
    for r in records {
        w.write_record(poses_row(r))?;
    }
    w.flush()
}

/// The `poses.csv` fields of one record.
fn poses_row(r: &FrameRecord) -> Vec<String> {
    let mode = mode_name(r.mode);
    let mut row = vec![
        r.seq.to_string(),
        r.t_ns.to_string(),
        mode.to_string(),
        (r.valid as u8).to_string(),
    ];
    row.extend(
        r.est_t
            .iter()
            .chain(&r.est_q)
            .chain(&r.true_t)
            .chain(&r.true_q)
            .map(f64::to_string),
    );
    row.push(r.latency_us.to_string());
    row.push((r.refined as u8).to_string());
    row.extend((0..6).map(|k| r.covariance[k][k].to_string()));
    row
}

/// Why a poses file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PosesError {
    /// Unreadable or malformed.
    #[error("poses {path}: line {line}: {message}")]
    Bad {
        /// File.
        path: String,
        /// Line (1 = header).
        line: u64,
        /// What is wrong.
        message: String,
    },
}

/// Reads `poses.csv` back (rejects and recomputes are not in the file and read as zero). The
/// covariance is its diagonal (off-diagonal 0); a file from before the refinement, without
/// `refined` and `cov_*`, reads as not refined with a NaN (unknown) diagonal. Of those seven
/// columns a file has all or none.
pub fn read_poses_csv(path: &Path) -> Result<Vec<FrameRecord>, PosesError> {
    let bad = |line: u64, message: String| PosesError::Bad {
        path: path.display().to_string(),
        line,
        message,
    };
    let mut rdr = csv::Reader::from_path(path).map_err(|e| bad(0, e.to_string()))?;
    let header = rdr.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let find = |c: &str| header.iter().position(|h| h == c);
    let has_refine = POSES_COLUMNS[POSES_COLUMNS_V1..]
        .iter()
        .any(|c| find(c).is_some());
    let wanted = if has_refine {
        POSES_COLUMNS.len()
    } else {
        POSES_COLUMNS_V1
    };
    let cols: Vec<usize> = POSES_COLUMNS[..wanted]
        .iter()
        .map(|c| find(c).ok_or_else(|| bad(1, format!("missing column `{c}`"))))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for row in rdr.records() {
        let row = row.map_err(|e| bad(e.position().map_or(0, |p| p.line()), e.to_string()))?;
        let line = row.position().map_or(0, |p| p.line());
        let num = |k: usize| -> Result<f64, PosesError> {
            let s = &row[cols[k]];
            s.parse::<f64>().map_err(|_| {
                bad(
                    line,
                    format!("column `{}` = {s:?} is not a number", POSES_COLUMNS[k]),
                )
            })
        };
        let mode_s = &row[cols[2]];
        let mode = mode_s
            .parse::<codes::Mode>()
            .map_err(|_| {
                bad(
                    line,
                    format!("mode {mode_s:?} is not one of {:?}", codes::Mode::NAMES),
                )
            })?
            .code();
        let mut covariance = [[0.0; 6]; 6];
        for (k, c) in covariance.iter_mut().enumerate() {
            c[k] = if has_refine {
                num(POSES_COLUMNS_V1 + 1 + k)?
            } else {
                f64::NAN
            };
        }
        out.push(FrameRecord {
            seq: num(0)? as u64,
            t_ns: num(1)? as u64,
            mode,
            valid: num(3)? != 0.0,
            est_t: [num(4)?, num(5)?, num(6)?],
            est_q: [num(7)?, num(8)?, num(9)?, num(10)?],
            true_t: [num(11)?, num(12)?, num(13)?],
            true_q: [num(14)?, num(15)?, num(16)?, num(17)?],
            latency_us: num(18)? as u32,
            rejected: false,
            recomputes: 0,
            refined: has_refine && num(POSES_COLUMNS_V1)? != 0.0,
            covariance,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rec(
        seq: u64,
        est_t: [f64; 3],
        est_q: [f64; 4],
        true_t: [f64; 3],
        true_q: [f64; 4],
    ) -> FrameRecord {
        FrameRecord {
            seq,
            t_ns: seq * 100,
            mode: 1,
            valid: true,
            est_t,
            est_q,
            true_t,
            true_q,
            latency_us: 1000 + seq as u32,
            rejected: false,
            recomputes: 0,
            refined: false,
            covariance: diag(SIGMA2),
        }
    }

    const I: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

    /// A covariance's diagonal: 1 mrad² about each axis, 1 cm² along each.
    const SIGMA2: [f64; 6] = [1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4];

    fn diag(d: [f64; 6]) -> [[f64; 6]; 6] {
        let mut c = [[0.0; 6]; 6];
        for k in 0..6 {
            c[k][k] = d[k];
        }
        c
    }

    #[test]
    fn hand_computed_scores() {
        // frame 0: 10 cm off at 2 m along x (e_t = 0.05), no rotation error
        // frame 1: exact t, rotated 10 degrees about z
        let h = 5f64.to_radians();
        let q10 = [h.cos(), 0.0, 0.0, h.sin()];
        let r = [
            rec(0, [0.1, 0.0, 2.0], I, [0.0, 0.0, 2.0], I),
            rec(1, [0.0, 0.0, 2.0], q10, [0.0, 0.0, 2.0], I),
        ];
        let m = score(&r, SpeedPlus::default(), 0.5);
        assert!((m.e_t_mean - 0.025).abs() < 1e-12);
        assert!((m.e_q_mean_deg - 5.0).abs() < 1e-9);
        assert!((m.speed_score - (0.05 + 10f64.to_radians()) / 2.0).abs() < 1e-12);
        assert!((m.rmse_m - (0.01f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!(m.drift_rss_m, [0.1, 0.0, 0.0]);
        assert!((m.e_q_max_deg - 10.0).abs() < 1e-9 && (m.e_q_p95_deg - 10.0).abs() < 1e-9);
        assert_eq!((m.frames, m.valid_frames, m.modes), (2, 2, [0, 2, 0, 0]));
        assert_eq!(
            m.latency_us,
            Percentiles {
                p50: 1000.0,
                p99: 1001.0,
                max: 1001.0
            }
        );
        assert_eq!(m.by_range.len(), 1);
        assert_eq!((m.by_range[0].range_min_m, m.by_range[0].frames), (2.0, 2));
        // SPEED+: errors under the thresholds count as zero
        let tiny = [rec(0, [0.001, 0.0, 2.0], I, [0.0, 0.0, 2.0], I)];
        assert_eq!(score(&tiny, SpeedPlus::default(), 0.0).speedplus_score, 0.0);
        assert!(score(&tiny, SpeedPlus::default(), 0.0).speed_score > 0.0);
    }

    #[test]
    fn invalid_frames_are_counted_but_not_scored() {
        let mut bad = rec(1, [5.0, 5.0, 5.0], I, [0.0, 0.0, 2.0], I);
        bad.valid = false;
        bad.mode = 2;
        bad.rejected = true;
        bad.recomputes = 1;
        let m = score(
            &[rec(0, [0.0, 0.0, 2.0], I, [0.0, 0.0, 2.0], I), bad],
            SpeedPlus::default(),
            0.2,
        );
        assert_eq!(
            (m.frames, m.valid_frames, m.rejects, m.recomputes),
            (2, 1, 1, 1)
        );
        assert_eq!(m.speed_score, 0.0);
        assert_eq!(
            (m.valid_fraction, m.reject_rate, m.recompute_rate),
            (0.5, 0.5, 0.5)
        );
        assert_eq!(m.modes, [0, 1, 1, 0]);
    }

    #[test]
    fn without_a_valid_pose_the_pose_scores_are_undefined_not_zero() {
        let mut bad = rec(0, [0.0, 0.0, 2.0], I, [0.0, 0.0, 2.0], I);
        bad.valid = false;
        let m = score(&[bad], SpeedPlus::default(), 0.2);
        assert_eq!((m.frames, m.valid_frames), (1, 0));
        for (name, v) in [
            ("speed", m.speed_score),
            ("speed+", m.speedplus_score),
            ("e_t", m.e_t_mean),
            ("e_q", m.e_q_mean_deg),
            ("e_q p95", m.e_q_p95_deg),
            ("e_q max", m.e_q_max_deg),
            ("rmse", m.rmse_m),
            ("drift x", m.drift_rss_m[0]),
        ] {
            assert!(v.is_nan(), "{name} = {v}");
        }
        let json: serde_json::Value = serde_json::to_value(&m).unwrap();
        for key in ["speed_score", "e_t_mean", "e_q_mean_deg", "rmse_m"] {
            assert!(json[key].is_null(), "{key}: {}", json[key]);
        }
        assert_eq!(json["valid_frames"], 0);
    }

    fn arb_q() -> impl Strategy<Value = [f64; 4]> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64).prop_map(|(x, y, z, w)| {
            let n = (w * w + x * x + y * y + z * z).sqrt();
            [w / n, x / n, y / n, z / n]
        })
    }

    proptest! {
        #[test]
        fn quaternion_sign_does_not_matter(q in arb_q(), p in arb_q()) {
            let a = rec(0, [0.0, 0.0, 2.0], q, [0.0, 0.0, 2.0], p);
            let neg = rec(0, [0.0, 0.0, 2.0], q.map(|v| -v), [0.0, 0.0, 2.0], p);
            prop_assert!((errors(&a).1 - errors(&neg).1).abs() < 1e-9);
        }

        #[test]
        fn a_perfect_estimate_scores_zero(q in arb_q(), x in -0.1..0.1f64, z in 1.4..2.6f64) {
            let r = rec(0, [x, 0.0, z], q, [x, 0.0, z], q);
            let m = score(&[r], SpeedPlus::default(), 0.2);
            prop_assert!(m.speed_score < 1e-7 && m.speedplus_score == 0.0 && m.rmse_m == 0.0);
        }

        #[test]
        fn scores_do_not_depend_on_frame_order(qs in proptest::collection::vec(arb_q(), 2..12), seed in 0u64..1000) {
            let recs: Vec<FrameRecord> = qs.iter().enumerate()
                .map(|(i, q)| rec(i as u64, [0.01 * i as f64, 0.0, 2.0], *q, [0.0, 0.0, 1.5 + 0.1 * i as f64], I))
                .collect();
            let mut shuffled = recs.clone();
            let k = (seed as usize) % shuffled.len();
            shuffled.rotate_left(k);
            shuffled.reverse();
            let (a, b) = (score(&recs, SpeedPlus::default(), 0.2), score(&shuffled, SpeedPlus::default(), 0.2));
            prop_assert!((a.speed_score - b.speed_score).abs() < 1e-12);
            prop_assert!((a.rmse_m - b.rmse_m).abs() < 1e-12);
            prop_assert_eq!(a.e_q_p95_deg, b.e_q_p95_deg);
            prop_assert_eq!(a.by_range.len(), b.by_range.len());
            for (x, y) in a.by_range.iter().zip(&b.by_range) {
                // sums in another order differ in the last bits only
                prop_assert_eq!(x.frames, y.frames);
                prop_assert!((x.e_t_mean - y.e_t_mean).abs() < 1e-12 && (x.e_q_mean_deg - y.e_q_mean_deg).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn poses_csv_header_and_rows_are_as_documented() {
        // DESIGN §11: these bytes are a promise to scripts; floats as Rust prints them
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.csv");
        let mut lost = rec(
            7,
            [0.1, -0.25, 2.0],
            [0.9999999, 1e-7, -0.0, 0.000316],
            [1e-3, 0.0, 1.5],
            [0.0, 1.0, 0.0, 0.0],
        );
        lost.mode = 3;
        lost.valid = false;
        lost.covariance = diag([f64::INFINITY; 6]);
        let mut unknown = rec(8, [f64::NAN, 0.0, 1e21], I, [0.0, 0.0, 2.0], I);
        unknown.mode = 9;
        unknown.refined = true;
        unknown.covariance = diag([1e-6, 2.5e-7, 0.0001, 0.0004, f64::NAN, 1e21]);
        unknown.covariance[0][1] = 0.5; // only the diagonal is written
        write_poses_csv(&p, &[lost, unknown]).unwrap();
        // DESIGN §11's columns and their text as before; the refinement's after `latency_us`
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,\
             true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us,\
             refined,cov_rx,cov_ry,cov_rz,cov_tx,cov_ty,cov_tz\n\
             7,700,LOST,0,0.1,-0.25,2,0.9999999,0.0000001,-0,0.000316,0.001,0,1.5,0,1,0,0,1007,\
             0,inf,inf,inf,inf,inf,inf\n\
             8,800,UNKNOWN,1,NaN,0,1000000000000000000000,1,0,0,0,0,0,2,1,0,0,0,1008,\
             1,0.000001,0.00000025,0.0001,0.0004,NaN,1000000000000000000000\n"
        );
        // and they read back, non-finite values included
        unknown.mode = 1;
        write_poses_csv(&p, &[lost, unknown]).unwrap();
        let back = read_poses_csv(&p).unwrap();
        assert!(!back[0].refined && back[1].refined);
        assert!(back[0].covariance[5][5] == f64::INFINITY && back[1].covariance[4][4].is_nan());
        assert_eq!(
            (back[1].covariance[0][0], back[1].covariance[0][1]),
            (1e-6, 0.0)
        );
    }

    #[test]
    fn poses_csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.csv");
        let mut refined = rec(1, [0.0, 0.0, 2.0], I, [0.0, 0.0, 2.0], I);
        refined.refined = true;
        refined.covariance = diag([2e-8, 3e-8, 1e-9, 1e-6, 2e-6, 3e-5]);
        let r = vec![
            rec(0, [0.1, 0.2, 2.0], I, [0.0, 0.0, 2.0], [0.0, 1.0, 0.0, 0.0]),
            refined,
        ];
        write_poses_csv(&p, &r).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us,refined,cov_rx,cov_ry,cov_rz,cov_tx,cov_ty,cov_tz\n"));
        let back = read_poses_csv(&p).unwrap();
        assert_eq!(back, r);
        std::fs::write(&p, "seq,t_ns\n1,2\n").unwrap();
        assert!(
            read_poses_csv(&p)
                .unwrap_err()
                .to_string()
                .contains("missing column `mode`")
        );
        // of the refinement's columns a file has all or none
        let v1 = "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us";
        std::fs::write(
            &p,
            format!("{v1},refined\n0,0,TRACKING,1,0,0,2,1,0,0,0,0,0,2,1,0,0,0,5,1\n"),
        )
        .unwrap();
        let e = read_poses_csv(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 1") && e.contains("missing column `cov_rx`"),
            "{e}"
        );
    }

    #[test]
    fn a_poses_csv_from_before_the_refinement_reads_as_unrefined_with_unknown_covariance() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.csv");
        std::fs::write(
            &p,
            "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,\
             true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us\n\
             3,300,TRACKING,1,0.1,0,2,1,0,0,0,0,0,2,1,0,0,0,900\n",
        )
        .unwrap();
        let back = read_poses_csv(&p).unwrap();
        let mut want = rec(3, [0.1, 0.0, 2.0], I, [0.0, 0.0, 2.0], I);
        want.latency_us = 900;
        let got = back[0];
        assert!(!got.refined);
        for i in 0..6 {
            for j in 0..6 {
                let c = got.covariance[i][j];
                assert!(
                    if i == j { c.is_nan() } else { c == 0.0 },
                    "[{i}][{j}] = {c}"
                );
            }
        }
        assert_eq!(
            FrameRecord {
                covariance: want.covariance,
                ..got
            },
            want
        );
        // scored, the old columns' metrics as ever, and no NEES (null, not 0)
        let m = score(&back, SpeedPlus::default(), RANGE_BIN_M);
        assert!((m.e_t_mean - 0.05).abs() < 1e-12);
        assert_eq!((m.refined_frames, m.refined_fraction), (0, Some(0.0)));
        assert_eq!(
            (m.nees_frames, m.nees_mean, m.nees_inside_95),
            (0, None, None)
        );
        let json = serde_json::to_string(&m).unwrap();
        assert!(
            json.contains("\"nees_mean\":null") && json.contains("\"nees_inside_95\":null"),
            "{json}"
        );
    }

    /// A record whose true pose is `R_true = exp([δθ]×)·R_est` with the estimate at R_est = the
    /// quaternion `est_q`, t_true = t_est + dt.
    fn with_error(est_q: [f64; 4], dtheta: [f64; 3], dt: [f64; 3]) -> FrameRecord {
        let est = UnitQuaternion::from_quaternion(Quaternion::new(
            est_q[0], est_q[1], est_q[2], est_q[3],
        ));
        let truth = UnitQuaternion::from_scaled_axis(Vector3::from(dtheta)) * est;
        let est_t = [0.05, -0.1, 2.0];
        let c = truth.coords; // (x, y, z, w)
        rec(
            0,
            est_t,
            est_q,
            [est_t[0] + dt[0], est_t[1] + dt[1], est_t[2] + dt[2]],
            [c[3], c[0], c[1], c[2]],
        )
    }

    #[test]
    fn nees_of_a_known_error_and_a_known_covariance() {
        // δθ = (0, 0, 2 mrad) in the camera frame, dt = (-1 cm, 2 cm, 0): with σ² = 1 mrad², 1 cm²
        // on every axis the NEES is 4 + 1 + 4
        let r = with_error(I, [0.0, 0.0, 0.002], [-0.01, 0.02, 0.0]);
        let e = pose_error(&r);
        assert!(
            (e - Vector6::new(0.0, 0.0, 0.002, -0.01, 0.02, 0.0)).norm() < 1e-12,
            "{e}"
        );
        assert!((nees(&r).unwrap() - 9.0).abs() < 1e-9);
        // each axis weighed by its own variance: rx, ry loose, rz tight; tx tight, ty loose
        let mut r2 = r;
        r2.covariance = diag([1.0, 1.0, 4e-6, 1e-4, 4e-4, 1.0]);
        assert!((nees(&r2).unwrap() - (1.0 + 1.0 + 1.0)).abs() < 1e-9);
        // δθ is in the camera frame (left of R_est): with R_est 90° about x, the same δθ about
        // camera z is not mistaken for one about the target's axes
        let h = std::f64::consts::FRAC_PI_4;
        let mut turned = with_error([h.cos(), h.sin(), 0.0, 0.0], [0.0, 0.0, 0.002], [0.0; 3]);
        turned.covariance = diag([1.0, 1.0, 1e-6, 1.0, 1.0, 1.0]);
        assert!((nees(&turned).unwrap() - 4.0).abs() < 1e-9);
        // a full matrix: t_x and t_y correlated, Σ_xy = [[2, 1], [1, 2]] cm², e = (1, 1) cm:
        // eᵀ Σ⁻¹ e = (2 − 1 − 1 + 2) / 3
        let mut corr = with_error(I, [0.0; 3], [0.01, 0.01, 0.0]);
        corr.covariance = diag([1e-6, 1e-6, 1e-6, 2e-4, 2e-4, 1e-4]);
        corr.covariance[3][4] = 1e-4;
        corr.covariance[4][3] = 1e-4;
        assert!((nees(&corr).unwrap() - 2.0 / 3.0).abs() < 1e-9);
        // the quaternions' signs do not matter
        let mut neg = r;
        neg.est_q = neg.est_q.map(|v| -v);
        neg.true_q = neg.true_q.map(|v| -v);
        assert!((nees(&neg).unwrap() - 9.0).abs() < 1e-9);
        neg.true_q = r.true_q;
        assert!((nees(&neg).unwrap() - 9.0).abs() < 1e-9);
    }

    #[test]
    fn nees_and_refined_metrics_leave_out_unusable_covariances_and_invalid_frames() {
        let good = with_error(I, [0.0, 0.0, 0.002], [-0.01, 0.02, 0.0]); // NEES 9
        let mut far = with_error(I, [0.004, 0.0, 0.0], [0.0, 0.0, 0.02]); // NEES 16 + 4
        far.refined = true;
        let mut inf = good;
        inf.covariance = diag([f64::INFINITY; 6]);
        let mut nan = good;
        nan.covariance[2][5] = f64::NAN;
        nan.refined = true;
        let mut singular = good;
        singular.covariance[3][3] = 0.0;
        let mut indefinite = good;
        indefinite.covariance[4][4] = -1e-4;
        let mut invalid = far;
        invalid.valid = false;
        let recs = [good, far, inf, nan, singular, indefinite, invalid];
        for r in &recs[2..6] {
            assert_eq!(nees(r), None, "{:?}", r.covariance);
        }
        let m = score(&recs, SpeedPlus::default(), RANGE_BIN_M);
        assert_eq!((m.valid_frames, m.nees_frames), (6, 2));
        assert!((m.nees_mean.unwrap() - (9.0 + 20.0) / 2.0).abs() < 1e-9);
        assert_eq!(m.nees_inside_95, Some(0.5));
        // refined: valid frames flagged so (the invalid one is not counted), over valid frames
        assert_eq!(m.refined_frames, 2);
        assert!((m.refined_fraction.unwrap() - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(m.nees_covariance, NeesCovariance::Full);
        // no valid frame: both undefined
        let none = score(&[invalid], SpeedPlus::default(), RANGE_BIN_M);
        assert_eq!(
            (none.refined_fraction, none.nees_mean, none.nees_inside_95),
            (None, None, None)
        );
        assert_eq!((none.refined_frames, none.nees_frames), (0, 0));
    }

    #[test]
    fn a_valid_pose_is_hazardous_on_each_condition_alone_and_an_invalid_one_never() {
        // σ² = 1 mrad², 1 cm² on every axis (SIGMA2)
        let ok = with_error(I, [0.0, 0.0, 0.002], [-0.01, 0.02, 0.0]); // NEES 9, e_q 0.11°
        assert!((nees_diagonal(&ok).unwrap() - nees(&ok).unwrap()).abs() < 1e-9);
        assert!(!is_hazardous(&ok));
        // e_q alone: 6° about z with a covariance that covers it (1 rad²), translation exact
        let mut rot = with_error(I, [0.0, 0.0, 6f64.to_radians()], [0.0; 3]);
        rot.covariance = diag([1.0, 1.0, 1.0, 1e-4, 1e-4, 1e-4]);
        assert!(nees_diagonal(&rot).unwrap() < HAZARD_NEES);
        assert!(is_hazardous(&rot));
        // …and just under the bound it is not
        let mut rot_ok = with_error(I, [0.0, 0.0, 4.9f64.to_radians()], [0.0; 3]);
        rot_ok.covariance = rot.covariance;
        assert!(!is_hazardous(&rot_ok));
        // e_t alone: 12 cm at 2 m (e_t 0.06 > 0.05), covered by a 1 m² covariance
        let mut far = with_error(I, [0.0; 3], [0.0, 0.0, 0.12]);
        far.covariance = diag([1e-6, 1e-6, 1e-6, 1.0, 1.0, 1.0]);
        let (e_t, e_q) = errors(&far);
        assert!(e_t > HAZARD_E_T && e_q == 0.0 && nees_diagonal(&far).unwrap() < 1.0);
        assert!(is_hazardous(&far));
        let mut near = with_error(I, [0.0; 3], [0.0, 0.0, 0.08]); // e_t 0.04
        near.covariance = far.covariance;
        assert!(!is_hazardous(&near));
        // NEES alone: 5 mrad and 1 cm off with σ 1 mrad, 1 cm: NEES 25 + 1, errors tiny
        let tight = with_error(I, [0.005, 0.0, 0.0], [0.01, 0.0, 0.0]);
        let (e_t, e_q) = errors(&tight);
        assert!(e_t < 0.01 && e_q.to_degrees() < 0.5);
        assert!((nees_diagonal(&tight).unwrap() - 26.0).abs() < 1e-6);
        assert!(is_hazardous(&tight));
        // the diagonal only: 4 σ off about x and along x (NEES 32 from the diagonal), with a
        // correlation of 0.9 between them that brings the full NEES to 32 / 1.9
        let mut corr = with_error(I, [0.004, 0.0, 0.0], [0.04, 0.0, 0.0]);
        corr.covariance[0][3] = 0.9e-5;
        corr.covariance[3][0] = 0.9e-5;
        assert!((nees(&corr).unwrap() - 32.0 / 1.9).abs() < 1e-6);
        assert!((nees_diagonal(&corr).unwrap() - 32.0).abs() < 1e-6 && is_hazardous(&corr));
        // an invalid pose is never hazardous, however wrong
        for r in [rot, far, tight] {
            assert!(!is_hazardous(&FrameRecord { valid: false, ..r }));
        }
        // no usable diagonal: no NEES, so hazardous only by its errors
        for bad in [f64::INFINITY, f64::NAN, 0.0, -1e-6] {
            let mut r = tight;
            r.covariance[2][2] = bad;
            assert_eq!(nees_diagonal(&r), None, "{bad}");
            assert!(!is_hazardous(&r), "{bad}");
            let mut r = rot;
            r.covariance[2][2] = bad;
            assert!(is_hazardous(&r), "{bad}");
        }
        // a valid pose with a non-finite estimate is hazardous
        let mut nan = ok;
        nan.est_t[0] = f64::NAN;
        assert!(is_hazardous(&nan));
        // metrics count them over the valid frames
        let m = score(
            &[
                ok,
                rot,
                far,
                tight,
                FrameRecord {
                    valid: false,
                    ..far
                },
            ],
            SpeedPlus::default(),
            RANGE_BIN_M,
        );
        assert_eq!(m.hazardous_frames, 3);
    }

    #[test]
    fn metrics_json_from_before_the_hazards_reads_with_none_counted() {
        let m = score(
            &[with_error(I, [0.0; 3], [0.0; 3])],
            SpeedPlus::default(),
            0.2,
        );
        let mut v = serde_json::to_value(&m).unwrap();
        v.as_object_mut().unwrap().remove("hazardous_frames");
        let back: Metrics = serde_json::from_value(v).unwrap();
        assert_eq!(back.hazardous_frames, 0);
    }

    #[test]
    fn metrics_json_keeps_its_keys_in_order_and_appends_the_refinements() {
        let m = score(
            &[with_error(I, [0.0, 0.0, 0.002], [-0.01, 0.02, 0.0])],
            SpeedPlus::default(),
            RANGE_BIN_M,
        );
        let json = serde_json::to_string_pretty(&m).unwrap();
        let keys: Vec<&str> = json
            .lines()
            .filter_map(|l| l.strip_prefix("  \""))
            .filter_map(|l| l.split_once('"').map(|(k, _)| k))
            .collect();
        assert_eq!(
            keys,
            [
                // DESIGN §11, then the earlier additions, unchanged
                "frames",
                "valid_frames",
                "speed_score",
                "speedplus_score",
                "e_t_mean",
                "e_q_mean_deg",
                "e_q_p95_deg",
                "rmse_m",
                "drift_rss_m",
                "rejects",
                "recomputes",
                "deadline_misses",
                "latency_us",
                "e_q_max_deg",
                "valid_fraction",
                "reject_rate",
                "recompute_rate",
                "modes",
                "by_range",
                "speedplus_thresholds",
                // the refinement's
                "refined_frames",
                "refined_fraction",
                "nees_mean",
                "nees_inside_95",
                "nees_frames",
                "nees_covariance",
                // the hazards'
                "hazardous_frames",
            ]
        );
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["nees_covariance"], "full");
        assert_eq!(v["nees_frames"], 1);
        assert!((v["nees_mean"].as_f64().unwrap() - 9.0).abs() < 1e-9);
        assert_eq!(v["nees_inside_95"], 1.0);
        assert_eq!(
            (v["refined_frames"].clone(), v["refined_fraction"].clone()),
            (0.into(), 0.0.into())
        );
    }
}
