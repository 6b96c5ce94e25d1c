//! `sim-feeder view`: a running node's frames, poses and health, live in Foxglove over a
//! WebSocket (the topics of `run.mcap`); ends cleanly on SIGINT or SIGTERM.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use clap::Args;
use sim_feeder::view::{
    DEFAULT_HOST, DEFAULT_PORT, DEFAULT_RATE_HZ, ViewOptions, ViewServer, run_view,
};

use super::args::IpcArgs;

/// How often the view prints its counts.
const REPORT_EVERY: Duration = Duration::from_secs(10);

#[derive(Args)]
pub(super) struct ViewArgs {
    /// Address to listen on.
    #[arg(long, default_value = DEFAULT_HOST)]
    host: String,
    /// Port to listen on (0: a free one, printed).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    port: u16,
    /// Most images per second sent (the newest frame each time; the others are dropped and counted).
    #[arg(long, default_value_t = DEFAULT_RATE_HZ, value_parser = positive)]
    rate_hz: f64,
    /// Seconds to wait for the node's services to appear.
    #[arg(long, default_value_t = 10.0)]
    wait_s: f64,
    #[command(flatten)]
    ipc: IpcArgs,
}

/// A positive finite number.
pub(super) fn positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number")),
    }
}

pub(super) fn run(a: ViewArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let ipc = a.ipc.config();
    ipc.validate()?;
    let server = ViewServer::start(&a.host, a.port)?;
    // the address goes out even with --quiet: it is what the user connects to
    eprintln!(
        "view: serving {} (Foxglove: open a connection, Foxglove WebSocket)",
        server.url()
    );
    let opts = ViewOptions {
        ipc,
        rate_hz: a.rate_hz,
        wait_for_node: Duration::from_secs_f64(a.wait_s.max(0.0)),
        report_every: (!quiet).then_some(REPORT_EVERY),
    };
    let stop = AtomicBool::new(false);
    let result = run_view(&server, &opts, &stop, &mut || {
        eprintln!("view: subscribed to the node's services")
    });
    server.stop();
    let stats = result?;
    eprintln!("view: stopped; {stats}");
    Ok(ExitCode::SUCCESS)
}
