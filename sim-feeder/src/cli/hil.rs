//! `sim-feeder hil`: one run (scenario, trajectory or recording) or a campaign through the real
//! node; exit code 2 when a run fails a criterion, 1 when a run could not complete, 130 when
//! interrupted.

use sim_feeder::files::sha256_hex;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::bail;
use clap::{Args, Subcommand};
use sim_feeder::hil::{
    CAMPAIGN_RECORD_FORMAT, CampaignFile, CampaignRecord, Criteria, FaultPlan, HilOutcome, HilRun,
    HilSettings, HilSource, HilView, NodeLaunch, campaign_runs, merge_shards, profile_table,
    run_hil, run_name, shard_of, summary_table, write_campaign_report,
};
use sim_feeder::run::{BackgroundChoice, PoseSource, SceneOptions};
use sim_feeder::scenario::{DEFAULT_RATE_HZ, ScenarioKind};
use sim_feeder::variation::Profile;
use sim_feeder::view::{DEFAULT_HOST, DEFAULT_PORT, DEFAULT_RATE_HZ as VIEW_RATE_HZ, ViewServer};

use super::args::{
    IpcArgs, MeshArgs, SceneFileArgs, SpeedPlusArgs, default_threads, parse_shard, parse_vec3,
};
use super::view::positive;

#[derive(Args)]
struct CriteriaArgs {
    /// Fail when the mean normalised translation error e_t exceeds this.
    #[arg(long)]
    max_e_t: Option<f64>,
    /// Fail when the mean orientation error exceeds this, degrees.
    #[arg(long)]
    max_e_q_deg: Option<f64>,
    /// Fail when the SPEED score exceeds this.
    #[arg(long)]
    max_speed_score: Option<f64>,
    /// Fail when the translation RMSE exceeds this, m.
    #[arg(long)]
    max_rmse_m: Option<f64>,
    /// Fail when fewer poses than this fraction are valid.
    #[arg(long)]
    min_valid_fraction: Option<f64>,
    /// Fail when fewer poses than this are valid [default: 1, so a run without a valid pose
    /// fails; 0 for a run that expects the node to reject every frame].
    #[arg(long)]
    min_valid_poses: Option<u64>,
    /// Fail when the p99 latency exceeds this, µs.
    #[arg(long)]
    max_p99_us: Option<f64>,
    /// Fail when the node misses its deadline more often than this.
    #[arg(long)]
    max_deadline_misses: Option<u64>,
    /// Fail when fewer of the valid poses than this fraction are refined (or none is valid).
    #[arg(long)]
    min_refined_fraction: Option<f64>,
    /// Fail when the covariance's mean NEES exceeds this (6 when calibrated; fails when no valid
    /// pose has a finite, positive-definite covariance).
    #[arg(long)]
    max_nees_mean: Option<f64>,
    /// Fail when more poses than this are hazardous (published VALID while e_q > 5°,
    /// e_t > 0.05 or the diagonal NEES > 22.5); 0 is what a guidance filter needs.
    #[arg(long)]
    max_hazardous_frames: Option<u64>,
    /// Criteria file (TOML with the same keys); flags override it.
    #[arg(long)]
    criteria: Option<PathBuf>,
}

impl CriteriaArgs {
    /// The criteria given as flags.
    fn flags(&self) -> Criteria {
        Criteria {
            max_e_t: self.max_e_t,
            max_e_q_deg: self.max_e_q_deg,
            max_speed_score: self.max_speed_score,
            max_rmse_m: self.max_rmse_m,
            min_valid_fraction: self.min_valid_fraction,
            min_valid_poses: self.min_valid_poses,
            max_p99_us: self.max_p99_us,
            max_deadline_misses: self.max_deadline_misses,
            min_refined_fraction: self.min_refined_fraction,
            max_nees_mean: self.max_nees_mean,
            max_hazardous_frames: self.max_hazardous_frames,
        }
    }
}

#[derive(Args)]
#[group(id = "hil_source", required = true, multiple = false)]
struct HilSourceArgs {
    /// Built-in scenario.
    #[arg(long, group = "hil_source", requires = "seed")]
    scenario: Option<ScenarioKind>,
    /// Trajectory CSV.
    #[arg(long, group = "hil_source")]
    trajectory: Option<PathBuf>,
    /// Existing recording.
    #[arg(long, group = "hil_source")]
    recording: Option<PathBuf>,
    /// Campaign file (TOML: [[run]] scenario + seeds | trajectory | recording; [criteria]).
    #[arg(long, group = "hil_source")]
    campaign: Option<PathBuf>,
}

#[derive(Subcommand)]
enum HilCommand {
    /// Merge the shards of a campaign (each a `hil --campaign --shard` output folder, run
    /// anywhere) into one campaign.json, summary and campaign report.
    Merge(MergeArgs),
}

#[derive(Args)]
struct MergeArgs {
    /// Output folder of the merged campaign (campaign.json, report.html).
    #[arg(long)]
    out: PathBuf,
    /// The shards' output folders (each with its campaign.json and run folders).
    #[arg(required = true, num_args = 1..)]
    shards: Vec<PathBuf>,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(super) struct HilArgs {
    #[command(subcommand)]
    command: Option<HilCommand>,
    #[command(flatten)]
    source: HilSourceArgs,
    /// Scenario seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Frames to render.
    #[arg(long)]
    frames: Option<usize>,
    /// Variation profile to render the run with, sampled from its seed: a built-in one
    /// (nominal, harsh-light, plenoptic, optics, model-error, miscalibrated) or a profile file
    /// (a campaign lists them in its `[[run]]`s as `variations = [...]`).
    #[arg(long, value_name = "NAME|FILE")]
    variation: Option<String>,
    /// Output folder (a campaign writes one folder per run inside it).
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    #[command(flatten)]
    criteria: CriteriaArgs,
    /// Background instead of the scenario's (trajectories: black).
    #[arg(long)]
    background: Option<BackgroundChoice>,
    /// Direction towards the sun in the camera frame, `x,y,z`.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    sun: Option<[f64; 3]>,
    #[command(flatten)]
    mesh: MeshArgs,
    #[command(flatten)]
    files: SceneFileArgs,
    /// nav-node configuration for the node the harness starts.
    #[arg(long, default_value = "deploy/config/nav-node.toml")]
    config: PathBuf,
    /// nav-node executable (default: next to this one).
    #[arg(long)]
    node_bin: Option<PathBuf>,
    /// Use a running node instead of starting one (it is reset first).
    #[arg(long)]
    attach: bool,
    /// Campaign shard `I/N`: run every N-th run starting at I (0-based); `auto` takes them from
    /// a Kubernetes Indexed Job (JOB_COMPLETION_INDEX, JOB_COMPLETIONS), a Slurm job array
    /// (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a CI matrix (CI_NODE_INDEX from 1,
    /// CI_NODE_TOTAL).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Seconds to wait for each pose.
    #[arg(long, default_value_t = 20.0)]
    pose_timeout_s: f64,
    /// Seconds to wait for the node to be ready.
    #[arg(long, default_value_t = 60.0)]
    ready_timeout_s: f64,
    #[command(flatten)]
    speedplus: SpeedPlusArgs,
    /// Render threads.
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    /// Fault plan (TOML: drops, gaps, corrupt and duplicated frames, time jumps, node restarts)
    /// injected into every run and checked; overrides a campaign's `[faults]`.
    #[arg(long)]
    faults: Option<PathBuf>,
    #[command(flatten)]
    ipc: IpcArgs,
    #[command(flatten)]
    view: HilViewArgs,
    /// Do not write run.mcap (the frames, truth and the node's outputs for Foxglove: about the
    /// recording's size again).
    #[arg(long)]
    no_run_mcap: bool,
}

// `--view`: the live view of each run.
#[derive(Args)]
struct HilViewArgs {
    /// Serve each run's frames, poses and health live to Foxglove (as `sim-feeder view`).
    #[arg(long)]
    view: bool,
    /// Address of the live view.
    #[arg(long, default_value = DEFAULT_HOST, requires = "view")]
    view_host: String,
    /// Port of the live view (0: a free one, printed).
    #[arg(long, default_value_t = DEFAULT_PORT, requires = "view")]
    view_port: u16,
    /// Most images per second in the live view.
    #[arg(long, default_value_t = VIEW_RATE_HZ, value_parser = positive, requires = "view")]
    view_rate_hz: f64,
    /// Before each replay, wait up to this many seconds for a Foxglove client to subscribe.
    #[arg(long, default_value_t = 0.0, requires = "view")]
    view_wait_s: f64,
}

impl HilViewArgs {
    /// The server (started here: the address is printed before any run) and its settings.
    fn start(&self) -> anyhow::Result<Option<HilView>> {
        if !self.view {
            return Ok(None);
        }
        let server = ViewServer::start(&self.view_host, self.view_port)?;
        // printed even with --quiet: it is what the user connects to
        eprintln!("hil: view: serving {}", server.url());
        Ok(Some(HilView {
            server: Arc::new(server),
            rate_hz: self.view_rate_hz,
            wait_for_client: Duration::from_secs_f64(self.view_wait_s.max(0.0)),
        }))
    }
}

pub(super) fn run(a: HilArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    if let Some(HilCommand::Merge(m)) = &a.command {
        return merge(m);
    }
    let out = a.out.clone().expect("clap requires --out");
    let flags = a.criteria.flags();
    let from_file = match &a.criteria.criteria {
        None => Criteria::default(),
        Some(p) => Criteria::load(p)?,
    };
    let node = node_launch(&a)?;
    let (runs, criteria, campaign_faults, mut record) = runs(&a, &out, &from_file, &flags)?;
    let faults = match &a.faults {
        Some(p) => {
            if let Some(r) = record.as_mut() {
                let bytes = std::fs::read(p)
                    .map_err(|e| anyhow::anyhow!("fault plan {}: {e}", p.display()))?;
                r.faults_sha256 = Some(sha256_hex(&bytes));
            }
            Some(FaultPlan::load(p)?)
        }
        None => campaign_faults,
    };
    let settings = HilSettings {
        node,
        ipc: a.ipc.config(),
        criteria,
        speedplus: a.speedplus.thresholds(),
        ready_timeout: Duration::from_secs_f64(a.ready_timeout_s.max(0.1)),
        pose_timeout: Duration::from_secs_f64(a.pose_timeout_s.max(0.1)),
        quiet,
        threads: a.threads,
        faults,
        view: a.view.start()?,
        run_mcap: !a.no_run_mcap,
    };
    if let Some(r) = record.as_ref().filter(|_| runs.is_empty()) {
        eprintln!(
            "hil: shard {}/{} has no runs (the campaign has {}); its campaign.json says so",
            r.shard[0],
            r.shard[1],
            r.runs.len()
        );
    }
    let mut outcomes = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        if runs.len() > 1 {
            eprintln!("hil: run {}/{}: {}", k + 1, runs.len(), run.name);
        }
        let o = run_hil(run, &settings)?;
        let stop = o.interrupted;
        outcomes.push(o);
        if stop && k + 1 < runs.len() {
            eprintln!(
                "hil: interrupted; {} of {} runs not started",
                runs.len() - k - 1,
                runs.len()
            );
            break;
        }
    }
    if let Some(v) = settings.view
        && let Ok(server) = Arc::try_unwrap(v.server)
    {
        // the clients see the connection closed, not reset
        server.stop();
    }
    print_summary(&outcomes);
    match record {
        Some(mut r) => {
            r.outcomes = outcomes;
            write_campaign(&out, &r)?;
            Ok(exit_code(&r.outcomes))
        }
        None => {
            if let Some(o) = outcomes.first() {
                outln!("report: {}", o.out.join("report.html").display());
            }
            Ok(exit_code(&outcomes))
        }
    }
}

/// The summary table, then, when a run has a variation profile, the per-profile table.
fn print_summary(outcomes: &[HilOutcome]) {
    out!("{}", summary_table(outcomes));
    if outcomes.iter().any(|o| o.variation.is_some()) {
        out!("{}", profile_table(outcomes));
    }
}

/// Writes a campaign's `campaign.json` and campaign report into `out` and says where they are.
fn write_campaign(out: &std::path::Path, r: &CampaignRecord) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("output folder {}: {e}", out.display()))?;
    let json = r.write(out)?;
    let report = write_campaign_report(out, r)?;
    outln!("campaign summary: {}", json.display());
    outln!("campaign report: {}", report.display());
    Ok(())
}

/// `hil merge`: checks every shard before it writes anything.
fn merge(m: &MergeArgs) -> anyhow::Result<ExitCode> {
    let out_abs = std::path::absolute(&m.out)?;
    for d in &m.shards {
        if std::path::absolute(d)? == out_abs {
            bail!(
                "--out {} is one of the shard folders: merge into another folder",
                m.out.display()
            );
        }
    }
    let record = merge_shards(&m.shards)?;
    print_summary(&record.outcomes);
    write_campaign(&m.out, &record)?;
    Ok(exit_code(&record.outcomes))
}

/// 0 when every run passed, 2 when a run completed and failed a criterion, 1 when a run could
/// not be completed (the node died or stopped answering), 130 when interrupted.
fn exit_code(outcomes: &[HilOutcome]) -> ExitCode {
    if outcomes.iter().any(|o| o.interrupted) {
        ExitCode::from(130)
    } else if outcomes.iter().any(|o| o.error.is_some()) {
        ExitCode::from(1)
    } else if outcomes.iter().all(|o| o.pass) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}

/// Attach, or spawn the nav-node next to this executable (or `--node-bin`) with `--config`.
fn node_launch(a: &HilArgs) -> anyhow::Result<NodeLaunch> {
    if a.attach {
        return Ok(NodeLaunch::Attach);
    }
    let bin = match &a.node_bin {
        Some(b) => b.clone(),
        None => std::env::current_exe()?.with_file_name("nav-node"),
    };
    anyhow::ensure!(
        a.config.is_file(),
        "nav-node config {} not found (pass --config)",
        a.config.display()
    );
    Ok(NodeLaunch::Spawn {
        bin,
        config: a.config.clone(),
    })
}

/// The runs asked for and their criteria: a campaign's (its `[criteria]`, then the criteria
/// file, then the flags), or a single run into `--out` (the file, then the flags).
type Runs = (
    Vec<HilRun>,
    Criteria,
    Option<FaultPlan>,
    Option<CampaignRecord>,
);

/// The runs asked for, their criteria, a campaign's fault plan, and (for a campaign) the record
/// its outcomes go into.
fn runs(
    a: &HilArgs,
    out: &std::path::Path,
    from_file: &Criteria,
    flags: &Criteria,
) -> anyhow::Result<Runs> {
    let s = &a.source;
    if let Some(v) = &a.variation {
        // profiles apply when rendering: refused before anything is read or started
        if s.recording.is_some() {
            bail!(
                "--variation {v}: a recording is replayed as it is (profiles apply when \
                 rendering: give --scenario or --trajectory)"
            );
        }
        if s.campaign.is_some() {
            bail!(
                "--variation {v}: a campaign names its profiles in its [[run]]s \
                 (variations = [...])"
            );
        }
    }
    let variation = match &a.variation {
        Some(v) => Some(Profile::load(v).map_err(|e| anyhow::anyhow!("--variation: {e}"))?),
        None => None,
    };
    let single = |name: String, source: HilSource| -> anyhow::Result<Runs> {
        let scene = SceneOptions {
            background: a.background,
            sun: a.sun,
            mesh: a.mesh.mesh(),
            variation: variation.clone(),
            ..SceneOptions::default()
        }
        .with_files(a.files.camera.as_deref(), a.files.envelope.as_deref())?;
        // the profile in the name, as a campaign names its runs
        let name = match &variation {
            Some(p) => format!("{name}-{}", p.name),
            None => name,
        };
        let run = HilRun {
            name,
            source,
            scene,
            out: out.to_owned(),
        };
        Ok((vec![run], from_file.overridden_by(flags), None, None))
    };
    Ok(
        match (&s.campaign, s.scenario, &s.trajectory, &s.recording) {
            (Some(c), ..) => {
                let file = CampaignFile::load(c)?;
                let bytes = std::fs::read(c)
                    .map_err(|e| anyhow::anyhow!("campaign {}: {e}", c.display()))?;
                let mut all = campaign_runs(c, &file, out)?;
                // the command line's target, camera and envelope replace the campaign's
                if a.mesh.mesh.is_some() || a.files.camera.is_some() || a.files.envelope.is_some() {
                    let mut scene = all.first().map(|r| r.scene.clone()).unwrap_or_default();
                    if let Some(m) = a.mesh.mesh() {
                        scene.mesh = Some(m);
                    }
                    let scene =
                        scene.with_files(a.files.camera.as_deref(), a.files.envelope.as_deref())?;
                    for r in &mut all {
                        // each run keeps its own profile
                        r.scene = SceneOptions {
                            variation: r.scene.variation.take(),
                            ..scene.clone()
                        };
                    }
                }
                let shard = a.shard.unwrap_or((0, 1));
                let criteria = file.criteria.overridden_by(from_file).overridden_by(flags);
                if let Some(plan) = &file.faults {
                    plan.validate()
                        .map_err(|e| anyhow::anyhow!("campaign {}: [faults]: {e}", c.display()))?;
                }
                let record = CampaignRecord {
                    format: CAMPAIGN_RECORD_FORMAT,
                    campaign: c.clone(),
                    campaign_sha256: sha256_hex(&bytes),
                    runs: all.iter().map(|r| r.name.clone()).collect(),
                    shard: [shard.0, shard.1],
                    criteria: criteria.clone(),
                    faults_sha256: None,
                    merged_from: Vec::new(),
                    outcomes: Vec::new(),
                };
                (
                    shard_of(all, shard),
                    criteria,
                    file.faults.clone(),
                    Some(record),
                )
            }
            (None, Some(kind), _, _) => {
                let seed = a.seed.expect("clap requires --seed with --scenario");
                let src = PoseSource::Scenario {
                    kind,
                    seed,
                    frames: a.frames,
                    rate_hz: DEFAULT_RATE_HZ,
                };
                single(format!("{}-{seed}", kind.name()), HilSource::Render(src))?
            }
            (None, None, Some(t), _) => {
                let src = PoseSource::Trajectory {
                    path: t.clone(),
                    frames: a.frames,
                    seed: a.seed.unwrap_or(0),
                };
                single(run_name(t, "trajectory"), HilSource::Render(src))?
            }
            (None, None, None, Some(r)) => {
                single(run_name(r, "recording"), HilSource::Recording(r.clone()))?
            }
            _ => bail!("give one of --scenario, --trajectory, --recording, --campaign"),
        },
    )
}
