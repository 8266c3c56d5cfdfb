//! Buffer sizing shared by the engine's per-grain and per-pair tables: what a buffer holds, and
//! how it grows. `Vec`'s own growth doubles the capacity, so a table refilled a little larger
//! after a neighbour rebuild could hold up to twice what it needs for the rest of a run; these
//! tables grow by an eighth instead (a rebuild lists within a few per cent of the last one's
//! pairs once a sample is prepared).

/// Heap bytes of a vector's buffer (its capacity, not its length: what the process holds).
pub fn heap_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

/// Make room for `n` elements in an emptied `v`, with an eighth to spare where it must grow.
pub fn reserve_for<T>(v: &mut Vec<T>, n: usize) {
    if v.capacity() < n {
        v.reserve_exact(n + n / 8 - v.len());
    }
}

/// `v` emptied and refilled with `n` copies of `value`, grown by [`reserve_for`].
pub fn refill<T: Clone>(v: &mut Vec<T>, n: usize, value: T) {
    v.clear();
    reserve_for(v, n);
    v.resize(n, value);
}

/// Hand the heap pages that freed buffers left behind back to the operating system.
///
/// glibc's allocator keeps freed memory inside its heap for reuse and returns only what lies
/// at the heap's top, so the buffers a preparation grows and frees (its grown grains list more
/// pairs than the loading keeps; a rebuild's old tables are dropped) stay in the resident set
/// for the rest of a run. `malloc_trim(0)` releases every whole free page wherever it lies.
/// Nothing a run computes changes: only which pages the process holds. Elsewhere (another
/// C library or system) it does nothing.
pub fn give_back_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only walks the allocator's own free lists, under its own lock; it
    // touches no memory the program holds.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refilled_table_grows_by_an_eighth_not_double() {
        let mut v = vec![0u64; 1000];
        v.shrink_to_fit();
        refill(&mut v, 1001, 7);
        assert_eq!(v.len(), 1001);
        assert!(v.iter().all(|&x| x == 7));
        assert!(v.capacity() >= 1001 && v.capacity() <= 1001 + 1001 / 8 + 8);
        // no growth while it fits
        let cap = v.capacity();
        refill(&mut v, 900, 1);
        assert_eq!((v.len(), v.capacity()), (900, cap));
        assert_eq!(heap_bytes(&v), cap * 8);
    }
}
