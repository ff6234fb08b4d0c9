//! The ARCOS robot's sonar ring: where each transducer sits, and the latest range of each
//! (a SIP carries only the sonars that fired since the one before). The mounts are ARIA's
//! robot parameters for the AmigoBot (`ArRobotTypes.cpp`, `amigo` and `amigo-sh`: x, y in
//! mm and heading in degrees, robot frame); docs/gateway.md, "Sonar".

use std::sync::Arc;

use crate::state::RangeReading;

/// One transducer: its number and where it sits (mm, mm, degrees; x forward, y left,
/// heading counter-clockwise from x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SonarMount {
    /// Its number in the SIP.
    pub number: u8,
    /// Forward of the wheel axle (mm).
    pub x_mm: f64,
    /// Left of the centre line (mm).
    pub y_mm: f64,
    /// Where it points (degrees).
    pub heading_deg: f64,
}

const fn mount(number: u8, x_mm: f64, y_mm: f64, heading_deg: f64) -> SonarMount {
    SonarMount {
        number,
        x_mm,
        y_mm,
        heading_deg,
    }
}

/// The AmigoBot's ring (`amigo`).
pub const AMIGO: [SonarMount; 8] = [
    mount(0, 76.0, 100.0, 90.0),
    mount(1, 125.0, 75.0, 41.0),
    mount(2, 150.0, 30.0, 15.0),
    mount(3, 150.0, -30.0, -15.0),
    mount(4, 125.0, -75.0, -41.0),
    mount(5, 76.0, -100.0, -90.0),
    mount(6, -140.0, -58.0, -145.0),
    mount(7, -140.0, 58.0, 145.0),
];

/// The AmigoBot-SH's ring (`amigo-sh`).
pub const AMIGO_SH: [SonarMount; 8] = [
    mount(0, 70.0, 100.0, 90.0),
    mount(1, 125.0, 75.0, 41.0),
    mount(2, 144.0, 30.0, 15.0),
    mount(3, 144.0, -30.0, -15.0),
    mount(4, 120.0, -75.0, -41.0),
    mount(5, 70.0, -100.0, -90.0),
    mount(6, -146.0, -58.0, -145.0),
    mount(7, -146.0, 58.0, 145.0),
];

/// The farthest range an AmigoBot sonar reports (m; ARIA's sonar device default, 5 m).
pub const MAX_RANGE_M: f64 = 5.0;

/// The latest reading of every transducer of one link.
#[derive(Debug, Clone)]
pub struct SonarRing {
    mounts: &'static [SonarMount],
    /// mm per SIP range unit (RangeConvFactor).
    range_conv_mm: f64,
    /// Per mount: the latest range (m) and its time (s, robot clock).
    latest: Vec<Option<(f64, f64)>>,
}

impl SonarRing {
    /// A ring of `mounts` with no readings yet.
    pub fn new(mounts: &'static [SonarMount], range_conv_mm: f64) -> Self {
        Self {
            mounts,
            range_conv_mm,
            latest: vec![None; mounts.len()],
        }
    }

    /// Takes one SIP's `(number, range)` pairs at time `t` (s); numbers the ring does not
    /// have are ignored.
    pub fn update(&mut self, readings: &[(u8, u16)], t: f64) {
        for &(number, raw) in readings {
            if let Some(k) = self.mounts.iter().position(|m| m.number == number) {
                self.latest[k] = Some((f64::from(raw) * self.range_conv_mm / 1000.0, t));
            }
        }
    }

    /// Every transducer that has reported on this link, with its latest reading (m, rad).
    pub fn readings(&self) -> Option<Arc<[RangeReading]>> {
        let readings: Arc<[RangeReading]> = self
            .mounts
            .iter()
            .zip(&self.latest)
            .filter_map(|(m, latest)| {
                latest.map(|(range, t)| RangeReading {
                    sensor: u32::from(m.number),
                    position: (m.x_mm / 1000.0, m.y_mm / 1000.0),
                    angle: m.heading_deg.to_radians(),
                    range,
                    max_range: MAX_RANGE_M,
                    t,
                    beam_width: rumbo_robot::SONAR_BEAM_WIDTH,
                })
            })
            .collect();
        (!readings.is_empty()).then_some(readings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sip_s_sonars_update_only_their_transducers() {
        let mut ring = SonarRing::new(&AMIGO_SH, 1.0);
        assert!(ring.readings().is_none());
        ring.update(&[(2, 1234), (9, 77)], 1.0);
        let r = ring.readings().unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].sensor, 2);
        assert_eq!(r[0].range, 1.234);
        assert_eq!(r[0].position, (0.144, 0.030));
        assert!((r[0].angle - 15f64.to_radians()).abs() < 1e-15);
        ring.update(&[(0, 500)], 1.1);
        let r = ring.readings().unwrap();
        assert_eq!(
            r.iter().map(|r| (r.sensor, r.t)).collect::<Vec<_>>(),
            [(0, 1.1), (2, 1.0)],
            "each keeps its own time"
        );
    }
}
