//! `campaign.json` and `sim-feeder hil merge`: a campaign run as shards on any batch engine
//! (a Kubernetes Indexed Job, a Slurm array, a CI matrix; `deploy/campaigns/`), put back together.
//!
//! Each shard's folder holds one folder per run and a `campaign.json` ([`CampaignRecord`]): the
//! campaign file's sha256, the names of all its runs (every shard's), which shard this is, the
//! criteria and fault plan it ran with, and the outcome of each of its runs. [`merge_shards`]
//! takes the shards' folders, refuses shards of another campaign (or other criteria or faults),
//! a run in two shards, and runs in none (naming them), and gives one record with every run in
//! the campaign's order; the CLI then writes it with the campaign report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::{Criteria, HilOutcome};
use crate::files::write_whole;

/// File name of the record in a campaign's (or shard's) output folder.
pub const CAMPAIGN_JSON: &str = "campaign.json";

/// Format of [`CampaignRecord`]; bumped when a key changes meaning.
pub const CAMPAIGN_RECORD_FORMAT: u32 = 1;

/// What a campaign (or one shard of it) ran and how each run did: `campaign.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CampaignRecord {
    /// [`CAMPAIGN_RECORD_FORMAT`].
    pub format: u32,
    /// The campaign file, as given.
    pub campaign: PathBuf,
    /// sha256 of the campaign file's bytes, hex: shards of one campaign share it.
    pub campaign_sha256: String,
    /// Every run of the campaign, in its order (all shards', not only this one's).
    pub runs: Vec<String>,
    /// `[index, count]`: this record's shard; `[0, 1]` for a whole (or merged) campaign.
    pub shard: [usize; 2],
    /// Criteria every run was judged by.
    pub criteria: Criteria,
    /// sha256 of the `--faults` file injected into every run, `None` without one (a campaign's
    /// own `[faults]` is in [`Self::campaign_sha256`]).
    pub faults_sha256: Option<String>,
    /// The shard folders a merged record was made from (empty for a shard or a whole campaign).
    #[serde(default)]
    pub merged_from: Vec<PathBuf>,
    /// Outcomes of the runs this record covers, in the campaign's order.
    pub outcomes: Vec<HilOutcome>,
}

impl CampaignRecord {
    /// Reads `DIR/campaign.json`, naming the folder and the file in every error.
    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(CAMPAIGN_JSON);
        if !dir.is_dir() {
            anyhow::bail!("shard folder {} not found", dir.display());
        }
        if !path.is_file() {
            anyhow::bail!(
                "shard folder {} has no {CAMPAIGN_JSON} (did its `hil --campaign` finish?)",
                dir.display()
            );
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let record: Self = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is not a campaign record of this sim-feeder (format {CAMPAIGN_RECORD_FORMAT})",
                path.display()
            )
        })?;
        anyhow::ensure!(
            record.format == CAMPAIGN_RECORD_FORMAT,
            "{}: format {} (this sim-feeder reads {CAMPAIGN_RECORD_FORMAT})",
            path.display(),
            record.format
        );
        let [i, n] = record.shard;
        anyhow::ensure!(
            n > 0 && i < n,
            "{}: shard [{i}, {n}] is not an index below a count",
            path.display()
        );
        Ok(record)
    }

    /// Writes `DIR/campaign.json` (through a `.partial` file, so a reader never sees half of it).
    pub fn write(&self, dir: &Path) -> anyhow::Result<PathBuf> {
        let path = dir.join(CAMPAIGN_JSON);
        write_whole(
            &path,
            (serde_json::to_string_pretty(self)? + "\n").as_bytes(),
        )?;
        Ok(path)
    }
}

/// One campaign from the records in the shard folders `dirs`: every run once, in the
/// campaign's order, each outcome's `out` pointing into the shard folder it is in now. Refuses
/// (naming them) shards of different campaign files, criteria or fault plans, a run in two
/// shards or one the campaign does not have, and runs in no shard.
pub fn merge_shards(dirs: &[PathBuf]) -> anyhow::Result<CampaignRecord> {
    anyhow::ensure!(!dirs.is_empty(), "give the shard folders to merge");
    let records = dirs
        .iter()
        .map(|d| CampaignRecord::load(d))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first = &records[0];
    for (dir, r) in dirs.iter().zip(&records).skip(1) {
        let differs = |what: &str, a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug| {
            anyhow::anyhow!(
                "shards of different {what}: {} ran campaign {} ({} {:?}) and {} ran campaign {} \
                 ({} {:?})",
                dirs[0].display(),
                first.campaign.display(),
                what,
                a,
                dir.display(),
                r.campaign.display(),
                what,
                b
            )
        };
        if r.campaign_sha256 != first.campaign_sha256 {
            return Err(differs(
                "campaign files",
                &first.campaign_sha256,
                &r.campaign_sha256,
            ));
        }
        if r.runs != first.runs {
            return Err(differs("run lists", &first.runs, &r.runs));
        }
        if r.criteria != first.criteria {
            return Err(differs("criteria", &first.criteria, &r.criteria));
        }
        if r.faults_sha256 != first.faults_sha256 {
            return Err(differs(
                "fault plans",
                &first.faults_sha256,
                &r.faults_sha256,
            ));
        }
    }
    let mut by_name: BTreeMap<&str, (usize, HilOutcome)> = BTreeMap::new();
    for (k, r) in records.iter().enumerate() {
        for o in &r.outcomes {
            if !first.runs.contains(&o.name) {
                anyhow::bail!(
                    "{}: run {} is not one of the campaign's runs",
                    dirs[k].join(CAMPAIGN_JSON).display(),
                    o.name
                );
            }
            if let Some((j, _)) = by_name.get(o.name.as_str()) {
                anyhow::bail!(
                    "run {} is in two shards: {} and {}",
                    o.name,
                    dirs[*j].display(),
                    dirs[k].display()
                );
            }
            let mut o = o.clone();
            // the run's folder where the shard folder is now (it ran somewhere else)
            let folder = o
                .out
                .file_name()
                .map_or_else(|| PathBuf::from(&o.name), PathBuf::from);
            o.out = dirs[k].join(folder);
            by_name.insert(name_ref(&first.runs, &o.name), (k, o));
        }
    }
    let missing: Vec<&str> = first
        .runs
        .iter()
        .map(String::as_str)
        .filter(|n| !by_name.contains_key(n))
        .collect();
    anyhow::ensure!(
        missing.is_empty(),
        "runs in no shard ({} of the campaign's {}): {} (a shard not run, not finished, or not \
         given)",
        missing.len(),
        first.runs.len(),
        missing.join(", ")
    );
    let outcomes = first
        .runs
        .iter()
        .map(|n| by_name.remove(n.as_str()).expect("checked above").1)
        .collect();
    Ok(CampaignRecord {
        format: CAMPAIGN_RECORD_FORMAT,
        campaign: first.campaign.clone(),
        campaign_sha256: first.campaign_sha256.clone(),
        runs: first.runs.clone(),
        shard: [0, 1],
        criteria: first.criteria.clone(),
        faults_sha256: first.faults_sha256.clone(),
        merged_from: dirs.to_vec(),
        outcomes,
    })
}

/// `name` as borrowed from the campaign's run list (which outlives the map).
fn name_ref<'a>(runs: &'a [String], name: &str) -> &'a str {
    runs.iter()
        .find(|r| r.as_str() == name)
        .map_or("", String::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(name: &str, variation: Option<&str>) -> HilOutcome {
        crate::hil::test_outcome(name, variation, &PathBuf::from("/elsewhere").join(name))
    }

    fn record(shard: usize, outcomes: Vec<HilOutcome>) -> CampaignRecord {
        CampaignRecord {
            format: CAMPAIGN_RECORD_FORMAT,
            campaign: "robustness.toml".into(),
            campaign_sha256: "ab".into(),
            runs: vec![
                "approach-201-nominal".into(),
                "approach-201-harsh-light".into(),
                "tumble-201".into(),
            ],
            shard: [shard, 2],
            criteria: Criteria::default(),
            faults_sha256: None,
            merged_from: vec![],
            outcomes,
        }
    }

    #[test]
    fn merged_shards_keep_each_runs_variation() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("s0"), dir.path().join("s1"));
        for d in [&a, &b] {
            std::fs::create_dir(d).unwrap();
        }
        record(
            0,
            vec![
                outcome("approach-201-nominal", Some("nominal")),
                outcome("tumble-201", None),
            ],
        )
        .write(&a)
        .unwrap();
        record(
            1,
            vec![outcome("approach-201-harsh-light", Some("harsh-light"))],
        )
        .write(&b)
        .unwrap();
        let text = std::fs::read_to_string(b.join(CAMPAIGN_JSON)).unwrap();
        assert!(text.contains("\"variation\": \"harsh-light\""), "{text}");
        let m = merge_shards(&[b.clone(), a.clone()]).unwrap();
        let got: Vec<(&str, Option<&str>)> = m
            .outcomes
            .iter()
            .map(|o| (o.name.as_str(), o.variation.as_deref()))
            .collect();
        assert_eq!(
            got,
            [
                ("approach-201-nominal", Some("nominal")),
                ("approach-201-harsh-light", Some("harsh-light")),
                ("tumble-201", None),
            ]
        );
        // and the merged record writes and reads back with them
        let merged = dir.path().join("merged");
        std::fs::create_dir(&merged).unwrap();
        m.write(&merged).unwrap();
        let back = CampaignRecord::load(&merged).unwrap();
        assert_eq!(back.outcomes[1].variation.as_deref(), Some("harsh-light"));
        assert_eq!(back.outcomes[1].out, b.join("approach-201-harsh-light"));
    }

    #[test]
    fn a_campaign_json_from_before_profiles_reads_with_no_variation() {
        let dir = tempfile::tempdir().unwrap();
        let mut v = serde_json::to_value(record(0, vec![outcome("tumble-201", None)])).unwrap();
        let o = v["outcomes"][0].as_object_mut().unwrap();
        o.remove("variation");
        o["metrics"]
            .as_object_mut()
            .unwrap()
            .remove("hazardous_frames");
        std::fs::write(dir.path().join(CAMPAIGN_JSON), v.to_string()).unwrap();
        let r = CampaignRecord::load(dir.path()).unwrap();
        assert_eq!(r.outcomes[0].variation, None);
        assert_eq!(r.outcomes[0].metrics.hazardous_frames, 0);
    }
}
