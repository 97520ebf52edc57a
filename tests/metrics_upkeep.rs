//! The metrics upkeep bounds what unscraped histograms hold: recorded values are folded into
//! buckets as they come, not kept until the next scrape. Its own test binary, because it
//! counts the bytes the whole process holds (a counting allocator) and nothing else may run.

use dmp_planner::service::metrics::spawn_upkeep;
use metrics::{Key, Metadata, Recorder};
use metrics_exporter_prometheus::PrometheusBuilder;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::{Duration, Instant};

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

/// Records `values` latencies in bursts of 10,000 a millisecond apart (the pause paces the
/// bursts, so that an upkeep every 10 ms runs between them, as under a steady load), with an
/// upkeep every 10 ms or none; returns the recorder and the bytes live before the bursts.
fn record(values: usize, upkeep: bool) -> (metrics_exporter_prometheus::PrometheusRecorder, isize) {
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
    let before = LIVE.load(Ordering::Relaxed);
    for _ in 0..values / 10_000 {
        for _ in 0..10_000 {
            histogram.record(0.002);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    (recorder, before)
}

/// Folding them all at once (a scrape) still counts every value.
fn assert_every_value_counted(
    recorder: &metrics_exporter_prometheus::PrometheusRecorder,
    values: usize,
) {
    let text = recorder.handle().render();
    assert!(
        text.contains(&format!(
            "probe_seconds_count {}",
            values / 10_000 * 10_000 + 1
        )),
        "{text}"
    );
}

#[test]
fn unscraped_histograms_hold_a_bounded_number_of_values() {
    const VALUES: usize = 1_000_000;
    // Without upkeep every value is kept (8 bytes and more each) until a scrape: nothing
    // runs in the background, so what is held is known once the bursts are recorded.
    let (recorder, before) = record(VALUES, false);
    let without = LIVE.load(Ordering::Relaxed) - before;
    assert!(
        without > 8 * VALUES as isize,
        "without upkeep: {without} bytes held"
    );
    assert_every_value_counted(&recorder, VALUES);
    drop(recorder);
    // With it, what is held falls to what a few bursts recorded (the exporter frees folded
    // values lazily, through epoch-based reclamation, so not to zero) once an upkeep has run
    // after the last burst: polled, with a deadline, rather than a sleep assumed long enough.
    let (recorder, before) = record(VALUES, true);
    let deadline = Instant::now() + Duration::from_secs(10);
    let with = loop {
        let held = LIVE.load(Ordering::Relaxed) - before;
        if held < without / 4 || Instant::now() > deadline {
            break held;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(
        with < without / 4,
        "with upkeep: {with} bytes held 10 s after the last burst, without: {without}"
    );
    assert_every_value_counted(&recorder, VALUES);
}
