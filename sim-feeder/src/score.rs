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

use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

/// Default SPEED+ translation threshold: a normalised e_t below it counts as zero.
pub const DEFAULT_SPEEDPLUS_E_T: f64 = 0.002173;

/// Default SPEED+ orientation threshold, degrees: an e_q below it counts as zero.
pub const DEFAULT_SPEEDPLUS_E_Q_DEG: f64 = 0.169;

/// Columns of `poses.csv` (DESIGN §11).
pub(crate) const POSES_COLUMNS: [&str; 19] = [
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
];

/// Mode names as written in `poses.csv`, indexed by `NAV_MODE_*`.
pub(crate) const MODE_NAMES: [&str; 4] = ["ACQUIRING", "TRACKING", "COASTING", "LOST"];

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
}

/// Thresholds of SPEED+.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedPlus {
    /// Normalised translation error below which it counts as zero.
    pub e_t: f64,
    /// Orientation error below which it counts as zero, degrees.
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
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
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RangeBin {
    /// Lower edge of the true range, m.
    pub range_min_m: f64,
    /// Upper edge, m.
    pub range_max_m: f64,
    /// Valid frames in the bin.
    pub frames: u64,
    /// Mean e_t.
    pub e_t_mean: f64,
    /// Mean orientation error, degrees.
    pub e_q_mean_deg: f64,
}

/// Scores of a run. The keys of DESIGN §11's `metrics.json` come first.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Frames (poses received).
    pub frames: u64,
    /// Frames flagged valid (the pose scores are over these).
    pub valid_frames: u64,
    /// SPEED score, mean of e_q (rad) + e_t.
    pub speed_score: f64,
    /// SPEED+ score.
    pub speedplus_score: f64,
    /// Mean normalised translation error.
    pub e_t_mean: f64,
    /// Mean orientation error, degrees.
    pub e_q_mean_deg: f64,
    /// 95th percentile orientation error, degrees.
    pub e_q_p95_deg: f64,
    /// Translation RMSE, m.
    pub rmse_m: f64,
    /// Root-sum-square of the errors along x, y, z, m.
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
    pub e_q_max_deg: f64,
    /// Fraction of frames flagged valid.
    pub valid_fraction: f64,
    /// Fraction of frames rejected.
    pub reject_rate: f64,
    /// Recomputes per frame.
    pub recompute_rate: f64,
    /// Frames per mode (ACQUIRING, TRACKING, COASTING, LOST).
    pub modes: [u64; 4],
    /// Errors by true range.
    pub by_range: Vec<RangeBin>,
    /// SPEED+ thresholds used.
    pub speedplus_thresholds: SpeedPlus,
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

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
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
    Metrics {
        frames: records.len() as u64,
        valid_frames: valid.len() as u64,
        speed_score: mean(&sum),
        speedplus_score: mean(&sum_plus),
        e_t_mean: mean(&et),
        e_q_mean_deg: mean(&eq).to_degrees(),
        e_q_p95_deg: if eq_sorted.is_empty() {
            0.0
        } else {
            nav_stats::percentile_sorted(&eq_sorted, 0.95).to_degrees()
        },
        rmse_m: if valid.is_empty() {
            0.0
        } else {
            (sq / valid.len() as f64).sqrt()
        },
        drift_rss_m: drift.map(f64::sqrt),
        rejects,
        recomputes,
        deadline_misses: 0,
        latency_us: Percentiles::of(&mut lat).unwrap_or_default(),
        e_q_max_deg: eq_sorted.last().copied().unwrap_or(0.0).to_degrees(),
        valid_fraction: valid.len() as f64 / n,
        reject_rate: rejects as f64 / n,
        recompute_rate: recomputes as f64 / n,
        modes,
        by_range: bins,
        speedplus_thresholds: plus,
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
    let mode = MODE_NAMES
        .get(r.mode as usize)
        .copied()
        .unwrap_or("UNKNOWN");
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

/// Reads `poses.csv` back (rejects and recomputes are not in the file and read as zero).
pub fn read_poses_csv(path: &Path) -> Result<Vec<FrameRecord>, PosesError> {
    let bad = |line: u64, message: String| PosesError::Bad {
        path: path.display().to_string(),
        line,
        message,
    };
    let mut rdr = csv::Reader::from_path(path).map_err(|e| bad(0, e.to_string()))?;
    let header = rdr.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let cols: Vec<usize> = POSES_COLUMNS
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == *c)
                .ok_or_else(|| bad(1, format!("missing column `{c}`")))
        })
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
        let mode = MODE_NAMES
            .iter()
            .position(|m| *m == mode_s)
            .ok_or_else(|| {
                bad(
                    line,
                    format!("mode {mode_s:?} is not one of {MODE_NAMES:?}"),
                )
            })? as u32;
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
        }
    }

    const I: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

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
        let mut unknown = rec(8, [f64::NAN, 0.0, 1e21], I, [0.0, 0.0, 2.0], I);
        unknown.mode = 9;
        write_poses_csv(&p, &[lost, unknown]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,\
             true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us\n\
             7,700,LOST,0,0.1,-0.25,2,0.9999999,0.0000001,-0,0.000316,0.001,0,1.5,0,1,0,0,1007\n\
             8,800,UNKNOWN,1,NaN,0,1000000000000000000000,1,0,0,0,0,0,2,1,0,0,0,1008\n"
        );
    }

    #[test]
    fn poses_csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.csv");
        let r = vec![rec(
            0,
            [0.1, 0.2, 2.0],
            I,
            [0.0, 0.0, 2.0],
            [0.0, 1.0, 0.0, 0.0],
        )];
        write_poses_csv(&p, &r).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us\n"));
        let back = read_poses_csv(&p).unwrap();
        assert_eq!(back, r);
        std::fs::write(&p, "seq,t_ns\n1,2\n").unwrap();
        assert!(
            read_poses_csv(&p)
                .unwrap_err()
                .to_string()
                .contains("missing column `mode`")
        );
    }
}
