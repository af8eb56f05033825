//! Large per-particle and per-pair arrays on transparent huge pages.
//!
//! From about 10^5 particles on, the force pass's gathers and the integrator's streams touch more
//! 4 KiB pages than the TLB holds, and every miss is a page walk. On Linux, an allocation of at
//! least `HUGE_MIN_BYTES` is advised `MADV_HUGEPAGE` before it is first written, so that the kernel
//! backs it with 2 MiB pages where transparent huge pages are enabled ("always" or "madvise", the
//! usual default). The advice covers only memory this library allocated itself, changes no value
//! (results are bit-identical with and without it), and is ignored where unsupported. What it
//! gains is measured in docs/performance.md (`perf scaling`).

/// Arrays smaller than this stay as the allocator gives them (a huge page would be mostly empty).
pub const HUGE_MIN_BYTES: usize = 4 << 20;
const HUGE_PAGE: usize = 2 << 20;

/// Advise the whole 2 MiB pages inside `v`'s allocation (capacity, not length).
fn advise<T>(v: &Vec<T>) {
    let bytes = v.capacity() * std::mem::size_of::<T>();
    if bytes < HUGE_MIN_BYTES {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        let start = v.as_ptr() as usize;
        let a = (start + HUGE_PAGE - 1) & !(HUGE_PAGE - 1);
        let b = (start + bytes) & !(HUGE_PAGE - 1);
        if b > a {
            // SAFETY: [a, b) lies inside this Vec's allocation; MADV_HUGEPAGE is advice only (it
            // changes no contents); a failure (THP compiled out or disabled) leaves 4 KiB pages.
            unsafe {
                libc::madvise(a as *mut libc::c_void, b - a, libc::MADV_HUGEPAGE);
            }
        }
    }
}

/// Make room for `n` elements in `v`: when that needs a new allocation of at least
/// `HUGE_MIN_BYTES`, it is made fresh (not grown in place, whose first part would already be
/// on small pages), advised, and the current elements are copied over.
pub fn reserve<T: Copy>(v: &mut Vec<T>, n: usize) {
    if v.capacity() >= n {
        return;
    }
    if n * std::mem::size_of::<T>() < HUGE_MIN_BYTES {
        v.reserve(n - v.len());
        return;
    }
    let mut fresh: Vec<T> = Vec::with_capacity(n);
    advise(&fresh);
    fresh.extend_from_slice(v);
    *v = fresh;
}

/// Move a filled array that may be on small pages to a fresh advised allocation of its length
/// (once, when a world is made; a no-op for small arrays).
pub fn rehome<T: Copy>(v: &mut Vec<T>) {
    if v.len() * std::mem::size_of::<T>() < HUGE_MIN_BYTES {
        return;
    }
    let mut fresh: Vec<T> = Vec::with_capacity(v.len());
    advise(&fresh);
    fresh.extend_from_slice(v);
    *v = fresh;
}

/// Memory a simulation needs per particle, as measured (`perf scaling`: 513 B of peak RSS per
/// particle for the settled bed of 10^6 spheres, the pair list and its histories included).
/// Used only to refuse scenes that cannot fit (`available_bytes`) with a message, rather than
/// let an allocation fail, which aborts the process (and the master with it).
pub const BYTES_PER_PARTICLE: u64 = 512;

/// What this process can still allocate, as far as the system tells: the smallest of the
/// memory available (MemAvailable + SwapFree), what the container's cgroup limit leaves
/// (memory.max - memory.current; "max" means none) and what the address-space and data-segment
/// limits leave. None where nothing is known (not Linux, or nothing readable).
pub fn available_bytes() -> Option<u64> {
    #[cfg(target_os = "linux")]
    {
        fn kb_field(text: &str, key: &str) -> Option<u64> {
            let line = text.lines().find(|l| l.starts_with(key))?;
            line[key.len()..].split_whitespace().next()?.parse::<u64>().ok().map(|k| k * 1024)
        }
        let mut best: Option<u64> = None;
        let mut take = |b: u64| best = Some(best.map_or(b, |x: u64| x.min(b)));
        if let Ok(mi) = std::fs::read_to_string("/proc/meminfo") {
            if let Some(avail) = kb_field(&mi, "MemAvailable:") {
                take(avail + kb_field(&mi, "SwapFree:").unwrap_or(0));
            }
        }
        // A container's memory limit (cgroup v2), which /proc/meminfo does not show.
        let cg = |f: &str| std::fs::read_to_string(format!("/sys/fs/cgroup/{f}")).ok().and_then(|t| t.trim().parse::<u64>().ok());
        if let (Some(max), Some(cur)) = (cg("memory.max"), cg("memory.current")) {
            take(max.saturating_sub(cur));
        }
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        for (resource, used) in [(libc::RLIMIT_AS, "VmSize:"), (libc::RLIMIT_DATA, "VmData:")] {
            let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
            // SAFETY: getrlimit writes into the struct we own.
            if unsafe { libc::getrlimit(resource, &mut lim) } == 0 && lim.rlim_cur != libc::RLIM_INFINITY {
                let used = kb_field(&status, used).unwrap_or(0);
                #[allow(clippy::unnecessary_cast, reason = "rlim_t is not u64 on every platform")]
                take((lim.rlim_cur as u64).saturating_sub(used));
            }
        }
        best
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn reserve_and_rehome_keep_contents() {
        let big = super::HUGE_MIN_BYTES / 8 + 100;
        let mut v: Vec<f64> = (0..1000).map(|k| k as f64).collect();
        super::reserve(&mut v, big);
        assert!(v.capacity() >= big);
        assert_eq!(v, (0..1000).map(|k| k as f64).collect::<Vec<_>>());
        v.extend((1000..big).map(|k| k as f64));
        super::rehome(&mut v);
        assert_eq!(v.len(), big);
        assert!(v.iter().enumerate().all(|(k, &x)| x == k as f64));
        let mut small = vec![1u32, 2, 3];
        super::reserve(&mut small, 10);
        assert_eq!(small, [1, 2, 3]);
        assert!(small.capacity() >= 10);
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn available_memory_is_known_and_plausible() {
        let a = super::available_bytes().expect("Linux reports available memory");
        // More than this test process holds, less than an exabyte.
        assert!(a > 1 << 20 && a < 1 << 60, "{a}");
    }
}
