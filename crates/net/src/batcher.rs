//! The producer thread: draws frames, builds examples and their input pyramids on CPU threads
//! while the model trains, and packs them into batches up to a point budget (ref §4.2: the
//! reference packs frames until `batch_limit` points). A bounded channel keeps it a few
//! batches ahead.
//!
//! Each batch carries the sampler state from which the *next* batch is drawn, so a checkpoint
//! taken after batch k resumes with batch k + 1 exactly, whatever the producer had prepared.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use foresee_io::ply::PlyReader;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::NetConfig;
use crate::data::{DataConfig, DataResult, Example, RootIndex, build_example};
use crate::pyramid::InputPyramid;
use crate::sampler::{Sampler, SamplerState};

/// A training batch.
#[derive(Debug)]
pub struct Batch {
    /// The network input.
    pub pyramid: InputPyramid,
    /// Level-0 labels of all clouds, stacked.
    pub labels_3d: Vec<u8>,
    /// Label tensors `[B, n_past + 1 + T, 3, H, W]`, stacked.
    pub sogm: Vec<f32>,
    /// `session/stamp` of each example.
    pub frames: Vec<String>,
    /// The sampler state to resume from after this batch.
    pub next_state: SamplerState,
}

/// Batch packing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BatchLimits {
    /// Most level-0 points per batch (a lone larger example still makes a batch of 1).
    pub max_points: usize,
    /// Most examples per batch.
    pub max_frames: usize,
}

/// The running producer; dropping it stops the thread at its next send.
#[derive(Debug)]
pub struct Producer {
    rx: Receiver<DataResult<Batch>>,
    handle: Option<JoinHandle<()>>,
}

impl Producer {
    /// Starts the thread from `sampler`'s current state.
    pub fn spawn(
        roots: Arc<Vec<RootIndex>>,
        sampler: Sampler,
        data: DataConfig,
        net: NetConfig,
        limits: BatchLimits,
        prefetch: usize,
    ) -> Self {
        let (tx, rx) = sync_channel(prefetch.max(1));
        let handle = std::thread::Builder::new()
            .name("sogm-batches".into())
            .spawn(move || produce(&roots, sampler, &data, &net, limits, &tx))
            .ok();
        Self { rx, handle }
    }

    /// The next batch (blocks); an error when the thread failed or ended.
    pub fn next_batch(&self) -> DataResult<Batch> {
        self.rx.recv().unwrap_or_else(|_| {
            Err(crate::data::DataError::NoFrames { what: "the batch producer".into(), reason: "thread ended".into() })
        })
    }
}

impl Drop for Producer {
    fn drop(&mut self) {
        // Unblock the thread (its send fails once the receiver is gone), then join it.
        let (_tx, rx) = sync_channel(1);
        drop(std::mem::replace(&mut self.rx, rx));
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn example_of(
    roots: &[RootIndex],
    sampler: &mut Sampler,
    data: &DataConfig,
    net: &NetConfig,
    reader: &mut PlyReader,
) -> DataResult<Example> {
    let d = sampler.draw();
    let root = &roots[d.root];
    let fr = root.frames[d.frame];
    let mut rng = ChaCha8Rng::seed_from_u64(d.seed);
    build_example(&root.sessions[fr.session], fr.frame, data, net, Some(&mut rng), true, reader)
}

fn produce(
    roots: &[RootIndex],
    mut sampler: Sampler,
    data: &DataConfig,
    net: &NetConfig,
    limits: BatchLimits,
    tx: &SyncSender<DataResult<Batch>>,
) {
    let mut reader = PlyReader::new();
    let mut pending: Option<(Example, SamplerState)> = None;
    loop {
        let mut batch: Vec<Example> = Vec::new();
        let mut points = 0;
        let next_state = loop {
            let (ex, before) = match pending.take() {
                Some(p) => p,
                None => {
                    let before = sampler.state.clone();
                    match example_of(roots, &mut sampler, data, net, &mut reader) {
                        Ok(ex) => (ex, before),
                        Err(e) => {
                            let _ = tx.send(Err(e));
                            return;
                        }
                    }
                }
            };
            let n = ex.cloud.points.len();
            if !batch.is_empty() && (points + n > limits.max_points || batch.len() >= limits.max_frames) {
                pending = Some((ex, before.clone()));
                break before;
            }
            points += n;
            batch.push(ex);
        };
        let clouds: Vec<_> = batch.iter().map(|e| e.cloud.clone()).collect();
        let out = InputPyramid::build(&clouds, net).map_err(Into::into).map(|pyramid| Batch {
            pyramid,
            labels_3d: batch.iter().flat_map(|e| e.cloud.labels.iter().copied()).collect(),
            sogm: batch.iter().flat_map(|e| e.sogm.iter().copied()).collect(),
            frames: batch.iter().map(|e| e.name.clone()).collect(),
            next_state,
        });
        let failed = out.is_err();
        if tx.send(out).is_err() || failed {
            return;
        }
    }
}
