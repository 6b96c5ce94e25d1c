//! Campaigns: a TOML file of runs (scenarios × seeds, trajectories, recordings) with shared
//! criteria, expanded into one run per output folder, sharded, and summarised in a table.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::Deserialize;

use super::{Criteria, HilOutcome, HilRun, HilSource};
use crate::run::{PoseSource, SceneOptions};
use crate::scenario::{DEFAULT_RATE_HZ, ScenarioKind};
use crate::score::Metrics;

/// A campaign file: runs (scenarios × seeds, trajectories, recordings) and shared criteria.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// Criteria for every run (flags override them).
    #[serde(default)]
    pub criteria: Criteria,
    /// Run groups.
    #[serde(default, rename = "run")]
    pub runs: Vec<CampaignEntry>,
}

/// One `[[run]]` of a campaign.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignEntry {
    /// Scenario name.
    pub scenario: Option<String>,
    /// Seeds of the scenario.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// Trajectory CSV (relative to the campaign file).
    pub trajectory: Option<std::path::PathBuf>,
    /// Recording (relative to the campaign file).
    pub recording: Option<std::path::PathBuf>,
    /// Frames to render.
    pub frames: Option<usize>,
}

impl CampaignFile {
    /// Reads a campaign file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("campaign {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("campaign {}", path.display()))
    }
}

/// The name of a run from a file: its stem, or `fallback` for a path without one.
pub fn run_name(path: &Path, fallback: &str) -> String {
    path.file_stem()
        .map_or_else(|| fallback.to_owned(), |s| s.to_string_lossy().into_owned())
}

/// Expands a campaign into runs under `out`, then keeps shard `index` of `count`.
pub fn campaign_runs(
    path: &Path,
    file: &CampaignFile,
    out: &Path,
    shard: (usize, usize),
) -> anyhow::Result<Vec<HilRun>> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut runs: Vec<HilRun> = Vec::new();
    for (k, e) in file.runs.iter().enumerate() {
        for (mut name, source) in entry_sources(path, base, k + 1, e)? {
            // two files with one stem (or a run listed twice) must not share an output folder
            if runs.iter().any(|r| r.name == name) {
                name = format!("{name}-{}", runs.len() + 1);
            }
            runs.push(HilRun {
                out: out.join(&name),
                name,
                source,
                scene: SceneOptions::default(),
            });
        }
    }
    let (i, n) = shard;
    Ok(runs
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .map(|(_, r)| r)
        .collect())
}

/// The named sources of `[[run]]` number `number` (1-based) of campaign `path`; files are
/// relative to `base`.
fn entry_sources(
    path: &Path,
    base: &Path,
    number: usize,
    e: &CampaignEntry,
) -> anyhow::Result<Vec<(String, HilSource)>> {
    match (&e.scenario, &e.trajectory, &e.recording) {
        (Some(name), None, None) => {
            let kind = ScenarioKind::from_name(name).ok_or_else(|| {
                anyhow::anyhow!(
                    "campaign {}: run {number}: unknown scenario `{name}`",
                    path.display(),
                )
            })?;
            anyhow::ensure!(
                !e.seeds.is_empty(),
                "campaign {}: run {number}: scenario `{name}` needs seeds",
                path.display(),
            );
            Ok(e.seeds
                .iter()
                .map(|&seed| {
                    let source = HilSource::Render(PoseSource::Scenario {
                        kind,
                        seed,
                        frames: e.frames,
                        rate_hz: DEFAULT_RATE_HZ,
                    });
                    (format!("{name}-{seed}"), source)
                })
                .collect())
        }
        (None, Some(t), None) => {
            let p = base.join(t);
            let source = HilSource::Render(PoseSource::Trajectory {
                path: p.clone(),
                frames: e.frames,
                seed: 0,
            });
            Ok(vec![(run_name(&p, "trajectory"), source)])
        }
        (None, None, Some(r)) => {
            let p = base.join(r);
            Ok(vec![(run_name(&p, "recording"), HilSource::Recording(p))])
        }
        _ => anyhow::bail!(
            "campaign {}: run {number} needs exactly one of scenario, trajectory, recording",
            path.display(),
        ),
    }
}

/// The campaign summary table: a row per run, totals per scenario.
pub fn summary_table(outcomes: &[HilOutcome]) -> String {
    let mut s = format!(
        "{:<24} {:>6} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}  {}\n",
        "run", "frames", "valid%", "e_t", "e_q deg", "SPEED", "RMSE mm", "p99 us", "result"
    );
    for o in outcomes {
        s += &outcome_row(o);
    }
    if outcomes.len() > 1 {
        s += "totals per scenario (frame-weighted):\n";
        s += &scenario_totals(outcomes);
    }
    s
}

/// One run's row: its scores, PASS or FAIL, the failed criteria and the error.
fn outcome_row(o: &HilOutcome) -> String {
    let mut result = if o.pass {
        "PASS".to_string()
    } else {
        "FAIL".to_string()
    };
    for c in o.criteria.iter().filter(|c| !c.pass) {
        result.push_str(&format!(" {} {:.5} > {}", c.name, c.value, c.limit));
    }
    if let Some(e) = &o.error {
        result.push_str(&format!(" ({e})"));
    }
    let m = &o.metrics;
    format!(
        "{:<24} {:>6} {:>7.1} {:>9.5} {:>9.3} {:>9.5} {:>9.2} {:>9.0}  {}\n",
        o.name,
        m.frames,
        100.0 * m.valid_fraction,
        m.e_t_mean,
        m.e_q_mean_deg,
        m.speed_score,
        1000.0 * m.rmse_m,
        m.latency_us.p99,
        result
    )
}

/// A row per scenario (the run name up to its last `-`): frame-weighted means of the per-run
/// scores and how many runs passed.
fn scenario_totals(outcomes: &[HilOutcome]) -> String {
    let mut groups: BTreeMap<String, Vec<&HilOutcome>> = BTreeMap::new();
    for o in outcomes {
        let scen = o
            .name
            .rsplit_once('-')
            .map_or(o.name.as_str(), |(a, _)| a)
            .to_string();
        groups.entry(scen).or_default().push(o);
    }
    let mut s = String::new();
    for (name, os) in groups {
        let frames: u64 = os.iter().map(|o| o.metrics.valid_frames).sum();
        let w = |f: fn(&Metrics) -> f64| {
            if frames == 0 {
                0.0
            } else {
                os.iter()
                    .map(|o| f(&o.metrics) * o.metrics.valid_frames as f64)
                    .sum::<f64>()
                    / frames as f64
            }
        };
        let passed = os.iter().filter(|o| o.pass).count();
        s += &format!(
            "{:<24} {:>6} {:>7.1} {:>9.5} {:>9.3} {:>9.5} {:>9.2} {:>9}  {passed}/{} pass\n",
            name,
            os.iter().map(|o| o.metrics.frames).sum::<u64>(),
            100.0 * w(|m| m.valid_fraction),
            w(|m| m.e_t_mean),
            w(|m| m.e_q_mean_deg),
            w(|m| m.speed_score),
            1000.0 * w(|m| m.rmse_m),
            "",
            os.len()
        );
    }
    s
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn campaign_runs_get_one_output_folder_each() {
        let file: CampaignFile = toml::from_str(
            "[[run]]\nscenario = \"tumble\"\nseeds = [3, 4]\n\n\
             [[run]]\ntrajectory = \"a/pass.csv\"\n\n[[run]]\ntrajectory = \"b/pass.csv\"\n",
        )
        .unwrap();
        let runs = campaign_runs(
            Path::new("/c/campaign.toml"),
            &file,
            Path::new("/out"),
            (0, 1),
        )
        .unwrap();
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["tumble-3", "tumble-4", "pass", "pass-4"]);
        let mut outs: Vec<_> = runs.iter().map(|r| r.out.clone()).collect();
        outs.dedup();
        assert_eq!(outs.len(), 4, "no two runs write into one folder");
        // shards split the same list
        let odd = campaign_runs(
            Path::new("/c/campaign.toml"),
            &file,
            Path::new("/out"),
            (1, 2),
        )
        .unwrap();
        assert_eq!(
            odd.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(),
            ["tumble-4", "pass-4"]
        );
    }

    #[test]
    fn a_campaign_entry_with_two_sources_or_an_unknown_scenario_is_named() {
        let both: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"tumble\"\nseeds = [1]\nrecording = \"x.mcap\"\n")
                .unwrap();
        let e = campaign_runs(Path::new("c.toml"), &both, Path::new("o"), (0, 1))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.toml") && e.contains("run 1") && e.contains("exactly one"),
            "{e}"
        );
        let unknown: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"spiral\"\nseeds = [1]\n").unwrap();
        let e = campaign_runs(Path::new("c.toml"), &unknown, Path::new("o"), (0, 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown scenario `spiral`"), "{e}");
    }
}
