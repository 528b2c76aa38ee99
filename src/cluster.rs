//! The processes of one training job, and the collective operations that keep their learners
//! in step.
//!
//! A program started by `mpirun -np K` (built with the `mpi` feature) is one of `K` *ranks*.
//! In a data-parallel run every rank steps its own share of the environments, and after each
//! rollout the ranks sum what the update needs from all of them (the gradients, the
//! statistics of the advantages and of the observations and rewards), so that every rank
//! applies the same optimiser step and the parameters stay identical. Rank 0 alone writes the
//! run folder and prints. A program not started by `mpirun`, or built without the feature, is
//! a cluster of one, on which every operation is the identity.
//!
//! The job's processes are the process-wide [`world`], which the command line sets up once
//! ([`set_world`]) before any training. A multi-seed command that gives each rank seeds of its
//! own trains each of them [`alone`]: the learners see a cluster of one.

use std::cell::Cell;
use std::sync::{Arc, OnceLock};

#[cfg(feature = "mpi")]
pub mod mpi;

/// What a learner needs of the processes of a job. Every rank makes the same calls in the same
/// order; each call returns once every rank has made it.
pub trait Collective: Send + Sync {
    /// This process's number, from 0.
    fn rank(&self) -> usize;
    /// The number of processes.
    fn size(&self) -> usize;
    /// Replaces every value by its sum over the ranks (the same on every rank).
    fn sum_f64(&self, values: &mut [f64]);
    /// The same for 32-bit values.
    fn sum_f32(&self, values: &mut [f32]);
    /// Replaces `bytes` on every rank by rank 0's.
    fn broadcast(&self, bytes: &mut Vec<u8>);
    /// Every rank's `bytes`, in rank order, on rank 0; nothing on the others.
    fn gather(&self, bytes: &[u8]) -> Vec<Vec<u8>>;
    /// Ends every process of the job with `code` (after this one's error was printed).
    fn abort(&self, code: i32) -> !;
}

/// A cluster of one: this process alone.
#[derive(Debug, Clone, Copy)]
struct Alone;

impl Collective for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn sum_f64(&self, _values: &mut [f64]) {}
    fn sum_f32(&self, _values: &mut [f32]) {}
    fn broadcast(&self, _bytes: &mut Vec<u8>) {}
    fn gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
        vec![bytes.to_vec()]
    }
    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }
}

/// A handle on the processes of a job (cheap to clone).
#[derive(Clone)]
pub struct Cluster(Arc<dyn Collective>);

impl std::fmt::Debug for Cluster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Cluster(rank {} of {})", self.rank(), self.size())
    }
}

impl Default for Cluster {
    fn default() -> Self {
        Self::single()
    }
}

impl Cluster {
    /// This process alone.
    pub fn single() -> Self {
        Self(Arc::new(Alone))
    }

    /// A cluster of the processes `collective` reaches.
    pub fn new(collective: impl Collective + 'static) -> Self {
        Self(Arc::new(collective))
    }

    /// This process's rank.
    pub fn rank(&self) -> usize {
        self.0.rank()
    }

    /// The number of processes.
    pub fn size(&self) -> usize {
        self.0.size()
    }

    /// Whether this process is rank 0, the one that writes and prints.
    pub fn is_root(&self) -> bool {
        self.rank() == 0
    }

    /// Whether there are other processes.
    pub fn is_distributed(&self) -> bool {
        self.size() > 1
    }

    /// See [`Collective::sum_f64`].
    pub fn sum_f64(&self, values: &mut [f64]) {
        if self.is_distributed() {
            self.0.sum_f64(values);
        }
    }

    /// See [`Collective::sum_f32`].
    pub fn sum_f32(&self, values: &mut [f32]) {
        if self.is_distributed() {
            self.0.sum_f32(values);
        }
    }

    /// Whether `flag` holds on any rank.
    pub fn any(&self, flag: bool) -> bool {
        let mut value = [f64::from(u8::from(flag))];
        self.sum_f64(&mut value);
        value[0] > 0.0
    }

    /// Returns once every rank has called it.
    pub fn wait_for_all(&self) {
        self.any(false);
    }

    /// Rank 0's `flag`, on every rank (for the decisions only rank 0 can make: it alone
    /// reads the run folder, records the episodes and evaluates).
    pub fn root_decides(&self, flag: bool) -> bool {
        self.any(self.is_root() && flag)
    }

    /// See [`Collective::broadcast`].
    pub fn broadcast(&self, bytes: &mut Vec<u8>) {
        if self.is_distributed() {
            self.0.broadcast(bytes);
        }
    }

    /// See [`Collective::gather`].
    pub fn gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
        match self.is_distributed() {
            true => self.0.gather(bytes),
            false => vec![bytes.to_vec()],
        }
    }

    /// See [`Collective::abort`].
    pub fn abort(&self, code: i32) -> ! {
        self.0.abort(code)
    }
}

/// Updates between two comparisons of the ranks' parameters in a data-parallel run.
pub const CHECKSUM_EVERY_UPDATES: u64 = 200;

static WORLD: OnceLock<Cluster> = OnceLock::new();

thread_local! {
    /// Set while this thread trains [`alone`].
    static ALONE: Cell<bool> = const { Cell::new(false) };
}

/// Makes `cluster` the process's [`world`]; the first call wins (later ones are ignored).
pub fn set_world(cluster: Cluster) {
    let _ = WORLD.set(cluster);
}

/// Every process of the job: the one [`set_world`] set, else this process alone.
pub fn world() -> Cluster {
    WORLD.get().cloned().unwrap_or_default()
}

/// The processes a learner on this thread trains with: the [`world`], or this process alone
/// inside [`alone`].
pub fn for_training() -> Cluster {
    match ALONE.get() {
        true => Cluster::single(),
        false => world(),
    }
}

/// Runs `f` with [`for_training`] giving this process alone, on this thread.
pub fn alone<T>(f: impl FnOnce() -> T) -> T {
    let before = ALONE.replace(true);
    let result = f();
    ALONE.set(before);
    result
}

/// How many ranks of the job run on this machine (the MPI launcher says: OpenMPI's
/// `OMPI_COMM_WORLD_LOCAL_SIZE`, MPICH's `MPI_LOCALNRANKS`), 1 outside a job: a multi-seed
/// command shares the machine's cores among them.
pub fn ranks_on_this_machine() -> usize {
    ["OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS"]
        .iter()
        .find_map(|name| std::env::var(name).ok()?.parse().ok())
        .unwrap_or(1)
        .max(1)
}

/// Standardises `values` in place, `(x - mean) / (std + 1e-8)`, with the mean and the
/// (population) standard deviation of every rank's values together; nothing changes where
/// there is at most one value in all. Two passes, as on one process: the sums, then the
/// squared deviations from the mean.
pub fn standardize(values: &mut [f64], cluster: &Cluster) {
    let mut sums = [values.len() as f64, values.iter().sum::<f64>()];
    cluster.sum_f64(&mut sums);
    let [n, total] = sums;
    if n <= 1.0 {
        return;
    }
    let mean = total / n;
    let mut squares = [values.iter().map(|a| (a - mean).powi(2)).sum::<f64>()];
    cluster.sum_f64(&mut squares);
    let std = (squares[0] / n).sqrt();
    values
        .iter_mut()
        .for_each(|a| *a = (*a - mean) / (std + 1e-8));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alone_every_collective_is_the_identity() {
        let cluster = Cluster::single();
        let mut values = [1.5, -2.0];
        cluster.sum_f64(&mut values);
        assert_eq!(values, [1.5, -2.0]);
        assert_eq!(cluster.gather(b"abc"), vec![b"abc".to_vec()]);
        assert!(cluster.any(true) && !cluster.any(false));
        assert!(cluster.is_root() && !cluster.is_distributed());
    }

    #[test]
    fn standardize_alone_matches_the_two_pass_formula() {
        let mut values = vec![1.0, 2.0, 4.0, 9.0];
        standardize(&mut values, &Cluster::single());
        let (mean, std) = (4.0, (38.0f64 / 4.0).sqrt());
        for (got, x) in values.iter().zip([1.0, 2.0, 4.0, 9.0]) {
            assert!((got - (x - mean) / (std + 1e-8)).abs() < 1e-15);
        }
        let mut one = vec![3.0];
        standardize(&mut one, &Cluster::single());
        assert_eq!(one, vec![3.0]);
    }

    #[test]
    fn alone_scopes_the_training_cluster_to_this_thread() {
        assert_eq!(alone(|| for_training().size()), 1);
        assert!(!ALONE.get());
    }
}
