//! `--nodes`: a profile of tract's optimised graphs, node by node.

use nav_pipeline::inference::Stage;
use nav_pipeline::manifest::Manifest;
use serde::Serialize;

/// Median time of one node of an optimised graph (`--nodes`).
#[derive(Debug, Clone, Serialize)]
pub struct NodeStat {
    /// Model file key in the manifest (rgb, depth, recurrent).
    pub stage: String,
    /// Node name.
    pub node: String,
    /// tract operator.
    pub op: String,
    /// For a matrix product: `m:… k:… n:… with [kernel]`; else tract's description, shortened.
    pub detail: String,
    /// Median over the profiled runs, µs.
    pub p50_us: f64,
    /// Share of the sum of the stage's node medians.
    pub share: f64,
}

/// The part of tract's description of a node that says what it computes: for a matrix product
/// `m:… k:… n:… with [kernel]`, else the first 80 characters.
fn node_detail(detail: &str) -> String {
    if let Some(i) = detail.find("Mult: ")
        && let Some(rest) = detail[i + 6..].split(" Ops:").next()
    {
        return rest.trim_end_matches(';').to_string();
    }
    detail.chars().take(80).collect()
}

/// Profiles each model of `manifest` node by node over `runs` runs (after 10 of warm-up), with
/// `matmul_threads` threads sharing each matrix product as in the pipeline, pinned to
/// `pool_cores` in turn (the caller may be pinned to one core, which unpinned workers would
/// inherit).
pub fn profile_nodes(
    manifest: &Manifest,
    runs: usize,
    matmul_threads: u32,
    pool_cores: &[usize],
) -> anyhow::Result<Vec<NodeStat>> {
    let pool = nav_pipeline::inference::matmul_pool(matmul_threads, pool_cores)?;
    let mut out = Vec::new();
    for key in ["rgb", "depth", "recurrent"] {
        let spec = manifest.files.get(key).ok_or_else(|| {
            anyhow::anyhow!("manifest {}: no `{key}` file", manifest.path.display())
        })?;
        let mut stage = Stage::load(key, manifest, spec)?;
        stage.set_executor(pool.clone());
        let nodes = stage.nodes()?;
        let slots = nodes.iter().map(|n| n.id + 1).max().unwrap_or(0);
        let mut times = vec![Vec::with_capacity(runs); slots];
        for _ in 0..10 {
            stage.run_profiled(&mut [])?;
        }
        for _ in 0..runs.max(1) {
            stage.run_profiled(&mut times)?;
        }
        let medians: Vec<(usize, f64)> = nodes
            .iter()
            .map(|n| {
                let v = &mut times[n.id];
                v.sort_by(f64::total_cmp);
                (n.id, v.get(v.len() / 2).copied().unwrap_or(0.0))
            })
            .collect();
        let sum: f64 = medians.iter().map(|(_, m)| m).sum::<f64>().max(1e-9);
        for (n, (_, m)) in nodes.iter().zip(medians) {
            out.push(NodeStat {
                stage: key.to_string(),
                node: n.name.clone(),
                op: n.op.clone(),
                detail: node_detail(&n.detail),
                p50_us: m,
                share: m / sum,
            });
        }
    }
    Ok(out)
}
