//! Decode time of a NatNet frame of 50 rigid bodies (target < 10 µs), NatNet 3.1 and 4.1,
//! with and without a realistic load of markers (a marker set of 200 markers, 200
//! labeled markers); and the planar conversion of one body.
//!
//! Run: `cargo bench -p rumbo-natnet --bench decode` (prints the median over 7 runs of
//! 20,000 decodes each).

use std::time::Instant;

use rumbo_natnet::encode::{self, FrameContent, LabeledMarker, MarkerSet};
use rumbo_natnet::packet::{FrameSuffix, RigidBody, Version, decode_frame};
use rumbo_natnet::pose::Calibration;

fn frame(bodies: i32, markers: usize) -> FrameContent {
    FrameContent {
        frame_number: 123_456,
        marker_sets: if markers > 0 {
            vec![MarkerSet {
                name: "all".into(),
                markers: vec![[0.1, 0.2, 0.3]; markers],
            }]
        } else {
            Vec::new()
        },
        rigid_bodies: (1..=bodies)
            .map(|id| RigidBody {
                id,
                position: [0.5, 0.1, -0.25],
                orientation: [0.0, 0.38, 0.0, 0.92],
                mean_error: 0.0002,
                params: 1,
            })
            .collect(),
        labeled_markers: vec![LabeledMarker::default(); markers],
        suffix: FrameSuffix {
            timestamp: 1234.5,
            ..FrameSuffix::default()
        },
        end_tag: true,
        ..FrameContent::default()
    }
}

/// Median ns per call of `f` over 7 runs of `n` calls.
fn median_ns(n: u32, mut f: impl FnMut()) -> f64 {
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..n {
                f();
            }
            start.elapsed().as_secs_f64() * 1e9 / f64::from(n)
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[3]
}

fn main() {
    println!("{:<44} {:>8} {:>10}", "frame", "bytes", "decode µs");
    for version in [Version::V3_1, Version::V4_1] {
        for (bodies, markers) in [(50, 0), (50, 200)] {
            let bytes = encode::frame(&frame(bodies, markers), version);
            let ns = median_ns(20_000, || {
                std::hint::black_box(decode_frame(std::hint::black_box(&bytes), version).unwrap());
            });
            println!(
                "{:<44} {:>8} {:>10.3}",
                format!("NatNet {version}: {bodies} bodies, {markers}+{markers} markers"),
                bytes.len(),
                ns / 1000.0
            );
        }
    }
    let cal = Calibration::default();
    let body = frame(1, 0).rigid_bodies[0];
    let ns = median_ns(200_000, || {
        std::hint::black_box(cal.body_to_map(std::hint::black_box(&body)).unwrap());
    });
    println!(
        "{:<44} {:>8} {:>10.3}",
        "planar pose of one body",
        "",
        ns / 1000.0
    );
}
