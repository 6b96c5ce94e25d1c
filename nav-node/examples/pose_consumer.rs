//! A guidance consumer of nav-node's poses in Rust (`cargo run --release -p nav-node --example
//! pose_consumer [-- PREFIX]`): waits on the pose event, prints each pose with its validity.

use std::time::Duration;

use nav_ipc::IpcConfig;
use nav_msgs::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut ipc = IpcConfig::from_env();
    if let Some(prefix) = std::env::args().nth(1) {
        ipc.prefix = Some(prefix);
    }
    let node = ipc.node("pose-consumer")?;
    let sub = nav_ipc::pose(&node)?
        .subscriber_builder()
        .create()
        .map_err(nav_ipc::port_err(NAV_POSE_SERVICE, "subscriber"))?;
    let listener = nav_ipc::listener(&node, NAV_POSE_SERVICE)?;
    println!("subscribed to {NAV_POSE_SERVICE}");
    loop {
        // returns at the node's notification, or after 1 s to notice Ctrl-C
        let _ = listener.timed_wait(|_| {}, Duration::from_secs(1));
        if node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
        while let Some(s) = sub.receive()? {
            let p = s.payload();
            if p.layout_version != NAV_LAYOUT_VERSION {
                eprintln!("skipping a pose of layout version {}", p.layout_version);
                continue;
            }
            let valid = p.flags & NAV_POSE_FLAG_VALID != 0;
            println!(
                "pose seq={} t_ns={} mode={} {} t=({:.3}, {:.3}, {:.3}) m q=({:.4}, {:.4}, {:.4}, {:.4}) latency={} us",
                p.seq,
                p.t_ns,
                p.mode,
                if valid { "valid" } else { "invalid" },
                p.t[0],
                p.t[1],
                p.t[2],
                p.q[0],
                p.q[1],
                p.q[2],
                p.q[3],
                p.latency_us[NAV_STAGE_TOTAL]
            );
        }
    }
}
