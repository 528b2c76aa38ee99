//! The ranks of an `mpirun` job, through rsmpi (the `mpi` crate) over the system's MPI
//! library (OpenMPI: Debian's `libopenmpi-dev`). Built with the cargo feature `mpi`.

use super::{Cluster, Collective};
use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives, Destination, Root, Source};
use mpi::Threading;
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Whether this process was started by an MPI launcher (`mpirun`, `mpiexec`, `srun`), which
/// sets one of these variables; outside one, the program never initialises MPI.
pub fn launched_by_mpirun() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .any(|name| std::env::var_os(name).is_some())
}

/// Initialises MPI when the process was started by `mpirun` and returns the job's cluster
/// with the universe, which must live until the program ends (dropping it finalises MPI).
/// Returns `None` outside `mpirun`.
pub fn init() -> Option<(Cluster, mpi::environment::Universe)> {
    if !launched_by_mpirun() {
        return None;
    }
    // Serialized: any thread may call MPI, never two at once (the mutex below sees to it).
    let (universe, _) = mpi::initialize_with_threading(Threading::Serialized)?;
    let world = MpiWorld {
        rank: universe.world().rank() as usize,
        size: universe.world().size() as usize,
        comm: Mutex::new(universe.world()),
    };
    Some((Cluster::new(world), universe))
}

/// `MPI_COMM_WORLD` behind a mutex.
struct MpiWorld {
    rank: usize,
    size: usize,
    comm: Mutex<SimpleCommunicator>,
}

// SAFETY: the communicator is a handle that MPI lets any thread use when MPI was initialised
// with `Threading::Serialized`, as `init` does, provided no two threads call at once: every
// use goes through the mutex.
unsafe impl Send for MpiWorld {}
// SAFETY: as above; shared references reach the communicator only through the mutex.
unsafe impl Sync for MpiWorld {}

impl MpiWorld {
    fn comm(&self) -> MutexGuard<'_, SimpleCommunicator> {
        self.comm.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Collective for MpiWorld {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn sum_f64(&self, values: &mut [f64]) {
        let send = values.to_vec();
        self.comm()
            .all_reduce_into(&send[..], values, SystemOperation::sum());
    }

    fn sum_f32(&self, values: &mut [f32]) {
        let send = values.to_vec();
        self.comm()
            .all_reduce_into(&send[..], values, SystemOperation::sum());
    }

    fn broadcast(&self, bytes: &mut Vec<u8>) {
        let comm = self.comm();
        let root = comm.process_at_rank(0);
        let mut len = bytes.len() as u64;
        root.broadcast_into(&mut len);
        bytes.resize(len as usize, 0);
        // Every rank knows the length now; MPI refuses an empty buffer.
        if len > 0 {
            root.broadcast_into(&mut bytes[..]);
        }
    }

    fn gather(&self, bytes: &[u8]) -> Vec<Vec<u8>> {
        let comm = self.comm();
        if self.rank != 0 {
            comm.process_at_rank(0).send(bytes);
            return Vec::new();
        }
        let mut all = vec![bytes.to_vec()];
        for rank in 1..self.size {
            let (received, _) = comm.process_at_rank(rank as i32).receive_vec::<u8>();
            all.push(received);
        }
        all
    }

    fn abort(&self, code: i32) -> ! {
        self.comm().abort(code)
    }
}
