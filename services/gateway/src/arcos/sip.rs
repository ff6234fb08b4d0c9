//! The ARCOS server information packet (SIP) and its conversion to SI (ARIA's
//! `ArRobot::processMotorPacket`, p2os's `sip.cpp`).
//!
//! A SIP (id 0x32 stopped, 0x33 moving) is little-endian: X, Y (wrapping), TH, wheel
//! velocities, battery, stall and bumpers, control, flags, compass, sonars, then optional
//! fields read only while bytes remain. The field table with types and units: docs/gateway.md,
//! "The server information packet".

use rumbo_math::{Pose2, wrap_angle};

use super::codec::{Packet, id};

/// The robot's conversion factors (ARIA's robot parameter file, `params/<model>.p`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcosUnits {
    /// mm per X/Y position unit (DistConvFactor).
    pub dist_conv_mm: f64,
    /// mm/s per wheel velocity unit (VelConvFactor).
    pub vel_conv_mm_s: f64,
    /// rad per TH unit (AngleConvFactor; 2π/4096 ≈ 0.001534).
    pub angle_conv_rad: f64,
    /// mm/s per VEL2 unit (Vel2Divisor).
    pub vel2_divisor_mm_s: f64,
    /// rad per mm of wheel-speed difference over two (DiffConvFactor = 1 / half track in
    /// mm): ω = (right − left) / 2 × DiffConv.
    pub diff_conv_per_mm: f64,
    /// mm per sonar range unit (RangeConvFactor).
    pub range_conv_mm: f64,
    /// The sonar ring.
    pub sonars: &'static [super::sonar::SonarMount],
}

impl ArcosUnits {
    /// The AmigoBot (`amigo`): positions in 0.5083 mm units, wheel speeds in plain mm/s
    /// (as seen against AMRISim), Vel2Divisor 20 mm/s, DiffConvFactor 0.011 (a half track
    /// of ≈ 0.09 m).
    pub const fn amigo() -> Self {
        Self {
            dist_conv_mm: 0.5083,
            vel_conv_mm_s: 1.0,
            angle_conv_rad: 0.001534,
            vel2_divisor_mm_s: 20.0,
            diff_conv_per_mm: 0.011,
            range_conv_mm: 1.0,
            sonars: &super::sonar::AMIGO,
        }
    }

    /// The AmigoBot-SH (`amigo-sh`): mm and mm/s (factors 1.0), Vel2Divisor 20 mm/s.
    pub const fn amigo_sh() -> Self {
        Self {
            dist_conv_mm: 1.0,
            vel_conv_mm_s: 1.0,
            angle_conv_rad: 0.001534,
            vel2_divisor_mm_s: 20.0,
            diff_conv_per_mm: 0.011,
            range_conv_mm: 1.0,
            sonars: &super::sonar::AMIGO_SH,
        }
    }

    /// A preset by its robot model name (`amigo`, `amigo-sh`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "amigo" => Some(Self::amigo()),
            "amigo-sh" | "amigo_sh" => Some(Self::amigo_sh()),
            _ => None,
        }
    }
}

impl Default for ArcosUnits {
    /// `amigo-sh`, the preferred model (docs/gateway.md, "Seen against AMRISim").
    fn default() -> Self {
        Self::amigo_sh()
    }
}

/// Errors parsing a SIP.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SipError {
    /// The packet's id is not 0x32 or 0x33.
    #[error("packet id {0:#04x} is not a SIP")]
    NotASip(u8),
    #[error("SIP truncated: {len} bytes, needed {needed}")]
    /// The packet is shorter than its fields need.
    Truncated {
        /// Its length (bytes).
        len: usize,
        /// The length the fields need (bytes).
        needed: usize,
    },
}

/// One SIP as received: every field in robot units.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Sip {
    /// 0x32 (stopped) or 0x33 (moving).
    pub id: u8,
    /// X and Y as sent (15- or 16-bit wrapping counters).
    pub x: u16,
    /// Y as sent.
    pub y: u16,
    /// Heading, in robot units (× AngleConv → rad).
    pub th: i16,
    /// Left wheel velocity, in robot units (× VelConv → mm/s).
    pub left_vel: i16,
    /// Right wheel velocity, in robot units (× VelConv → mm/s).
    pub right_vel: i16,
    /// Battery, 0.1 V units.
    pub battery: u8,
    /// Stall bits (bit 0 left, bit 8 right) and bumper bits.
    pub stall_bumpers: u16,
    /// The server's heading set point, in angle units.
    pub control: i16,
    /// Status flags (bit 0: motors enabled).
    pub flags: u16,
    /// Compass heading, 2° units.
    pub compass: u8,
    /// `(sonar number, range)` pairs; only the sonars that changed are sent.
    pub sonars: Vec<(u8, u16)>,
    /// Gripper state (when sent).
    pub grip_state: Option<u8>,
    /// Selected analog port number (when sent).
    pub analog_port: Option<u8>,
    /// Its reading (when sent).
    pub analog: Option<u8>,
    /// Digital inputs, one bit each (when sent).
    pub digital_in: Option<u8>,
    /// Digital outputs, one bit each (when sent).
    pub digital_out: Option<u8>,
    /// Battery, 0.1 V units, 16-bit (newer firmware).
    pub battery_x10: Option<u16>,
    /// Whatever follows the fields above (newer firmware), unparsed.
    pub extra: Vec<u8>,
}

/// A little-endian reader that never reads past the end.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let bytes = self.data.get(self.pos..self.pos + N)?;
        self.pos += N;
        bytes.try_into().ok()
    }
    fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|[b]| b)
    }
    fn u16(&mut self) -> Option<u16> {
        self.take::<2>().map(u16::from_le_bytes)
    }
    fn i16(&mut self) -> Option<i16> {
        self.take::<2>().map(i16::from_le_bytes)
    }
}

/// Bytes of the mandatory part, up to and including the sonar count.
const FIXED_LEN: usize = 2 + 2 + 2 + 2 + 2 + 1 + 2 + 2 + 2 + 1 + 1;

impl Sip {
    /// Whether `packet` is a SIP (id 0x32 or 0x33).
    pub fn is_sip(packet: &Packet) -> bool {
        matches!(packet.id(), id::SIP_STOPPED | id::SIP_MOVING)
    }

    /// Parses a SIP packet. Optional trailing fields are read only while bytes remain.
    pub fn parse(packet: &Packet) -> Result<Self, SipError> {
        if !Self::is_sip(packet) {
            return Err(SipError::NotASip(packet.id()));
        }
        let data = packet.data();
        let truncated = |needed| SipError::Truncated {
            len: data.len(),
            needed,
        };
        if data.len() < FIXED_LEN {
            return Err(truncated(FIXED_LEN));
        }
        let mut r = Reader { data, pos: 0 };
        let mut sip = Sip {
            id: packet.id(),
            // the length check above makes these infallible
            x: r.u16().unwrap_or_default(),
            y: r.u16().unwrap_or_default(),
            th: r.i16().unwrap_or_default(),
            left_vel: r.i16().unwrap_or_default(),
            right_vel: r.i16().unwrap_or_default(),
            battery: r.u8().unwrap_or_default(),
            stall_bumpers: r.u16().unwrap_or_default(),
            control: r.i16().unwrap_or_default(),
            flags: r.u16().unwrap_or_default(),
            compass: r.u8().unwrap_or_default(),
            ..Default::default()
        };
        let count = r.u8().unwrap_or_default() as usize;
        if r.remaining() < count * 3 {
            return Err(truncated(FIXED_LEN + count * 3));
        }
        for _ in 0..count {
            let (Some(n), Some(range)) = (r.u8(), r.u16()) else {
                return Err(truncated(FIXED_LEN + count * 3));
            };
            sip.sonars.push((n, range));
        }
        sip.grip_state = r.u8();
        sip.analog_port = r.u8();
        sip.analog = r.u8();
        sip.digital_in = r.u8();
        sip.digital_out = r.u8();
        if r.remaining() >= 2 {
            sip.battery_x10 = r.u16();
        }
        sip.extra = data[r.pos..].to_vec();
        Ok(sip)
    }

    /// Encodes this SIP as a packet (the inverse of [`Sip::parse`], for tests and
    /// emulators). Optional fields are written up to the first `None`.
    pub fn to_packet(&self) -> Result<Packet, super::codec::CodecError> {
        let mut d = Vec::with_capacity(FIXED_LEN + 3 * self.sonars.len() + 8);
        d.extend(self.x.to_le_bytes());
        d.extend(self.y.to_le_bytes());
        d.extend(self.th.to_le_bytes());
        d.extend(self.left_vel.to_le_bytes());
        d.extend(self.right_vel.to_le_bytes());
        d.push(self.battery);
        d.extend(self.stall_bumpers.to_le_bytes());
        d.extend(self.control.to_le_bytes());
        d.extend(self.flags.to_le_bytes());
        d.push(self.compass);
        d.push(self.sonars.len() as u8);
        for (n, range) in &self.sonars {
            d.push(*n);
            d.extend(range.to_le_bytes());
        }
        let optional = [
            self.grip_state,
            self.analog_port,
            self.analog,
            self.digital_in,
            self.digital_out,
        ];
        let mut complete = true;
        for b in optional {
            match b {
                Some(b) if complete => d.push(b),
                _ => complete = false,
            }
        }
        if complete {
            if let Some(b) = self.battery_x10 {
                d.extend(b.to_le_bytes());
                d.extend(&self.extra);
            } else if self.extra.len() == 1 {
                // One byte after the 8-bit fields: `parse` keeps it as `extra` (too short
                // for the 16-bit battery), so it is written back.
                d.extend(&self.extra);
            }
        }
        Packet::new(self.id, d)
    }

    /// Motors enabled (flags bit 0).
    pub fn motors_enabled(&self) -> bool {
        self.flags & 1 != 0
    }
}

/// The modulus of the X/Y counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PositionWrap {
    /// 15 bits (ARCOS firmware; ARIA masks with 0x7FFF). Also correct for AMRISim's signed
    /// 16-bit values: a counter that wraps modulo 2¹⁶ also wraps consistently modulo 2¹⁵,
    /// so this is the safe default as long as the robot moves less than 2¹⁴ units
    /// (≈ 8 m with `amigo`) between SIPs.
    #[default]
    Bits15,
    /// 16 bits (AMRISim's signed 16-bit X/Y).
    Bits16,
}

impl PositionWrap {
    fn modulus(self) -> i64 {
        match self {
            PositionWrap::Bits15 => 1 << 15,
            PositionWrap::Bits16 => 1 << 16,
        }
    }
}

/// Keeps a continuous count from a wrapping counter: each new reading moves the count by
/// the shortest signed difference modulo 2^bits, so a step of less than half the modulus
/// between readings is tracked exactly. The first reading is taken as a signed value in
/// the modulus (odometry starts at 0 on each connection, so a robot backing up from the
/// origin reads as negative).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Unwrapper {
    wrap: PositionWrap,
    last: Option<i64>,
    total: i64,
}

impl Unwrapper {
    /// An unwrapper of `wrap`-bit counters, starting at the origin.
    pub fn new(wrap: PositionWrap) -> Self {
        Self {
            wrap,
            last: None,
            total: 0,
        }
    }

    /// Forgets the history (a new connection: odometry restarted).
    pub fn reset(&mut self) {
        self.last = None;
        self.total = 0;
    }

    /// Feeds a raw reading; returns the continuous count. O(1).
    pub fn update(&mut self, raw: u16) -> i64 {
        let m = self.wrap.modulus();
        let value = i64::from(raw).rem_euclid(m);
        match self.last {
            None => {
                self.total = if value >= m / 2 { value - m } else { value };
            }
            Some(last) => {
                let mut delta = (value - last).rem_euclid(m);
                if delta >= m / 2 {
                    delta -= m;
                }
                self.total += delta;
            }
        }
        self.last = Some(value);
        self.total
    }
}

/// The robot state of one SIP, in SI units (m, m/s, rad, rad/s, V).
#[derive(Debug, Clone, PartialEq)]
pub struct SipState {
    /// The pose, continuous across X/Y wraps. For an [`ArcosRobot`](super::ArcosRobot)
    /// it is the odometry of the current connection (starting at (0, 0, 0)); the
    /// [`ArcosSupervisor`](super::ArcosSupervisor) composes it with the pose at which the
    /// previous connection ended, so it also continues across reconnects. θ in (−π, π].
    pub pose: Pose2,
    /// The odometry of this connection alone (unwrapped, starts at the origin).
    pub odometry: Pose2,
    /// Wheel speeds, m/s.
    pub left_m_s: f64,
    /// Right wheel speed, m/s.
    pub right_m_s: f64,
    /// Forward speed (left + right) / 2, m/s.
    pub v: f64,
    /// Turn rate (right − left) / 2 × DiffConv, rad/s, counter-clockwise positive.
    pub omega: f64,
    /// Battery, V (the 16-bit field when present).
    pub battery_v: f64,
    /// Whether the motors are enabled (flags bit 0).
    pub motors_enabled: bool,
    /// The robot reports itself moving (SIP id 0x33).
    pub moving: bool,
    /// The left wheel is stalled.
    pub left_stalled: bool,
    /// The right wheel is stalled.
    pub right_stalled: bool,
    /// The bumper bits of the stall/bumper word (bits 1-7 front, 9-15 rear).
    pub bumpers: u16,
    /// SIPs received on this connection, counting from 1.
    pub seq: u64,
    /// When the SIP was received.
    pub received_at: std::time::Instant,
    /// The SIP as received.
    pub raw: Sip,
}

impl SipState {
    /// Converts a SIP with the robot's `units`, feeding X and Y to their unwrappers.
    pub fn from_sip(
        raw: Sip,
        units: &ArcosUnits,
        unwrap_x: &mut Unwrapper,
        unwrap_y: &mut Unwrapper,
        seq: u64,
        received_at: std::time::Instant,
    ) -> Self {
        let x = unwrap_x.update(raw.x) as f64 * units.dist_conv_mm / 1000.0;
        let y = unwrap_y.update(raw.y) as f64 * units.dist_conv_mm / 1000.0;
        let theta = wrap_angle(f64::from(raw.th) * units.angle_conv_rad);
        let left_mm = f64::from(raw.left_vel) * units.vel_conv_mm_s;
        let right_mm = f64::from(raw.right_vel) * units.vel_conv_mm_s;
        let odometry = Pose2::new(x, y, theta);
        let battery_v = raw.battery_x10.map_or(f64::from(raw.battery), f64::from) * 0.1;
        Self {
            pose: odometry,
            odometry,
            left_m_s: left_mm / 1000.0,
            right_m_s: right_mm / 1000.0,
            v: (left_mm + right_mm) / 2000.0,
            omega: (right_mm - left_mm) / 2.0 * units.diff_conv_per_mm,
            battery_v,
            motors_enabled: raw.motors_enabled(),
            moving: raw.id == id::SIP_MOVING,
            left_stalled: raw.stall_bumpers & 0x0001 != 0,
            right_stalled: raw.stall_bumpers & 0x0100 != 0,
            bumpers: raw.stall_bumpers & !0x0101,
            seq,
            received_at,
            raw,
        }
    }
}

/// `origin ⊕ local`: the pose `local`, given in a frame whose origin is at `origin`,
/// expressed in the outer frame (SE(2) composition). θ wrapped to (−π, π].
pub fn compose(origin: &Pose2, local: &Pose2) -> Pose2 {
    let (s, c) = origin.theta.sin_cos();
    Pose2::new(
        origin.x + c * local.x - s * local.y,
        origin.y + s * local.x + c * local.y,
        wrap_angle(origin.theta + local.theta),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    fn sample() -> Sip {
        Sip {
            id: id::SIP_MOVING,
            x: 1000,
            y: (-500i16) as u16,
            th: 1024, // ≈ π/2
            left_vel: 100,
            right_vel: 300,
            battery: 129,
            stall_bumpers: 0x0101 | 0x0002,
            control: 7,
            flags: 0x0001,
            compass: 45,
            sonars: vec![(0, 500), (3, 1200)],
            ..Default::default()
        }
    }

    #[test]
    fn parses_the_mandatory_fields() {
        let packet = sample().to_packet().unwrap();
        let sip = Sip::parse(&packet).unwrap();
        assert_eq!(sip, sample());
        assert!(sip.motors_enabled());
        assert_eq!(sip.grip_state, None);
        assert!(sip.extra.is_empty());
    }

    #[test]
    fn reads_optional_fields_only_while_bytes_remain() {
        let mut with = sample();
        with.grip_state = Some(1);
        with.analog_port = Some(2);
        with.analog = Some(3);
        with.digital_in = Some(4);
        with.digital_out = Some(5);
        with.battery_x10 = Some(131);
        with.extra = vec![9, 8, 7];
        let sip = Sip::parse(&with.to_packet().unwrap()).unwrap();
        assert_eq!(sip, with);

        // only three of the optional bytes
        let mut data = sample().to_packet().unwrap().data().to_vec();
        data.extend([1, 2, 3]);
        let sip = Sip::parse(&Packet::new(0x32, data).unwrap()).unwrap();
        assert_eq!(
            (sip.grip_state, sip.analog_port, sip.analog, sip.digital_in),
            (Some(1), Some(2), Some(3), None)
        );
        assert_eq!(sip.battery_x10, None);

        // one byte of battery_x10 is not a battery_x10
        let mut data = sample().to_packet().unwrap().data().to_vec();
        data.extend([1, 2, 3, 4, 5, 6]);
        let sip = Sip::parse(&Packet::new(0x32, data).unwrap()).unwrap();
        assert_eq!(sip.battery_x10, None);
        assert_eq!(sip.extra, vec![6]);
    }

    #[test]
    fn rejects_truncated_and_foreign_packets() {
        let full = sample().to_packet().unwrap();
        for len in 0..full.data().len() {
            let cut = Packet::new(0x32, full.data()[..len].to_vec()).unwrap();
            assert!(
                matches!(Sip::parse(&cut), Err(SipError::Truncated { .. })),
                "{len}"
            );
        }
        assert_eq!(
            Sip::parse(&Packet::new(0x20, vec![]).unwrap()),
            Err(SipError::NotASip(0x20))
        );
    }

    #[test]
    fn converts_to_si() {
        let units = ArcosUnits::amigo();
        let (mut ux, mut uy) = (Unwrapper::default(), Unwrapper::default());
        let s = SipState::from_sip(
            sample(),
            &units,
            &mut ux,
            &mut uy,
            1,
            std::time::Instant::now(),
        );
        assert_abs_diff_eq!(s.pose.x, 1000.0 * 0.5083e-3, epsilon = 1e-12);
        assert_abs_diff_eq!(s.pose.y, -500.0 * 0.5083e-3, epsilon = 1e-12);
        assert_abs_diff_eq!(s.pose.theta, 1024.0 * 0.001534, epsilon = 1e-12);
        assert_abs_diff_eq!(s.left_m_s, 0.1, epsilon = 1e-12);
        assert_abs_diff_eq!(s.right_m_s, 0.3, epsilon = 1e-12);
        assert_abs_diff_eq!(s.v, 0.2, epsilon = 1e-12);
        assert_abs_diff_eq!(s.omega, 100.0 * 0.011, epsilon = 1e-12);
        assert_abs_diff_eq!(s.battery_v, 12.9, epsilon = 1e-12);
        assert!(s.motors_enabled && s.moving && s.left_stalled && s.right_stalled);
        assert_eq!(s.bumpers, 0x0002);
    }

    #[test]
    fn unwraps_15_bit_counters() {
        let mut u = Unwrapper::new(PositionWrap::Bits15);
        assert_eq!(u.update(32_700), 32_700 - 32_768, "first reading is signed");
        u.reset();
        assert_eq!(u.update(32_700), -68);
        assert_eq!(u.update(10), 10);
        u.reset();
        assert_eq!(u.update(16_000), 16_000);
        assert_eq!(u.update(32_000), 32_000);
        assert_eq!(u.update(100), 32_868, "forward across the wrap");
        assert_eq!(u.update(32_000), 32_000, "and back");
        // the sign bit of an AMRISim signed value is ignored consistently
        assert_eq!(u.update(32_000 | 0x8000), 32_000);
    }

    #[test]
    fn unwraps_16_bit_signed_counters() {
        let mut u = Unwrapper::new(PositionWrap::Bits16);
        assert_eq!(u.update((-5i16) as u16), -5);
        assert_eq!(u.update(100), 100);
        u.reset();
        assert_eq!(u.update(32_760), 32_760);
        assert_eq!(u.update((-32_760i16) as u16), 32_776, "signed wrap forward");
    }

    #[test]
    fn composes_poses() {
        let origin = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let p = compose(&origin, &Pose2::new(1.0, 0.0, 0.5));
        assert_abs_diff_eq!(p.x, 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.y, 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.theta, std::f64::consts::FRAC_PI_2 + 0.5, epsilon = 1e-12);
    }

    /// Found by the `arcos_decode` fuzz target: a SIP with exactly one byte after the
    /// optional 8-bit fields parses with `extra: [b]` and no 16-bit battery, and
    /// `to_packet` dropped that byte, so the SIP did not survive a round trip.
    #[test]
    fn one_trailing_byte_survives_a_round_trip() {
        let mut data = Sip {
            id: 0x33,
            ..Default::default()
        }
        .to_packet()
        .unwrap()
        .data()
        .to_vec();
        data.extend([103, 51, 51, 239, 222, 16]); // gripper … digital out, then one byte
        let packet = Packet::new(0x33, data).unwrap();
        let sip = Sip::parse(&packet).unwrap();
        assert_eq!((sip.digital_out, sip.battery_x10), (Some(222), None));
        assert_eq!(sip.extra, [16]);
        assert_eq!(sip.to_packet().unwrap(), packet);
        assert_eq!(Sip::parse(&sip.to_packet().unwrap()).unwrap(), sip);
    }

    proptest! {
        /// A walk of steps below half the modulus is tracked exactly, whatever the wraps.
        #[test]
        fn unwrapper_tracks_a_walk(
            start in -100_000i64..100_000,
            steps in proptest::collection::vec(-16_000i64..16_000, 0..200),
            sixteen in any::<bool>(),
        ) {
            let (wrap, m) = if sixteen { (PositionWrap::Bits16, 65_536) } else { (PositionWrap::Bits15, 32_768) };
            let mut u = Unwrapper::new(wrap);
            let mut truth = start;
            let first = u.update(truth.rem_euclid(65_536) as u16);
            // the first reading is only known modulo m
            prop_assert_eq!((first - truth).rem_euclid(m), 0);
            let offset = first - truth;
            for s in steps {
                truth += s;
                let got = u.update(truth.rem_euclid(65_536) as u16);
                prop_assert_eq!(got, truth + offset);
            }
        }

        #[test]
        fn sip_parse_never_panics(id in prop_oneof![Just(0x32u8), Just(0x33u8)], data in proptest::collection::vec(any::<u8>(), 0..197)) {
            let _ = Sip::parse(&Packet::new(id, data).unwrap());
        }

        #[test]
        fn parsed_sips_round_trip(data in proptest::collection::vec(any::<u8>(), 19..60)) {
            if let Ok(sip) = Sip::parse(&Packet::new(0x33, data).unwrap()) {
                prop_assert_eq!(Sip::parse(&sip.to_packet().unwrap()).unwrap(), sip);
            }
        }

        #[test]
        fn sip_round_trip(
            x in any::<u16>(), y in any::<u16>(), th in any::<i16>(), l in any::<i16>(), r in any::<i16>(),
            sonars in proptest::collection::vec((any::<u8>(), any::<u16>()), 0..16),
            optional in proptest::option::of((any::<[u8; 5]>(), any::<u16>(), proptest::collection::vec(any::<u8>(), 0..8))),
        ) {
            let mut sip = Sip { id: 0x32, x, y, th, left_vel: l, right_vel: r, sonars, ..Default::default() };
            if let Some((b, batt, extra)) = optional {
                sip.grip_state = Some(b[0]);
                sip.analog_port = Some(b[1]);
                sip.analog = Some(b[2]);
                sip.digital_in = Some(b[3]);
                sip.digital_out = Some(b[4]);
                sip.battery_x10 = Some(batt);
                sip.extra = extra;
            }
            prop_assert_eq!(Sip::parse(&sip.to_packet().unwrap()).unwrap(), sip);
        }
    }
}
