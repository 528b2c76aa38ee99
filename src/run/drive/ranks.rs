//! What the on-policy driver does beside the learner in a data-parallel run (see
//! [`crate::cluster`]): rank 0 records every rank's episodes (and so decides when to stop),
//! rank 0's checkpoints hold every rank's collector, and the ranks compare their parameters
//! every [`CHECKSUM_EVERY_UPDATES`] updates. On one process each of these is what the driver
//! would do alone.

use super::{CollectorState, FinishedEpisode};
use crate::cluster::{Cluster, CHECKSUM_EVERY_UPDATES};
use crate::error::{Error, Result};
use crate::policy::ActorCritic;

/// Every rank's episodes of this update, on rank 0 (none on the others), in rank order, each
/// with the run's step count when it ended: `K` ranks collect in lockstep, so the run had
/// taken `K` times the steps of the rank's own collector.
pub(crate) fn gather_episodes(
    cluster: &Cluster,
    finished: Vec<FinishedEpisode>,
) -> Vec<FinishedEpisode> {
    if !cluster.is_distributed() {
        return finished;
    }
    let mut bytes = Vec::with_capacity(16 * finished.len());
    for episode in &finished {
        bytes.extend(episode.score.to_le_bytes());
        bytes.extend(episode.collector_steps.to_le_bytes());
    }
    let ranks = cluster.size() as u64;
    let word = |chunk: &[u8]| <[u8; 8]>::try_from(chunk).expect("8 bytes");
    cluster
        .gather(&bytes)
        .iter()
        .flat_map(|rank| rank.chunks_exact(16))
        .map(|record| FinishedEpisode {
            score: f64::from_le_bytes(word(&record[..8])),
            collector_steps: u64::from_le_bytes(word(&record[8..])) * ranks,
        })
        .collect()
}

/// The collector states of ranks 1 to `K - 1`, on rank 0, for its resume point; empty on the
/// other ranks and alone. `None` where some rank's environments cannot be saved.
pub(crate) fn gather_collectors(
    cluster: &Cluster,
    own: Option<&CollectorState>,
) -> Option<Vec<CollectorState>> {
    if !cluster.is_distributed() {
        return own.map(|_| Vec::new());
    }
    let json = own.map_or_else(Vec::new, |state| {
        serde_json::to_vec(state).expect("a collector state serialises")
    });
    let all = cluster.gather(&json);
    if !cluster.is_root() {
        return own.map(|_| Vec::new());
    }
    all[1..]
        .iter()
        .map(|bytes| serde_json::from_slice(bytes).ok())
        .collect()
}

/// After update `update` (from 1), every [`CHECKSUM_EVERY_UPDATES`]: compares every rank's
/// parameters with rank 0's by a checksum of their bits, and stops the run on every rank if
/// one differs.
pub(crate) fn check_parameters(
    cluster: &Cluster,
    model: &impl ActorCritic,
    update: u64,
) -> Result<()> {
    if !cluster.is_distributed() || !update.is_multiple_of(CHECKSUM_EVERY_UPDATES) {
        return Ok(());
    }
    let mut checksum = 0u32;
    for (_, var) in model.named_vars() {
        let values: Vec<f32> = var
            .as_tensor()
            .flatten_all()?
            .to_dtype(candle_core::DType::F32)?
            .to_vec1()?;
        for v in values {
            checksum = crc32c::crc32c_append(checksum, &v.to_bits().to_le_bytes());
        }
    }
    let all = cluster.gather(&checksum.to_le_bytes());
    let differing: Vec<usize> = (1..all.len()).filter(|r| all[*r] != all[0]).collect();
    if cluster.any(!differing.is_empty()) {
        return Err(Error::Diverged {
            update,
            ranks: differing,
        });
    }
    Ok(())
}
