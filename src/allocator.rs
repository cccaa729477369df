//! The process's allocator: mimalloc, asked for an alignment only when a layout needs more than
//! every block has.
//!
//! Why mimalloc: a request allocates and frees many small buffers on one thread and hands some to
//! another (the blocking pool); glibc's allocator spent about a sixth of a loaded server's time on
//! them (docs/performance.md, "Where a single-point prediction's time goes").
//!
//! Why not the `mimalloc` crate's allocator as it comes: it passes every layout's alignment to
//! `mi_malloc_aligned`, whose fast path serves only blocks up to 1 KiB; a larger block whose size
//! is not a power of two is then over-allocated and freed by a slower path, even at the alignment
//! of 8 that every mimalloc block has. A single-point prediction made four of them (the request's
//! buffers), about 1,000 instructions of its 37,000 (docs/performance.md, "The steps in place").

use std::alloc::{GlobalAlloc, Layout};
use std::ffi::c_void;

use libmimalloc_sys::{
    mi_free, mi_malloc, mi_malloc_aligned, mi_realloc, mi_realloc_aligned, mi_zalloc,
    mi_zalloc_aligned,
};

/// The alignment of every block mimalloc hands out: its blocks are whole words.
const BLOCK_ALIGN: usize = std::mem::size_of::<usize>();

/// mimalloc, by plain calls where the alignment comes free.
pub struct Allocator;

// SAFETY: each method forwards to the mimalloc call of the same contract, with the layout's
// alignment passed whenever it exceeds `BLOCK_ALIGN`, which every mimalloc block meets.
unsafe impl GlobalAlloc for Allocator {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: mimalloc's allocation calls take any size and power-of-two alignment.
        unsafe {
            if layout.align() <= BLOCK_ALIGN {
                mi_malloc(layout.size()).cast()
            } else {
                mi_malloc_aligned(layout.size(), layout.align()).cast()
            }
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        unsafe {
            if layout.align() <= BLOCK_ALIGN {
                mi_zalloc(layout.size()).cast()
            } else {
                mi_zalloc_aligned(layout.size(), layout.align()).cast()
            }
        }
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, _layout: Layout) {
        // SAFETY: `ptr` came from this allocator, so from mimalloc, which frees blocks of
        // either kind of call.
        unsafe { mi_free(ptr.cast::<c_void>()) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` came from this allocator with `layout`; the new block keeps its alignment.
        unsafe {
            if layout.align() <= BLOCK_ALIGN {
                mi_realloc(ptr.cast::<c_void>(), new_size).cast()
            } else {
                mi_realloc_aligned(ptr.cast::<c_void>(), new_size, layout.align()).cast()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(i: usize) -> u8 {
        (i.wrapping_mul(31) % 251) as u8
    }

    /// A block of `layout` filled with the pattern.
    unsafe fn filled(layout: Layout) -> *mut u8 {
        // SAFETY: a non-zero layout, written within its size.
        unsafe {
            let p = Allocator.alloc(layout);
            assert!(!p.is_null());
            for i in 0..layout.size() {
                *p.add(i) = pattern(i);
            }
            p
        }
    }

    #[test]
    fn every_layout_is_aligned_and_keeps_its_bytes_through_reallocation() {
        let sizes = [
            1, 3, 8, 24, 100, 1000, 1024, 1025, 1500, 4097, 70_000, 3_000_000,
        ];
        for align in [1, 2, 4, 8, 16, 32, 64, 128, 4096] {
            for size in sizes {
                let layout = Layout::from_size_align(size, align).unwrap();
                let what = format!("{size} bytes at {align}");
                // SAFETY: non-zero layouts; each block is read within its size and freed with
                // the layout it has.
                unsafe {
                    let p = filled(layout);
                    assert_eq!(p as usize % align, 0, "{what}");
                    Allocator.dealloc(p, layout);
                    for new_size in [size * 3 + 7, size.div_ceil(2)] {
                        let q = Allocator.realloc(filled(layout), layout, new_size);
                        assert!(!q.is_null());
                        assert_eq!(q as usize % align, 0, "{what} → {new_size}");
                        for i in 0..size.min(new_size) {
                            assert_eq!(*q.add(i), pattern(i), "{what} → {new_size}");
                        }
                        Allocator.dealloc(q, Layout::from_size_align(new_size, align).unwrap());
                    }
                    let z = Allocator.alloc_zeroed(layout);
                    assert_eq!(z as usize % align, 0, "zeroed {what}");
                    assert!((0..size).all(|i| *z.add(i) == 0), "zeroed {what}");
                    Allocator.dealloc(z, layout);
                }
            }
        }
    }
}
