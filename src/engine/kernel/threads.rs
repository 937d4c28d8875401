//! The engines' thread pools: one per engine (`config.threads` > 1), a whole call run on it,
//! and the size from which a pass over all slots is split among its threads.

use std::sync::Arc;

/// Fewest particles for which a call's passes over all of them (the column grid's counting
/// sort, the swept boxes and their fill's counting sort, the write-back) run on the pool's
/// threads: handing work to them costs some microseconds.
pub const PARALLEL_MIN_SLOTS: usize = 1 << 15;

/// `pool` where a pass has at least [`PARALLEL_MIN_SLOTS`] items to split, else none.
pub(crate) fn pool_for(
    pool: Option<&rayon::ThreadPool>,
    items: usize,
) -> Option<&rayon::ThreadPool> {
    pool.filter(|_| items >= PARALLEL_MIN_SLOTS)
}

/// An engine's thread pool: `threads` threads, or none for one (shared, so that a call can
/// run on it while the engine that holds it is borrowed).
pub(crate) fn thread_pool(threads: usize) -> Option<Arc<rayon::ThreadPool>> {
    (threads > 1).then(|| {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("rayon thread pool"),
        )
    })
}

/// Run a whole engine call `f` on `pool` if there is one, else here. On the pool, the call's
/// sequential parts run on one of its threads, so that no idle thread of the pool, waiting
/// for work after a parallel part, competes with them for a core.
pub(crate) fn run_on<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}
