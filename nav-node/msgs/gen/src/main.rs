//! `cargo run -p nav-msgs-gen [-- --check]`: writes (or checks) nav-node/msgs/include/nav_msgs.h.

use std::process::ExitCode;

fn main() -> ExitCode {
    let check = std::env::args().any(|a| a == "--check");
    let path = nav_msgs_gen::msgs_dir().join(nav_msgs_gen::HEADER_PATH);
    let fresh = match nav_msgs_gen::generate() {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: generating {}: {e:#}", path.display());
            return ExitCode::FAILURE;
        }
    };
    if check {
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        if committed != fresh {
            eprintln!(
                "error: {} is stale: run `cargo run -p nav-msgs-gen` and commit it",
                path.display()
            );
            return ExitCode::FAILURE;
        }
        println!("{} is up to date", path.display());
        return ExitCode::SUCCESS;
    }
    if let Err(e) = std::fs::write(&path, fresh) {
        eprintln!("error: writing {}: {e}", path.display());
        return ExitCode::FAILURE;
    }
    println!("wrote {}", path.display());
    ExitCode::SUCCESS
}
