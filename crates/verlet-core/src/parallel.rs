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
