//! A counting global allocator: live and peak heap bytes, so `slosh bench --scaling` can state
//! memory per particle. The binary that wants the figures installs it
//! (`#[global_allocator] static A: CountingAlloc = CountingAlloc;`); without it the counters
//! stay at zero and the bench says "not measured".

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// The system allocator with a live-bytes counter and its high-water mark.
pub struct CountingAlloc;

fn grew(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Relaxed) + bytes;
    PEAK.fetch_max(live, Relaxed);
}

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is System's.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as alloc.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from this allocator (System underneath) with this layout.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as dealloc and alloc.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Relaxed);
            grew(new_size);
        }
        p
    }
}

/// Heap bytes live now (0 when the counting allocator is not installed).
pub fn live_bytes() -> usize {
    LIVE.load(Relaxed)
}

/// The largest live heap since the last [`reset_peak`].
pub fn peak_bytes() -> usize {
    PEAK.load(Relaxed)
}

/// Starts a new high-water mark from what is live now.
pub fn reset_peak() {
    PEAK.store(LIVE.load(Relaxed), Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Calling the allocator directly (it is not this test binary's global one): an
    /// allocation raises live and peak by its size, freeing it lowers live but not the peak,
    /// a reset brings the peak back to live.
    #[test]
    fn the_counters_follow_allocations() {
        let layout = Layout::from_size_align(1 << 20, 8).unwrap();
        reset_peak();
        let (live0, peak0) = (live_bytes(), peak_bytes());
        let p = unsafe { CountingAlloc.alloc(layout) };
        assert!(!p.is_null());
        assert_eq!(live_bytes(), live0 + (1 << 20));
        assert!(peak_bytes() >= peak0 + (1 << 20));
        let p = unsafe { CountingAlloc.realloc(p, layout, 3 << 20) };
        assert!(!p.is_null());
        assert_eq!(live_bytes(), live0 + (3 << 20));
        unsafe { CountingAlloc.dealloc(p, Layout::from_size_align(3 << 20, 8).unwrap()) };
        assert_eq!(live_bytes(), live0);
        assert!(peak_bytes() >= live0 + (3 << 20));
        reset_peak();
        assert_eq!(peak_bytes(), live_bytes());
    }
}
