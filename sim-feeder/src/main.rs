//! `sim-feeder`: render, record, import and replay rendezvous trajectories (DESIGN §11).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};
use nav_ipc::IpcConfig;
use sim_feeder::camera::CameraModel;
use sim_feeder::dataset::{DatasetSpec, write_dataset};
use sim_feeder::import::import_folder;
use sim_feeder::recording::Recording;
use sim_feeder::replay::{Pace, RecordingSource, ReplayOptions, replay};
use sim_feeder::run::{BackgroundChoice, PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::{DEFAULT_RATE_HZ, ScenarioKind};

#[derive(Parser)]
#[command(
    name = "sim-feeder",
    version,
    about = "Renders and replays rendezvous trajectories for HIL tests of nav-node"
)]
struct Cli {
    /// No progress bars or periodic progress lines.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scenario or a trajectory CSV into an MCAP recording.
    Render(RenderArgs),
    /// Replay a recording into shared memory on nav/frames.
    Replay(ReplayArgs),
    /// Write training data (single frames and sequences) for models/.
    Dataset(DatasetArgs),
    /// Turn a folder of images, depth maps and poses.csv into a recording.
    Import(ImportArgs),
    /// Print what a recording holds.
    Info(InfoArgs),
    /// Replay through the real node in lockstep, score the poses, write poses.csv, metrics.json, report.html.
    Hil(Box<HilArgs>),
    /// Score a poses.csv (as written by `hil`).
    Score(ScoreArgs),
}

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
    /// Fail when the p99 latency exceeds this, µs.
    #[arg(long)]
    max_p99_us: Option<f64>,
    /// Fail when the node misses its deadline more often than this.
    #[arg(long)]
    max_deadline_misses: Option<u64>,
    /// Criteria file (TOML with the same keys); flags override it.
    #[arg(long)]
    criteria: Option<PathBuf>,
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

#[derive(Args)]
struct HilArgs {
    #[command(flatten)]
    source: HilSourceArgs,
    /// Scenario seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Frames to render.
    #[arg(long)]
    frames: Option<usize>,
    /// Output folder (a campaign writes one folder per run inside it).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    criteria: CriteriaArgs,
    /// Background instead of the scenario's (trajectories: black).
    #[arg(long)]
    background: Option<BackgroundChoice>,
    /// Direction towards the sun in the camera frame, `x,y,z`.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    sun: Option<[f64; 3]>,
    /// nav-node configuration for the node the harness starts.
    #[arg(long, default_value = "deploy/config/nav-node.toml")]
    config: PathBuf,
    /// nav-node executable (default: next to this one).
    #[arg(long)]
    node_bin: Option<PathBuf>,
    /// Use a running node instead of starting one (it is reset first).
    #[arg(long)]
    attach: bool,
    /// Campaign shard `I/N`: run every N-th run starting at I (0-based).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Seconds to wait for each pose.
    #[arg(long, default_value_t = 20.0)]
    pose_timeout_s: f64,
    /// Seconds to wait for the node to be ready.
    #[arg(long, default_value_t = 60.0)]
    ready_timeout_s: f64,
    /// SPEED+ translation threshold.
    #[arg(long, default_value_t = 0.002173)]
    speedplus_e_t: f64,
    /// SPEED+ orientation threshold, degrees.
    #[arg(long, default_value_t = 0.169)]
    speedplus_e_q_deg: f64,
    /// Render threads.
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    #[command(flatten)]
    ipc: IpcArgs,
}

#[derive(Args)]
struct ScoreArgs {
    /// poses.csv.
    poses: PathBuf,
    /// SPEED+ translation threshold.
    #[arg(long, default_value_t = 0.002173)]
    speedplus_e_t: f64,
    /// SPEED+ orientation threshold, degrees.
    #[arg(long, default_value_t = 0.169)]
    speedplus_e_q_deg: f64,
}

#[derive(Args)]
#[group(id = "poses", required = true, multiple = false)]
struct PoseArgs {
    /// Built-in scenario.
    #[arg(long, group = "poses", requires = "seed")]
    scenario: Option<ScenarioKind>,
    /// Trajectory CSV (header t_s,x,y,z,qw,qx,qy,qz).
    #[arg(long, group = "poses")]
    trajectory: Option<PathBuf>,
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    poses: PoseArgs,
    /// Scenario seed (also seeds the sensor noise; 0 for trajectories if not given).
    #[arg(long)]
    seed: Option<u64>,
    /// Number of frames (scenarios: default 200; trajectories: the first N rows).
    #[arg(long)]
    frames: Option<usize>,
    /// Scenario frame rate, Hz.
    #[arg(long, default_value_t = DEFAULT_RATE_HZ)]
    rate_hz: f64,
    /// Output recording (.mcap).
    #[arg(long)]
    out: PathBuf,
    /// Background instead of the scenario's (trajectories: black).
    #[arg(long)]
    background: Option<BackgroundChoice>,
    /// Direction towards the sun in the camera frame, `x,y,z` (default: the scenario's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    sun: Option<[f64; 3]>,
    /// Target mesh (Wavefront OBJ) instead of the built-in mock-up.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Scale applied to the mesh's vertices (e.g. 0.001 for a model in millimetres).
    #[arg(long, default_value_t = 1.0, requires = "mesh")]
    mesh_scale: f64,
    /// No sensor noise (RGB shot/read noise and depth error).
    #[arg(long)]
    no_noise: bool,
    /// Gaussian blur of the RGB image, σ in pixels.
    #[arg(long, default_value_t = 0.0)]
    blur_px: f32,
    #[command(flatten)]
    camera: CameraArgs,
    /// Render threads (frames are identical for any count).
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct CameraArgs {
    /// RGB image size `WxH` (default 405x281).
    #[arg(long, value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// Depth map size `WxH` (default 203x141).
    #[arg(long, value_parser = parse_size)]
    depth_size: Option<(u32, u32)>,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = 18.0)]
    hfov_deg: f64,
}

#[derive(Args)]
struct IpcArgs {
    /// iceoryx2 file prefix (keeps parallel test setups apart; default: $NAV_IOX_PREFIX or iceoryx2's).
    #[arg(long)]
    iox_prefix: Option<String>,
    /// iceoryx2 configuration file (default: $NAV_IOX_CONFIG or built-in defaults).
    #[arg(long)]
    iox_config: Option<PathBuf>,
}

impl IpcArgs {
    fn config(&self) -> IpcConfig {
        let env = IpcConfig::from_env();
        IpcConfig {
            prefix: self.iox_prefix.clone().or(env.prefix),
            config_file: self.iox_config.clone().or(env.config_file),
        }
    }
}

#[derive(Args)]
struct ReplayArgs {
    /// Recording to replay.
    recording: PathBuf,
    /// Pacing.
    #[arg(long, default_value = "realtime")]
    pace: Pace,
    /// Lockstep: seconds to wait for each pose (also the longest wait on a full subscriber).
    #[arg(long, default_value_t = 10.0)]
    pose_timeout_s: f64,
    /// Seconds to wait for a first subscriber (0: send at once).
    #[arg(long, default_value_t = 10.0)]
    wait_s: f64,
    /// Replay only the first N frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    ipc: IpcArgs,
}

#[derive(Args)]
struct DatasetArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Single frames sampled over the envelope.
    #[arg(long, default_value_t = 10_000)]
    singles: usize,
    /// Sequences (the built-in scenarios in turn, each with its own seed).
    #[arg(long, default_value_t = 300)]
    sequences: usize,
    /// Frames per sequence.
    #[arg(long, default_value_t = 40)]
    sequence_length: usize,
    /// Master seed (keep training and evaluation seeds apart).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fraction of single frames with the Earth behind the target.
    #[arg(long, default_value_t = 0.5)]
    earth_fraction: f64,
    /// Render threads (files are identical for any count).
    #[arg(long, default_value_t = default_threads())]
    threads: usize,
    /// Overwrite a complete dataset.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct ImportArgs {
    /// Folder with poses.csv, images and depth maps.
    dir: PathBuf,
    /// Output recording (.mcap).
    #[arg(long)]
    out: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct InfoArgs {
    /// Recording.
    recording: PathBuf,
    /// Also read every frame (checks the whole file, prints first and last times).
    #[arg(long)]
    verify: bool,
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{p}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|v| format!("expected x,y,z, got {} values", v.len()))
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}` is not I/N"))?;
    let (i, n): (usize, usize) = (
        i.parse()
            .map_err(|_| format!("shard index `{i}` is not a number"))?,
        n.parse()
            .map_err(|_| format!("shard count `{n}` is not a number"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("shard {i}/{n}: need 0 <= I < N"));
    }
    Ok((i, n))
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("`{s}` is not WxH"))?;
    Ok((
        w.parse()
            .map_err(|_| format!("width `{w}` is not a number"))?,
        h.parse()
            .map_err(|_| format!("height `{h}` is not a number"))?,
    ))
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Render(a) => render(a, cli.quiet),
        Command::Replay(a) => replay_cmd(a, cli.quiet),
        Command::Dataset(a) => {
            let spec = DatasetSpec {
                singles: a.singles,
                sequences: a.sequences,
                sequence_length: a.sequence_length,
                rate_hz: DEFAULT_RATE_HZ,
                seed: a.seed,
                earth_fraction: a.earth_fraction.clamp(0.0, 1.0),
            };
            let start = std::time::Instant::now();
            let n = write_dataset(&a.out, &spec, a.threads, a.force, cli.quiet)?;
            let s = start.elapsed().as_secs_f64();
            println!(
                "dataset {}: {n} frames ({} singles, {} sequences of {}) in {s:.1} s ({:.0} frames/s)",
                a.out.display(),
                spec.singles,
                spec.sequences,
                spec.sequence_length,
                n as f64 / s
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Import(a) => {
            let s = import_folder(&a.dir, &a.out, a.force, cli.quiet)?;
            println!(
                "imported {} frames ({}x{}, depth {}x{}) into {}; {} non-finite depth values written as 0",
                s.frames,
                s.camera.rgb.width,
                s.camera.rgb.height,
                s.camera.depth.width,
                s.camera.depth.height,
                a.out.display(),
                s.non_finite_depth
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Info(a) => info(a),
        Command::Hil(a) => hil(*a, cli.quiet),
        Command::Score(a) => {
            let recs = sim_feeder::score::read_poses_csv(&a.poses)?;
            let plus = sim_feeder::score::SpeedPlus {
                e_t: a.speedplus_e_t,
                e_q_deg: a.speedplus_e_q_deg,
            };
            let m = sim_feeder::score::score(&recs, plus, sim_feeder::score::RANGE_BIN_M);
            println!("{}", serde_json::to_string_pretty(&m)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn render(a: RenderArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let source = match (a.poses.scenario, a.poses.trajectory) {
        (Some(kind), None) => PoseSource::Scenario {
            kind,
            seed: a.seed.expect("clap requires --seed with --scenario"),
            frames: a.frames,
            rate_hz: a.rate_hz,
        },
        (None, Some(path)) => PoseSource::Trajectory {
            path,
            frames: a.frames,
            seed: a.seed.unwrap_or(0),
        },
        _ => bail!("give exactly one of --scenario or --trajectory"),
    };
    let camera = match (a.camera.size, a.camera.depth_size, a.camera.hfov_deg) {
        (None, None, 18.0) => None,
        (size, depth, fov) => {
            let (w, h) = size.unwrap_or((405, 281));
            let (dw, dh) = depth.unwrap_or((w.div_ceil(2), h.div_ceil(2)));
            Some(CameraModel::from_fov(w, h, dw, dh, fov)?)
        }
    };
    let opts = SceneOptions {
        camera,
        background: a.background,
        sun: a.sun,
        mesh: a.mesh.map(|m| (m, a.mesh_scale)),
        no_noise: a.no_noise,
        blur_px: a.blur_px,
    };
    let run = RenderRun::new(&source, &opts)?;
    let s = run.render_to_recording(&a.out, a.force, a.threads, quiet)?;
    println!(
        "rendered {} frames ({}, seed {}, {} background) to {} in {:.2} s: {:.0} frames/s on {} thread(s)",
        s.frames,
        run.info.scenario,
        run.info.seed,
        run.info.background,
        s.path.display(),
        s.elapsed_s,
        s.frames_per_s,
        s.threads
    );
    Ok(ExitCode::SUCCESS)
}

fn replay_cmd(a: ReplayArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let rec = Recording::open(&a.recording)?;
    let mut source = RecordingSource::new(&rec)?;
    let opts = ReplayOptions {
        pace: a.pace,
        ipc: a.ipc.config(),
        pose_timeout: Duration::from_secs_f64(a.pose_timeout_s.max(0.001)),
        wait_for_subscriber: Duration::from_secs_f64(a.wait_s.max(0.0)),
        max_frames: a.frames,
        quiet,
    };
    let s = replay(&mut source, &opts)
        .with_context(|| format!("replay of {}", a.recording.display()))?;
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        let fmt = |p: Option<sim_feeder::stats::Percentiles>| {
            p.map_or("-".to_string(), |p| {
                format!(
                    "p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
                    p.p50, p.p99, p.max
                )
            })
        };
        println!(
            "replayed {} of {} frames ({:?}) in {:.2} s: {:.1} frames/s; undelivered {}; jitter {}; round trip {}{}",
            s.frames,
            rec.frame_count(),
            s.pace,
            s.elapsed_s,
            s.rate_hz,
            s.undelivered,
            fmt(s.jitter_us),
            fmt(s.round_trip_us),
            if s.interrupted { "; interrupted" } else { "" }
        );
    }
    Ok(if s.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

fn hil(a: HilArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    use sim_feeder::hil::*;
    let flags = Criteria {
        max_e_t: a.criteria.max_e_t,
        max_e_q_deg: a.criteria.max_e_q_deg,
        max_speed_score: a.criteria.max_speed_score,
        max_rmse_m: a.criteria.max_rmse_m,
        min_valid_fraction: a.criteria.min_valid_fraction,
        max_p99_us: a.criteria.max_p99_us,
        max_deadline_misses: a.criteria.max_deadline_misses,
    };
    let from_file = match &a.criteria.criteria {
        None => Criteria::default(),
        Some(p) => toml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("criteria {}", p.display()))?,
        )
        .with_context(|| format!("criteria {}", p.display()))?,
    };
    let node = if a.attach {
        NodeLaunch::Attach
    } else {
        let bin = match a.node_bin {
            Some(b) => b,
            None => std::env::current_exe()?.with_file_name("nav-node"),
        };
        anyhow::ensure!(
            a.config.is_file(),
            "nav-node config {} not found (pass --config)",
            a.config.display()
        );
        NodeLaunch::Spawn {
            bin,
            config: a.config.clone(),
        }
    };
    let scene = SceneOptions {
        background: a.background,
        sun: a.sun,
        ..SceneOptions::default()
    };
    let (runs, criteria) = match (
        &a.source.campaign,
        a.source.scenario,
        &a.source.trajectory,
        &a.source.recording,
    ) {
        (Some(c), ..) => {
            let text =
                std::fs::read_to_string(c).with_context(|| format!("campaign {}", c.display()))?;
            let file: CampaignFile =
                toml::from_str(&text).with_context(|| format!("campaign {}", c.display()))?;
            let runs = campaign_runs(c, &file, &a.out, a.shard.unwrap_or((0, 1)))?;
            (
                runs,
                file.criteria
                    .overridden_by(&from_file)
                    .overridden_by(&flags),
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
            let run = HilRun {
                name: format!("{}-{seed}", kind.name()),
                source: HilSource::Render(src),
                scene,
                out: a.out.clone(),
            };
            (vec![run], from_file.overridden_by(&flags))
        }
        (None, None, Some(t), _) => {
            let src = PoseSource::Trajectory {
                path: t.clone(),
                frames: a.frames,
                seed: a.seed.unwrap_or(0),
            };
            let name = sim_feeder::hil::run_name(t, "trajectory");
            (
                vec![HilRun {
                    name,
                    source: HilSource::Render(src),
                    scene,
                    out: a.out.clone(),
                }],
                from_file.overridden_by(&flags),
            )
        }
        (None, None, None, Some(r)) => {
            let name = sim_feeder::hil::run_name(r, "recording");
            (
                vec![HilRun {
                    name,
                    source: HilSource::Recording(r.clone()),
                    scene,
                    out: a.out.clone(),
                }],
                from_file.overridden_by(&flags),
            )
        }
        _ => bail!("give one of --scenario, --trajectory, --recording, --campaign"),
    };
    let settings = HilSettings {
        node,
        ipc: a.ipc.config(),
        criteria,
        speedplus: sim_feeder::score::SpeedPlus {
            e_t: a.speedplus_e_t,
            e_q_deg: a.speedplus_e_q_deg,
        },
        ready_timeout: Duration::from_secs_f64(a.ready_timeout_s.max(0.1)),
        pose_timeout: Duration::from_secs_f64(a.pose_timeout_s.max(0.1)),
        quiet,
        threads: a.threads,
    };
    let mut outcomes = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        if runs.len() > 1 {
            eprintln!("hil: run {}/{}: {}", k + 1, runs.len(), run.name);
        }
        outcomes.push(run_hil(run, &settings)?);
    }
    print!("{}", summary_table(&outcomes));
    if runs.len() > 1 {
        std::fs::write(
            a.out.join("campaign.json"),
            serde_json::to_string_pretty(&outcomes)? + "\n",
        )?;
        println!(
            "campaign summary: {}",
            a.out.join("campaign.json").display()
        );
    } else if let Some(o) = outcomes.first() {
        println!("report: {}", o.out.join("report.html").display());
    }
    let pass = outcomes.iter().all(|o| o.pass);
    Ok(if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

fn info(a: InfoArgs) -> anyhow::Result<ExitCode> {
    let rec = Recording::open(&a.recording)?;
    let i = rec.info();
    let c = rec.camera();
    println!("recording  {}", a.recording.display());
    println!("frames     {}", rec.frame_count());
    println!("source     {} `{}` seed {}", i.source, i.scenario, i.seed);
    println!("rate       {} Hz", i.rate_hz);
    println!("background {}", i.background);
    println!("sun        {:?}", i.sun_dir);
    println!("target     {}", i.target);
    println!(
        "camera     rgb {}x{} fx {:.2} fy {:.2} cx {:.2} cy {:.2}; depth {}x{} ({:.1} deg horizontal)",
        c.rgb.width,
        c.rgb.height,
        c.rgb.fx,
        c.rgb.fy,
        c.rgb.cx,
        c.rgb.cy,
        c.depth.width,
        c.depth.height,
        c.rgb.hfov_deg()
    );
    for (k, v) in &i.extra {
        println!("{k:<10} {v}");
    }
    if a.verify {
        let (mut n, mut first, mut last, mut truth) = (0u64, None, 0u64, 0u64);
        for f in rec.frames()? {
            let f = f?;
            n += 1;
            first.get_or_insert(f.t_ns);
            last = f.t_ns;
            truth += f.truth.is_some() as u64;
        }
        println!(
            "verified   {n} frames, {truth} with truth, t {} .. {} ns",
            first.unwrap_or(0),
            last
        );
        if n != rec.frame_count() {
            bail!(
                "summary says {} frames but {n} were read",
                rec.frame_count()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
