//! How soon a cancelled build stops (issue #19): builds the 32,400-vertex square grid
//! ([`rumbo_geometry::rooms::square_grid`] 90 × 90) on every core, sets the token at several
//! moments of the build and prints the time from the cancel to the build's return.
//!
//! Run: `cargo bench -p rumbo-geometry --bench cancel`.

use std::time::{Duration, Instant};

use rumbo_geometry::rooms::square_grid;
use rumbo_geometry::{Cancel, ConfigSpace, Footprint, GeometryError};

fn main() {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let map = square_grid(90, 90);
    let footprint = Footprint::disc(0.1);
    println!("threads: {threads}, obstacle vertices: {}\n", 4 * 90 * 90);
    println!("| cancelled after | stopped after the cancel |");
    println!("|---:|---:|");
    let mut worst = Duration::ZERO;
    for ms in [1u64, 20, 100, 300, 1000, 2000, 4000] {
        let cancel = Cancel::new();
        let setter = {
            let cancel = cancel.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(ms));
                cancel.cancel();
            })
        };
        let result = ConfigSpace::build_cancellable(&map, &footprint, threads, &cancel);
        let stopped = Instant::now();
        setter.join().expect("setter");
        assert_eq!(result.unwrap_err(), GeometryError::Cancelled);
        let after = stopped - cancel.cancelled_at().expect("cancelled");
        worst = worst.max(after);
        println!("| {ms} ms | {:.2} ms |", after.as_secs_f64() * 1e3);
    }
    println!("\nworst: {:.2} ms", worst.as_secs_f64() * 1e3);
}
