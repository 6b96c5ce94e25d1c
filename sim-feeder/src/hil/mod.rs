//! `sim-feeder hil`: one command replays a trajectory through the real node and says, with
//! evidence, whether navigation met its requirements (DESIGN §§10–11).
//!
//! A run ([`run_hil`]): recording (rendered into the output folder, or given) → nav-node started
//! with the default config on a private iceoryx2 prefix (or attached) → wait for its health to
//! say ready → lockstep replay, every pose collected and matched to the truth by seq →
//! `poses.csv`, `metrics.json`, `report.html` (+ plots), `run.mcap` → [`Criteria`] → exit code.
//! If the node dies or stops answering, the harness says so (seq, last health), keeps what it
//! collected, and fails; it never hangs (every wait has a timeout).
//!
//! `run.mcap` ([`RUN_MCAP`]) is the run on one timeline, to open in Foxglove: the recording's
//! frames and truth and the node's poses, per-pose status and health, in the topics of
//! [`crate::foxglove_out`], every message at its frame's exposure time (health at the exposure
//! time of the last frame sent before it arrived). It lies beside `recording.mcap`, which stays
//! the untouched input, and is written as `run.mcap.partial` and renamed once whole; like the
//! other files it is written for a failed or interrupted run too, with what was collected
//! ([`HilSettings::run_mcap`] off: not at all).
//!
//! A campaign ([`CampaignFile`]) expands into runs ([`campaign_runs`]), one output folder each,
//! optionally one shard of them; [`summary_table`] prints the rows and per-scenario totals, and
//! `campaign.json` ([`CampaignRecord`]) records them so that [`merge_shards`] can put the shards
//! of a campaign run on several machines back together. A campaign's runs may each be rendered
//! with a variation profile ([`crate::variation`]; `variations = [...]` in a `[[run]]`); then
//! [`profile_table`] pools their frames per profile, hazards first.

mod campaign;
mod criteria;
mod faults;
mod merge;
mod node;
mod profiles;
mod report;
mod run;
mod run_mcap;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use nav_ipc::IpcConfig;
use serde::{Deserialize, Serialize};

pub use campaign::{CampaignEntry, CampaignFile, campaign_runs, run_name, shard_of, summary_table};
pub use criteria::{Criteria, CriterionResult};
pub use faults::{Fault, FaultKind, FaultPlan, FaultReport};
pub use merge::{CAMPAIGN_JSON, CAMPAIGN_RECORD_FORMAT, CampaignRecord, merge_shards};
pub use profiles::{
    NO_PROFILE, PROFILE_COLUMNS, ProfileGroup, ProfileRow, hazard_definition, profile_groups,
    profile_table, profile_table_of,
};
pub use report::write_campaign_report;
pub use run::run_hil;
pub use run_mcap::{RUN_MCAP, RUN_METADATA_NAME};

use crate::run::{PoseSource, SceneOptions};
use crate::score::{Metrics, SpeedPlus};

/// How the harness reaches the node.
#[derive(Debug, Clone)]
pub enum NodeLaunch {
    /// Start `bin run --config config` on a private prefix; stop it at the end.
    Spawn {
        /// nav-node executable.
        bin: PathBuf,
        /// Configuration.
        config: PathBuf,
    },
    /// Use a node already running on the configured prefix (reset it first).
    Attach,
}

/// One HIL run.
#[derive(Debug, Clone)]
pub struct HilRun {
    /// Name (report title, campaign row).
    pub name: String,
    /// Poses: a scenario, a trajectory, or a recording.
    pub source: HilSource,
    /// Scene overrides for rendering.
    pub scene: SceneOptions,
    /// Output folder.
    pub out: PathBuf,
}

/// Where the frames come from.
#[derive(Debug, Clone)]
pub enum HilSource {
    /// Rendered from a scenario or trajectory into `out/recording.mcap`.
    Render(PoseSource),
    /// An existing recording.
    Recording(PathBuf),
}

/// Settings shared by the runs of a campaign.
#[derive(Debug, Clone)]
pub struct HilSettings {
    /// Node.
    pub node: NodeLaunch,
    /// iceoryx2 (a private prefix per run when spawning, unless one is given).
    pub ipc: IpcConfig,
    /// Criteria.
    pub criteria: Criteria,
    /// SPEED+ thresholds.
    pub speedplus: SpeedPlus,
    /// Longest wait for the node to be ready.
    pub ready_timeout: Duration,
    /// Longest wait for one pose.
    pub pose_timeout: Duration,
    /// No progress output.
    pub quiet: bool,
    /// Render threads.
    pub threads: usize,
    /// Faults to inject into every run (a fault campaign), `None` for none.
    pub faults: Option<FaultPlan>,
    /// The live view of every run (`--view`), `None` for none.
    pub view: Option<HilView>,
    /// Write `run.mcap` (off: `--no-run-mcap`, for campaigns that cannot spare a second copy of
    /// every recording).
    pub run_mcap: bool,
}

/// `hil --view`: a live view of each run's node, on a server that serves the whole command.
#[derive(Debug, Clone)]
pub struct HilView {
    /// The WebSocket server and its channels.
    pub server: Arc<crate::view::ViewServer>,
    /// Most images per second.
    pub rate_hz: f64,
    /// Before each replay, the longest wait for a Foxglove client to subscribe (zero: none).
    pub wait_for_client: Duration,
}

/// Outcome of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HilOutcome {
    /// Run name.
    pub name: String,
    /// The variation profile the run was rendered with (its name), `None` for none (the
    /// nominal renderer, a recording, or a campaign.json from before profiles).
    #[serde(default)]
    pub variation: Option<String>,
    /// Scores (of what was collected).
    pub metrics: Metrics,
    /// Criteria results.
    pub criteria: Vec<CriterionResult>,
    /// Every criterion held and nothing failed.
    pub pass: bool,
    /// What went wrong, when something did (node died, timeout, …).
    pub error: Option<String>,
    /// Stopped by SIGINT or SIGTERM (then `error` says how far it got).
    pub interrupted: bool,
    /// Output folder.
    pub out: PathBuf,
}

/// A passing outcome without frames, for tests.
#[cfg(test)]
pub(crate) fn test_outcome(
    name: &str,
    variation: Option<&str>,
    out: &std::path::Path,
) -> HilOutcome {
    HilOutcome {
        name: name.into(),
        variation: variation.map(Into::into),
        metrics: crate::score::score(&[], SpeedPlus::default(), 0.2),
        criteria: vec![],
        pass: true,
        error: None,
        interrupted: false,
        out: out.to_owned(),
    }
}
