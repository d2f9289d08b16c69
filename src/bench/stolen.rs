//! The share of the CPU that the hypervisor gave to other machines while something ran (Linux's
//! steal time in /proc/stat): a bench row measured while a neighbour took part of the CPU measures
//! the neighbour as much as the loop.

/// Steal and total CPU time, in clock ticks, from the aggregate `cpu` line of a /proc/stat text.
fn steal_and_total(stat: &str) -> Option<(u64, u64)> {
    let fields = stat.lines().next()?.strip_prefix("cpu ")?;
    let ticks: Vec<u64> = fields
        .split_whitespace()
        .map(|f| f.parse().ok())
        .collect::<Option<_>>()?;
    // user, nice, system, idle, iowait, irq, softirq, steal; guest time is counted in user's.
    let steal = *ticks.get(7)?;
    Some((steal, ticks.iter().take(8).sum()))
}

fn now() -> Option<(u64, u64)> {
    steal_and_total(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// `run`'s result, and the share of all cores' time stolen while it ran (in clock ticks, 10 ms on
/// most kernels); None where /proc/stat cannot be read.
pub fn stolen_during<T>(run: impl FnOnce() -> T) -> (T, Option<f64>) {
    let before = now();
    let out = run();
    let share = match (before, now()) {
        (Some((steal0, total0)), Some((steal1, total1))) if total1 > total0 => {
            Some(steal1.saturating_sub(steal0) as f64 / (total1 - total0) as f64)
        }
        _ => None,
    };
    (out, share)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steal_is_the_eighth_field_of_the_cpu_line() {
        let stat = "cpu  790995 2 43004 505970 1983 0 450 149144 0 0\ncpu0 402875 0 20313 247438 592 0 65 74135 0 0\n";
        assert_eq!(
            steal_and_total(stat),
            Some((149144, 790995 + 2 + 43004 + 505970 + 1983 + 450 + 149144))
        );
        assert_eq!(
            steal_and_total("cpu0 1 2 3 4 5 6 7 8\n"),
            None,
            "not the aggregate line"
        );
        assert_eq!(steal_and_total("cpu  1 2 3\n"), None, "a kernel without steal time");
    }

    #[test]
    fn a_share_is_measured_where_the_kernel_reports_it() {
        let ((), share) = stolen_during(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if std::path::Path::new("/proc/stat").exists() {
            let share = share.expect("/proc/stat is readable here");
            assert!((0.0..=1.0).contains(&share), "{share}");
        }
    }
}
