//! The solvers' threads yield the CPU to the UI: on these 2-core machines the repair keeps both
//! cores busy and a software rasterizer (lavapipe) needs them for every frame, so with equal
//! priorities each frame waits behind the solver. The repair and solver worker threads and the
//! threads of rayon's global pool (where the per-sample passes run) take a nice value of
//! [`SOLVER_NICE`]; the UI thread and the rasterizer's threads (started at nice 0 by the UI
//! thread) then get the cores first whenever they draw, and the solver has them the rest of the
//! time.

/// The solvers' nice value (0 is the default, 19 the lowest priority). Under Linux's scheduler
/// a nice-10 thread gets about a tenth of a core that a nice-0 thread also wants.
pub const SOLVER_NICE: i32 = 10;

/// Lowers the calling thread's priority to [`SOLVER_NICE`] (never raises it: a process started
/// with a higher nice value keeps it); returns whether the thread now runs at least that low
/// (other systems than Linux keep the priority as it is).
pub fn lower_current_thread() -> bool {
    #[cfg(target_os = "linux")]
    {
        if current_nice().is_some_and(|n| n >= SOLVER_NICE) {
            return true;
        }
        // Linux keeps the nice value per thread: PRIO_PROCESS with who = 0 names the calling
        // thread (setpriority(2), "BUGS").
        // SAFETY: setpriority takes plain integers and touches no memory of ours.
        unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, SOLVER_NICE) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

/// The calling thread's nice value (Linux); None when it cannot be read.
#[cfg(target_os = "linux")]
fn current_nice() -> Option<i32> {
    // SAFETY: getpriority takes plain integers; errno is this thread's own and is cleared first,
    // since −1 is a valid nice value.
    unsafe {
        *libc::__errno_location() = 0;
        let nice = libc::getpriority(libc::PRIO_PROCESS, 0);
        (nice != -1 || *libc::__errno_location() == 0).then_some(nice)
    }
}

/// Builds rayon's global pool with threads at the solvers' priority. Must run before anything
/// uses rayon; returns an error when the pool already exists.
pub fn build_solver_pool() -> Result<(), String> {
    rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("sinew-solver-{i}"))
        .start_handler(|_| {
            lower_current_thread();
        })
        .build_global()
        .map_err(|e| format!("rayon's pool: {e}"))
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn lowering_takes_on_the_calling_thread_only() {
        let before = current_nice().expect("the nice value reads");
        let (lowered, nice) = std::thread::spawn(|| (lower_current_thread(), current_nice().expect("reads")))
            .join()
            .expect("the thread runs");
        // Raising the nice value needs no privilege; a thread already lower stays as it is.
        assert!(lowered);
        assert_eq!(nice, SOLVER_NICE.max(before));
        assert_eq!(
            current_nice(),
            Some(before),
            "the calling thread of the test is untouched"
        );
    }
}
