//! Real-time factor of the simulated robot.
//!
//! `cargo bench -p rumbo-robot --bench realtime`
//!
//! - `hold_100ms`: one AmigoBot (dynamic model, wheel-speed input) advanced by one 0.1 s
//!   hold of a varying twist command; real-time factor = 0.1 s / time per iteration.
//! - `step_10ms`: one 10 ms hold; robot-steps per second of one core = 1 / time per
//!   iteration (1000 robots at 100 Hz need 10⁵ per second).
//! - `hold_100ms_torque`: the same with torque input (no speed loop).

// criterion_group! defines an undocumented `pub fn benches`.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use rumbo_robot::{Actuation, InputMode, RobotSim, SimConfig};
use std::hint::black_box;

fn command(k: u64) -> Actuation {
    // A wandering twist: speed and turn rate change every command.
    let s = (k as f64 * 0.37).sin();
    let c = (k as f64 * 0.23).cos();
    Actuation::Twist {
        v: 0.3 + 0.15 * s,
        omega: 0.6 * c,
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("robot");
    // A new command every 0.1 s of robot time (a 10 Hz pilot, as in the thesis).
    for (name, hold, per_command) in [("hold_100ms", 0.1, 1), ("step_10ms", 0.01, 10)] {
        let mut sim = RobotSim::new(SimConfig::default()).unwrap();
        let mut k = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                black_box(sim.advance(command(k / per_command), hold).unwrap())
            })
        });
    }
    // Torque input: a proportional wheel-speed law outside the robot, as a torque pilot
    // would run it, so that the robot stays in a realistic speed range.
    let mut sim = RobotSim::new(SimConfig {
        input_mode: InputMode::Torque,
        ..SimConfig::default()
    })
    .unwrap();
    let mut k = 0u64;
    g.bench_function("hold_100ms_torque", |b| {
        b.iter(|| {
            k += 1;
            let Actuation::Twist { v, omega } = command(k) else {
                unreachable!()
            };
            let p = *sim.params();
            let want =
                rumbo_robot::kinematics::wheels_from_twist(&p, rumbo_robot::Twist::new(v, omega));
            let w = sim.wheel_speeds();
            let act = Actuation::WheelTorques {
                left: 0.05 * (want.left - w.left),
                right: 0.05 * (want.right - w.right),
            };
            black_box(sim.advance(act, 0.1).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
