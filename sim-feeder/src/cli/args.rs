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
    #[arg(long, value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// Depth map size `WxH` (default 203x141).
    #[arg(long, value_parser = parse_size)]
    depth_size: Option<(u32, u32)>,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = DEFAULT_HFOV_DEG)]
    hfov_deg: f64,
}

impl CameraArgs {
    /// The camera asked for; `None` when that is the default camera. The depth map is half the
    /// RGB size (rounded up) unless given.
    pub(super) fn model(&self) -> anyhow::Result<Option<CameraModel>> {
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
