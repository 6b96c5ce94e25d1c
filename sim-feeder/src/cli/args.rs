//! Arguments and value parsers that several subcommands share.

use std::path::PathBuf;

use clap::Args;
use nav_ipc::IpcConfig;
use sim_feeder::camera::{CameraModel, DEFAULT_HFOV_DEG, DEFAULT_RGB_SIZE};
use sim_feeder::score::{DEFAULT_SPEEDPLUS_E_Q_DEG, DEFAULT_SPEEDPLUS_E_T, SpeedPlus};

// The camera of `render`.
#[derive(Args)]
pub(super) struct CameraArgs {
    /// RGB image size `WxH` (default 405x281).
    #[arg(long, value_parser = parse_size, conflicts_with = "camera")]
    size: Option<(u32, u32)>,
    /// Depth map size `WxH` (default 203x141).
    #[arg(long, value_parser = parse_size, conflicts_with = "camera")]
    depth_size: Option<(u32, u32)>,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = DEFAULT_HFOV_DEG)]
    hfov_deg: f64,
    #[command(flatten)]
    pub(super) files: SceneFileArgs,
}

// Your own camera and envelope.
#[derive(Args)]
pub(super) struct SceneFileArgs {
    /// Camera file: sizes, intrinsics or field of view, depth noise
    /// (deploy/cameras/default.toml is the built-in camera).
    #[arg(long)]
    pub(super) camera: Option<PathBuf>,
    /// Envelope file the scenarios are drawn in: range, lateral offsets, attitude ranges, rates
    /// (deploy/envelopes/default.toml is the built-in envelope).
    #[arg(long)]
    pub(super) envelope: Option<PathBuf>,
}

// Your own target.
#[derive(Args)]
pub(super) struct MeshArgs {
    /// Target mesh (Wavefront OBJ) instead of the built-in mock-up.
    #[arg(long)]
    pub(super) mesh: Option<PathBuf>,
    /// Scale applied to the mesh's vertices (e.g. 0.001 for a model in millimetres).
    #[arg(long, default_value_t = 1.0, requires = "mesh")]
    pub(super) mesh_scale: f64,
}

impl MeshArgs {
    /// The mesh and its scale, when given.
    pub(super) fn mesh(&self) -> Option<(PathBuf, f64)> {
        self.mesh.clone().map(|m| (m, self.mesh_scale))
    }
}

impl CameraArgs {
    /// The camera asked for; `None` when that is the default camera. The depth map is half the
    /// RGB size (rounded up) unless given.
    pub(super) fn model(&self) -> anyhow::Result<Option<CameraModel>> {
        if self.files.camera.is_some() {
            anyhow::ensure!(
                self.hfov_deg == DEFAULT_HFOV_DEG,
                "--hfov-deg and --camera: give the field of view in the camera file"
            );
            return Ok(None); // SceneOptions::with_files reads it
        }
        Ok(match (self.size, self.depth_size, self.hfov_deg) {
            (None, None, fov) if fov == DEFAULT_HFOV_DEG => None,
            (size, depth, fov) => {
                let (w, h) = size.unwrap_or(DEFAULT_RGB_SIZE);
                let (dw, dh) = depth.unwrap_or((w.div_ceil(2), h.div_ceil(2)));
                Some(CameraModel::from_fov(w, h, dw, dh, fov)?)
            }
        })
    }
}

// Where the iceoryx2 services live.
#[derive(Args)]
pub(super) struct IpcArgs {
    /// iceoryx2 file prefix (keeps parallel test setups apart; default: $NAV_IOX_PREFIX or iceoryx2's).
    #[arg(long)]
    iox_prefix: Option<String>,
    /// iceoryx2 configuration file (default: $NAV_IOX_CONFIG or built-in defaults).
    #[arg(long)]
    iox_config: Option<PathBuf>,
}

impl IpcArgs {
    /// The flags, else the environment.
    pub(super) fn config(&self) -> IpcConfig {
        let env = IpcConfig::from_env();
        IpcConfig {
            prefix: self.iox_prefix.clone().or(env.prefix),
            config_file: self.iox_config.clone().or(env.config_file),
        }
    }
}

// The SPEED+ thresholds of `hil` and `score`.
#[derive(Args)]
pub(super) struct SpeedPlusArgs {
    /// SPEED+ translation threshold.
    #[arg(long, default_value_t = DEFAULT_SPEEDPLUS_E_T)]
    speedplus_e_t: f64,
    /// SPEED+ orientation threshold, degrees.
    #[arg(long, default_value_t = DEFAULT_SPEEDPLUS_E_Q_DEG)]
    speedplus_e_q_deg: f64,
}

impl SpeedPlusArgs {
    pub(super) fn thresholds(&self) -> SpeedPlus {
        SpeedPlus {
            e_t: self.speedplus_e_t,
            e_q_deg: self.speedplus_e_q_deg,
        }
    }
}

/// Render threads by default: one per core.
pub(super) fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `x,y,z`.
pub(super) fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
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

/// `I/N` with 0 <= I < N.
pub(super) fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    if s == "auto" {
        let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let (i, n, from) = shard_from_env(&env)?;
        eprintln!("hil: shard {i}/{n} from {from}");
        return Ok((i, n));
    }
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

/// The batch engines `--shard auto` reads: (engine, index variable, count variable, the index of
/// the first task). Kubernetes gives an Indexed Job's index; its count is the job's
/// `completions`, passed in as `JOB_COMPLETIONS` by the manifest (deploy/campaigns/). GitLab's
/// CI_NODE_INDEX starts at 1; a Slurm array starts at SLURM_ARRAY_TASK_MIN.
const SHARD_ENGINES: [(&str, &str, &str, usize); 3] = [
    (
        "a Kubernetes Indexed Job",
        "JOB_COMPLETION_INDEX",
        "JOB_COMPLETIONS",
        0,
    ),
    (
        "a Slurm job array",
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        0,
    ),
    ("a CI matrix", "CI_NODE_INDEX", "CI_NODE_TOTAL", 1),
];

/// `--shard auto`: index and count from the first engine whose index variable is set, and
/// where they came from.
pub(super) fn shard_from_env(
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<(usize, usize, String), String> {
    for (engine, index_var, count_var, first) in SHARD_ENGINES {
        let Some(index) = env(index_var) else {
            continue;
        };
        let count = env(count_var).ok_or_else(|| {
            format!("--shard auto: {index_var} is set ({engine}) but {count_var} is not")
        })?;
        let number = |var: &str, v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("--shard auto: {var} = {v:?} is not a number"))
        };
        let (index, count) = (number(index_var, &index)?, number(count_var, &count)?);
        // a Slurm array may start anywhere
        let first = if index_var == "SLURM_ARRAY_TASK_ID" {
            match env("SLURM_ARRAY_TASK_MIN") {
                Some(m) => number("SLURM_ARRAY_TASK_MIN", &m)?,
                None => first,
            }
        } else {
            first
        };
        let i = index.checked_sub(first).ok_or_else(|| {
            format!("--shard auto: {index_var} = {index} is below the first task's {first}")
        })?;
        if count == 0 || i >= count {
            return Err(format!(
                "--shard auto: shard {i} of {count} from {index_var} and {count_var}: need 0 <= I < N"
            ));
        }
        return Ok((i, count, format!("{engine} ({index_var}, {count_var})")));
    }
    let names: Vec<String> = SHARD_ENGINES
        .iter()
        .map(|(engine, i, n, _)| format!("{i} and {n} ({engine})"))
        .collect();
    Err(format!("--shard auto: none is set of {}", names.join(", ")))
}

/// `WxH`.
pub(super) fn parse_size(s: &str) -> Result<(u32, u32), String> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        let vars = vars.to_vec();
        move |k: &str| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shard_auto_reads_kubernetes_slurm_and_ci_and_says_what_is_missing() {
        let k8s = env(&[("JOB_COMPLETION_INDEX", "2"), ("JOB_COMPLETIONS", "3")]);
        assert_eq!(shard_from_env(&k8s).map(|s| (s.0, s.1)), Ok((2, 3)));
        // Slurm arrays start where --array says; CI_NODE_INDEX starts at 1
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "4"),
        ]);
        assert_eq!(shard_from_env(&slurm).map(|s| (s.0, s.1)), Ok((1, 4)));
        let ci = env(&[("CI_NODE_INDEX", "1"), ("CI_NODE_TOTAL", "2")]);
        let (i, n, from) = shard_from_env(&ci).unwrap();
        assert_eq!((i, n), (0, 2));
        assert!(from.contains("CI matrix"), "{from}");
        let e = shard_from_env(&env(&[("JOB_COMPLETION_INDEX", "0")])).unwrap_err();
        assert!(e.contains("JOB_COMPLETIONS is not"), "{e}");
        let e =
            shard_from_env(&env(&[("CI_NODE_INDEX", "3"), ("CI_NODE_TOTAL", "2")])).unwrap_err();
        assert!(e.contains("need 0 <= I < N"), "{e}");
        let e =
            shard_from_env(&env(&[("CI_NODE_INDEX", "x"), ("CI_NODE_TOTAL", "2")])).unwrap_err();
        assert!(e.contains("CI_NODE_INDEX = \"x\" is not a number"), "{e}");
        let e = shard_from_env(&env(&[])).unwrap_err();
        assert!(
            e.contains("JOB_COMPLETION_INDEX")
                && e.contains("SLURM_ARRAY_TASK_ID")
                && e.contains("CI_NODE_TOTAL"),
            "{e}"
        );
    }
}
