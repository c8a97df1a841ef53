//! Where the step's parallel loops run: a pool of the simulation's own, a pool passed in, or
//! the caller's. Results do not depend on which (no reduction depends on the thread count;
//! the IC(0) block count is a scene key, `solver.ic0_blocks`).

use crate::error::SloshError;
use std::sync::Arc;

#[derive(Clone)]
pub(crate) enum Workers {
    /// The rayon pool of whoever calls the simulation (the global pool by default).
    Caller,
    /// A pool of the simulation's own, or one shared between simulations.
    Pool(Arc<rayon::ThreadPool>),
}

impl Workers {
    /// 0: the caller's pool; N: a new pool of N threads.
    pub(crate) fn for_threads(threads: usize) -> Result<Workers, SloshError> {
        if threads == 0 {
            return Ok(Workers::Caller);
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("slosh-{i}"))
            .build()
            .map_err(|e| {
                SloshError::InvalidCall(format!("cannot start {threads} worker threads: {e}"))
            })?;
        Ok(Workers::Pool(Arc::new(pool)))
    }

    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match self {
            Workers::Caller => f(),
            Workers::Pool(p) => p.install(f),
        }
    }

    pub(crate) fn threads(&self) -> usize {
        match self {
            Workers::Caller => rayon::current_num_threads(),
            Workers::Pool(p) => p.current_num_threads(),
        }
    }
}
