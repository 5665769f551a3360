//! Handing freed memory back to the system: MuJoCo's `mjData` arenas are large (megabytes to
//! gigabytes per env), made when a session starts and freed when it closes.
//!
//! glibc's malloc serves a request of at least `M_MMAP_THRESHOLD` bytes with its own `mmap` and
//! returns it with `munmap` on free, but by default it raises that threshold to the size of each
//! such block freed (up to 32 MiB), after which same-sized arenas come from its heaps, which it
//! keeps. A server that creates and closes sessions then grows without bound: measured, a 256-env
//! session created and closed four times left 903 → 1679 → 2462 → 2462 MB resident, a 5-minute
//! create/step/close soak 3187 → 4164 MB. Fixing the threshold (which also stops its adjustment)
//! keeps every arena an `mmap` of its own, returned when the session closes; the same soak stays
//! at 133–172 MB. What stays behind then is the many small blocks of closed sessions, freed
//! inside the heaps of the threads that made them: [`trim`] after a session is freed returns
//! those pages too (measured, a 60 s four-client soak ended 285 MB above a 125 MB start without
//! it, 131 MB with it).

/// Blocks of at least this many bytes get their own `mmap` (glibc's starting value, 128 KiB, kept
/// fixed). Smaller blocks — per-step buffers of small sessions — stay on the heap, where reusing
/// them is cheap.
pub const MMAP_THRESHOLD_BYTES: i32 = 128 << 10;

/// Free memory at the top of a heap beyond this many bytes is returned to the system (glibc's
/// default, kept fixed as the threshold above unpins it).
pub const TRIM_THRESHOLD_BYTES: i32 = 128 << 10;

/// Makes the C allocator (which MuJoCo, the batch buffers and Rust's `Vec`s all use) return
/// freed arenas to the system: fixes glibc's mmap threshold at [`MMAP_THRESHOLD_BYTES`] and its
/// trim threshold at [`TRIM_THRESHOLD_BYTES`]. Call it once, early, before threads start.
/// Returns false when glibc refused a setting.
pub fn return_freed_memory() -> bool {
    // SAFETY: mallopt only changes glibc malloc's tuning parameters; it takes malloc's own lock,
    // touches no memory of ours, and both values are in the accepted ranges.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
    }
}

/// Hands free memory inside the allocator's heaps back to the system (`malloc_trim(0)`: every
/// arena, including free pages in the middle of a heap). Blocks below the mmap threshold — the
/// many small buffers of a closed session's envs, spread over the heaps of the threads that
/// made them — otherwise stay resident between their neighbours. Takes the arenas' locks in
/// turn: call it off the hot path, e.g. after a session is freed. Returns true when memory was
/// released.
pub fn trim() -> bool {
    // SAFETY: malloc_trim only returns free memory of glibc's own heaps to the system, under
    // malloc's locks; it touches no live allocation.
    unsafe { libc::malloc_trim(0) == 1 }
}
