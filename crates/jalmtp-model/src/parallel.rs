//! Splitting independent work (scenarios of a batch, rows of the decoder) across the cores.
//!
//! burn-flex's ops on these small tensors are too small to use two cores inside one op, so the
//! network splits its work instead: consecutive ranges, one per rayon thread, each on a scoped
//! thread. Scoped threads rather than rayon tasks: with rayon, about half the calls ran both
//! halves on one worker (the ops inside use rayon themselves; BENCHMARKS.md).
//!
//! Only on the CPU backend: on a GPU (wgpu, cuda) the ops are queued to the device, and one
//! batch in one piece keeps it busier than several threads queueing small pieces.

use std::ops::Range;

use burn::tensor::Device;

/// How many parts `n` independent items on `device` are split into: one per rayon thread,
/// each of at least `min_len` items; 1 when the caller already runs inside the rayon pool (it
/// parallelises itself) or the device is not the CPU.
pub(crate) fn parts(device: &Device, n: usize, min_len: usize) -> usize {
    if rayon::current_thread_index().is_some() || !crate::device::is_cpu(device) {
        return 1;
    }
    rayon::current_num_threads().min(n / min_len.max(1)).max(1)
}

/// `f` over `parts` consecutive ranges of `0..n` (part 0 on this thread, the others on scoped
/// threads), results in part order. A panic in a part is the caller's panic.
pub(crate) fn in_parts<T: Send>(
    n: usize,
    parts: usize,
    f: impl Fn(Range<usize>) -> T + Sync,
) -> Vec<T> {
    let parts = parts.clamp(1, n.max(1));
    let range = |p: usize| p * n / parts..(p + 1) * n / parts;
    if parts == 1 {
        return vec![f(range(0))];
    }
    std::thread::scope(|sc| {
        let f = &f;
        let handles: Vec<_> = (1..parts).map(|p| sc.spawn(move || f(range(p)))).collect();
        let mut out = Vec::with_capacity(parts);
        out.push(f(range(0)));
        for h in handles {
            out.push(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
        out
    })
}

/// How many threads may run `parts` parts on `device` side by side: one per rayon thread, at
/// most `parts`; 1 inside the rayon pool or on a device other than the CPU.
pub(crate) fn threads_for(device: &Device, parts: usize) -> usize {
    if rayon::current_thread_index().is_some() || !crate::device::is_cpu(device) {
        return 1;
    }
    rayon::current_num_threads().clamp(1, parts.max(1))
}

/// `f` over `parts` consecutive ranges of `0..n`, run on `threads` threads (thread `j` takes
/// parts `j, j + threads, ...`), results in part order. The ranges depend on `parts` only, so
/// the results do not depend on the number of threads.
pub(crate) fn in_parts_on<T: Send>(
    n: usize,
    parts: usize,
    threads: usize,
    f: impl Fn(Range<usize>) -> T + Sync,
) -> Vec<T> {
    let parts = parts.clamp(1, n.max(1));
    let threads = threads.clamp(1, parts);
    let range = |p: usize| p * n / parts..(p + 1) * n / parts;
    if threads == 1 {
        return (0..parts).map(|p| f(range(p))).collect();
    }
    let run = |j: usize| -> Vec<(usize, T)> {
        (j..parts)
            .step_by(threads)
            .map(|p| (p, f(range(p))))
            .collect()
    };
    let mut all: Vec<(usize, T)> = std::thread::scope(|sc| {
        let run = &run;
        let handles: Vec<_> = (1..threads).map(|j| sc.spawn(move || run(j))).collect();
        let mut out = run(0);
        for h in handles {
            out.extend(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
        out
    });
    all.sort_by_key(|(p, _)| *p);
    all.into_iter().map(|(_, t)| t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_cover_every_item_once_in_order() {
        for (n, parts) in [(36, 2), (7, 3), (5, 8), (1, 2), (32, 1)] {
            let got = in_parts(n, parts, |r| r.collect::<Vec<_>>());
            assert_eq!(got.len(), parts.min(n));
            assert!(got.iter().all(|r| !r.is_empty()), "{n}/{parts}: {got:?}");
            assert_eq!(got.concat(), (0..n).collect::<Vec<_>>(), "{n}/{parts}");
        }
    }

    #[test]
    fn parts_do_not_depend_on_the_thread_count() {
        for (n, parts) in [(32, 4), (7, 3), (5, 8), (1, 2)] {
            let want = in_parts_on(n, parts, 1, |r| r.collect::<Vec<_>>());
            assert_eq!(want.concat(), (0..n).collect::<Vec<_>>());
            assert_eq!(want.len(), parts.min(n));
            for threads in [2, 3, 16] {
                let got = in_parts_on(n, parts, threads, |r| r.collect::<Vec<_>>());
                assert_eq!(got, want, "{n}/{parts} on {threads} threads");
            }
        }
    }

    #[test]
    fn no_split_inside_the_rayon_pool() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let cpu = Device::flex();
        assert_eq!(pool.install(|| parts(&cpu, 100, 1)), 1);
        assert_eq!(parts(&cpu, 100, 200), 1);
        assert_eq!(pool.install(|| threads_for(&cpu, 4)), 1);
    }
}
