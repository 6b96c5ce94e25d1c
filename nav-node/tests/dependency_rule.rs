//! The flight binary links no test equipment (DESIGN §3): `cargo tree` of nav-node's normal
//! dependencies, with its default features and with none, holds no renderer, plotting library,
//! Foxglove SDK, image codec, mesh loader or progress bar. A change that pulls one in fails here.

use std::process::Command;

const TEST_EQUIPMENT: [&str; 6] = [
    "sim-feeder",
    "plotters",
    "foxglove",
    "image",
    "tobj",
    "indicatif",
];

fn tree(extra: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args(["tree", "-p", "nav-node", "-e", "normal", "--prefix", "none"])
        .args(extra)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Crate names in a `cargo tree --prefix none` listing (`name v1.2.3 (...)` per line).
fn names(listing: &str) -> Vec<&str> {
    listing
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect()
}

#[test]
fn the_flight_binary_links_no_test_equipment() {
    for features in [&[][..], &["--no-default-features"][..]] {
        let listing = tree(features);
        let crates = names(&listing);
        assert!(
            crates.contains(&"nav-pipeline") && crates.contains(&"tract-onnx"),
            "the listing is not nav-node's: {listing}"
        );
        for banned in TEST_EQUIPMENT {
            assert!(
                !crates.contains(&banned),
                "nav-node {features:?} depends on {banned}:\n{listing}"
            );
        }
    }
    // the opt-in plot feature is what brings plotters in, and only it
    assert!(names(&tree(&["--features", "histogram"])).contains(&"plotters"));
}
