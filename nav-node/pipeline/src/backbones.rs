//! The two backbones, in sequence on the calling thread or in parallel on a second, persistent
//! thread (the depth backbone there, the RGB one on the caller). Each backbone runs the same
//! code on the same inputs either way, so results are bit-identical for 1 and 2 threads.
//!
//! The hand-over uses bounded channels of unit messages and a mutex around the depth stage:
//! nothing is allocated per frame.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::inference::{ModelError, Stage, pin_current_thread};

struct DepthSide {
    stage: Stage,
    out: Vec<f32>,
    result: Result<u32, ModelError>,
}

/// RGB and depth backbones.
pub struct Backbones {
    rgb: Stage,
    depth: Arc<Mutex<DepthSide>>,
    rgb_len: usize,
    worker: Option<Worker>,
}

struct Worker {
    go: SyncSender<bool>,
    done: Receiver<()>,
    handle: Option<JoinHandle<()>>,
}

impl Drop for Backbones {
    fn drop(&mut self) {
        if let Some(w) = &mut self.worker {
            let _ = w.go.send(false);
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

impl Backbones {
    /// Backbones from their stages; `parallel` starts the second thread, pinned to
    /// `pin_cores[1]` when given (the caller pins itself to `pin_cores[0]`).
    pub fn new(
        rgb: Stage,
        depth: Stage,
        parallel: bool,
        pin_cores: &[usize],
    ) -> Result<Self, std::io::Error> {
        let rgb_len = rgb.output_lens()[0];
        let depth_len = depth.output_lens()[0];
        let side = Arc::new(Mutex::new(DepthSide {
            stage: depth,
            out: vec![0.0; depth_len],
            result: Ok(0),
        }));
        let worker = if parallel {
            let (go_tx, go_rx) = sync_channel::<bool>(1);
            let (done_tx, done_rx) = sync_channel::<()>(1);
            let shared = side.clone();
            let pin = pin_cores.get(1).copied();
            let handle = std::thread::Builder::new()
                .name("nav-depth".into())
                .spawn(move || {
                    if let Some(core) = pin
                        && !pin_current_thread(core)
                    {
                        tracing::warn!(core, "could not pin the depth backbone thread");
                    }
                    while let Ok(true) = go_rx.recv() {
                        {
                            let mut s = shared.lock().expect("depth side lock");
                            let t = Instant::now();
                            let DepthSide { stage, out, result } = &mut *s;
                            *result = depth_backbone(stage, out).map(|_| elapsed_us(t));
                        }
                        if done_tx.send(()).is_err() {
                            return;
                        }
                    }
                })?;
            Some(Worker {
                go: go_tx,
                done: done_rx,
                handle: Some(handle),
            })
        } else {
            None
        };
        Ok(Self {
            rgb,
            depth: side,
            rgb_len,
            worker,
        })
    }

    /// The RGB backbone's input tensor.
    pub fn rgb_input(&mut self) -> &mut [f32] {
        self.rgb.input_mut(0)
    }

    /// Writes the depth backbone's input tensor through `f` (under the lock; the worker is idle
    /// between frames, so this never waits).
    pub fn with_depth_input<R>(&mut self, f: impl FnOnce(&mut [f32]) -> R) -> R {
        let mut side = self.depth.lock().expect("depth side lock");
        f(side.stage.input_mut(0))
    }

    /// Runs both backbones; `features` receives [rgb features, depth features]. Returns the
    /// backbones' times, µs.
    pub fn run(&mut self, features: &mut [f32]) -> Result<(u32, u32), ModelError> {
        let (rgb_out, depth_out) = features.split_at_mut(self.rgb_len);
        if let Some(w) = &self.worker {
            w.go.send(true).expect("depth backbone thread alive");
            let t = Instant::now();
            let rgb_res = rgb_backbone(&mut self.rgb, rgb_out);
            let rgb_us = elapsed_us(t);
            w.done.recv().expect("depth backbone thread alive");
            rgb_res?;
            let mut s = self.depth.lock().expect("depth side lock");
            let depth_us = std::mem::replace(&mut s.result, Ok(0))?;
            depth_out.copy_from_slice(&s.out);
            Ok((rgb_us, depth_us))
        } else {
            let t = Instant::now();
            rgb_backbone(&mut self.rgb, rgb_out)?;
            let rgb_us = elapsed_us(t);
            let mut s = self.depth.lock().expect("depth side lock");
            let t = Instant::now();
            let DepthSide { stage, out, .. } = &mut *s;
            depth_backbone(stage, out)?;
            depth_out.copy_from_slice(out);
            Ok((rgb_us, elapsed_us(t)))
        }
    }
}

// One named function per stage, never inlined, so that profilers (deploy/instructions.sh) can
// attribute instructions to it. With the same body the compiler would fold the two into one
// symbol (all of both counted as `rgb_backbone`, none as `depth_backbone`); the marker value,
// different in each, keeps them apart at the cost of one store.
#[inline(never)]
fn rgb_backbone(stage: &mut Stage, out: &mut [f32]) -> Result<(), ModelError> {
    std::hint::black_box(1u8);
    stage.run(&mut [out])
}

#[inline(never)]
fn depth_backbone(stage: &mut Stage, out: &mut [f32]) -> Result<(), ModelError> {
    std::hint::black_box(2u8);
    stage.run(&mut [out])
}

fn elapsed_us(t: Instant) -> u32 {
    t.elapsed().as_micros().min(u32::MAX as u128) as u32
}
