//! Frame times, for `SINEW_FRAME_LOG=1`: the interval between frames and the time spent building
//! each frame's UI, kept apart for frames during a repair; the time from the process start to the
//! first UI pass and to the second (by then the first frame has been presented). The summary
//! goes to stderr when the app exits.

use std::time::{Duration, Instant};

/// Collected frame times.
#[derive(Clone, Debug)]
pub struct FrameLog {
    started: Instant,
    enabled: bool,
    first_pass: Option<Duration>,
    second_pass: Option<Duration>,
    last_frame: Option<Instant>,
    /// Frame intervals (s) while idle, while a repair runs.
    intervals: [Vec<f64>; 2],
    /// UI build times (s), same split.
    build: [Vec<f64>; 2],
}

/// Statistics of a list of durations (ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    /// Count.
    pub n: usize,
    /// Mean (ms).
    pub mean: f64,
    /// Median (ms).
    pub p50: f64,
    /// 95th percentile (ms).
    pub p95: f64,
    /// Largest (ms).
    pub max: f64,
}

impl Stats {
    /// Of durations in seconds; None when empty.
    pub fn of(seconds: &[f64]) -> Option<Self> {
        if seconds.is_empty() {
            return None;
        }
        let mut v: Vec<f64> = seconds.iter().map(|s| s * 1e3).collect();
        v.sort_by(f64::total_cmp);
        let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some(Self {
            n: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p50: at(0.5),
            p95: at(0.95),
            max: v[v.len() - 1],
        })
    }
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} frames, mean {:.1} ms, median {:.1} ms, p95 {:.1} ms, max {:.1} ms",
            self.n, self.mean, self.p50, self.p95, self.max
        )
    }
}

impl FrameLog {
    /// A log counting from `started`; it records always, and prints at exit when `enabled`.
    pub fn new(started: Instant, enabled: bool) -> Self {
        Self {
            started,
            enabled,
            first_pass: None,
            second_pass: None,
            last_frame: None,
            intervals: [Vec::new(), Vec::new()],
            build: [Vec::new(), Vec::new()],
        }
    }

    /// Whether `SINEW_FRAME_LOG` asks for the summary.
    pub fn enabled_by_env() -> bool {
        std::env::var("SINEW_FRAME_LOG").is_ok_and(|v| !v.is_empty() && v != "0")
    }

    /// Marks the start of a UI pass; returns its start time for [`Self::end_frame`].
    pub fn begin_frame(&mut self, repairing: bool) -> Instant {
        let now = Instant::now();
        if self.first_pass.is_none() {
            self.first_pass = Some(now - self.started);
        } else if self.second_pass.is_none() {
            let second = now - self.started;
            self.second_pass = Some(second);
            if self.enabled {
                eprintln!(
                    "sinew frame log: first UI pass {:.0} ms after start, first frame presented by {:.0} ms",
                    self.first_pass.unwrap_or_default().as_secs_f64() * 1e3,
                    second.as_secs_f64() * 1e3
                );
            }
        }
        if let Some(last) = self.last_frame {
            self.intervals[usize::from(repairing)].push((now - last).as_secs_f64());
        }
        self.last_frame = Some(now);
        now
    }

    /// Marks the end of the UI pass begun at `begun`.
    pub fn end_frame(&mut self, begun: Instant, repairing: bool) {
        self.build[usize::from(repairing)].push(begun.elapsed().as_secs_f64());
    }

    /// Interval statistics while idle (false) or repairing (true).
    pub fn intervals(&self, repairing: bool) -> Option<Stats> {
        Stats::of(&self.intervals[usize::from(repairing)])
    }

    /// UI build statistics.
    pub fn build_times(&self, repairing: bool) -> Option<Stats> {
        Stats::of(&self.build[usize::from(repairing)])
    }

    /// The summary (several lines).
    pub fn summary(&self) -> String {
        let ms = |d: Option<Duration>| d.map_or("—".to_string(), |d| format!("{:.0} ms", d.as_secs_f64() * 1e3));
        let mut s = format!(
            "sinew frame log: start → first UI pass {}, → second pass (first frame presented) {}\n",
            ms(self.first_pass),
            ms(self.second_pass)
        );
        for (repairing, what) in [(false, "idle/playing"), (true, "during repair")] {
            if let Some(st) = self.intervals(repairing) {
                s.push_str(&format!("  frame interval, {what}: {st}\n"));
            }
            if let Some(st) = self.build_times(repairing) {
                s.push_str(&format!("  UI build time, {what}: {st}\n"));
            }
        }
        s
    }

    /// Prints the summary to stderr when enabled, headed by `when`.
    pub fn report(&self, when: &str) {
        if self.enabled {
            eprintln!("sinew frame log ({when}):");
            eprint!("{}", self.summary());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_values() {
        let s = Stats::of(&[0.001, 0.002, 0.003, 0.004, 0.010]).unwrap();
        assert_eq!(s.n, 5);
        assert!((s.mean - 4.0).abs() < 1e-9);
        assert!((s.p50 - 3.0).abs() < 1e-9);
        assert!((s.max - 10.0).abs() < 1e-9);
        assert!(Stats::of(&[]).is_none());
    }
}
