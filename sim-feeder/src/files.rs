//! Files as the feeder writes and identifies them: whole or not at all, and by their sha256.

use std::path::Path;

use anyhow::Context;
use sha2::{Digest, Sha256};

/// sha256 of `bytes`, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// sha256 of a file's bytes, hex.
pub fn sha256_file(path: &std::path::Path) -> std::io::Result<String> {
    std::fs::read(path).map(|b| sha256_hex(&b))
}

/// Writes `path` through `path.partial` and a rename.
pub fn write_whole(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let partial = nav_recording::partial_path(path);
    std::fs::write(&partial, bytes).with_context(|| format!("writing {}", partial.display()))?;
    std::fs::rename(&partial, path).with_context(|| format!("writing {}", path.display()))
}
