//! Shared parts of the fuzz targets: a counting allocator that holds every execution to the memory rule
//! (peak ≤ 64 MB + 20 × the input's size) and records the largest peak, and the invariants every successful
//! parse must satisfy.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// The system allocator, counting live bytes and their peak.
pub struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Relaxed) + layout.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now =
                    LIVE.fetch_add(new_size - layout.size(), Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The memory rule: at most 64 MB + 20 × the input's size.
pub fn memory_bound(input_len: usize) -> usize {
    64_000_000 + 20 * input_len
}

/// Runs one execution: `f` on `data`, then checks that the peak of live heap bytes above what was live before
/// stayed within [`memory_bound`] (else a panic, which libFuzzer reports as a crash), and prints each new
/// largest peak as `peak-per-exec: <bytes> bytes (input <n> bytes)`.
pub fn run(data: &[u8], f: impl FnOnce(&[u8])) {
    let base = LIVE.load(Relaxed);
    PEAK.store(base, Relaxed);
    f(data);
    let peak = PEAK.load(Relaxed).saturating_sub(base);
    assert!(
        peak <= memory_bound(data.len()),
        "peak {peak} bytes for an input of {} bytes breaks the memory rule",
        data.len()
    );
    if peak > LARGEST.fetch_max(peak, Relaxed) {
        eprintln!("peak-per-exec: {peak} bytes (input {} bytes)", data.len());
    }
}

/// A path for messages (nothing is read from it).
pub fn path(name: &str) -> &Path {
    Path::new(name)
}

/// The invariants of a successful detections read.
pub fn check_detections(d: &acinonyx_io::Detections2d) {
    assert_eq!(d.frames.len(), d.points.len());
    assert!(
        d.frames.windows(2).all(|w| w[0] < w[1]),
        "frames not strictly ascending"
    );
    assert!(d.frames.iter().all(|&f| f >= 0), "negative frame");
    for row in &d.points {
        assert_eq!(row.len(), d.bodyparts.len());
        for p in row.iter().flatten() {
            assert!(p.x.is_finite() && p.y.is_finite(), "non-finite point");
            assert!(p.x.abs() <= acinonyx_io::MAX_PIXEL && p.y.abs() <= acinonyx_io::MAX_PIXEL);
            if let Some(l) = p.likelihood {
                assert!((0.0..=1.0).contains(&l));
            }
        }
    }
    let mut names = d.bodyparts.clone();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), d.bodyparts.len(), "duplicate body part");
}

/// Every number finite.
pub fn all_finite<'a>(v: impl IntoIterator<Item = &'a f64>) -> bool {
    v.into_iter().all(|x| x.is_finite())
}

/// A text input, as the readers decode files (invalid UTF-8 ends the execution).
pub fn text(data: &[u8]) -> Option<String> {
    acinonyx_text::decode(Path::new("input"), data.to_vec()).ok()
}
