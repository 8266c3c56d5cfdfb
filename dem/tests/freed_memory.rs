//! The loading hands the preparation's freed buffers back to the system
//! (`dem::buffers::give_back_freed_memory`, called by `System::trim`). Its own test binary: the
//! resident set it reads is the whole process's, which other tests' threads would move.

/// A size line of /proc/self/status, kB.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn status_kb(key: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let line = status
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("{key} in /proc/self/status"));
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .expect("a size in kB")
}

/// 40 MB in blocks of 1 kB (below the allocator's mmap threshold, so inside its heap), every
/// page written, then all but every 64th block freed: the kept blocks pin the heap's top, so
/// the allocator returns nothing by itself, as after a preparation's rebuilds. Giving the freed
/// memory back must take the resident set down by most of the 39 MB freed, and leave the kept
/// blocks as they were.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn freed_heap_pages_leave_the_resident_set() {
    const BLOCKS: usize = 40_000;
    const SIZE: usize = 1_000;
    let mut blocks: Vec<Option<Vec<u8>>> = (0..BLOCKS)
        .map(|k| Some(vec![(k % 251) as u8; SIZE]))
        .collect();
    let full = status_kb("VmRSS:");
    for (k, b) in blocks.iter_mut().enumerate() {
        if k % 64 != 0 {
            *b = None;
        }
    }
    let freed = status_kb("VmRSS:");
    assert!(
        full.saturating_sub(freed) < 8_000,
        "the allocator returned {} kB by itself: the test's heap does not hold freed pages",
        full.saturating_sub(freed)
    );
    dem::buffers::give_back_freed_memory();
    let given = status_kb("VmRSS:");
    assert!(
        freed.saturating_sub(given) > 30_000,
        "giving the freed memory back took the resident set from {freed} to {given} kB"
    );
    for (k, b) in blocks.iter().enumerate() {
        if let Some(b) = b {
            assert!(b.iter().all(|&x| x == (k % 251) as u8), "block {k} changed");
        }
    }
}
