//! Prints E1/E2 (`docs/pilot.md`) in process: `cargo run -p rumbo-pilot --example experiments`.
//!
//! `EXACT=1` also runs E1 without mocap noise and on the kinematic model;
//! `TUNE=lookahead,control_point,linear_gain,k1d,k2d,k2p` runs E1/E2 with rumbo's potential
//! pilot so changed.

use rumbo_pilot::closed_loop::{Run, scenario, simulate};
use rumbo_pilot::de_luca::DeLucaParams;
use rumbo_pilot::law::{ControllerSpec, Law};
use rumbo_pilot::potential::PotentialParams;
use rumbo_pilot::vocabulary::Output;
use rumbo_robot::RobotParams;

fn spec(law: Law) -> ControllerSpec {
    ControllerSpec {
        law,
        output: Some(Output::WheelSpeeds),
        robot: RobotParams::amigobot(),
    }
}

fn show(name: &str, run: &Run) {
    let m = &run.steady;
    println!(
        "{name:<40} max {:.4} m  rms {:.4} m  heading {:.4} rad  mean {:.4} m  along {:.4} cross {:.4}  torque {:.3} N·m  settle(0.05) {:?}",
        m.max_position_error,
        m.rms_position_error,
        m.max_heading_error,
        m.mean_distance,
        m.max_along_track,
        m.max_cross_track,
        m.max_wheel_torque,
        run.settling_time(0.05)
    );
}

fn main() {
    let curve = scenario::epicycle();
    let de_luca = spec(Law::DeLuca(DeLucaParams::thesis()));
    show(
        "E1 de luca (table 2.2)",
        &simulate(&curve, &scenario::e1(de_luca, 60.0)).unwrap(),
    );
    if let Ok(v) = std::env::var("TUNE") {
        let x: Vec<f64> = v.split(',').map(|t| t.parse().unwrap()).collect();
        let p = PotentialParams {
            lookahead: x[0],
            control_point: x[1],
            linear_gain: x[2],
            k1d: x[3],
            k2d: x[4],
            k2p: x[5],
            ..PotentialParams::rumbo()
        };
        let s = spec(Law::Potential(p));
        show(
            &format!("E1 {v}"),
            &simulate(&curve, &scenario::e1(s, 60.0)).unwrap(),
        );
        show(
            &format!("E2 {v}"),
            &simulate(&curve, &scenario::e2(s, 60.0)).unwrap(),
        );
        return;
    }
    if std::env::var("EXACT").is_ok() {
        let mut c = scenario::e1(de_luca, 60.0);
        c.mocap = None;
        show("E1 de luca exact pose", &simulate(&curve, &c).unwrap());
        let mut c = scenario::e1(spec(Law::Potential(PotentialParams::rumbo())), 60.0);
        c.mocap = None;
        show("E1 rumbo exact pose", &simulate(&curve, &c).unwrap());
        let mut c = scenario::e1(de_luca, 60.0);
        c.model = rumbo_robot::Model::Kinematic;
        show("E1 de luca kinematic", &simulate(&curve, &c).unwrap());
        return;
    }
    show(
        "E2 de luca (table 2.2)",
        &simulate(&curve, &scenario::e2(de_luca, 60.0)).unwrap(),
    );
    for (name, p) in [
        ("thesis (lookahead 1 s)", PotentialParams::thesis()),
        (
            "thesis, no lookahead",
            PotentialParams {
                lookahead: 0.0,
                ..PotentialParams::thesis()
            },
        ),
        (
            "thesis, lookahead 2 s",
            PotentialParams {
                lookahead: 2.0,
                ..PotentialParams::thesis()
            },
        ),
        (
            "thesis + lag lookahead",
            PotentialParams {
                lag_lookahead: true,
                ..PotentialParams::thesis()
            },
        ),
        ("rumbo", PotentialParams::rumbo()),
    ] {
        let s = spec(Law::Potential(p));
        show(
            &format!("E1 potential {name}"),
            &simulate(&curve, &scenario::e1(s, 60.0)).unwrap(),
        );
        show(
            &format!("E2 potential {name}"),
            &simulate(&curve, &scenario::e2(s, 60.0)).unwrap(),
        );
    }
}
