//! The metrics upkeep bounds what unscraped histograms hold: recorded values are folded into
//! buckets as they come, not kept until the next scrape. Its own test binary, because it
//! counts the bytes the whole process holds (a counting allocator) and nothing else may run.

use dmp_planner::service::metrics::spawn_upkeep;
use metrics::{Key, Metadata, Recorder};
use metrics_exporter_prometheus::PrometheusBuilder;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::Duration;

/// The system allocator, counting the bytes live at any moment.
struct Counting;

static LIVE: AtomicIsize = AtomicIsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Bytes held after recording `values` latencies in bursts of 10,000 a millisecond apart,
/// with an upkeep every 10 ms or none.
fn held_after_recording(values: usize, upkeep: bool) -> isize {
    let recorder = PrometheusBuilder::new()
        .set_buckets(&[0.001, 0.01, 0.1])
        .unwrap()
        .build_recorder();
    if upkeep {
        spawn_upkeep(recorder.handle(), Duration::from_millis(10));
    }
    static METADATA: Metadata<'static> = Metadata::new(module_path!(), metrics::Level::INFO, None);
    let histogram = recorder.register_histogram(&Key::from_name("probe_seconds"), &METADATA);
    histogram.record(0.002);
    std::thread::sleep(Duration::from_millis(30));
    let before = LIVE.load(Ordering::Relaxed);
    for _ in 0..values / 10_000 {
        for _ in 0..10_000 {
            histogram.record(0.002);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(50));
    let held = LIVE.load(Ordering::Relaxed) - before;
    // Folding them all at once (a scrape) still counts every value.
    let text = recorder.handle().render();
    assert!(
        text.contains(&format!(
            "probe_seconds_count {}",
            values / 10_000 * 10_000 + 1
        )),
        "{text}"
    );
    held
}

#[test]
fn unscraped_histograms_hold_a_bounded_number_of_values() {
    const VALUES: usize = 1_000_000;
    let without = held_after_recording(VALUES, false);
    let with = held_after_recording(VALUES, true);
    // Without upkeep every value is kept (8 bytes and more each) until a scrape.
    assert!(
        without > 8 * VALUES as isize,
        "without upkeep: {without} bytes held"
    );
    // With it, what a few bursts recorded (the exporter frees folded values lazily, through
    // epoch-based reclamation, so this is not zero).
    assert!(
        with < without / 4,
        "with upkeep: {with} bytes held, without: {without}"
    );
}
