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
    /// Largest p99 latency, µs.
    pub max_p99_us: Option<f64>,
    /// Largest number of deadline misses.
    pub max_deadline_misses: Option<u64>,
}

/// One criterion and how the run did against it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriterionResult {
    /// Name, as the flag (`max_e_t`, …).
    pub name: String,
    /// Limit.
    pub limit: f64,
    /// Measured value.
    pub value: f64,
    /// Whether it held.
    pub pass: bool,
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
            max_p99_us: other.max_p99_us.or(self.max_p99_us),
            max_deadline_misses: other.max_deadline_misses.or(self.max_deadline_misses),
        }
    }

    /// Checks `m`; one result per criterion set. Pose scores of a run without a single valid
    /// pose are undefined (NaN) and fail.
    pub(crate) fn evaluate(&self, m: &Metrics) -> Vec<CriterionResult> {
        let mut out = Vec::new();
        let mut max = |name: &str, limit: Option<f64>, value: f64| {
            if let Some(limit) = limit {
                out.push(CriterionResult {
                    name: name.into(),
                    limit,
                    value,
                    pass: value <= limit,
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
        if let Some(limit) = self.min_valid_fraction {
            out.push(CriterionResult {
                name: "min_valid_fraction".into(),
                limit,
                value: m.valid_fraction,
                pass: m.valid_fraction >= limit,
            });
        }
        out
    }
}
