//! Process and machine facts for benchmarks, `ferrogym check` and run files: resident memory, core
//! count, host name.

/// Resident set size of this process in bytes (from /proc/self/status), if readable.
pub fn rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Number of CPUs this process may run on.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// This machine's host name (from /proc/sys/kernel/hostname, else $HOSTNAME, else "localhost").
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|name| name.trim().to_string())
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "localhost".to_string())
}

/// Memory this process may use, in bytes: the smallest of the machine's physical memory
/// (MemTotal in /proc/meminfo), the cgroup's memory limit (a container), and what the process's
/// own limits still leave — its address-space limit (RLIMIT_AS) less the address space it has
/// mapped (VmSize), and its data limit (RLIMIT_DATA) less its data (VmData), from
/// /proc/self/limits and /proc/self/status. None when none can be read.
pub fn memory_bytes() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let total = meminfo.as_deref().and_then(|m| kib_field(m, "MemTotal:"));
    // cgroup v2, then v1 ("max" or a huge number means no limit).
    let cgroup = ["/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok()?.trim().parse::<u64>().ok());
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let limits = std::fs::read_to_string("/proc/self/limits").unwrap_or_default();
    let room = |limit: &str, used: &str| -> Option<u64> {
        Some(soft_limit(&limits, limit)?.saturating_sub(kib_field(&status, used).unwrap_or(0)))
    };
    [total, cgroup, room("Max address space", "VmSize:"), room("Max data size", "VmData:")].into_iter().flatten().min()
}

/// A `KEY:  N kB` field of /proc/meminfo or /proc/PID/status, in bytes.
fn kib_field(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse::<u64>().ok().map(|kb| kb * 1024)
}

/// The soft limit on the line of /proc/self/limits that starts with `name` (None: unlimited or
/// absent). The lines read "Max address space   unlimited   unlimited   bytes".
fn soft_limit(limits: &str, name: &str) -> Option<u64> {
    let line = limits.lines().find(|l| l.starts_with(name))?;
    line[name.len()..].split_whitespace().next()?.parse::<u64>().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_and_status_fields_parse() {
        let limits = "Limit                     Soft Limit           Hard Limit           Units\n\
                      Max data size             unlimited            unlimited            bytes\n\
                      Max address space         4294967296           unlimited            bytes\n";
        assert_eq!(soft_limit(limits, "Max address space"), Some(4 << 30));
        assert_eq!(soft_limit(limits, "Max data size"), None);
        let status = "Name:\tferrogym\nVmSize:\t  1048576 kB\nVmData:\t    2048 kB\n";
        assert_eq!(kib_field(status, "VmSize:"), Some(1 << 30));
        assert_eq!(kib_field(status, "VmData:"), Some(2 << 20));
        assert!(memory_bytes().is_some_and(|m| m > 0));
    }
}
