//! Campaigns: a TOML file of runs (scenarios × seeds, trajectories, recordings) with shared
//! criteria, expanded into one run per output folder, sharded, and summarised in a table.
//!
//! A rendered `[[run]]` may list `variations` (profile names, or profile files relative to the
//! campaign file): it then expands into scenario × seeds × variations, each run named
//! `{scenario}-{seed}-{profile}` (without `variations`, `{scenario}-{seed}` as before).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::Deserialize;

use super::{Criteria, HilOutcome, HilRun, HilSource};
use crate::run::{PoseSource, SceneOptions};
use crate::scenario::{DEFAULT_RATE_HZ, ScenarioKind};
use crate::score::Metrics;
use crate::variation::Profile;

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
    /// Faults injected into every run (a fault campaign).
    pub faults: Option<super::FaultPlan>,
    /// The target, camera and envelope of every rendered run (a user's own target).
    #[serde(default)]
    pub scene: CampaignScene,
}

/// `[scene]` of a campaign: files relative to the campaign file; the built-in ones where absent.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignScene {
    /// Target mesh (Wavefront OBJ).
    pub mesh: Option<std::path::PathBuf>,
    /// Scale applied to its vertices.
    pub mesh_scale: Option<f64>,
    /// Camera file.
    pub camera: Option<std::path::PathBuf>,
    /// Envelope file the scenarios are drawn in.
    pub envelope: Option<std::path::PathBuf>,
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
    /// Variation profiles to render each seed with (built-in names, or files relative to the
    /// campaign file); absent: the nominal renderer, one run per seed.
    pub variations: Option<Vec<String>>,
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

/// Shard `index` of `count` of a campaign's runs: every `count`-th run from `index`.
pub fn shard_of(runs: Vec<HilRun>, (index, count): (usize, usize)) -> Vec<HilRun> {
    runs.into_iter()
        .enumerate()
        .filter(|(k, _)| k % count == index)
        .map(|(_, r)| r)
        .collect()
}

/// Expands a campaign into all its runs, one folder each under `out` ([`shard_of`] keeps a
/// shard of them).
pub fn campaign_runs(path: &Path, file: &CampaignFile, out: &Path) -> anyhow::Result<Vec<HilRun>> {
    let base = path.parent().unwrap_or(Path::new("."));
    let sc = &file.scene;
    if sc.mesh_scale.is_some() && sc.mesh.is_none() {
        anyhow::bail!("campaign {}: [scene] mesh_scale needs mesh", path.display());
    }
    let scene = SceneOptions {
        mesh: sc
            .mesh
            .as_ref()
            .map(|m| (base.join(m), sc.mesh_scale.unwrap_or(1.0))),
        ..SceneOptions::default()
    }
    .with_files(
        sc.camera.as_ref().map(|p| base.join(p)).as_deref(),
        sc.envelope.as_ref().map(|p| base.join(p)).as_deref(),
    )
    .with_context(|| format!("campaign {}: [scene]", path.display()))?;
    let mut runs: Vec<HilRun> = Vec::new();
    for (k, e) in file.runs.iter().enumerate() {
        let profiles = entry_profiles(path, base, k + 1, e)?;
        for (name, source) in entry_sources(path, base, k + 1, e)? {
            for profile in &profiles {
                let mut name = match profile {
                    Some(p) => format!("{name}-{}", p.name),
                    None => name.clone(),
                };
                // two files with one stem (or a run listed twice) must not share an output folder
                if runs.iter().any(|r| r.name == name) {
                    name = format!("{name}-{}", runs.len() + 1);
                }
                runs.push(HilRun {
                    out: out.join(&name),
                    name,
                    source: source.clone(),
                    scene: SceneOptions {
                        variation: profile.clone(),
                        ..scene.clone()
                    },
                });
            }
        }
    }
    Ok(runs)
}

/// The profiles `[[run]]` number `number` of campaign `path` renders each of its seeds with:
/// `[None]` without `variations`. A built-in name is taken as it is, anything else as a file
/// relative to `base`; a bad one is refused naming the campaign, the run and the value.
fn entry_profiles(
    path: &Path,
    base: &Path,
    number: usize,
    e: &CampaignEntry,
) -> anyhow::Result<Vec<Option<Profile>>> {
    let Some(names) = &e.variations else {
        return Ok(vec![None]);
    };
    let refuse = |why: String| {
        anyhow::anyhow!(
            "campaign {}: run {number}: variations: {why}",
            path.display()
        )
    };
    if e.recording.is_some() {
        return Err(refuse(
            "a recording is replayed as it is (profiles apply when rendering a scenario or \
             trajectory)"
                .to_owned(),
        ));
    }
    if names.is_empty() {
        return Err(refuse(
            "the list is empty (leave it out for the nominal renderer)".to_owned(),
        ));
    }
    names
        .iter()
        .map(|v| {
            let builtin = crate::variation::BUILTIN.iter().any(|b| b.0 == v);
            let arg = if builtin {
                v.clone()
            } else {
                base.join(v).to_string_lossy().into_owned()
            };
            Profile::load(&arg)
                .map(Some)
                .map_err(|err| refuse(format!("`{v}`: {err}")))
        })
        .collect()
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

/// The campaign summary table: a row per run, totals per scenario. `refined%` is of the valid
/// frames; `NEES` is the covariance's mean NEES (6 when calibrated) and `in95%` the share of frames
/// at or below χ²₆'s 95 % quantile (95 when calibrated); `-` where undefined.
pub fn summary_table(outcomes: &[HilOutcome]) -> String {
    let mut s = format!(
        "{:<24} {:>6} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6}  {}\n",
        "run",
        "frames",
        "valid%",
        "e_t",
        "e_q deg",
        "SPEED",
        "RMSE mm",
        "p99 us",
        "refined%",
        "NEES",
        "in95%",
        "result"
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
        result.push_str(&format!(" {}", c.failure()));
    }
    if let Some(e) = &o.error {
        result.push_str(&format!(" ({e})"));
    }
    let m = &o.metrics;
    format!(
        "{:<24} {:>6} {:>7.1} {:>9} {:>9} {:>9} {:>9} {:>9.0} {:>8} {:>8} {:>6}  {}\n",
        o.name,
        m.frames,
        100.0 * m.valid_fraction,
        num(m.e_t_mean, 5),
        num(m.e_q_mean_deg, 3),
        num(m.speed_score, 5),
        num(1000.0 * m.rmse_m, 2),
        m.latency_us.p99,
        opt(m.refined_fraction.map(|f| 100.0 * f), 1),
        opt(m.nees_mean, 2),
        opt(m.nees_inside_95.map(|f| 100.0 * f), 1),
        result
    )
}

/// `v` with `prec` decimals, `-` when undefined (NaN: no valid pose).
fn num(v: f64, prec: usize) -> String {
    opt(v.is_finite().then_some(v), prec)
}

/// `v` with `prec` decimals, `-` when undefined.
fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.prec$}"))
}

/// Σ w·v / Σ w over the runs where `v` is defined (weights `w`); `None` when no weight.
fn weighted(os: &[&HilOutcome], f: impl Fn(&Metrics) -> Option<(f64, u64)>) -> Option<f64> {
    let (sum, weight) = os
        .iter()
        .filter_map(|o| f(&o.metrics))
        .fold((0.0, 0u64), |(s, n), (v, w)| (s + v * w as f64, n + w));
    (weight > 0).then(|| sum / weight as f64)
}

/// A row per scenario (the run name, without its profile, up to its last `-`): frame-weighted
/// means of the per-run scores and how many runs passed.
fn scenario_totals(outcomes: &[HilOutcome]) -> String {
    let mut groups: BTreeMap<String, Vec<&HilOutcome>> = BTreeMap::new();
    for o in outcomes {
        // `{scenario}-{seed}-{profile}`: the profile's name may itself hold a `-`
        let name = o
            .variation
            .as_ref()
            .and_then(|v| o.name.strip_suffix(v.as_str())?.strip_suffix('-'))
            .unwrap_or(&o.name);
        let scen = name.rsplit_once('-').map_or(name, |(a, _)| a).to_string();
        groups.entry(scen).or_default().push(o);
    }
    let mut s = String::new();
    for (name, os) in groups {
        let frames: u64 = os.iter().map(|o| o.metrics.valid_frames).sum();
        // pose scores weighted by valid frames (runs without one carry no weight: their NaN
        // scores are left out); NaN when no run has a valid frame
        let w = |f: fn(&Metrics) -> f64| {
            if frames == 0 {
                f64::NAN
            } else {
                os.iter()
                    .filter(|o| o.metrics.valid_frames > 0)
                    .map(|o| f(&o.metrics) * o.metrics.valid_frames as f64)
                    .sum::<f64>()
                    / frames as f64
            }
        };
        let all_frames: u64 = os.iter().map(|o| o.metrics.frames).sum();
        let valid_fraction = frames as f64 / all_frames.max(1) as f64;
        let passed = os.iter().filter(|o| o.pass).count();
        // refined over the valid frames, NEES over the frames it was taken on
        let refined = weighted(&os, |m| m.refined_fraction.map(|f| (f, m.valid_frames)));
        let nees = weighted(&os, |m| m.nees_mean.map(|v| (v, m.nees_frames)));
        let inside = weighted(&os, |m| m.nees_inside_95.map(|v| (v, m.nees_frames)));
        s += &format!(
            "{:<24} {:>6} {:>7.1} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6}  {passed}/{} pass\n",
            name,
            os.iter().map(|o| o.metrics.frames).sum::<u64>(),
            100.0 * valid_fraction,
            num(w(|m| m.e_t_mean), 5),
            num(w(|m| m.e_q_mean_deg), 3),
            num(w(|m| m.speed_score), 5),
            num(1000.0 * w(|m| m.rmse_m), 2),
            "",
            opt(refined.map(|f| 100.0 * f), 1),
            opt(nees, 2),
            opt(inside.map(|f| 100.0 * f), 1),
            os.len()
        );
    }
    s
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_campaign_scene_gives_every_run_its_target_camera_and_envelope() {
        let dir = tempfile::tempdir().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let default_env =
            std::fs::read_to_string(root.join("deploy/envelopes/default.toml")).unwrap();
        std::fs::write(
            dir.path().join("env.toml"),
            default_env.replace("[1.4, 2.6]", "[1.5, 2.5]"),
        )
        .unwrap();
        std::fs::copy(
            root.join("deploy/cameras/default.toml"),
            dir.path().join("cam.toml"),
        )
        .unwrap();
        let c = dir.path().join("c.toml");
        let file: CampaignFile = toml::from_str(
            "[scene]\nmesh = \"sat.obj\"\nmesh_scale = 0.5\ncamera = \"cam.toml\"\nenvelope = \"env.toml\"\n\
             [[run]]\nscenario = \"tumble\"\nseeds = [1, 2]\n",
        )
        .unwrap();
        let runs = campaign_runs(&c, &file, Path::new("o")).unwrap();
        assert_eq!(runs.len(), 2);
        for r in &runs {
            assert_eq!(r.scene.mesh, Some((dir.path().join("sat.obj"), 0.5)));
            assert_eq!(
                r.scene.camera_file.as_ref().unwrap().0,
                dir.path().join("cam.toml")
            );
            let (env, src) = r.scene.envelope.as_ref().unwrap();
            assert_eq!(env.range_m, [1.5, 2.5]);
            assert_eq!(src.path, dir.path().join("env.toml"));
        }
        // a bad envelope names the campaign, its [scene] and the envelope file
        std::fs::write(
            dir.path().join("env.toml"),
            default_env.replace("[1.4, 2.6]", "[2.6, 1.4]"),
        )
        .unwrap();
        let e = format!(
            "{:#}",
            campaign_runs(&c, &file, Path::new("o")).unwrap_err()
        );
        assert!(
            e.contains("c.toml") && e.contains("[scene]") && e.contains("env.toml: range_m"),
            "{e}"
        );
    }

    #[test]
    fn campaign_runs_get_one_output_folder_each() {
        let file: CampaignFile = toml::from_str(
            "[[run]]\nscenario = \"tumble\"\nseeds = [3, 4]\n\n\
             [[run]]\ntrajectory = \"a/pass.csv\"\n\n[[run]]\ntrajectory = \"b/pass.csv\"\n",
        )
        .unwrap();
        let runs = campaign_runs(Path::new("/c/campaign.toml"), &file, Path::new("/out")).unwrap();
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["tumble-3", "tumble-4", "pass", "pass-4"]);
        let mut outs: Vec<_> = runs.iter().map(|r| r.out.clone()).collect();
        outs.dedup();
        assert_eq!(outs.len(), 4, "no two runs write into one folder");
        // shards split the same list
        let odd = shard_of(runs.clone(), (1, 2));
        assert_eq!(
            odd.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(),
            ["tumble-4", "pass-4"]
        );
    }

    #[test]
    fn variations_expand_each_seed_into_one_run_per_profile() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("p")).unwrap();
        std::fs::write(
            dir.path().join("p/mine.toml"),
            "name = \"dim\"\n[light]\nexposure_ev = -1.0\n",
        )
        .unwrap();
        let c = dir.path().join("c.toml");
        let file: CampaignFile = toml::from_str(
            "[[run]]\nscenario = \"approach\"\nseeds = [201, 202]\n\
             variations = [\"nominal\", \"harsh-light\", \"p/mine.toml\"]\nframes = 5\n\n\
             [[run]]\nscenario = \"tumble\"\nseeds = [7]\n",
        )
        .unwrap();
        let runs = campaign_runs(&c, &file, Path::new("/out")).unwrap();
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "approach-201-nominal",
                "approach-201-harsh-light",
                "approach-201-dim",
                "approach-202-nominal",
                "approach-202-harsh-light",
                "approach-202-dim",
                // no `variations`: no suffix, no profile, as before
                "tumble-7",
            ]
        );
        let profiles: Vec<Option<&str>> = runs
            .iter()
            .map(|r| r.scene.variation.as_ref().map(|p| p.name.as_str()))
            .collect();
        assert_eq!(
            profiles,
            [
                Some("nominal"),
                Some("harsh-light"),
                Some("dim"),
                Some("nominal"),
                Some("harsh-light"),
                Some("dim"),
                None
            ]
        );
        let mine = runs[2].scene.variation.as_ref().unwrap();
        assert_eq!(
            mine.source,
            dir.path().join("p/mine.toml").display().to_string()
        );
        assert_eq!(runs[1].out, Path::new("/out/approach-201-harsh-light"));
        for r in &runs[..6] {
            let HilSource::Render(PoseSource::Scenario { seed, frames, .. }) = r.source else {
                panic!("{}: not a scenario", r.name)
            };
            assert!(r.name.contains(&seed.to_string()) && frames == Some(5));
        }
    }

    #[test]
    fn a_bad_variation_is_refused_naming_the_campaign_the_run_and_the_value() {
        let refused = |runs: &str| {
            let file: CampaignFile = toml::from_str(runs).unwrap();
            format!(
                "{:#}",
                campaign_runs(Path::new("/c/robust.toml"), &file, Path::new("o")).unwrap_err()
            )
        };
        let e = refused(
            "[[run]]\nscenario = \"tumble\"\nseeds = [1]\n\n\
             [[run]]\nscenario = \"approach\"\nseeds = [1]\nvariations = [\"nominal\", \"harsh-lite\"]\n",
        );
        assert!(
            e.contains("campaign /c/robust.toml: run 2: variations: `harsh-lite`")
                && e.contains("not a built-in profile (nominal, harsh-light,"),
            "{e}"
        );
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, "[light]\nexposure_ev = 99.0\n").unwrap();
        let e = refused(&format!(
            "[[run]]\nscenario = \"tumble\"\nseeds = [1]\nvariations = [{:?}]\n",
            bad.display().to_string()
        ));
        assert!(
            e.contains("run 1: variations: `") && e.contains("bad.toml: light.exposure_ev"),
            "{e}"
        );
        let e = refused("[[run]]\nrecording = \"r.mcap\"\nvariations = [\"optics\"]\n");
        assert!(
            e.contains("run 1: variations: a recording is replayed as it is"),
            "{e}"
        );
        let e = refused("[[run]]\nscenario = \"tumble\"\nseeds = [1]\nvariations = []\n");
        assert!(e.contains("run 1: variations: the list is empty"), "{e}");
    }

    #[test]
    fn the_robustness_campaign_is_every_scenario_by_every_profile_on_seeds_201_and_202() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/campaigns/robustness.toml");
        let file = CampaignFile::load(&path).unwrap();
        let runs = campaign_runs(&path, &file, Path::new("o")).unwrap();
        assert_eq!(runs.len(), 5 * 6 * 2);
        let profiles: std::collections::BTreeSet<&str> = runs
            .iter()
            .map(|r| r.scene.variation.as_ref().unwrap().name.as_str())
            .collect();
        let builtin: std::collections::BTreeSet<&str> =
            crate::variation::BUILTIN.iter().map(|b| b.0).collect();
        assert_eq!(profiles, builtin);
        for r in &runs {
            let HilSource::Render(PoseSource::Scenario { seed, frames, .. }) = r.source else {
                panic!("{}: not a scenario", r.name)
            };
            assert!((201..=202).contains(&seed), "{}: seeds in the 200s", r.name);
            assert_eq!(frames, Some(100), "{}", r.name);
        }
        // a measurement campaign: no bound but the one that lets a run reject every frame
        assert_eq!(
            file.criteria,
            Criteria {
                min_valid_poses: Some(0),
                ..Criteria::default()
            }
        );
    }

    #[test]
    fn scenario_totals_group_runs_of_every_profile_under_their_scenario() {
        use crate::score::{RANGE_BIN_M, SpeedPlus, score};
        let m = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        let mut os = vec![
            outcome("approach-earth-201-harsh-light", m.clone(), vec![]),
            outcome("approach-earth-202-nominal", m.clone(), vec![]),
            outcome("approach-201-harsh-light", m.clone(), vec![]),
        ];
        os[0].variation = Some("harsh-light".into());
        os[1].variation = Some("nominal".into());
        os[2].variation = Some("harsh-light".into());
        let t = summary_table(&os);
        let totals: Vec<&str> = t
            .lines()
            .skip_while(|l| !l.starts_with("totals per scenario"))
            .skip(1)
            .map(|l| l.split_whitespace().next().unwrap())
            .collect();
        assert_eq!(totals, ["approach", "approach-earth"], "{t}");
        assert!(t.contains("2/2 pass") && t.contains("1/1 pass"), "{t}");
    }

    fn outcome(name: &str, m: Metrics, criteria: Vec<crate::hil::CriterionResult>) -> HilOutcome {
        HilOutcome {
            name: name.into(),
            variation: None,
            pass: criteria.iter().all(|c| c.pass),
            metrics: m,
            criteria,
            error: None,
            interrupted: false,
            out: "/out".into(),
        }
    }

    #[test]
    fn the_summary_shows_refined_fraction_and_nees_and_dashes_where_undefined() {
        use crate::score::{RANGE_BIN_M, SpeedPlus, score};
        let mut a = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        a.valid_frames = 30;
        a.refined_frames = 24;
        a.refined_fraction = Some(0.8);
        a.nees_mean = Some(5.0);
        a.nees_inside_95 = Some(1.0);
        a.nees_frames = 10;
        let mut b = a.clone();
        b.valid_frames = 10;
        b.refined_frames = 10;
        b.refined_fraction = Some(1.0);
        b.nees_mean = Some(9.0);
        b.nees_inside_95 = Some(0.8);
        b.nees_frames = 30;
        let none = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        let undefined = Criteria {
            max_nees_mean: Some(8.0),
            min_refined_fraction: Some(0.5),
            ..Criteria::default()
        }
        .evaluate(&none);
        let t = summary_table(&[
            outcome("tumble-1", a, vec![]),
            outcome("tumble-2", b, vec![]),
            outcome("approach-1", none, undefined),
        ]);
        let lines: Vec<&str> = t.lines().collect();
        let cols = |l: &str| l.split_whitespace().map(str::to_owned).collect::<Vec<_>>();
        let head = cols(lines[0]);
        assert_eq!(
            head[head.len() - 4..],
            ["refined%", "NEES", "in95%", "result"]
        );
        let row = |name: &str| {
            lines
                .iter()
                .find(|l| l.starts_with(&format!("{name} ")))
                .unwrap_or_else(|| panic!("{name} not in\n{t}"))
                .to_string()
        };
        let r1 = row("tumble-1");
        assert!(r1.contains(" 80.0     5.00  100.0  PASS"), "{r1}");
        let r3 = row("approach-1");
        assert!(r3.contains("        -        -      -  FAIL"), "{r3}");
        assert!(
            r3.contains("min_refined_fraction undefined (")
                && r3.contains("max_nees_mean undefined ("),
            "{r3}"
        );
        // totals: refined over valid frames (24 + 10) / 40, NEES over its frames
        // (5·10 + 9·30) / 40 = 8, inside (1·10 + 0.8·30) / 40 = 0.85
        let tumble = row("tumble");
        assert!(
            tumble.contains(" 85.0     8.00   85.0  2/2 pass"),
            "{tumble}"
        );
        assert!(
            row("approach").contains("        -        -      -  0/1 pass"),
            "{t}"
        );
    }

    #[test]
    fn a_campaign_reads_the_refinement_criteria() {
        let file: CampaignFile = toml::from_str(
            "[criteria]\nmin_refined_fraction = 0.8\nmax_nees_mean = 9.0\n\n[[run]]\nscenario = \"tumble\"\nseeds = [1]\n",
        )
        .unwrap();
        assert_eq!(
            (
                file.criteria.min_refined_fraction,
                file.criteria.max_nees_mean
            ),
            (Some(0.8), Some(9.0))
        );
    }

    #[test]
    fn a_campaign_entry_with_two_sources_or_an_unknown_scenario_is_named() {
        let both: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"tumble\"\nseeds = [1]\nrecording = \"x.mcap\"\n")
                .unwrap();
        let e = campaign_runs(Path::new("c.toml"), &both, Path::new("o"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.toml") && e.contains("run 1") && e.contains("exactly one"),
            "{e}"
        );
        let unknown: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"spiral\"\nseeds = [1]\n").unwrap();
        let e = campaign_runs(Path::new("c.toml"), &unknown, Path::new("o"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown scenario `spiral`"), "{e}");
    }
}
