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
    let all = cluster.gather(&parameter_checksum(model)?.to_le_bytes());
    let differing: Vec<usize> = (1..all.len()).filter(|r| all[*r] != all[0]).collect();
    if cluster.any(!differing.is_empty()) {
        return Err(Error::Diverged {
            update,
            ranks: differing,
        });
    }
    Ok(())
}

/// A CRC-32C checksum of the bits of every parameter of `model`, in order.
fn parameter_checksum(model: &impl ActorCritic) -> Result<u32> {
    let mut bytes = Vec::new();
    for (_, var) in model.named_vars() {
        let values: Vec<f32> = var
            .as_tensor()
            .flatten_all()?
            .to_dtype(candle_core::DType::F32)?
            .to_vec1()?;
        bytes.extend(values.iter().flat_map(|v| v.to_bits().to_le_bytes()));
    }
    Ok(crc32c::crc32c(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::Collective;

    /// Rank 0 of a job of two whose other rank gathers `theirs` and adds nothing to sums.
    struct RankZeroOfTwo {
        theirs: Vec<u8>,
    }

    impl Collective for RankZeroOfTwo {
        fn rank(&self) -> usize {
            0
        }
        fn size(&self) -> usize {
            2
        }
        fn sum_f64(&self, _values: &mut [f64]) {}
        fn sum_f32(&self, _values: &mut [f32]) {}
        fn broadcast(&self, _bytes: &mut Vec<u8>) {}
        fn gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
            vec![bytes.to_vec(), self.theirs.clone()]
        }
        fn abort(&self, code: i32) -> ! {
            std::process::exit(code)
        }
    }

    fn model() -> crate::policy::MlpActorCritic {
        let config = crate::config::Config::preset("a2c").unwrap();
        let spec = crate::env::EnvSpec::pendulum_from(&config).unwrap();
        crate::run::pendulum::new_model(&spec.make(), &config).unwrap()
    }

    #[test]
    fn rank_zero_records_both_ranks_episodes_at_the_run_s_step_count() {
        let theirs: Vec<u8> = [(-7.5f64).to_le_bytes(), 40u64.to_le_bytes()].concat();
        let cluster = Cluster::new(RankZeroOfTwo { theirs });
        let mine = vec![FinishedEpisode {
            score: -3.0,
            collector_steps: 40,
        }];
        let all = gather_episodes(&cluster, mine);
        let got: Vec<(f64, u64)> = all.iter().map(|e| (e.score, e.collector_steps)).collect();
        assert_eq!(got, vec![(-3.0, 80), (-7.5, 80)]);
    }

    #[test]
    fn parameters_that_differ_between_ranks_stop_the_run_naming_the_rank() {
        let model = model();
        // The other rank's checksum is not this rank's: divergence, named.
        let cluster = Cluster::new(RankZeroOfTwo {
            theirs: 12345u32.to_le_bytes().to_vec(),
        });
        let e = check_parameters(&cluster, &model, CHECKSUM_EVERY_UPDATES).unwrap_err();
        assert!(matches!(&e, Error::Diverged { ranks, .. } if ranks == &vec![1]));
        assert!(
            e.to_string().contains("rank(s) [1] differ from rank 0's"),
            "{e}"
        );
        // Between two comparisons nothing is compared.
        assert!(check_parameters(&cluster, &model, CHECKSUM_EVERY_UPDATES + 1).is_ok());
        // The same parameters on both ranks: the other rank sends this one's checksum.
        let checksum = parameter_checksum(&model).unwrap();
        let same = Cluster::new(RankZeroOfTwo {
            theirs: checksum.to_le_bytes().to_vec(),
        });
        assert!(check_parameters(&same, &model, CHECKSUM_EVERY_UPDATES).is_ok());
    }
}
