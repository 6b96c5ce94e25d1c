//! `sim-feeder`: render, record, import and replay rendezvous trajectories (DESIGN §11).
//!
//! This file sets up logging and turns the outcome into an exit code; the subcommands live in
//! `cli/`, one module each, on top of the `sim_feeder` library.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    match cli::Cli::parse().run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
