//! The three ONNX stages through tract: loaded once with concrete shapes, optimised, warmed up,
//! then only run.
//!
//! Each stage owns its input tensors behind `Arc`s and hands tract clones of them: once a run is
//! over tract has dropped its clones, so the next frame writes into the same memory (no
//! allocation by the node; tract's own per-run allocations remain, counted in the tests).

use std::path::Path;
use std::sync::Arc;

use tract_linalg::multithread::{Executor, multithread_tract_scope};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use crate::manifest::{FileSpec, Manifest};

/// tract's error, kept as the source of ours.
pub type TractSource = Box<dyn std::error::Error + Send + Sync>;

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Loading, typing or optimising failed.
    #[error("model {path}: tract cannot load it")]
    Load {
        /// File.
        path: String,
        /// tract's error.
        #[source]
        source: TractSource,
    },
    /// The ONNX file's interface differs from the manifest.
    #[error("model {path}: {message}")]
    Interface {
        /// File.
        path: String,
        /// What differs.
        message: String,
    },
    /// A run failed.
    #[error("model {stage}: run failed")]
    Run {
        /// Stage.
        stage: &'static str,
        /// tract's error.
        #[source]
        source: TractSource,
    },
}

/// One optimised ONNX model with its reusable state and input tensors.
pub struct Stage {
    name: &'static str,
    state: TypedSimpleState,
    inputs: Vec<Arc<Tensor>>,
    output_lens: Vec<usize>,
    executor: Executor,
}

impl std::fmt::Debug for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stage")
            .field("name", &self.name)
            .field("inputs", &self.inputs.len())
            .finish()
    }
}

impl Stage {
    /// Loads `spec` (relative to the manifest) with the manifest's concrete input shapes.
    pub fn load(
        name: &'static str,
        manifest: &Manifest,
        spec: &FileSpec,
    ) -> Result<Self, ModelError> {
        let path = manifest.resolve(&spec.file);
        let p = path.display().to_string();
        let err = |e: TractError| ModelError::Load {
            path: p.clone(),
            source: e.into(),
        };
        let mut model = tract_onnx::onnx().model_for_path(&path).map_err(err)?;
        let declared = model.input_outlets().map_err(err)?.len();
        if declared != spec.inputs.len() {
            return Err(ModelError::Interface {
                path: p,
                message: format!("has {declared} inputs, the manifest {}", spec.inputs.len()),
            });
        }
        for (i, t) in spec.inputs.iter().enumerate() {
            let onnx_name = &model.node(model.input_outlets().map_err(err)?[i].node).name;
            if onnx_name != &t.name {
                return Err(ModelError::Interface {
                    path: p,
                    message: format!("input {i} is `{onnx_name}`, the manifest says `{}`", t.name),
                });
            }
            // the manifest's shape replaces the file's: they must agree where the file is
            // concrete (a symbolic batch is fine), or the model would run on a shape it was
            // not exported for
            let fact = model.input_fact(i).map_err(err)?;
            if !fact.shape.is_open() {
                let declared: Vec<Option<i64>> = fact
                    .shape
                    .dims()
                    .map(|d| d.concretize().and_then(|d| d.to_i64().ok()))
                    .collect();
                let agrees = declared.len() == t.shape.len()
                    && declared
                        .iter()
                        .zip(&t.shape)
                        .all(|(d, &m)| d.is_none_or(|d| d == m as i64));
                if !agrees {
                    let shown: Vec<String> = declared
                        .iter()
                        .map(|d| d.map_or_else(|| "?".to_owned(), |d| d.to_string()))
                        .collect();
                    return Err(ModelError::Interface {
                        path: p,
                        message: format!(
                            "input `{}` is declared [{}] in the file, the manifest says {:?}",
                            t.name,
                            shown.join(", "),
                            t.shape
                        ),
                    });
                }
            }
            model = model
                .with_input_fact(i, f32::fact(&t.shape).into())
                .map_err(err)?;
        }
        let typed = model.into_optimized().map_err(err)?;
        for (i, t) in spec.outputs.iter().enumerate() {
            let fact = typed.output_fact(i).map_err(err)?;
            let shape: Option<Vec<usize>> = fact.shape.as_concrete().map(|s| s.to_vec());
            if shape.as_deref() != Some(&t.shape[..]) {
                return Err(ModelError::Interface {
                    path: p,
                    message: format!(
                        "output `{}` has shape {:?}, the manifest says {:?}",
                        t.name, fact.shape, t.shape
                    ),
                });
            }
        }
        let plan = typed.into_runnable().map_err(err)?;
        let state = plan.spawn().map_err(err)?;
        let inputs = spec
            .inputs
            .iter()
            .map(|t| Arc::new(Tensor::zero::<f32>(&t.shape).expect("f32 tensor")))
            .collect();
        Ok(Self {
            name,
            state,
            inputs,
            output_lens: spec
                .outputs
                .iter()
                .map(|t| t.shape.iter().product())
                .collect(),
            executor: Executor::SingleThread,
        })
    }

    /// Runs this stage's matrix products on `executor` (see [`matmul_pool`]); the default is
    /// the calling thread alone.
    pub fn set_executor(&mut self, executor: Executor) {
        self.executor = executor;
    }

    /// Writable view of input `i` for the next run (tract has released it after the last run;
    /// were it still shared, `make_mut` would copy rather than write under tract's feet).
    pub fn input_mut(&mut self, i: usize) -> &mut [f32] {
        Arc::make_mut(&mut self.inputs[i])
            .to_plain_array_view_mut::<f32>()
            .expect("f32 tensor")
            .into_slice()
            .expect("contiguous tensor")
    }

    /// Runs once; `out` receives each output's values in order.
    pub fn run(&mut self, out: &mut [&mut [f32]]) -> Result<(), ModelError> {
        let inputs: TVec<TValue> = self
            .inputs
            .iter()
            .map(|t| TValue::from_const(t.clone()))
            .collect();
        let res = multithread_tract_scope(self.executor.clone(), || self.state.run(inputs))
            .map_err(|e| self.run_err(e))?;
        for ((o, dst), &len) in res.iter().zip(out.iter_mut()).zip(&self.output_lens) {
            let view = o
                .to_plain_array_view::<f32>()
                .map_err(|e| ModelError::Run {
                    stage: self.name,
                    source: e.into(),
                })?;
            let src = view.as_slice().expect("contiguous output");
            debug_assert_eq!(src.len(), len);
            dst[..len].copy_from_slice(src);
        }
        Ok(())
    }

    fn run_err(&self, e: TractError) -> ModelError {
        ModelError::Run {
            stage: self.name,
            source: e.into(),
        }
    }

    /// Element counts of the outputs.
    pub fn output_lens(&self) -> &[usize] {
        &self.output_lens
    }

    /// The optimised graph's nodes in evaluation order: id, name, operator and tract's
    /// description of it (for a matrix product: m, k, n and the kernel it runs).
    pub fn nodes(&self) -> Result<Vec<NodeInfo>, ModelError> {
        let model = self.state.model();
        let order = model.eval_order().map_err(|e| self.run_err(e))?;
        Ok(order
            .into_iter()
            .map(|id| {
                let n = model.node(id);
                NodeInfo {
                    id,
                    name: n.name.clone(),
                    op: n.op().name().to_string(),
                    detail: n.op().info().unwrap_or_default().join("; "),
                }
            })
            .collect())
    }

    /// Runs once on the current inputs (outputs discarded) and adds each node's evaluation time,
    /// µs, to `times[node id]`: a profile for `nav-node bench --nodes`, never used in flight.
    pub fn run_profiled(&mut self, times: &mut [Vec<f64>]) -> Result<(), ModelError> {
        let inputs: TVec<TValue> = self
            .inputs
            .iter()
            .map(|t| TValue::from_const(t.clone()))
            .collect();
        let state = &mut self.state;
        multithread_tract_scope(self.executor.clone(), || {
            state.run_plan_with_eval(inputs, |ctx, state, node, input| {
                let t0 = std::time::Instant::now();
                let r = tract_onnx::tract_core::plan::eval(ctx, state, node, input);
                if let Some(v) = times.get_mut(node.id) {
                    v.push(t0.elapsed().as_secs_f64() * 1e6);
                }
                r
            })
        })
        .map_err(|e| ModelError::Run {
            stage: self.name,
            source: e.into(),
        })?;
        Ok(())
    }
}

/// A node of an optimised graph (see [`Stage::nodes`]).
#[derive(Debug, Clone)]
pub struct NodeInfo {
    /// Id in the optimised graph.
    pub id: usize,
    /// Name (from the ONNX node it came from).
    pub name: String,
    /// tract operator.
    pub op: String,
    /// tract's description of the operator.
    pub detail: String,
}

/// The flight model's three stages.
#[derive(Debug)]
pub struct Models {
    /// RGB backbone.
    pub rgb: Stage,
    /// Depth backbone.
    pub depth: Stage,
    /// Recurrent step.
    pub recurrent: Stage,
}

impl Models {
    /// Loads every stage named by `manifest` (files are expected verified).
    pub fn load(manifest: &Manifest) -> Result<Self, ModelError> {
        Ok(Self {
            rgb: Stage::load("rgb", manifest, &manifest.files["rgb"])?,
            depth: Stage::load("depth", manifest, &manifest.files["depth"])?,
            recurrent: Stage::load("recurrent", manifest, &manifest.files["recurrent"])?,
        })
    }
}

/// A pool of `threads` threads that share each matrix product of the stages given it
/// ([`Stage::set_executor`]; `[threads] matmul`), or the calling thread alone for 1. tract
/// splits a product into whole output tiles, each computed by one thread in the same order as
/// on one thread, so the outputs are bit-identical for any number of threads. Worker `i` is
/// pinned to `pin_cores[i % len]` when cores are given; the workers inherit the creating
/// thread's scheduling policy (SCHED_FIFO when the node set it before building the pipeline).
pub fn matmul_pool(threads: u32, pin_cores: &[usize]) -> Result<Executor, std::io::Error> {
    if threads <= 1 {
        return Ok(Executor::SingleThread);
    }
    let cores = pin_cores.to_vec();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads as usize)
        .thread_name(|i| format!("nav-matmul-{i}"))
        .start_handler(move |i| {
            if !cores.is_empty() {
                let core = cores[i % cores.len()];
                if !pin_current_thread(core) {
                    tracing::warn!(core, "could not pin a matrix-product thread");
                }
            }
        })
        .build()
        .map_err(std::io::Error::other)?;
    Ok(Executor::MultiThread(Arc::new(pool)))
}

/// Loads a single ONNX file for tests and tools.
pub fn load_path(path: &Path) -> TractResult<TypedModel> {
    tract_onnx::onnx().model_for_path(path)?.into_optimized()
}

/// Pins the calling thread to `core`; false when the OS refused.
pub fn pin_current_thread(core: usize) -> bool {
    core_affinity::set_for_current(core_affinity::CoreId { id: core })
}
