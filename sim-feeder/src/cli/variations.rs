//! `sim-feeder variations`: the built-in variation profiles, a profile's ranges and what one
//! seed draws from it, and every key a profile may hold.

use std::process::ExitCode;

use clap::Args;
use sim_feeder::variation::{BUILTIN, KEYS, Profile};

#[derive(Args)]
pub(super) struct VariationsArgs {
    /// A profile (built-in name or file) to show: its ranges, and with --seed the values drawn.
    profile: Option<String>,
    /// Seed to draw the profile's values with (as `render --seed` does).
    #[arg(long, requires = "profile")]
    seed: Option<u64>,
    /// Every key a profile may hold, with its limits and meaning.
    #[arg(long, conflicts_with = "profile")]
    keys: bool,
}

pub(super) fn run(a: VariationsArgs) -> anyhow::Result<ExitCode> {
    if a.keys {
        for k in KEYS {
            outln!("{:<34} [{}, {}]  {}", k.name, k.min, k.max, k.doc);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(name) = a.profile else {
        for (name, text) in BUILTIN {
            let description = toml::from_str::<toml::Table>(text)
                .ok()
                .and_then(|t| t.get("description")?.as_str().map(str::to_owned))
                .unwrap_or_default();
            outln!("{name:<14} {description}");
        }
        outln!("(deploy/variations/NAME.toml; a profile of your own: --variation FILE)");
        return Ok(ExitCode::SUCCESS);
    };
    let p = Profile::load(&name)?;
    outln!("{} ({}, sha256 {})", p.name, p.source, p.sha256);
    for (key, [lo, hi]) in p.ranges() {
        outln!("  {key:<34} [{lo}, {hi}]");
    }
    if let Some(seed) = a.seed {
        outln!("drawn with seed {seed}:");
        for (key, v) in p.sample(seed).values {
            outln!("  {key:<34} {v}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
