//! The prefetching loader of batches.

use std::sync::mpsc::{Receiver, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use burn::prelude::Device;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::batcher::{Batcher, ShapeViewBatch, ShapeViewBatcher};
use super::dataset::{ShapeViewDataset, ShapeViewItem};
use crate::data::key::derive_seed;
use crate::data::{Category, ShapeKey, Skipped};
use crate::{Error, Result};

const SHUFFLE_SALT: u64 = 0x5f1e_c0de;

/// How a [`ShapeViewLoader`] walks its dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoaderConfig {
    /// Items per batch (at least 1).
    pub batch_size: usize,
    /// Reshuffle every epoch (seeded by `seed` and the epoch); otherwise dataset order.
    pub shuffle: bool,
    /// Seeds the shuffle.
    pub seed: u64,
    /// Leave out a last batch smaller than `batch_size`.
    pub drop_last: bool,
    /// Batches loaded ahead of the consumer (memory is bounded by `prefetch + 1` batches).
    pub prefetch: usize,
}

impl Default for LoaderConfig {
    /// Batch 16 (DeformNet's), shuffled with seed 0, all items, 2 batches ahead.
    fn default() -> Self {
        LoaderConfig { batch_size: 16, shuffle: true, seed: 0, drop_last: false, prefetch: 2 }
    }
}

/// Streams batches of a [`ShapeViewDataset`]: a background thread loads the next batches
/// (the items of a batch in parallel on rayon's pool) while the caller trains on the
/// current one. Deterministic: the order, views and templates depend only on the seeds and
/// the epoch, not on thread timing.
pub struct ShapeViewLoader {
    dataset: Arc<ShapeViewDataset>,
    config: LoaderConfig,
    failures: Arc<Mutex<Vec<Skipped>>>,
}

impl ShapeViewLoader {
    /// A loader of `dataset`; an error if `batch_size` is 0.
    pub fn new(dataset: Arc<ShapeViewDataset>, config: LoaderConfig) -> Result<Self> {
        if config.batch_size == 0 {
            return Err(Error::InvalidArgument("batch size must be at least 1".into()));
        }
        Ok(ShapeViewLoader { dataset, config, failures: Arc::new(Mutex::new(Vec::new())) })
    }

    /// The dataset.
    pub fn dataset(&self) -> &ShapeViewDataset {
        &self.dataset
    }

    /// Batches per epoch.
    pub fn num_batches(&self) -> usize {
        let (n, b) = (self.dataset.len(), self.config.batch_size);
        if self.config.drop_last { n / b } else { n.div_ceil(b) }
    }

    /// The item order of `epoch`.
    pub fn order(&self, epoch: u64) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.dataset.len()).collect();
        if self.config.shuffle {
            let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(&[self.config.seed, epoch, SHUFFLE_SALT]));
            order.shuffle(&mut rng);
        }
        order
    }

    /// Items that failed to load so far (left out of their batch, with the reason).
    pub fn failures(&self) -> Vec<Skipped> {
        self.failures.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The batches of `epoch`, as tensors on `device`. An item that fails to load is left
    /// out of its batch (warned and recorded in [`failures`](Self::failures)); a batch
    /// whose every item fails is an `Err`.
    pub fn epoch(&self, epoch: u64, device: &Device) -> EpochBatches {
        self.epoch_from(epoch, 0, device)
    }

    /// The batches of `epoch` from batch `first` on (a resumed run's place in its epoch);
    /// the earlier batches are not loaded.
    pub fn epoch_from(&self, epoch: u64, first: usize, device: &Device) -> EpochBatches {
        let order = self.order(epoch);
        let b = self.config.batch_size;
        let mut chunks: Vec<Vec<usize>> = order.chunks(b).map(<[usize]>::to_vec).collect();
        if self.config.drop_last && chunks.last().is_some_and(|c| c.len() < b) {
            chunks.pop();
        }
        chunks.drain(..first.min(chunks.len()));
        let (tx, rx) = sync_channel(self.config.prefetch.max(1));
        let dataset = Arc::clone(&self.dataset);
        let failures = Arc::clone(&self.failures);
        let handle = std::thread::spawn(move || {
            for chunk in chunks {
                let batch = load_items(&dataset, &chunk, epoch, &failures);
                if tx.send(batch).is_err() {
                    return; // the consumer went away
                }
            }
        });
        EpochBatches { rx: Some(rx), handle: Some(handle), device: device.clone() }
    }
}

fn load_items(
    dataset: &ShapeViewDataset,
    chunk: &[usize],
    epoch: u64,
    failures: &Mutex<Vec<Skipped>>,
) -> Result<Vec<ShapeViewItem>> {
    let loaded: Vec<(usize, Result<ShapeViewItem>)> = chunk.par_iter().map(|&i| (i, dataset.get(i, epoch))).collect();
    let mut items = Vec::with_capacity(loaded.len());
    let mut last_error = None;
    for (i, r) in loaded {
        match r {
            Ok(item) => items.push(item),
            Err(e) => {
                let key = dataset.key(i).cloned().unwrap_or_else(|| ShapeKey::new(Category::Airplane, format!("#{i}")));
                let s = Skipped::new(key, e.to_string());
                dataset.progress().warn(&format!("left out of the batch: {s}"));
                failures.lock().unwrap_or_else(|p| p.into_inner()).push(s);
                last_error = Some(e);
            }
        }
    }
    match (items.is_empty(), last_error) {
        (true, Some(e)) => Err(e),
        _ => Ok(items),
    }
}

/// Iterator over one epoch's batches (see [`ShapeViewLoader::epoch`]).
pub struct EpochBatches {
    rx: Option<Receiver<Result<Vec<ShapeViewItem>>>>,
    handle: Option<JoinHandle<()>>,
    device: Device,
}

impl Iterator for EpochBatches {
    type Item = Result<ShapeViewBatch>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.rx.as_ref()?.recv() {
            Ok(items) => Some(items.and_then(|items| ShapeViewBatcher.batch(items, &self.device))),
            Err(_) => {
                // The producer is done; say so if it died instead of finishing the epoch.
                self.rx = None;
                let panicked = self.handle.take().is_some_and(|h| h.join().is_err());
                panicked.then(|| Err(Error::InvalidArgument("the batch loading thread panicked".into())))
            }
        }
    }
}

impl Drop for EpochBatches {
    fn drop(&mut self) {
        // Closing the channel makes the producer stop after the batch it is loading.
        self.rx.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
