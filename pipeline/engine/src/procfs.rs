//! This process's CPU time and memory high-water mark from Linux `/proc` (no `unsafe`
//! `getrusage` needed): used by the build summary and `langshape bench`.

/// Linux reports `/proc/*/stat` times in USER_HZ ticks, fixed at 100 per second for user
/// space on every architecture Linux supports (the kernel's own HZ may differ).
const USER_HZ: f64 = 100.0;

/// User + system CPU seconds of this process, all threads (dead ones included) summed;
/// `None` where `/proc/self/stat` is not available (not Linux).
pub fn process_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may hold spaces or parentheses: fields are counted after
    // its closing parenthesis, where field 3 (state) is first; utime and stime are 14 and 15.
    let rest = &text[text.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace().skip(11);
    let utime: f64 = fields.next()?.parse().ok()?;
    let stime: f64 = fields.next()?.parse().ok()?;
    Some((utime + stime) / USER_HZ)
}

/// Peak resident set size (VmHWM) of this process in bytes; `None` off Linux.
pub fn peak_rss_bytes() -> Option<u64> {
    status_kib("VmHWM:").map(|kib| kib * 1024)
}

/// A `kB` line of `/proc/self/status`.
fn status_kib(key: &str) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_cpu_time_and_peak_memory_of_this_process() {
        let t0 = process_cpu_seconds().unwrap();
        // Burn a little CPU so the counter cannot go backwards unnoticed.
        let mut x = 0u64;
        for i in 0..5_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(process_cpu_seconds().unwrap() >= t0);
        assert!(peak_rss_bytes().unwrap() > 1024 * 1024);
    }
}
