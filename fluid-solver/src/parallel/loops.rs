//! The data-parallel loops of the solver: each runs on the thread team ([`super::team`])
//! when its array is large and there are several threads, serially otherwise.

use super::team;

/// Below this size the kernels run serially (the thread hand-over costs more).
pub(crate) const PAR_MIN: usize = 16_384;

pub(crate) fn parallel(n: usize) -> bool {
    n >= PAR_MIN && team::size() > 1
}

/// `f(i, &mut out[i])` for every entry, in contiguous pieces run by the solver's thread
/// team ([`super::team`]) when the array is large and there are several threads (the entries
/// are independent, so the result does not depend on the number of threads).
pub fn for_each_par<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync) {
    if parallel(out.len()) {
        team::for_blocks(out, |r, part| {
            for (i, v) in r.zip(part.iter_mut()) {
                f(i, v);
            }
        });
    } else {
        for (i, v) in out.iter_mut().enumerate() {
            f(i, v);
        }
    }
}

/// `(0..n).map(f)` collected into a vector, in parallel pieces when `n` is large and there
/// are several threads: like [`for_each_par`] into a fresh vector, without first zeroing it.
pub fn par_map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    if parallel(n) {
        team::collect(n, f)
    } else {
        (0..n).map(f).collect()
    }
}

/// `src.iter().map(f)` collected into a vector, in parallel blocks like [`par_map`].
pub fn par_map_from<S: Sync, T: Send>(src: &[S], f: impl Fn(&S) -> T + Sync + Send) -> Vec<T> {
    if parallel(src.len()) {
        team::collect(src.len(), |i| f(&src[i]))
    } else {
        src.iter().map(f).collect()
    }
}

/// `(0..n).map(f)` unzipped into `K` vectors, entry k of `f(i)` into vector k, in parallel
/// blocks like [`par_map`] (one pass for the `K` components of a face or cell quantity).
pub fn par_columns<T: Send, const K: usize>(
    n: usize,
    f: impl Fn(usize) -> [T; K] + Sync + Send,
) -> [Vec<T>; K] {
    if parallel(n) {
        team::collect_columns(n, f)
    } else {
        let mut out: [Vec<T>; K] = std::array::from_fn(|_| Vec::with_capacity(n));
        for i in 0..n {
            for (col, v) in out.iter_mut().zip(f(i)) {
                col.push(v);
            }
        }
        out
    }
}

/// A copy of `src`, in parallel blocks like [`par_map`].
pub fn par_copy<T: Copy + Send + Sync>(src: &[T]) -> Vec<T> {
    par_map_from(src, |v| *v)
}

/// `n` copies of `v`, in parallel blocks like [`par_map`] (the accumulators of
/// [`scatter_faces`](crate::fvm::scatter_faces), zeroed without a serial memset).
pub fn filled<T: Copy + Send + Sync>(n: usize, v: T) -> Vec<T> {
    par_map(n, |_| v)
}

/// `max(0, f(0), …, f(n − 1))` by [`f64::max`] (a NaN value is passed over), in parallel
/// blocks when `n` is large; the maximum does not depend on the order.
pub fn max_par(n: usize, f: impl Fn(usize) -> f64 + Sync + Send) -> f64 {
    if parallel(n) {
        team::map_reduce(n, |r| r.map(&f).fold(0.0, f64::max), f64::max)
    } else {
        (0..n).map(f).fold(0.0, f64::max)
    }
}

/// `f(0..n, out)` on this thread, or with `par` [`super::team::blocks_reduce`] of it over the
/// team's pieces (the same on one thread).
pub(crate) fn blocks_if<T: Send, R: Send>(
    par: bool,
    out: &mut [T],
    f: impl Fn(std::ops::Range<usize>, &mut [T]) -> R + Sync,
    reduce: impl Fn(R, R) -> R,
) -> R {
    if par {
        super::team::blocks_reduce(out, f, reduce)
    } else {
        f(0..out.len(), out)
    }
}
