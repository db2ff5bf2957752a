//! Huge pages for libtorch's big short-lived tensors.
//!
//! Every layer of a PPO minibatch allocates its activations and gradients
//! afresh, tens of MB each (conv1's output at 6144 samples is 41 MB), and
//! frees them milliseconds later. glibc returns blocks that big to the
//! kernel on free and maps them anew on the next allocation, so every 4 KB
//! page of every big tensor page-faults each time it is written: a ReLU
//! over 10 M floats took 24 ms, 4-6 ms with huge pages (trainer/README.md,
//! "Throughput"). Keeping the freed memory in glibc instead (`mallopt`)
//! does not work with glibc 2.36: libtorch allocates with `posix_memalign`,
//! whose freed blocks that glibc does not reuse (glibc bug 14581), so the
//! heap only grows.
//!
//! libtorch's own switch, `THP_MEM_ALLOC_ENABLE`, aligns its allocations
//! of 2 MB and more to 2 MB and asks for transparent huge pages on them
//! (`madvise`), so a big tensor faults once per 2 MB. libtorch reads it
//! once, at its first allocation: [`enable_huge_page_tensors`] sets it
//! before that. [`set_huge_pages`] switches the kernel's side per process
//! (`PR_SET_THP_DISABLE`), which lets the bench compare both in one run.

/// The environment variable libtorch (c10's CPU allocator) reads.
pub const LIBTORCH_THP_VARIABLE: &str = "THP_MEM_ALLOC_ENABLE";

/// Asks libtorch for huge-page tensors unless the user set the variable
/// (to 0, say). Call it first thing in `main`, before any thread starts
/// and before libtorch allocates.
pub fn enable_huge_page_tensors() {
    if std::env::var_os(LIBTORCH_THP_VARIABLE).is_none() {
        // SAFETY: called at the top of main, before any other thread exists
        // that could read the environment at the same time.
        unsafe { std::env::set_var(LIBTORCH_THP_VARIABLE, "1") };
    }
}

/// OpenMP (libtorch's thread pool, libgomp) threads that sleep as soon as
/// a parallel region ends (`OMP_WAIT_POLICY=PASSIVE`), unless the user set
/// the variable. libgomp's default spins first: between the collection's
/// batched inferences the spinning threads took a core from the worlds'
/// threads (the env step ran 1.1-1.4x slower), and beside another busy
/// process a skills evaluation took 93 s instead of 6 (trainer/README.md,
/// "Profile"). libgomp reads the variable when it is loaded, before main,
/// so setting it here would change nothing: the process runs itself again
/// with it set (same pid, same arguments). Called first in main.
pub fn passive_openmp_threads() {
    use std::os::unix::process::CommandExt as _;
    if std::env::var_os("OMP_WAIT_POLICY").is_some() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else { return };
    let error = std::process::Command::new(exe).args(std::env::args_os().skip(1)).env("OMP_WAIT_POLICY", "PASSIVE").exec();
    // Only reached when exec failed: go on with libgomp's default.
    eprintln!("acro-train: could not restart with OMP_WAIT_POLICY=PASSIVE ({error}); OpenMP threads will spin between regions");
}

/// Whether the kernel would give this process huge pages where libtorch asks:
/// transparent huge pages "always" or "madvise", not "never".
pub fn kernel_offers_huge_pages() -> bool {
    std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled").map(|s| !s.contains("[never]")).unwrap_or(false)
}

/// Lets the kernel back this process's madvised memory with huge pages
/// (true) or not (false, 4 KB pages as without the setting), from the next
/// page fault on; false if the kernel refused.
pub fn set_huge_pages(enabled: bool) -> bool {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: PR_SET_THP_DISABLE takes an integer flag and touches no memory of ours.
        unsafe { libc::prctl(libc::PR_SET_THP_DISABLE, libc::c_ulong::from(!enabled), 0 as libc::c_ulong, 0 as libc::c_ulong, 0 as libc::c_ulong) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = enabled;
        false
    }
}
