//! Pass/fail criteria of a HIL run: from a campaign's `[criteria]`, a criteria file and flags,
//! each overriding the one before.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::score::Metrics;

/// Pass/fail criteria; `None` is not checked.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Largest mean e_t.
    pub max_e_t: Option<f64>,
    /// Largest mean orientation error, degrees.
    pub max_e_q_deg: Option<f64>,
    /// Largest SPEED score.
    pub max_speed_score: Option<f64>,
    /// Largest translation RMSE, m.
    pub max_rmse_m: Option<f64>,
    /// Smallest fraction of valid poses.
    pub min_valid_fraction: Option<f64>,
    /// Smallest number of valid poses; 1 when not set, so a run without a single valid pose
    /// fails by default (set 0 for a run that expects the node to reject everything).
    pub min_valid_poses: Option<u64>,
    /// Largest p99 latency, µs.
    pub max_p99_us: Option<f64>,
    /// Largest number of deadline misses.
    pub max_deadline_misses: Option<u64>,
    /// Smallest fraction of the valid poses that are refined (undefined without a valid pose).
    pub min_refined_fraction: Option<f64>,
    /// Largest mean NEES of the covariance (6 dof: 6 when calibrated; undefined without a valid
    /// pose with a finite, positive-definite covariance).
    pub max_nees_mean: Option<f64>,
    /// Largest number of hazardous poses (published VALID while e_q > 5°, e_t > 0.05 or the
    /// diagonal NEES > 22.5: [`crate::score::is_hazardous`]); 0 is what a guidance filter needs.
    pub max_hazardous_frames: Option<u64>,
}

/// One criterion and how the run did against it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriterionResult {
    /// Name, as the flag (`max_e_t`, …).
    pub name: String,
    /// Limit.
    #[serde(deserialize_with = "crate::score::nan_json::f64")]
    pub limit: f64,
    /// Measured value.
    #[serde(deserialize_with = "crate::score::nan_json::f64")]
    pub value: f64,
    /// Whether it held.
    pub pass: bool,
    /// Why it failed when its metric is undefined (then `value` is NaN, null in JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub undefined: Option<String>,
}

impl CriterionResult {
    /// How it failed, for a summary line: `name value > limit` (or `<` for a minimum), or
    /// `name undefined (why)`; for a criterion that held, `name value <= limit` (`>=`).
    pub fn failure(&self) -> String {
        match &self.undefined {
            Some(why) => format!("{} undefined ({why})", self.name),
            None => {
                let op = match (self.name.starts_with("min_"), self.pass) {
                    (true, false) => "<",
                    (false, false) => ">",
                    (true, true) => ">=",
                    (false, true) => "<=",
                };
                if self.name == "min_valid_poses" && self.value == 0.0 {
                    format!("min_valid_poses 0 < {} (no valid pose)", self.limit)
                } else if matches!(
                    self.name.as_str(),
                    "min_valid_poses" | "max_deadline_misses" | "max_hazardous_frames"
                ) {
                    format!("{} {} {op} {}", self.name, self.value, self.limit)
                } else {
                    format!("{} {:.5} {op} {}", self.name, self.value, self.limit)
                }
            }
        }
    }
}

impl Criteria {
    /// Reads a criteria file (TOML with the keys of [`Criteria`]).
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("criteria {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("criteria {}", path.display()))
    }

    /// `other`'s criteria where set, else ours.
    pub fn overridden_by(&self, other: &Criteria) -> Criteria {
        Criteria {
            max_e_t: other.max_e_t.or(self.max_e_t),
            max_e_q_deg: other.max_e_q_deg.or(self.max_e_q_deg),
            max_speed_score: other.max_speed_score.or(self.max_speed_score),
            max_rmse_m: other.max_rmse_m.or(self.max_rmse_m),
            min_valid_fraction: other.min_valid_fraction.or(self.min_valid_fraction),
            min_valid_poses: other.min_valid_poses.or(self.min_valid_poses),
            max_p99_us: other.max_p99_us.or(self.max_p99_us),
            max_deadline_misses: other.max_deadline_misses.or(self.max_deadline_misses),
            min_refined_fraction: other.min_refined_fraction.or(self.min_refined_fraction),
            max_nees_mean: other.max_nees_mean.or(self.max_nees_mean),
            max_hazardous_frames: other.max_hazardous_frames.or(self.max_hazardous_frames),
        }
    }

    /// Checks `m`; one result per criterion set, and `min_valid_poses` always (1 by default).
    /// Pose scores of a run without a single valid
    /// pose are undefined (NaN) and fail; so do the refined fraction without a valid pose and
    /// the mean NEES without a valid pose with a usable covariance, saying why.
    pub(crate) fn evaluate(&self, m: &Metrics) -> Vec<CriterionResult> {
        let mut out = Vec::new();
        let least = self.min_valid_poses.unwrap_or(1);
        if least > 0 {
            out.push(CriterionResult {
                name: "min_valid_poses".into(),
                limit: least as f64,
                value: m.valid_frames as f64,
                pass: m.valid_frames >= least,
                undefined: None,
            });
        }
        let mut max = |name: &str, limit: Option<f64>, value: f64| {
            if let Some(limit) = limit {
                out.push(CriterionResult {
                    name: name.into(),
                    limit,
                    value,
                    pass: value <= limit,
                    undefined: None,
                });
            }
        };
        let pose = |v: f64| if m.valid_frames == 0 { f64::NAN } else { v };
        max("max_e_t", self.max_e_t, pose(m.e_t_mean));
        max("max_e_q_deg", self.max_e_q_deg, pose(m.e_q_mean_deg));
        max("max_speed_score", self.max_speed_score, pose(m.speed_score));
        max("max_rmse_m", self.max_rmse_m, pose(m.rmse_m));
        max("max_p99_us", self.max_p99_us, m.latency_us.p99);
        max(
            "max_deadline_misses",
            self.max_deadline_misses.map(|v| v as f64),
            m.deadline_misses as f64,
        );
        max(
            "max_hazardous_frames",
            self.max_hazardous_frames.map(|v| v as f64),
            m.hazardous_frames as f64,
        );
        if let Some(limit) = self.min_valid_fraction {
            out.push(CriterionResult {
                name: "min_valid_fraction".into(),
                limit,
                value: m.valid_fraction,
                pass: m.valid_fraction >= limit,
                undefined: None,
            });
        }
        let mut optional = |name: &str,
                            limit: Option<f64>,
                            value: Option<f64>,
                            why: &str,
                            pass: fn(f64, f64) -> bool| {
            if let Some(limit) = limit {
                out.push(CriterionResult {
                    name: name.into(),
                    limit,
                    value: value.unwrap_or(f64::NAN),
                    pass: value.is_some_and(|v| pass(v, limit)),
                    undefined: value.is_none().then(|| why.to_owned()),
                });
            }
        };
        optional(
            "min_refined_fraction",
            self.min_refined_fraction,
            m.refined_fraction,
            "no valid pose to take the fraction of",
            |v, limit| v >= limit,
        );
        optional(
            "max_nees_mean",
            self.max_nees_mean,
            m.nees_mean,
            "no valid pose with a finite, positive-definite covariance",
            |v, limit| v <= limit,
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::score::{RANGE_BIN_M, SpeedPlus, score};

    fn result<'a>(r: &'a [CriterionResult], name: &str) -> &'a CriterionResult {
        r.iter().find(|c| c.name == name).unwrap()
    }

    #[test]
    fn the_hazard_criterion_counts_hazardous_frames_and_reads_from_toml() {
        let c: Criteria = toml::from_str("max_hazardous_frames = 0\n").unwrap();
        let mut m = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        m.valid_frames = 10;
        let held = c.evaluate(&m);
        assert!(result(&held, "max_hazardous_frames").pass);
        m.hazardous_frames = 3;
        let r = c.evaluate(&m);
        let h = result(&r, "max_hazardous_frames");
        assert!(!h.pass);
        assert_eq!(h.failure(), "max_hazardous_frames 3 > 0");
        let flags = Criteria {
            max_hazardous_frames: Some(5),
            ..Criteria::default()
        };
        assert_eq!(c.overridden_by(&flags).max_hazardous_frames, Some(5));
    }

    #[test]
    fn refined_fraction_and_nees_criteria_hold_fail_or_are_undefined() {
        let c: Criteria =
            toml::from_str("min_refined_fraction = 0.9\nmax_nees_mean = 8.0\n").unwrap();
        assert_eq!(
            (c.min_refined_fraction, c.max_nees_mean),
            (Some(0.9), Some(8.0))
        );
        // flags override a file key by key
        let flags = Criteria {
            max_nees_mean: Some(12.0),
            ..Criteria::default()
        };
        let both = c.overridden_by(&flags);
        assert_eq!(
            (both.min_refined_fraction, both.max_nees_mean),
            (Some(0.9), Some(12.0))
        );

        let mut m = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        m.refined_fraction = Some(0.95);
        m.nees_mean = Some(6.3);
        m.valid_frames = 10;
        let r = c.evaluate(&m);
        assert_eq!(r.len(), 3);
        assert!(r.iter().all(|c| c.pass && c.undefined.is_none()), "{r:?}");

        m.refined_fraction = Some(0.5);
        m.nees_mean = Some(40.0);
        let r = c.evaluate(&m);
        let (f, n) = (
            result(&r, "min_refined_fraction"),
            result(&r, "max_nees_mean"),
        );
        assert!(!f.pass && !n.pass);
        assert_eq!(f.failure(), "min_refined_fraction 0.50000 < 0.9");
        assert_eq!(n.failure(), "max_nees_mean 40.00000 > 8");

        // undefined (null in metrics.json): fails, and says so
        m.refined_fraction = None;
        m.nees_mean = None;
        let r = c.evaluate(&m);
        let (f, n) = (
            result(&r, "min_refined_fraction"),
            result(&r, "max_nees_mean"),
        );
        assert!(!f.pass && !n.pass && f.value.is_nan() && n.value.is_nan());
        assert!(
            f.failure()
                .starts_with("min_refined_fraction undefined (no valid pose"),
            "{}",
            f.failure()
        );
        assert!(
            n.failure().starts_with("max_nees_mean undefined (")
                && n.failure().contains("covariance"),
            "{}",
            n.failure()
        );
        let json = serde_json::to_value(n).unwrap();
        assert!(
            json["value"].is_null() && json["undefined"].is_string(),
            "{json}"
        );
        // a criterion with a defined metric keeps its JSON as before (no `undefined` key)
        let held = &Criteria {
            max_p99_us: Some(1.0),
            ..Criteria::default()
        }
        .evaluate(&m)[1];
        let json = serde_json::to_value(held).unwrap();
        assert_eq!(
            json.as_object().unwrap().keys().collect::<Vec<_>>(),
            ["limit", "name", "pass", "value"]
        );
    }

    #[test]
    fn a_run_without_a_valid_pose_fails_without_any_criterion_set() {
        let mut m = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        let r = Criteria::default().evaluate(&m);
        assert_eq!(r.len(), 1);
        assert!(!r[0].pass);
        assert_eq!(r[0].failure(), "min_valid_poses 0 < 1 (no valid pose)");
        // the pose criteria are undefined, never a perfect 0
        let r = Criteria {
            max_e_t: Some(0.01),
            min_valid_fraction: Some(0.9),
            ..Criteria::default()
        }
        .evaluate(&m);
        let e_t = result(&r, "max_e_t");
        assert!(!e_t.pass && e_t.value.is_nan());
        // a fraction under its minimum reads the right way round
        assert_eq!(
            result(&r, "min_valid_fraction").failure(),
            "min_valid_fraction 0.00000 < 0.9"
        );
        // one valid pose passes the default; 0 turns it off for runs that expect rejections
        m.valid_frames = 1;
        assert!(Criteria::default().evaluate(&m)[0].pass);
        m.valid_frames = 0;
        let off: Criteria = toml::from_str("min_valid_poses = 0\n").unwrap();
        assert!(off.evaluate(&m).is_empty());
    }

    #[test]
    fn an_unknown_criteria_key_is_refused() {
        let e = toml::from_str::<Criteria>("max_nees = 8.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_nees"), "{e}");
    }
}
