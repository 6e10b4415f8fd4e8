//! Process-wide settings the binaries apply first thing in `main` ([`init`]).
//!
//! **Allocator.** The binaries install mimalloc as the global allocator.
//! A training step allocates and frees hundreds of MB of edge tensors. glibc returns large blocks
//! to the kernel at once (munmap: TLB shoot-downs), mimalloc after its purge delay (1 s); either way the next
//! step faults the pages in again and the kernel zeroes them, which took 15–33 % of a step at
//! n = 2000, T = 7 (benches/README.md). Keeping freed pages costs nothing at the peak, which a
//! step reaches every time anyway.

/// mimalloc's `mi_option_purge_delay` (position in `mi_option_e`, mimalloc v3 `mimalloc.h`; the
/// `libmimalloc-sys` bindings do not name it). Its default is 1000 (ms) in v3's `options.c` (the
/// header comment still says 10).
pub const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Applies [`keep_freed_pages`] and [`one_candle_pool_thread`]. Call before any other thread starts.
pub fn init() {
    keep_freed_pages();
    one_candle_pool_thread();
}

/// Sets `CANDLE_NUM_THREADS=1` unless the user set it. candle runs its element-wise ops on a pool
/// of its own whose workers spin-wait between our many small ops; with one thread, those ops run
/// inline while GEMMs and our kernels still use rayon's threads (`RAYON_NUM_THREADS`): −25 % CPU
/// time per training step on 2 cores (docs/train_step_bench.md, "Thread settings").
pub fn one_candle_pool_thread() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        std::env::set_var("CANDLE_NUM_THREADS", "1");
    }
}

/// Stops mimalloc from returning freed pages to the OS. Call at the start of `main` of a binary
/// whose global allocator is `mimalloc::MiMalloc`; harmless otherwise. Returns whether the option
/// was recognised (its default read back as 1000 or 10 ms, or a value the user set through
/// `MIMALLOC_PURGE_DELAY`, which is then left alone).
pub fn keep_freed_pages() -> bool {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
        return true;
    }
    // SAFETY: plain option accessors of the C library; called before the program starts threads
    // of its own, as mimalloc asks (options are not synchronised).
    unsafe {
        if !matches!(libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY), 10 | 1000 | -1) {
            return false;
        }
        libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1);
    }
    true
}

/// CPU time of this process so far (user + system, all threads), seconds; 0 where the OS does not
/// say. Learning curves are drawn against it: unlike wall time it does not count the time other
/// processes on a busy machine take.
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}
