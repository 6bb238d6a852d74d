//! What the navigation benches share.

/// On a loaded machine wall time overstates the work: with
/// `NAV_BENCH_CPU=N`, runs `step` N times and prints this thread's CPU
/// time and the wall time per call (Linux: utime + stime of
/// `/proc/thread-self/stat`, 10 ms ticks). Does nothing without the
/// variable.
pub fn report_cpu_time(mut step: impl FnMut()) {
    let Some(n) = std::env::var("NAV_BENCH_CPU").ok().and_then(|v| v.parse::<usize>().ok()) else { return };
    let ticks = || -> Option<f64> {
        let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
        let rest = &s[s.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        Some(f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?)
    };
    let (t0, w0) = (ticks(), std::time::Instant::now());
    for _ in 0..n {
        step();
    }
    let wall = w0.elapsed().as_secs_f64() / n as f64;
    if let (Some(a), Some(b)) = (t0, ticks()) {
        eprintln!("{n} frames: CPU {:.2} ms/frame, wall {:.2} ms/frame", (b - a) * 10.0 / n as f64, wall * 1e3);
    }
}
