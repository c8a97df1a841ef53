//! Whole simulations side by side: `jobs` plain OS threads, each taking the next item of a
//! list until none is left (the study, the stress runs, the figure runs).
//!
//! Why not a rayon pool: every [`slosh::Simulation`] installs its work into its own rayon
//! pool, and a rayon worker that waits for another pool steals more work from its own pool
//! meanwhile. An outer `par_iter` therefore starts run after run while the first ones wait,
//! and all of them end up time-sharing the cores: measured, the first study sweep had all 84
//! runs in flight on 2 cores, and every run's wall time counted the others. Plain threads
//! block while their simulation works, so at most `jobs` runs are in flight.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Calls `work(item)` for every item of `order` on `jobs` threads (at most `jobs` at once,
/// taken in `order`), and returns the results indexed by item: `out[k]` is `work(k)` for
/// every `k` in `order`; items not in `order` are `None`.
pub fn run_in_order<R: Send>(
    n_items: usize,
    order: &[usize],
    jobs: usize,
    work: impl Fn(usize) -> R + Sync,
) -> Vec<Option<R>> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<R>>> = Mutex::new((0..n_items).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, order.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&item) = order.get(k) else { break };
                let r = work(item);
                out.lock().unwrap_or_else(|e| e.into_inner())[item] = Some(r);
            });
        }
    });
    out.into_inner().unwrap_or_else(|e| e.into_inner())
}

/// [`run_in_order`] over all items in list order, unwrapped.
pub fn run_all<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    work: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let order: Vec<usize> = (0..items.len()).collect();
    run_in_order(items.len(), &order, jobs, |k| work(&items[k]))
        .into_iter()
        .map(|r| r.expect("every item in order ran"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_most_jobs_items_in_flight_even_when_items_use_their_own_rayon_pool() {
        let active = AtomicUsize::new(0);
        let peak = AtomicUsize::new(0);
        let items: Vec<usize> = (0..12).collect();
        let out = run_all(&items, 2, |&k| {
            let now = active.fetch_add(1, Ordering::SeqCst) + 1;
            peak.fetch_max(now, Ordering::SeqCst);
            // As a Simulation does: its own one-thread pool.
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let v = pool.install(|| {
                std::thread::sleep(std::time::Duration::from_millis(20));
                k * k
            });
            active.fetch_sub(1, Ordering::SeqCst);
            v
        });
        assert_eq!(out, items.iter().map(|k| k * k).collect::<Vec<_>>());
        assert_eq!(peak.load(Ordering::SeqCst), 2);
    }

    #[test]
    fn order_decides_what_runs_and_results_stay_indexed() {
        let out = run_in_order(4, &[3, 1], 1, |k| k + 10);
        assert_eq!(out, vec![None, Some(11), None, Some(13)]);
        assert!(run_in_order(0, &[], 3, |k: usize| k).is_empty());
    }
}
