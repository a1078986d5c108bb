//! A small pool for the LM engine's parallel regions: helpers that spin between regions instead of sleeping.
//!
//! An epoch has four short parallel regions (0.1–1.5 ms each) separated by sequential work of tens of
//! microseconds. A general pool's workers go to sleep in those gaps, and on a VM waking a sleeping vCPU takes long
//! enough (it is descheduled by the host) that two threads ran an epoch 1.6× faster than one at best and slower
//! than one at worst. These helpers spin on an atomic for up to [`SPIN`] after their last region and only then
//! park, so within a training they are always awake. Which thread runs which chunk does not matter: the engine
//! adds the chunks' sums in chunk order.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper spins before it parks.
pub(crate) const SPIN: Duration = Duration::from_millis(20);

/// One region: `call(data, i)` for every index i < `count`.
#[derive(Clone, Copy)]
struct Region {
    call: unsafe fn(*const (), usize),
    data: *const (),
    count: usize,
}

struct Shared {
    /// The region's number, bumped to publish it (under `slot`'s lock).
    generation: AtomicU64,
    /// (generation << 32) | next index to claim: a claim is valid only in its own region.
    next: AtomicU64,
    /// Indices of the current region finished.
    done: AtomicUsize,
    exit: AtomicBool,
    /// The current region and the number of parked helpers.
    slot: Mutex<(Option<Region>, usize)>,
    wake: Condvar,
    /// A panic in a region, reported by [`SpinPool::run`] on the calling thread.
    panicked: AtomicBool,
}

// SAFETY: `Region::data` points at a closure that is `Sync` and outlives every call made through it (`run` waits
// for all of them); the pointer itself is only read.
unsafe impl Send for Shared {}
// SAFETY: as above.
unsafe impl Sync for Shared {}

/// `threads − 1` helper threads beside the calling one.
pub(crate) struct SpinPool {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    /// Held by [`run`](Self::run): one region at a time, whichever thread calls.
    caller: Mutex<()>,
}

impl SpinPool {
    /// A pool running regions on `threads` ≥ 2 threads (the caller's and `threads − 1` helpers).
    pub(crate) fn new(threads: usize) -> std::io::Result<SpinPool> {
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            next: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            exit: AtomicBool::new(false),
            slot: Mutex::new((None, 0)),
            wake: Condvar::new(),
            panicked: AtomicBool::new(false),
        });
        let mut pool = SpinPool {
            shared,
            helpers: Vec::new(),
            caller: Mutex::new(()),
        };
        for k in 1..threads.max(2) {
            let shared = Arc::clone(&pool.shared);
            let helper = std::thread::Builder::new()
                .name(format!("lm-helper-{k}"))
                .spawn(move || helper_loop(&shared))?;
            pool.helpers.push(helper);
        }
        Ok(pool)
    }

    /// Number of threads (the caller's included).
    #[cfg(test)]
    pub(crate) fn threads(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Calls `f(i)` for every i < `count`, each once, on this thread and the helpers; returns when all are done.
    /// Calls from several threads take turns; `f` must not call `run` on the same pool.
    ///
    /// # Panics
    /// If `f` panicked on any thread.
    pub(crate) fn run<F: Fn(usize) + Sync>(&self, count: usize, f: &F) {
        let _turn = self.caller.lock().unwrap_or_else(|e| e.into_inner());
        unsafe fn call<F: Fn(usize) + Sync>(data: *const (), i: usize) {
            // SAFETY: `data` is the `&F` given to `run`, alive until `run` returns.
            let f = unsafe { &*(data as *const F) };
            f(i);
        }
        assert!(count < 1 << 32);
        let s = &*self.shared;
        let region = Region {
            call: call::<F>,
            data: f as *const F as *const (),
            count,
        };
        let generation = {
            let mut slot = s.slot.lock().unwrap_or_else(|e| e.into_inner());
            let generation = s.generation.load(Ordering::Relaxed) + 1;
            slot.0 = Some(region);
            s.done.store(0, Ordering::Relaxed);
            s.next.store(generation << 32, Ordering::Release);
            s.generation.store(generation, Ordering::Release);
            if slot.1 > 0 {
                s.wake.notify_all();
            }
            generation
        };
        work(s, generation, region);
        let mut spins = 0u32;
        while s.done.load(Ordering::Acquire) < count {
            pause(&mut spins);
        }
        if s.panicked.swap(false, Ordering::AcqRel) {
            panic!("a training worker thread panicked");
        }
    }
}

impl Drop for SpinPool {
    fn drop(&mut self) {
        {
            let _slot = self.shared.slot.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.exit.store(true, Ordering::Release);
            self.shared.wake.notify_all();
        }
        for helper in self.helpers.drain(..) {
            let _ = helper.join();
        }
    }
}

/// Claims and runs indices of region `generation` until none is left.
fn work(s: &Shared, generation: u64, region: Region) {
    loop {
        let v = s.next.load(Ordering::Acquire);
        if v >> 32 != generation || (v & 0xffff_ffff) as usize >= region.count {
            return;
        }
        if s.next
            .compare_exchange_weak(v, v + 1, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            continue;
        }
        let i = (v & 0xffff_ffff) as usize;
        // SAFETY: the claim (generation, i) is valid, so `run` of this region has not returned: it waits until
        // `done` counts i.
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe {
            (region.call)(region.data, i)
        }));
        if result.is_err() {
            s.panicked.store(true, Ordering::Release);
        }
        s.done.fetch_add(1, Ordering::AcqRel);
    }
}

fn helper_loop(s: &Shared) {
    let mut seen = 0u64;
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        while s.generation.load(Ordering::Acquire) == seen && !s.exit.load(Ordering::Acquire) {
            pause(&mut spins);
            if spins.is_multiple_of(1024) && idle_since.elapsed() > SPIN {
                let mut slot = s.slot.lock().unwrap_or_else(|e| e.into_inner());
                slot.1 += 1;
                while s.generation.load(Ordering::Acquire) == seen && !s.exit.load(Ordering::Acquire) {
                    slot = s.wake.wait(slot).unwrap_or_else(|e| e.into_inner());
                }
                slot.1 -= 1;
            }
        }
        if s.exit.load(Ordering::Acquire) {
            return;
        }
        let (generation, region) = {
            let slot = s.slot.lock().unwrap_or_else(|e| e.into_inner());
            (s.generation.load(Ordering::Acquire), slot.0)
        };
        seen = generation;
        if let Some(region) = region {
            work(s, generation, region);
        }
    }
}

/// One step of a spin wait: a pause instruction, and every 64th time a yield, so that a thread the wait depends
/// on gets the core when there are more threads than cores.
fn pause(spins: &mut u32) {
    *spins = spins.wrapping_add(1);
    if spins.is_multiple_of(64) {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// A `T` per region index, for handing out `&mut` items to the threads.
pub(crate) struct Items<'a, T> {
    items: &'a [UnsafeCell<T>],
}

// SAFETY: each index is claimed once per region, so no two threads touch the same item.
unsafe impl<T: Send> Sync for Items<'_, T> {}

impl<'a, T> Items<'a, T> {
    pub(crate) fn new(items: &'a mut [T]) -> Items<'a, T> {
        let len = items.len();
        // SAFETY: `UnsafeCell<T>` has the layout of `T`, and the exclusive borrow is held for `'a`.
        let items = unsafe { std::slice::from_raw_parts(items.as_mut_ptr() as *const UnsafeCell<T>, len) };
        Items { items }
    }

    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }

    /// # Safety
    /// No other `get(i)` with the same `i` may be alive.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn get(&self, i: usize) -> &mut T {
        // SAFETY: the caller's promise.
        unsafe { &mut *self.items[i].get() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_index_runs_once_per_region_on_every_thread_count() {
        for threads in 2..=4 {
            let pool = SpinPool::new(threads).expect("threads");
            assert_eq!(pool.threads(), threads);
            for region in 0..200usize {
                let count = region % 9;
                let hits: Vec<AtomicUsize> = (0..count).map(|_| AtomicUsize::new(0)).collect();
                pool.run(count, &|i| {
                    hits[i].fetch_add(region + 1, Ordering::Relaxed);
                });
                assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == region + 1));
            }
        }
    }

    #[test]
    fn regions_from_several_threads_take_turns() {
        let pool = SpinPool::new(2).expect("threads");
        let hits = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..3 {
                scope.spawn(|| {
                    for _ in 0..100 {
                        pool.run(5, &|_| {
                            hits.fetch_add(1, Ordering::Relaxed);
                        });
                    }
                });
            }
        });
        assert_eq!(hits.load(Ordering::Relaxed), 3 * 100 * 5);
    }

    #[test]
    fn parked_helpers_wake_for_the_next_region() {
        let pool = SpinPool::new(2).expect("threads");
        std::thread::sleep(SPIN * 3);
        let hits = AtomicUsize::new(0);
        pool.run(64, &|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(hits.load(Ordering::Relaxed), 64);
    }

    #[test]
    fn a_panic_in_a_region_reaches_the_caller_and_the_pool_still_works() {
        let pool = SpinPool::new(2).expect("threads");
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.run(8, &|i| assert!(i != 5, "index 5"));
        }));
        assert!(caught.is_err());
        let hits = AtomicUsize::new(0);
        pool.run(8, &|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(hits.load(Ordering::Relaxed), 8);
    }
}
