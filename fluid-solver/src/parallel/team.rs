//! A persistent team of threads for the solver's data-parallel loops, in the OpenMP manner:
//! each loop is split into contiguous pieces (a few per thread, each thread taking its own
//! share first, or one block per thread where the partition matters), and between loops
//! the helper threads spin for a while instead of going to sleep. A time step is a few
//! hundred short loops with serial work between them; rayon's workers fell asleep in those
//! gaps and had to be woken for every loop (5–13 % of a 2-thread step in the kernel's
//! wake-up path, and the 2-thread step was no faster than the 1-thread one on the 2-core
//! benchmark machine).
//!
//! The team size is that of the rayon pool the caller runs in (`rayon::current_num_threads`),
//! so `ThreadPool::install` still chooses the threads of a run; each calling thread has its
//! own team (the two verification tanks running side by side each get theirs). A loop run
//! from inside a team loop runs serially on its thread. The pieces depend on the number of
//! threads only and reductions combine them in order, so results are reproducible for a
//! given thread count (and on one thread bitwise those of the serial loops).

use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::thread::JoinHandle;

/// Spin-loop hints of a waiting helper before it parks (tens of µs to about a millisecond,
/// as the CPU's pause instruction is quick or slow): longer than the serial parts of a step,
/// short enough not to hold a core while the coupler waits for the solid.
const SPIN: usize = 1 << 15;

/// The job of the current loop: `f(t)` for thread `t`, lifetime erased (see [`run`]).
type Job = *const (dyn Fn(usize) + Sync);

struct Shared {
    /// Incremented for each loop; helpers run the job when it changes.
    epoch: AtomicUsize,
    /// The current loop's job, on the stack of [`run`] (null between loops): published by
    /// the epoch's increment, without a lock (each lock was another cache line crossing
    /// between the cores per loop).
    job: AtomicPtr<Job>,
    /// Helpers finished with the current loop.
    done: AtomicUsize,
    panicked: AtomicBool,
    quit: AtomicBool,
    /// Helper t − 1 is parked (or about to).
    parked: Vec<AtomicBool>,
}

struct Team {
    size: usize,
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
}

thread_local! {
    static TEAM: RefCell<Option<Team>> = const { RefCell::new(None) };
    /// This thread is running a team loop (a helper, or the caller inside `run`).
    static IN_LOOP: Cell<bool> = const { Cell::new(false) };
}

impl Team {
    fn new(size: usize) -> Team {
        let shared = Arc::new(Shared {
            epoch: AtomicUsize::new(0),
            job: AtomicPtr::new(std::ptr::null_mut()),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            parked: (1..size).map(|_| AtomicBool::new(false)).collect(),
        });
        let helpers = (1..size)
            .map(|t| {
                let sh = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name(format!("fluid-team-{t}"))
                    .spawn(move || helper(&sh, t))
                    .expect("cannot start a solver thread")
            })
            .collect();
        Team {
            size,
            shared,
            helpers,
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        for h in self.helpers.drain(..) {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

fn helper(sh: &Shared, t: usize) {
    IN_LOOP.with(|c| c.set(true));
    let mut seen = 0;
    loop {
        // wait for the next loop: spin, then park
        let mut spins = 0;
        loop {
            if sh.quit.load(Ordering::Acquire) {
                return;
            }
            if sh.epoch.load(Ordering::Acquire) != seen {
                break;
            }
            if spins < SPIN {
                spins += 1;
                std::hint::spin_loop();
            } else {
                sh.parked[t - 1].store(true, Ordering::SeqCst);
                // re-check after announcing: a loop posted in between is not missed
                if sh.epoch.load(Ordering::SeqCst) == seen && !sh.quit.load(Ordering::SeqCst) {
                    std::thread::park();
                }
                sh.parked[t - 1].store(false, Ordering::SeqCst);
            }
        }
        seen = sh.epoch.load(Ordering::Acquire);
        let job = sh.job.load(Ordering::Acquire);
        if !job.is_null() {
            // SAFETY: `run` keeps the job (and what it points to) alive until every helper
            // has counted itself done; the epoch's increment published it
            let f = unsafe { &**job };
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(t))).is_err() {
                sh.panicked.store(true, Ordering::Release);
            }
        }
        sh.done.fetch_add(1, Ordering::AcqRel);
    }
}

/// Number of threads of the loops run from here: the current rayon pool's, 1 inside a loop.
pub fn size() -> usize {
    if IN_LOOP.with(|c| c.get()) {
        1
    } else {
        rayon::current_num_threads()
    }
}

/// Runs `f(t)` for every thread `t` in `0..size()` of this thread's team (t = 0 here) and
/// returns when all are done. A panic on any thread panics here.
pub fn run(f: &(dyn Fn(usize) + Sync)) {
    let size = size();
    if size <= 1 {
        f(0);
        return;
    }
    TEAM.with(|cell| {
        let mut slot = cell.borrow_mut();
        if slot.as_ref().is_none_or(|t| t.size != size) {
            *slot = None;
            *slot = Some(Team::new(size));
        }
        let team = slot.as_ref().expect("created above");
        let sh = &team.shared;
        // SAFETY: the lifetime is erased only for the helpers, and this function does not
        // return (nor unwind: the guard below waits) before every helper is done with it
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f) };
        sh.job.store((&raw const job).cast_mut(), Ordering::Release);
        sh.done.store(0, Ordering::Release);
        sh.epoch.fetch_add(1, Ordering::SeqCst);
        for (k, p) in sh.parked.iter().enumerate() {
            if p.load(Ordering::SeqCst) {
                team.helpers[k].thread().unpark();
            }
        }
        struct Wait<'a>(&'a Shared, usize);
        impl Drop for Wait<'_> {
            fn drop(&mut self) {
                let mut spins = 0usize;
                while self.0.done.load(Ordering::Acquire) < self.1 {
                    spins += 1;
                    if spins < SPIN {
                        std::hint::spin_loop();
                    } else {
                        std::thread::yield_now();
                    }
                }
                self.0.job.store(std::ptr::null_mut(), Ordering::Release);
            }
        }
        {
            let _wait = Wait(sh, size - 1);
            IN_LOOP.with(|c| c.set(true));
            struct Reset;
            impl Drop for Reset {
                fn drop(&mut self) {
                    IN_LOOP.with(|c| c.set(false));
                }
            }
            let _reset = Reset;
            f(0);
        }
        if sh.panicked.swap(false, Ordering::AcqRel) {
            panic!("a solver thread panicked");
        }
    });
}

/// Rows `start..end` of block `t` when `0..n` is split into `size` contiguous blocks of
/// `n.div_ceil(size)` (the last ones shorter or empty).
pub fn block(n: usize, size: usize, t: usize) -> std::ops::Range<usize> {
    let len = n.div_ceil(size.max(1));
    (t * len).min(n)..((t + 1) * len).min(n)
}

/// A pointer that may be shared by the threads of a loop writing disjoint parts.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T>(*mut T);
// SAFETY: only used for disjoint writes from the blocks of one loop (see the callers)
unsafe impl<T: Send> Send for SharedMut<T> {}
unsafe impl<T: Send> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    pub(crate) fn new(s: &mut [T]) -> Self {
        SharedMut(s.as_mut_ptr())
    }

    /// # Safety
    /// `r` lies within the slice this was made from, and no other thread touches `r`
    /// while the returned slice lives.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn range(&self, r: std::ops::Range<usize>) -> &mut [T] {
        unsafe { std::slice::from_raw_parts_mut(self.0.add(r.start), r.end - r.start) }
    }
}

/// Pieces per thread of the loops that need no fixed block per thread ([`map_reduce`]): a
/// thread done with its own takes those left of the others, so that a thread held up does
/// not hold up the loop.
const PIECES_PER_THREAD: usize = 4;

/// `f(range, &mut out[range])` for the contiguous blocks of `out`, one per thread (the
/// blocks of [`block`]), for loops whose result depends on that partition.
pub fn for_thread_blocks<T: Send>(
    out: &mut [T],
    f: impl Fn(std::ops::Range<usize>, &mut [T]) + Sync,
) {
    let n = out.len();
    let size = size();
    let p = SharedMut::new(out);
    run(&|t| {
        let r = block(n, size, t);
        // SAFETY: the blocks of the threads are disjoint and within out
        f(r.clone(), unsafe { p.range(r) });
    });
}

/// `f(range, &mut out[range])` for contiguous pieces of `out` that cover it.
pub fn for_blocks<T: Send>(out: &mut [T], f: impl Fn(std::ops::Range<usize>, &mut [T]) + Sync) {
    blocks_reduce(out, f, |(), ()| ());
}

/// `reduce` (in the order of the pieces) of `f(range, &mut out[range])` over contiguous
/// pieces of `out` that cover it. The pieces depend on the number of threads only.
pub fn blocks_reduce<T: Send, R: Send>(
    out: &mut [T],
    f: impl Fn(std::ops::Range<usize>, &mut [T]) -> R + Sync,
    reduce: impl Fn(R, R) -> R,
) -> R {
    let n = out.len();
    let p = SharedMut::new(out);
    map_reduce(
        n,
        |r| {
            // SAFETY: the pieces are disjoint and within out
            let part = unsafe { p.range(r.clone()) };
            f(r, part)
        },
        reduce,
    )
}

/// One piece of a [`map_reduce`] loop: whether a thread has taken it, and its result. A
/// cache line each, so that the threads claiming their own pieces do not share lines.
#[repr(align(64))]
struct Slot<R> {
    taken: AtomicBool,
    out: std::sync::Mutex<Option<R>>,
}

/// `reduce` (in the order of the pieces) of `map(range)` over contiguous pieces of `0..n`
/// that cover it. Thread t first takes its own pieces, the t-th contiguous share of them, in
/// order, then those of the other threads still left, from their ends. In the usual, even
/// case each thread thus works on the same part of the arrays in every loop (the part its
/// block of [`for_thread_blocks`] has too): on the benchmark machine the two cores share no
/// cache, and a line the other core wrote takes ~200 ns to come over (a write-then-read
/// pair of loops over 10⁵ entries: 1.33x faster on 2 threads with the pieces taken in turn,
/// 1.73x with these). A thread held up (by the machine, or by a costlier part of the mesh)
/// still does not hold up the loop. The pieces depend on the number of threads only, so
/// the result does too.
pub fn map_reduce<R: Send>(
    n: usize,
    map: impl Fn(std::ops::Range<usize>) -> R + Sync,
    reduce: impl Fn(R, R) -> R,
) -> R {
    let size = size();
    if size <= 1 {
        return map(0..n);
    }
    let per = PIECES_PER_THREAD;
    let pieces = size * per;
    let slots: Vec<Slot<R>> = (0..pieces)
        .map(|_| Slot {
            taken: AtomicBool::new(false),
            out: std::sync::Mutex::new(None),
        })
        .collect();
    let take = |k: usize| {
        let s = &slots[k];
        if !s.taken.load(Ordering::Relaxed) && !s.taken.swap(true, Ordering::AcqRel) {
            let r = map(block(n, pieces, k));
            *s.out.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        }
    };
    run(&|t| {
        (t * per..(t + 1) * per).for_each(take);
        for o in 1..size {
            let u = (t + o) % size;
            (u * per..(u + 1) * per).rev().for_each(take);
        }
    });
    slots
        .into_iter()
        .map(|s| {
            s.out
                .into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every piece ran")
        })
        .reduce(reduce)
        .expect("at least one piece")
}

/// `(0..n).map(f)` into a new vector, the blocks filled by their threads.
pub fn collect<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let [out] = collect_columns(n, |i| [f(i)]);
    out
}

/// `(0..n).map(f)` unzipped into `K` new vectors (entry k of `f(i)` to vector k), the
/// blocks filled by their threads: one pass where a vector of arrays and `K` passes taking
/// one component each would make `K + 1`.
pub fn collect_columns<T: Send, const K: usize>(
    n: usize,
    f: impl Fn(usize) -> [T; K] + Sync,
) -> [Vec<T>; K] {
    let mut out: [Vec<T>; K] = std::array::from_fn(|_| Vec::with_capacity(n));
    let cols: [SharedMut<std::mem::MaybeUninit<T>>; K] =
        std::array::from_fn(|k| SharedMut::new(&mut out[k].spare_capacity_mut()[..n]));
    map_reduce(
        n,
        |r| {
            // SAFETY: the pieces are disjoint and within the capacity of every column
            let mut parts = cols.each_ref().map(|c| unsafe { c.range(r.clone()) });
            for (j, i) in r.enumerate() {
                for (part, v) in parts.iter_mut().zip(f(i)) {
                    part[j].write(v);
                }
            }
        },
        |(), ()| (),
    );
    for v in &mut out {
        // SAFETY: every entry 0..n of every column was written above (a panic there
        // propagated before this)
        unsafe { v.set_len(n) };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loops_cover_every_entry_once_and_reduce_in_order() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| {
            for n in [0, 1, 2, 5, 1000] {
                let mut v = vec![0usize; n];
                for _ in 0..50 {
                    for_blocks(&mut v, |r, part| {
                        for (i, x) in r.zip(part) {
                            *x += i + 1;
                        }
                    });
                }
                assert!(v.iter().enumerate().all(|(i, &x)| x == 50 * (i + 1)));
                let s = map_reduce(n, |r| r.map(|i| i as u64).sum::<u64>(), |a, b| a + b);
                assert_eq!(s, (n as u64 * n.saturating_sub(1) as u64) / 2);
                assert_eq!(
                    collect(n, |i| 2 * i),
                    (0..n).map(|i| 2 * i).collect::<Vec<_>>()
                );
                let [a, b] = collect_columns(n, |i| [i as f64, -(i as f64)]);
                assert!((0..n).all(|i| a[i] == i as f64 && b[i] == -(i as f64)));
            }
            // nested loops run serially on their thread
            let total = map_reduce(
                10,
                |r| map_reduce(r.len(), |q| q.len(), |a, b| a + b),
                |a, b| a + b,
            );
            assert_eq!(total, 10);
        });
    }

    #[test]
    fn a_panic_in_a_loop_reaches_the_caller_and_the_team_goes_on() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            let r = std::panic::catch_unwind(|| run(&|t| assert!(t != 1, "thread 1")));
            assert!(r.is_err());
            let mut v = vec![0; 100];
            for_blocks(&mut v, |r, part| {
                part.iter_mut().zip(r).for_each(|(x, i)| *x = i)
            });
            assert_eq!(v[99], 99);
        });
    }
}
