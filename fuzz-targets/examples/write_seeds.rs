//! Writes every target's seeds to `DIR/TARGET/NAME` (`scripts/fuzz.sh` runs it).

fn main() {
    let dir = std::env::args()
        .nth(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| nav_fuzz::repo_root().join("fuzz/seeds"));
    for (target, _) in nav_fuzz::TARGETS {
        let d = dir.join(target);
        std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        for (name, data) in nav_fuzz::seeds::seeds(target) {
            std::fs::write(d.join(&name), data).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        println!("seeds {target}: {}", d.display());
    }
}
