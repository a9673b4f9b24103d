//! Running one piece of work on several threads of the current rayon pool at once.

/// Runs `member(m)` for `m` in `0..threads`, on up to that many threads of the current
/// rayon pool at once (`rayon::join`, recursively, so nothing is allocated). A member whose
/// job no other thread takes in time runs after the others on the calling thread, so
/// `member` must not wait for another member that may not have started: it may wait only
/// on work another member has already claimed.
///
/// ```
/// use std::sync::atomic::{AtomicU32, Ordering};
/// let ran = AtomicU32::new(0);
/// verlet_core::parallel::team(4, &|m| {
///     ran.fetch_add(1 << m, Ordering::Relaxed);
/// });
/// assert_eq!(ran.into_inner(), 0b1111);
/// ```
pub fn team(threads: u32, member: &(impl Fn(u32) + Sync)) {
    fn from(first: u32, threads: u32, member: &(impl Fn(u32) + Sync)) {
        if threads <= 1 {
            member(first);
            return;
        }
        rayon::join(|| member(first), || from(first + 1, threads - 1, member));
    }
    if threads > 0 {
        from(0, threads, member);
    }
}

/// Keeps `helpers` threads of the current rayon pool looking for work until `done`: each
/// takes the jobs a step hands out (the halves of a split, the members of a [`team`]) the
/// moment they appear, instead of sleeping between them and waiting to be woken. Run it
/// beside the work with `rayon::join` and set `done` when the work ends. On the virtual
/// machine of docs/PERFORMANCE.md, two-thread steps without helpers often ran at one-thread
/// speed: a sleeping thread woke too late for a sweep of some microseconds. A helper that
/// never starts, because the work ended first, returns at once.
///
/// ```
/// use std::sync::atomic::{AtomicBool, Ordering};
/// let done = AtomicBool::new(false);
/// let (sum, ()) = rayon::join(
///     || {
///         let sum: u32 = (1..=10).sum();
///         done.store(true, Ordering::Release);
///         sum
///     },
///     || verlet_core::parallel::stay_at_hand(&done, 1),
/// );
/// assert_eq!(sum, 55);
/// ```
pub fn stay_at_hand(done: &std::sync::atomic::AtomicBool, helpers: u32) {
    use std::sync::atomic::Ordering;
    team(helpers, &|_| {
        while !done.load(Ordering::Acquire) {
            if rayon::yield_now() != Some(rayon::Yield::Executed) {
                std::hint::spin_loop();
            }
        }
    });
}

/// Runs `work` on the calling thread with `helpers` threads of the current rayon pool kept
/// looking for its jobs until it ends ([`stay_at_hand`]), and returns what it returns: how
/// a world steps on its pool.
///
/// ```
/// let sum: u32 = verlet_core::parallel::with_helpers(1, || (1..=10).sum());
/// assert_eq!(sum, 55);
/// ```
pub fn with_helpers<R: Send>(helpers: u32, work: impl FnOnce() -> R + Send) -> R {
    use std::sync::atomic::{AtomicBool, Ordering};
    let done = AtomicBool::new(false);
    let work = || {
        let r = work();
        done.store(true, Ordering::Release);
        r
    };
    rayon::join(work, || stay_at_hand(&done, helpers)).0
}
