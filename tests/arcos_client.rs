//! The gateway's ARCOS client against the independent test-side emulator
//! (`harness/arcos_emulator.rs`): handshake, still-open retry, ENABLE, commands in the
//! robot's units, keep-alive against the firmware watchdog, stop, close, reconnect and
//! timeouts. Every test also asserts that the emulator saw no framing violation.

use std::time::Duration;

use rumbo_contract_tests::arcos_emulator::{ArcosEmulator, EmulatorOptions};
use rumbo_gateway::arcos::{
    ArcosConfig, ArcosError, ArcosRobot, ArcosSupervisor, ArcosUnits, Backoff, LinkStatus,
    PositionWrap, SipState, SyncStep,
};
use tokio::time::{sleep, timeout};

const PULSE: u8 = 0;
const OPEN: u8 = 1;
const CLOSE: u8 = 2;
const ENABLE: u8 = 4;
const VEL: u8 = 11;
const RVEL: u8 = 21;
const STOP: u8 = 29;

/// Bound of every wait for a condition: it only catches a hang (a condition that holds
/// returns at once). Windows of 1-2 s were wall-clock asserts that a busy machine can miss.
const WAIT: Duration = Duration::from_secs(20);

/// Polls `cond` every 20 ms until it holds or `within` passes.
async fn eventually(within: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let deadline = tokio::time::Instant::now() + within;
    while tokio::time::Instant::now() < deadline {
        if cond() {
            return true;
        }
        sleep(Duration::from_millis(20)).await;
    }
    cond()
}

/// Waits for a state satisfying `pred`.
async fn state_where(
    rx: &mut tokio::sync::watch::Receiver<Option<SipState>>,
    within: Duration,
    mut pred: impl FnMut(&SipState) -> bool,
) -> SipState {
    timeout(within, async {
        loop {
            if let Some(s) = rx.borrow_and_update().clone()
                && pred(&s)
            {
                return s;
            }
            rx.changed().await.expect("state channel open");
        }
    })
    .await
    .expect("state in time")
}

fn config() -> ArcosConfig {
    ArcosConfig {
        units: ArcosUnits::amigo_sh(),
        ..Default::default()
    }
}

fn assert_clean(emu: &ArcosEmulator) {
    assert!(
        emu.violations().is_empty(),
        "violations: {:?}",
        emu.violations()
    );
}

#[tokio::test]
async fn handshake_open_and_enable() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    let id = robot.identity();
    assert_eq!(
        (id.name.as_str(), id.class.as_str(), id.subclass.as_str()),
        ("AMRISim", "Pioneer", "amigo-sh")
    );
    assert!(eventually(WAIT, || emu.motors_enabled()).await);
    let ids = emu.command_ids(1);
    assert_eq!(&ids[..5], &[0, 1, 2, OPEN, ENABLE], "{ids:?}");
    let enable = emu.commands().into_iter().find(|c| c.id == ENABLE).unwrap();
    assert_eq!(enable.int_arg, Some(1));
    let mut states = robot.states();
    let s = state_where(&mut states, WAIT, |s| s.motors_enabled).await;
    assert!(s.seq >= 1);
    assert_eq!(s.pose.x, 0.0);
    assert!((s.battery_v - 13.0).abs() < 1e-9);
    assert_clean(&emu);
}

#[tokio::test]
async fn still_open_robot_is_closed_and_resynced() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        still_open: true,
        ..Default::default()
    })
    .await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    assert_eq!(robot.identity().name, "AMRISim");
    let cmds = emu.commands();
    let close = cmds
        .iter()
        .position(|c| c.id == CLOSE && !c.during_sync)
        .expect("a CLOSE to the open robot");
    let after: Vec<u8> = cmds[close + 1..].iter().map(|c| c.id).collect();
    assert_eq!(&after[..5], &[0, 1, 2, OPEN, ENABLE], "{after:?}");
    assert_eq!(emu.connections(), 1, "retried on the same connection");
    assert!(eventually(WAIT, || emu.motors_enabled()).await);
    assert_clean(&emu);
}

#[tokio::test]
async fn wheel_speeds_reach_the_robot_in_vel2_units() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    // the worked example: left 200 mm/s, right 100 mm/s → 10, 5 units of 20 mm/s
    robot.set_wheel_speeds(0.2, 0.1).await.unwrap();
    assert!(eventually(WAIT, || emu.last_vel2() == Some((10, 5))).await);
    assert_eq!(emu.commanded_wheel_speeds_mm_s(), (200.0, 100.0));
    // signs of either wheel, and rounding to the nearest unit
    for ((l, r), expected) in [
        ((-0.2, 0.3), (-10, 15)),
        ((0.3, -0.2), (15, -10)),
        ((-0.031, -0.029), (-2, -1)),
        ((5.0, -5.0), (127, -128)), // saturated
    ] {
        robot.set_wheel_speeds(l, r).await.unwrap();
        assert!(
            eventually(WAIT, || emu.last_vel2() == Some(expected)).await,
            "{l} {r} → {:?}, expected {expected:?}",
            emu.last_vel2()
        );
    }
    assert!(matches!(
        robot.set_wheel_speeds(f64::NAN, 0.0).await,
        Err(ArcosError::InvalidCommand(_))
    ));
    // the reported state follows: forward at 0.2 m/s
    robot.set_wheel_speeds(0.2, 0.2).await.unwrap();
    let mut states = robot.states();
    let start = states.borrow().clone().unwrap().pose;
    let s = state_where(&mut states, WAIT, |s| {
        (s.v - 0.2).abs() < 1e-9 && (s.pose.x - start.x).hypot(s.pose.y - start.y) > 0.02
    })
    .await;
    assert!((s.left_m_s - 0.2).abs() < 1e-9 && (s.right_m_s - 0.2).abs() < 1e-9);
    assert!(s.omega.abs() < 1e-9 && s.moving);
    assert_clean(&emu);
}

#[tokio::test]
async fn twist_is_sent_as_vel_and_rvel() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    robot.set_twist(0.1, 0.5).await.unwrap(); // 0.5 rad/s = 28.6 °/s → 29
    robot.set_twist(-0.25, -0.2).await.unwrap(); // −11.5 °/s → −11
    assert!(
        eventually(WAIT, || {
            let c = emu.commands();
            c.iter()
                .filter(|c| c.id == VEL)
                .map(|c| c.int_arg)
                .collect::<Vec<_>>()
                == [Some(100), Some(-250)]
                && c.iter()
                    .filter(|c| c.id == RVEL)
                    .map(|c| c.int_arg)
                    .collect::<Vec<_>>()
                    == [Some(29), Some(-11)]
        })
        .await,
        "{:?}",
        emu.commands()
    );
    robot.set_twist(0.1, 0.5).await.unwrap();
    let mut states = robot.states();
    let s = state_where(&mut states, WAIT, |s| (s.v - 0.1).abs() < 2e-3).await;
    // the emulator turns 29 °/s into wheel speeds with its half track; the client back
    // with DiffConv 0.011 /mm; both ≈ 1/90.9 mm
    assert!(
        (s.omega - 29f64.to_radians()).abs() < 0.02,
        "omega {}",
        s.omega
    );
    assert_clean(&emu);
}

#[tokio::test]
async fn pulse_keeps_the_watchdog_from_firing() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        watchdog: Duration::from_millis(800),
        ..Default::default()
    })
    .await;
    let robot = ArcosRobot::connect(
        emu.addr(),
        ArcosConfig {
            pulse_interval: Duration::from_millis(250),
            ..config()
        },
    )
    .await
    .expect("connect");
    robot.set_wheel_speeds(0.1, 0.1).await.unwrap();
    sleep(Duration::from_millis(2000)).await;
    assert_eq!(emu.watchdog_trips(), 0);
    assert_eq!(emu.applied_wheel_speeds_mm_s(), (100.0, 100.0));
    let pulses = emu
        .commands()
        .iter()
        .filter(|c| c.id == PULSE && !c.during_sync)
        .count();
    assert!(pulses >= 5, "{pulses} pulses");
    // The gaps between packets are not bounded in wall time here (that flakes on a busy
    // machine); the emulator's 0.8 s watchdog never tripping (above) is what they serve.
    assert_clean(&emu);
}

/// The control experiment of the test above: without keep-alive the emulator's watchdog
/// does fire (so that test would catch a broken PULSE).
#[tokio::test]
async fn without_pulse_the_watchdog_fires() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        watchdog: Duration::from_millis(500),
        ..Default::default()
    })
    .await;
    let robot = ArcosRobot::connect(
        emu.addr(),
        ArcosConfig {
            pulse_interval: Duration::from_secs(30),
            ..config()
        },
    )
    .await
    .expect("connect");
    robot.set_wheel_speeds(0.1, 0.1).await.unwrap();
    assert!(eventually(WAIT, || emu.watchdog_trips() >= 1).await);
    assert_eq!(emu.applied_wheel_speeds_mm_s(), (0.0, 0.0));
    assert_clean(&emu);
}

#[tokio::test]
async fn stop_and_close() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    robot.set_wheel_speeds(0.2, 0.2).await.unwrap();
    assert!(eventually(WAIT, || emu.applied_wheel_speeds_mm_s() == (200.0, 200.0)).await);
    robot.stop().await.unwrap();
    assert!(eventually(WAIT, || emu.commanded_wheel_speeds_mm_s() == (0.0, 0.0)).await);
    assert!(emu.command_ids(1).contains(&STOP));
    let mut states = robot.states();
    state_where(&mut states, WAIT, |s| s.v == 0.0 && !s.moving).await;

    timeout(Duration::from_secs(3), robot.close())
        .await
        .expect("close in time")
        .unwrap();
    assert!(eventually(WAIT, || !emu.is_open()).await);
    let ids = emu.command_ids(1);
    assert_eq!(&ids[ids.len() - 2..], &[STOP, CLOSE], "{ids:?}");
    assert_clean(&emu);
}

#[tokio::test]
async fn dropping_the_robot_closes_the_link() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    drop(robot);
    assert!(eventually(WAIT, || emu.command_ids(1).last() == Some(&CLOSE)).await);
    assert_clean(&emu);
}

#[tokio::test]
async fn a_dropped_link_is_reported() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let robot = ArcosRobot::connect(emu.addr(), config())
        .await
        .expect("connect");
    emu.drop_connection();
    let reason = timeout(Duration::from_secs(3), robot.closed())
        .await
        .expect("noticed in time");
    assert!(
        matches!(reason, ArcosError::Closed(_) | ArcosError::Io(_)),
        "{reason}"
    );
    assert!(!robot.is_open());
    assert!(robot.set_wheel_speeds(0.1, 0.1).await.is_err());
}

#[tokio::test]
async fn supervisor_reconnects_re_enables_and_continues_the_pose() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    let sup = ArcosSupervisor::spawn(
        emu.addr().to_string(),
        config(),
        Backoff {
            initial: Duration::from_millis(50),
            max: Duration::from_millis(400),
            factor: 2.0,
        },
    );
    let mut status = sup.status();
    timeout(
        Duration::from_secs(3),
        status.wait_for(|s| matches!(s, LinkStatus::Connected { .. })),
    )
    .await
    .expect("connected")
    .unwrap();
    sup.set_wheel_speeds(0.3, 0.3).await.unwrap();
    let mut states = sup.states();
    state_where(&mut states, WAIT, |s| s.pose.x > 0.1).await;
    sup.stop().await.unwrap();
    let before = state_where(&mut states, WAIT, |s| s.v == 0.0).await;

    emu.drop_connection();
    timeout(
        Duration::from_secs(3),
        status.wait_for(|s| matches!(s, LinkStatus::Unavailable { .. })),
    )
    .await
    .expect("unavailable")
    .unwrap();
    assert!(matches!(
        sup.set_wheel_speeds(0.1, 0.1).await,
        Err(ArcosError::Unavailable(_))
    ));
    timeout(
        Duration::from_secs(3),
        status.wait_for(|s| matches!(s, LinkStatus::Connected { .. })),
    )
    .await
    .expect("reconnected")
    .unwrap();
    assert_eq!(emu.connections(), 2);
    assert!(
        eventually(WAIT, || emu.motors_enabled()).await,
        "ENABLE re-sent"
    );
    assert!(emu.command_ids(2).contains(&ENABLE));

    // odometry restarted at 0, the published pose continues from where it was
    let after = state_where(&mut states, WAIT, |s| s.seq >= 2 && s.motors_enabled).await;
    assert!(after.odometry.x.abs() < 1e-9);
    assert!(
        (after.pose.x - before.pose.x).abs() < 1e-3,
        "{} vs {}",
        after.pose.x,
        before.pose.x
    );

    // and keeps integrating on top of it
    sup.set_wheel_speeds(0.2, 0.2).await.unwrap();
    let moved = state_where(&mut states, WAIT, |s| s.odometry.x > 0.05).await;
    assert!((moved.pose.x - (before.pose.x + moved.odometry.x)).abs() < 1e-3);
    sup.shutdown().await;
    assert_clean(&emu);
}

#[tokio::test]
async fn supervisor_reports_unavailable_while_refused() {
    let emu = ArcosEmulator::start(EmulatorOptions::default()).await;
    emu.set_refuse(true);
    let sup = ArcosSupervisor::spawn(
        emu.addr().to_string(),
        config(),
        Backoff {
            initial: Duration::from_millis(50),
            max: Duration::from_millis(200),
            factor: 2.0,
        },
    );
    let mut status = sup.status();
    let s = timeout(
        Duration::from_secs(3),
        status.wait_for(|s| matches!(s, LinkStatus::Unavailable { .. })),
    )
    .await
    .expect("unavailable")
    .unwrap()
    .clone();
    let LinkStatus::Unavailable { reason } = s else {
        unreachable!()
    };
    assert!(!reason.is_empty());
    emu.set_refuse(false);
    timeout(
        Duration::from_secs(5),
        status.wait_for(|s| matches!(s, LinkStatus::Connected { .. })),
    )
    .await
    .expect("connected once accepted")
    .unwrap();
    sup.shutdown().await;
    assert_clean(&emu);
}

#[tokio::test]
async fn a_mute_robot_times_out_the_handshake() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        answer_sync: false,
        ..Default::default()
    })
    .await;
    let cfg = ArcosConfig {
        sync_timeout: Duration::from_millis(100),
        handshake_attempts: 3,
        ..config()
    };
    let err = timeout(Duration::from_secs(3), ArcosRobot::connect(emu.addr(), cfg))
        .await
        .expect("bounded")
        .unwrap_err();
    assert!(
        matches!(
            err,
            ArcosError::Handshake {
                step: SyncStep::Sync0,
                got: None
            }
        ),
        "{err}"
    );
    assert_eq!(emu.command_ids(1), vec![0, 0, 0], "three attempts at SYNC0");
    assert_clean(&emu);
}

#[tokio::test]
async fn a_robot_without_sips_times_out() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        send_sips: false,
        ..Default::default()
    })
    .await;
    let cfg = ArcosConfig {
        sip_timeout: Duration::from_millis(300),
        ..config()
    };
    let err = timeout(Duration::from_secs(3), ArcosRobot::connect(emu.addr(), cfg))
        .await
        .expect("bounded")
        .unwrap_err();
    assert!(
        matches!(
            err,
            ArcosError::Timeout {
                what: "waiting for the first SIP",
                ..
            }
        ),
        "{err}"
    );
}

#[tokio::test]
async fn connecting_to_nothing_fails_fast() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    let err = timeout(Duration::from_secs(5), ArcosRobot::connect(addr, config()))
        .await
        .expect("bounded")
        .unwrap_err();
    assert!(
        matches!(err, ArcosError::Io(_) | ArcosError::Timeout { .. }),
        "{err}"
    );
}

/// AMRISim's signed 16-bit X wraps from 32767 to −32768; the default 15-bit unwrapping
/// keeps the pose continuous through it, and 16-bit unwrapping also keeps it absolute.
#[tokio::test]
async fn position_wrap_is_unwrapped() {
    for (wrap, absolute) in [(PositionWrap::Bits15, false), (PositionWrap::Bits16, true)] {
        let emu = ArcosEmulator::start(EmulatorOptions {
            start_odometry_mm: (32_600.0, 0.0),
            ..Default::default()
        })
        .await;
        let robot = ArcosRobot::connect(
            emu.addr(),
            ArcosConfig {
                position_wrap: wrap,
                ..config()
            },
        )
        .await
        .expect("connect");
        let mut states = robot.states();
        let first = states.borrow().clone().unwrap().pose.x;
        if absolute {
            assert!((first - 32.6).abs() < 1e-9, "{first}");
        }
        robot.set_wheel_speeds(0.5, 0.5).await.unwrap();
        let mut last = first;
        let end = state_where(&mut states, WAIT, |s| {
            assert!(
                (s.pose.x - last).abs() < 0.1,
                "jump {} → {}",
                last,
                s.pose.x
            );
            last = s.pose.x;
            s.pose.x - first > 0.3
        })
        .await;
        // the emulator really did wrap
        assert!(emu.pose().0 > 32_767.0 + 100.0, "{:?}", emu.pose());
        assert!(((end.pose.x - first) - (emu.pose().0 - 32_600.0) / 1000.0).abs() < 0.06);
        robot.close().await.unwrap();
        assert_clean(&emu);
    }
}

/// `amigo` units: 0.5083 mm position units, plain mm/s wheel speeds.
#[tokio::test]
async fn amigo_units_convert_positions() {
    let emu = ArcosEmulator::start(EmulatorOptions {
        dist_conv_mm: 0.5083,
        subclass: "amigo".into(),
        sip_trailer: vec![0, 0, 0, 0, 0, 0x82, 0x00, 7],
        ..Default::default()
    })
    .await;
    let robot = ArcosRobot::connect(
        emu.addr(),
        ArcosConfig {
            units: ArcosUnits::amigo(),
            ..Default::default()
        },
    )
    .await
    .expect("connect");
    assert_eq!(robot.identity().subclass, "amigo");
    robot.set_wheel_speeds(0.2, 0.2).await.unwrap();
    let mut states = robot.states();
    let s = state_where(&mut states, WAIT, |s| s.pose.x > 0.1).await;
    let truth = emu.pose().0 / 1000.0;
    // the SIP lags the emulator by at most one period at 0.2 m/s
    assert!(
        truth - s.pose.x >= -1e-3 && truth - s.pose.x < 0.2 * 0.25,
        "{} vs {truth}",
        s.pose.x
    );
    assert!((s.v - 0.2).abs() < 1e-9);
    assert_eq!(s.raw.battery_x10, Some(130));
    assert_eq!(s.raw.extra, vec![7]);
    assert_clean(&emu);
}
