//! CPU time of a run, in nanosecond resolution (`clock_gettime`).
//!
//! A run inside a one-thread rayon pool (a sweep's small runs, several at once in one process)
//! does all of its work on that pool's thread: its CPU time is that thread's. Any other run
//! (a headless process, a sweep's large run alone on every thread) is timed by the whole
//! process's CPU clock.

/// Which clock [`now`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    Thread,
    Process,
}

/// The clock that times a run started on the current thread (see the module docs).
pub fn clock_for_this_thread() -> Clock {
    if rayon::current_thread_index().is_some() && rayon::current_num_threads() == 1 {
        Clock::Thread
    } else {
        Clock::Process
    }
}

/// Seconds of CPU time on `clock` so far; `None` where the clock cannot be read.
pub fn now(clock: Clock) -> Option<f64> {
    let id = match clock {
        Clock::Thread => libc::CLOCK_THREAD_CPUTIME_ID,
        Clock::Process => libc::CLOCK_PROCESS_CPUTIME_ID,
    };
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// A running CPU stopwatch.
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    clock: Clock,
    start: Option<f64>,
}

impl Stopwatch {
    /// Starts on the clock that fits the current thread.
    pub fn start() -> Stopwatch {
        let clock = clock_for_this_thread();
        Stopwatch {
            clock,
            start: now(clock),
        }
    }

    /// CPU seconds since the start (`None` where the clock cannot be read).
    pub fn seconds(&self) -> Option<f64> {
        Some(now(self.clock)? - self.start?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_loop_takes_cpu_time_on_both_clocks() {
        let w = Stopwatch::start();
        assert_eq!(w.clock, Clock::Process);
        let mut x = 0u64;
        let t = std::time::Instant::now();
        while t.elapsed().as_millis() < 30 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let s = w.seconds().expect("the process clock reads");
        assert!(s > 0.005 && s < 5.0, "{s}");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (clock, thread_s) = pool.install(|| {
            let w = Stopwatch::start();
            let t = std::time::Instant::now();
            while t.elapsed().as_millis() < 30 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
            std::hint::black_box(x);
            (w.clock, w.seconds())
        });
        assert_eq!(clock, Clock::Thread);
        let s = thread_s.expect("the thread clock reads");
        assert!(s > 0.005 && s < 5.0, "{s}");
    }
}
