//! Times one ONNX file through tract the way nav-node loads its models (concrete input shape,
//! `into_optimized`, `into_runnable`, one thread), on zero inputs: for comparing layer choices
//! before a network is trained (`models/layer_sweep.py` runs it next to onnxruntime).
//!
//! ```sh
//! cargo run --release -p nav-pipeline --example onnx_time -- FILE.onnx 1,3,140,202 [RUNS] [--nodes]
//! ```
//!
//! Prints one JSON object: `p50_us`, `p99_us` over RUNS runs (default 300) after 20 of warm-up,
//! and with `--nodes` the median of every node that takes at least 1 % of the run.

use std::time::Instant;

use tract_onnx::prelude::*;

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: onnx_time FILE.onnx SHAPE(e.g. 1,3,140,202) [RUNS] [--nodes] [--threads N]";
    let path = args.first().ok_or_else(|| anyhow::anyhow!(usage))?;
    let shape: Vec<usize> = args
        .get(1)
        .ok_or_else(|| anyhow::anyhow!(usage))?
        .split(',')
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("shape `{}`: {e}", args[1]))?;
    let runs: usize = match args.get(2).filter(|a| !a.starts_with("--")) {
        Some(r) => r.parse().map_err(|e| anyhow::anyhow!("runs `{r}`: {e}"))?,
        None => 300,
    };
    let nodes = args.iter().any(|a| a == "--nodes");
    let threads: usize = match args.iter().position(|a| a == "--threads") {
        Some(i) => {
            let v = args.get(i + 1).ok_or_else(|| anyhow::anyhow!(usage))?;
            v.parse()
                .map_err(|e| anyhow::anyhow!("--threads `{v}`: {e}"))?
        }
        None => 1,
    };
    if threads > 1 {
        tract_linalg::multithread::set_default_executor(
            tract_linalg::multithread::Executor::multithread(threads),
        );
    }
    let model = tract_onnx::onnx()
        .model_for_path(path)
        .map_err(|e| anyhow::anyhow!("{path}: {e:#}"))?
        .with_input_fact(0, f32::fact(&shape).into())?
        .into_optimized()?;
    let names: Vec<(usize, String, String)> = model
        .eval_order()?
        .into_iter()
        .map(|id| {
            let n = model.node(id);
            (id, n.name.clone(), n.op().name().to_string())
        })
        .collect();
    let plan = model.into_runnable()?;
    let mut state = plan.spawn()?;
    let input: TValue = Tensor::zero::<f32>(&shape)?.into();
    let mut per_node =
        vec![Vec::with_capacity(runs); names.iter().map(|n| n.0 + 1).max().unwrap_or(0)];
    let mut totals = Vec::with_capacity(runs);
    for i in 0..runs + 20 {
        let t0 = Instant::now();
        if nodes && i >= 20 {
            state.run_plan_with_eval(tvec![input.clone()], |ctx, st, node, inp| {
                let t = Instant::now();
                let r = tract_onnx::tract_core::plan::eval(ctx, st, node, inp);
                per_node[node.id].push(t.elapsed().as_secs_f64() * 1e6);
                r
            })?;
        } else {
            state.run(tvec![input.clone()])?;
        }
        if i >= 20 {
            totals.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    let p50 = percentile(&mut totals, 0.5);
    let p99 = percentile(&mut totals, 0.99);
    let mut out = serde_json::json!({ "file": path, "runs": runs, "p50_us": p50, "p99_us": p99 });
    if nodes {
        let list: Vec<_> = names
            .iter()
            .filter_map(|(id, name, op)| {
                let v = &mut per_node[*id];
                if v.is_empty() {
                    return None;
                }
                let m = percentile(v, 0.5);
                (m >= 0.01 * p50)
                    .then(|| serde_json::json!({ "node": name, "op": op, "p50_us": m }))
            })
            .collect();
        out["nodes"] = serde_json::Value::Array(list);
    }
    println!("{out}");
    Ok(())
}
