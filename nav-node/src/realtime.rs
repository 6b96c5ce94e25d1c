//! Process settings for a flight computer: memory locking, SCHED_FIFO priority and core
//! affinity, applied once at start-up before the models are loaded (threads started later
//! inherit the scheduling policy). Not part of the pipeline.

use crate::config::{Config, OnFailure};
use nav_pipeline::inference::pin_current_thread;

/// A setting that was asked for and refused, with what to do about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Refused {
    /// The setting, e.g. `realtime.mlockall`.
    pub setting: String,
    /// What the system said and how to permit it.
    pub message: String,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.setting, self.message)
    }
}

/// What [`apply`] did.
#[derive(Debug, Clone, Default)]
pub struct Applied {
    /// Settings in effect, for the start-up log.
    pub done: Vec<String>,
    /// Settings refused.
    pub refused: Vec<Refused>,
}

fn main_core_refused(core: usize) -> Refused {
    Refused {
        setting: "threads.pin_cores".into(),
        message: format!(
            "cannot pin the main thread to core {core} (this machine has {} cores, or the affinity mask forbids it)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        ),
    }
}

/// The cores this thread may run on (its affinity mask).
pub fn allowed_cores() -> Vec<usize> {
    core_affinity::get_core_ids()
        .unwrap_or_default()
        .iter()
        .map(|c| c.id)
        .collect()
}

/// The second backbone thread pins itself when it starts; a core it cannot have is known now.
fn second_core_refused(cfg: &Config) -> Option<Refused> {
    let &core = cfg.threads.pin_cores.get(1)?;
    let allowed = allowed_cores();
    (cfg.threads.backbones == 2 && !allowed.contains(&core)).then(|| Refused {
        setting: "threads.pin_cores".into(),
        message: format!(
            "cannot pin the second backbone thread to core {core} (cores allowed here: {allowed:?})"
        ),
    })
}

/// What `check` can tell of `[threads] pin_cores` without pinning anything: a core that this
/// process may not run on is refused as [`apply`] would refuse it, an error with
/// `on_failure = "stop"` (the message `run` gives), a printed warning otherwise.
pub fn check_cores(cfg: &Config) -> anyhow::Result<()> {
    let allowed = allowed_cores();
    let mut refused: Vec<Refused> = cfg
        .threads
        .pin_cores
        .first()
        .filter(|c| !allowed.contains(c))
        .map(|&c| main_core_refused(c))
        .into_iter()
        .collect();
    refused.extend(second_core_refused(cfg));
    match refused.first() {
        Some(r) if cfg.realtime.on_failure == OnFailure::Stop => Err(stop_error(cfg, r)),
        _ => {
            for r in &refused {
                outln!("warning    {r} (run warns and goes on without it)");
            }
            Ok(())
        }
    }
}

/// The error `run` stops with when a setting is refused and `on_failure = "stop"`.
pub fn stop_error(cfg: &Config, r: &Refused) -> anyhow::Error {
    anyhow::anyhow!(
        "config {}: {r} (realtime.on_failure = \"stop\")",
        cfg.path.display()
    )
}

fn errno() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Applies `[realtime]` and the main thread's pin of `[threads] pin_cores` to the calling
/// thread and process. Returns an error only when something was refused and
/// `on_failure = "stop"`.
#[allow(unsafe_code)] // mlockall(2), sched_setscheduler(2)
pub fn apply(cfg: &Config) -> Result<Applied, Refused> {
    let rt = &cfg.realtime;
    let mut out = Applied::default();
    if rt.mlockall {
        // SAFETY: mlockall takes flags only
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            out.done.push("memory locked (mlockall)".into());
        } else {
            out.refused.push(Refused {
                setting: "realtime.mlockall".into(),
                message: format!(
                    "mlockall refused ({}); allow it with LimitMEMLOCK=infinity in the service unit or CAP_IPC_LOCK",
                    errno()
                ),
            });
        }
    }
    if rt.sched_fifo_priority > 0 {
        let param = libc::sched_param {
            sched_priority: rt.sched_fifo_priority as i32,
        };
        // SAFETY: pid 0 is the calling thread; param is a valid sched_param
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            out.done
                .push(format!("SCHED_FIFO priority {}", rt.sched_fifo_priority));
        } else {
            out.refused.push(Refused {
                setting: "realtime.sched_fifo_priority".into(),
                message: format!(
                    "SCHED_FIFO priority {} refused ({}); allow it with LimitRTPRIO={} or CAP_SYS_NICE",
                    rt.sched_fifo_priority,
                    errno(),
                    rt.sched_fifo_priority
                ),
            });
        }
    }
    if let Some(&core) = cfg.threads.pin_cores.first() {
        if pin_current_thread(core) {
            out.done.push(format!("main thread pinned to core {core}"));
        } else {
            out.refused.push(main_core_refused(core));
        }
    }
    // the second backbone thread pins itself when it starts; a core it cannot have is known now
    out.refused.extend(second_core_refused(cfg));
    if rt.on_failure == OnFailure::Stop
        && let Some(r) = out.refused.first()
    {
        return Err(r.clone());
    }
    Ok(out)
}
