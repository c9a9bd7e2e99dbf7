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

/// Lowers the calling thread's priority to [`SOLVER_NICE`]; returns whether it took (a thread
/// may lack the right to change it, and other systems than Linux keep it as it is).
pub fn lower_current_thread() -> bool {
    #[cfg(target_os = "linux")]
    {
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

/// The calling thread's nice value (Linux), for tests.
#[cfg(all(test, target_os = "linux"))]
fn current_nice() -> i32 {
    // SAFETY: as above; errno is cleared first since −1 is a valid nice value.
    unsafe {
        *libc::__errno_location() = 0;
        libc::getpriority(libc::PRIO_PROCESS, 0)
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn lowering_takes_on_the_calling_thread_only() {
        let before = current_nice();
        let (lowered, nice) = std::thread::spawn(|| (lower_current_thread(), current_nice()))
            .join()
            .expect("the thread runs");
        // Raising the nice value needs no privilege.
        assert!(lowered);
        assert_eq!(nice, SOLVER_NICE.max(before));
        assert_eq!(current_nice(), before, "the calling thread of the test is untouched");
    }
}
