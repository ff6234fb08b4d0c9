//! ARCOS packet framing and client commands (ARIA's `ArRobotPacket.cpp`, `ArCommands.h`; the
//! p2os driver's `packet.cpp`).
//!
//! ```text
//! FA FB | N | ID | args… | CKhi CKlo
//! ```
//!
//! `N` counts `ID`, the arguments and the checksum (`3 ≤ N ≤ 200`); the checksum adds
//! big-endian 16-bit words and XORs a last odd byte. Argument encodings, worked packets and
//! the command ids: docs/gateway.md, "Packets".

use bytes::{Buf, BufMut, BytesMut};

/// The two sync bytes every packet starts with.
pub const HEADER: [u8; 2] = [0xFA, 0xFB];
/// The largest `N` (ID + arguments + checksum) a packet may declare.
pub const MAX_COUNT: u8 = 200;
/// The smallest `N`: an ID and the checksum.
pub const MIN_COUNT: u8 = 3;
/// The largest payload (ID + arguments), in bytes.
pub const MAX_PAYLOAD: usize = MAX_COUNT as usize - 2;
/// The largest string argument: the payload minus ID, type byte and length byte.
pub const MAX_STRING: usize = MAX_PAYLOAD - 3;

/// Argument type byte: a non-negative integer follows.
pub const ARG_INT_POS: u8 = 0x3B;
/// Argument type byte: a negative integer follows (its magnitude is sent).
pub const ARG_INT_NEG: u8 = 0x1B;
/// Argument type byte: a length-prefixed string follows.
pub const ARG_STRING: u8 = 0x2B;

/// Command ids (ARIA's `ArCommands.h`). `SYNC0..SYNC2` share ids 0..2 with PULSE, OPEN and
/// CLOSE; they mean SYNC only during the handshake.
pub mod id {
    /// First handshake request.
    pub const SYNC0: u8 = 0;
    /// Second handshake request.
    pub const SYNC1: u8 = 1;
    /// Third handshake request (the reply carries the robot's identity).
    pub const SYNC2: u8 = 2;
    /// Keeps the connection alive.
    pub const PULSE: u8 = 0;
    /// Starts the robot's server.
    pub const OPEN: u8 = 1;
    /// Closes the connection.
    pub const CLOSE: u8 = 2;
    /// Enables (1) or disables (0) the motors.
    pub const ENABLE: u8 = 4;
    /// Translational acceleration, mm/s².
    pub const SETA: u8 = 5;
    /// Maximum translational speed, mm/s.
    pub const SETV: u8 = 6;
    /// Reset odometry to the origin.
    pub const SETO: u8 = 7;
    /// Maximum rotational speed, °/s.
    pub const SETRV: u8 = 10;
    /// Translational velocity, mm/s.
    pub const VEL: u8 = 11;
    /// Request a CONFIG packet (reply id 0x20).
    pub const CONFIG: u8 = 18;
    /// Rotational velocity, °/s, counter-clockwise positive.
    pub const RVEL: u8 = 21;
    /// Rotational acceleration, °/s².
    pub const SETRA: u8 = 23;
    /// Stops the robot, decelerating.
    pub const STOP: u8 = 29;
    /// Independent wheel velocities: high byte left, low byte right, signed, in units of
    /// the robot's Vel2Divisor.
    pub const VEL2: u8 = 32;
    /// Emergency stop: stops at once.
    pub const ESTOP: u8 = 55;
    /// Server information packet: robot stopped.
    pub const SIP_STOPPED: u8 = 0x32;
    /// Server information packet: robot moving.
    pub const SIP_MOVING: u8 = 0x33;
    /// Reply to CONFIG.
    pub const CONFIG_REPLY: u8 = 0x20;
}

/// Errors of framing, argument encoding and decoding.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// A header declared an `N` outside `3..=200`.
    #[error("bad packet length byte {n} (must be {MIN_COUNT}..={MAX_COUNT})")]
    BadLength {
        /// The length byte received.
        n: u8,
    },
    /// The checksum sent does not match the one computed over the payload.
    #[error("bad checksum: computed {computed:#06x}, received {received:#06x}")]
    BadChecksum {
        /// The checksum computed over the payload.
        computed: u16,
        /// The checksum the packet carries.
        received: u16,
    },
    /// A payload longer than a packet can carry.
    #[error("payload of {len} bytes exceeds {MAX_PAYLOAD}")]
    PayloadTooLong {
        /// The payload's length (bytes).
        len: usize,
    },
    /// An integer argument whose magnitude does not fit 16 bits.
    #[error("integer argument {value} out of range ±65535")]
    IntOutOfRange {
        /// The argument.
        value: i32,
    },
    /// Argument bytes that do not form an ARCOS argument.
    #[error("malformed argument of command {id}: {reason}")]
    MalformedArgument {
        /// The command's id.
        id: u8,
        /// What is wrong with the bytes.
        reason: &'static str,
    },
}

/// The ARCOS checksum of a payload (ID and arguments): the sum of big-endian 16-bit
/// words modulo 2¹⁶, with a last odd byte XORed into the low byte. O(n).
pub fn checksum(payload: &[u8]) -> u16 {
    let mut sum: u16 = 0;
    let mut words = payload.chunks_exact(2);
    for w in &mut words {
        sum = sum.wrapping_add(u16::from_be_bytes([w[0], w[1]]));
    }
    if let [last] = words.remainder() {
        sum ^= u16::from(*last);
    }
    sum
}

/// One framed packet: an id and its data bytes (everything between the id and the
/// checksum). Robot-to-client packets (SIPs, SYNC replies) carry raw data; client
/// commands are built from a [`Command`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    id: u8,
    data: Vec<u8>,
}

impl Packet {
    /// A packet of `id` and `data`; fails if the payload exceeds [`MAX_PAYLOAD`].
    pub fn new(id: u8, data: Vec<u8>) -> Result<Self, CodecError> {
        let len = data.len() + 1;
        if len > MAX_PAYLOAD {
            return Err(CodecError::PayloadTooLong { len });
        }
        Ok(Self { id, data })
    }

    /// The packet id (command number, or the SIP/reply type).
    pub fn id(&self) -> u8 {
        self.id
    }

    /// The data bytes after the id.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Appends the framed packet to `out`.
    pub fn encode_into(&self, out: &mut BytesMut) {
        let count = (self.data.len() + 3) as u8; // ≤ 200 by construction
        out.reserve(count as usize + 3);
        out.put_slice(&HEADER);
        out.put_u8(count);
        let start = out.len();
        out.put_u8(self.id);
        out.put_slice(&self.data);
        let ck = checksum(&out[start..]);
        out.put_u16(ck); // big-endian: high byte first
    }

    /// The framed bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = BytesMut::new();
        self.encode_into(&mut out);
        out.to_vec()
    }
}

/// A command argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Arg {
    /// No argument (PULSE, OPEN, CLOSE, STOP, SYNCs).
    None,
    /// A signed integer, |value| ≤ 65535.
    Int(i32),
    /// A string of at most [`MAX_STRING`] bytes.
    Str(Vec<u8>),
}

/// A client-to-robot command: an id and one argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Command {
    /// The command id ([`id`]).
    pub id: u8,
    /// Its argument.
    pub arg: Arg,
}

impl Command {
    /// A command without argument.
    pub const fn bare(id: u8) -> Self {
        Self { id, arg: Arg::None }
    }

    /// A command with an integer argument (the caller keeps |value| ≤ 65535; `i16` always
    /// fits).
    pub const fn int(id: u8, value: i16) -> Self {
        Self {
            id,
            arg: Arg::Int(value as i32),
        }
    }

    /// SYNC0, SYNC1 or SYNC2 (`step` 0..=2).
    pub const fn sync(step: u8) -> Self {
        Self::bare(step)
    }
    /// PULSE (keeps the connection alive).
    pub const fn pulse() -> Self {
        Self::bare(id::PULSE)
    }
    /// OPEN (starts the robot's server).
    pub const fn open() -> Self {
        Self::bare(id::OPEN)
    }
    /// CLOSE (ends the connection).
    pub const fn close() -> Self {
        Self::bare(id::CLOSE)
    }
    /// STOP (decelerates to rest).
    pub const fn stop() -> Self {
        Self::bare(id::STOP)
    }
    /// ESTOP (stops at once).
    pub const fn estop() -> Self {
        Self::bare(id::ESTOP)
    }
    /// ENABLE 1 (motors on) or ENABLE 0.
    pub const fn enable(on: bool) -> Self {
        Self::int(id::ENABLE, on as i16)
    }
    /// VEL: translational velocity, mm/s.
    pub const fn vel(mm_s: i16) -> Self {
        Self::int(id::VEL, mm_s)
    }
    /// RVEL: rotational velocity, °/s, counter-clockwise positive.
    pub const fn rvel(deg_s: i16) -> Self {
        Self::int(id::RVEL, deg_s)
    }

    /// VEL2: independent wheel velocities in units of the robot's Vel2Divisor.
    ///
    /// The two signed bytes are packed as ARIA's `com2Bytes` does: the 16-bit pattern
    /// `(left as u8) << 8 | (right as u8)`, read as an `i16`, is sent as an ordinary
    /// integer argument — sign byte `0x1B` and the magnitude when the pattern's top bit
    /// (left < 0) is set. The robot undoes the sign and recovers the same 16 bits, so left
    /// is the high byte and right the low byte of the value. Left 10, right 5 is the value
    /// 0x0A05, sent `3B 05 0A`.
    pub const fn vel2(left: i8, right: i8) -> Self {
        let pattern = ((left as u8 as u16) << 8) | (right as u8 as u16);
        Self::int(id::VEL2, pattern as i16)
    }

    /// The two wheel bytes `(left, right)` of a VEL2 command, inverse of [`Command::vel2`].
    pub fn vel2_bytes(&self) -> Option<(i8, i8)> {
        match (self.id, &self.arg) {
            (id::VEL2, Arg::Int(v)) => {
                let bits = *v as u16; // two's complement: the sign-applied value's low 16 bits
                Some(((bits >> 8) as u8 as i8, bits as u8 as i8))
            }
            _ => None,
        }
    }

    /// The integer argument, if any.
    pub fn int_arg(&self) -> Option<i32> {
        match self.arg {
            Arg::Int(v) => Some(v),
            _ => None,
        }
    }

    /// The packet carrying this command.
    pub fn to_packet(&self) -> Result<Packet, CodecError> {
        let data = match &self.arg {
            Arg::None => Vec::new(),
            Arg::Int(v) => {
                let mag = v.unsigned_abs();
                if mag > u32::from(u16::MAX) {
                    return Err(CodecError::IntOutOfRange { value: *v });
                }
                let [lo, hi] = (mag as u16).to_le_bytes();
                let ty = if *v >= 0 { ARG_INT_POS } else { ARG_INT_NEG };
                vec![ty, lo, hi]
            }
            Arg::Str(s) => {
                if s.len() > MAX_STRING {
                    return Err(CodecError::PayloadTooLong { len: s.len() + 3 });
                }
                let mut d = Vec::with_capacity(s.len() + 2);
                d.push(ARG_STRING);
                d.push(s.len() as u8);
                d.extend_from_slice(s);
                d
            }
        };
        Packet::new(self.id, data)
    }

    /// The framed bytes of this command.
    pub fn to_bytes(&self) -> Result<Vec<u8>, CodecError> {
        Ok(self.to_packet()?.to_bytes())
    }

    /// Parses a packet as a command (what a robot does with what it receives). A negative
    /// integer of magnitude 0 parses as `Int(0)`.
    pub fn from_packet(packet: &Packet) -> Result<Self, CodecError> {
        let id = packet.id;
        let arg = match packet.data.as_slice() {
            [] => Arg::None,
            [ARG_INT_POS, lo, hi] => Arg::Int(i32::from(u16::from_le_bytes([*lo, *hi]))),
            [ARG_INT_NEG, lo, hi] => Arg::Int(-i32::from(u16::from_le_bytes([*lo, *hi]))),
            [ARG_INT_POS | ARG_INT_NEG, ..] => {
                return Err(CodecError::MalformedArgument {
                    id,
                    reason: "integer argument must be exactly 2 bytes",
                });
            }
            [ARG_STRING, len, rest @ ..] => {
                if rest.len() != *len as usize {
                    return Err(CodecError::MalformedArgument {
                        id,
                        reason: "string length byte disagrees with the packet length",
                    });
                }
                Arg::Str(rest.to_vec())
            }
            _ => {
                return Err(CodecError::MalformedArgument {
                    id,
                    reason: "unknown argument type byte",
                });
            }
        };
        Ok(Self { id, arg })
    }
}

/// An incremental packet decoder over a [`BytesMut`] (bytes as they arrive from a
/// stream).
///
/// [`decode`](PacketDecoder::decode) returns `Ok(Some(packet))` for each valid packet,
/// `Ok(None)` when it needs more bytes, and `Err` for a header with a bad length or a
/// packet with a bad checksum — after which it has dropped the header's first byte, so
/// calling again resynchronises on the next `FA FB`. Bytes before a header are skipped
/// silently and counted ([`skipped`](PacketDecoder::skipped)). Never panics; each call
/// is O(bytes examined).
#[derive(Debug, Default, Clone)]
pub struct PacketDecoder {
    skipped: u64,
}

impl PacketDecoder {
    /// A decoder with an empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes discarded so far while looking for a header.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Decodes the next packet from the front of `buf`, consuming what it used.
    pub fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Packet>, CodecError> {
        // Find "FA FB"; keep a trailing lone FA, it may be the start of one.
        let start = buf
            .windows(2)
            .position(|w| w == HEADER)
            .unwrap_or_else(|| buf.len() - usize::from(buf.last() == Some(&HEADER[0])));
        if start > 0 {
            self.skipped += start as u64;
            buf.advance(start);
        }
        if buf.len() < 3 {
            return Ok(None);
        }
        let n = buf[2];
        if !(MIN_COUNT..=MAX_COUNT).contains(&n) {
            buf.advance(1);
            self.skipped += 1;
            return Err(CodecError::BadLength { n });
        }
        let total = 3 + n as usize;
        if buf.len() < total {
            return Ok(None);
        }
        let payload = &buf[3..total - 2];
        let received = u16::from_be_bytes([buf[total - 2], buf[total - 1]]);
        let computed = checksum(payload);
        if computed != received {
            buf.advance(1);
            self.skipped += 1;
            return Err(CodecError::BadChecksum { computed, received });
        }
        let packet = Packet {
            id: payload[0],
            data: payload[1..].to_vec(),
        };
        buf.advance(total);
        Ok(Some(packet))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    #[test]
    fn worked_packets_encode_byte_for_byte() {
        let cases = [
            (Command::sync(0), "FA FB 03 00 00 00"),
            (Command::enable(true), "FA FB 06 04 3B 01 00 05 3B"),
            (Command::vel(200), "FA FB 06 0B 3B C8 00 D3 3B"),
            (Command::vel(-200), "FA FB 06 0B 1B C8 00 D3 1B"),
            (Command::rvel(30), "FA FB 06 15 3B 1E 00 33 3B"),
            // left 200 mm/s, right 100 mm/s at Vel2Divisor 20 mm/s → 10, 5
            (Command::vel2(10, 5), "FA FB 06 20 3B 05 0A 25 45"),
        ];
        for (cmd, expected) in cases {
            assert_eq!(cmd.to_bytes().unwrap(), hex(expected), "{cmd:?}");
        }
    }

    #[test]
    fn worked_packets_decode() {
        let mut buf = BytesMut::from(&hex("FA FB 06 20 3B 05 0A 25 45 FA FB 03 00 00 00")[..]);
        let mut dec = PacketDecoder::new();
        let p = dec.decode(&mut buf).unwrap().unwrap();
        let c = Command::from_packet(&p).unwrap();
        assert_eq!(c.vel2_bytes(), Some((10, 5)));
        let p = dec.decode(&mut buf).unwrap().unwrap();
        assert_eq!((p.id(), p.data()), (0, &[][..]));
        assert_eq!(dec.decode(&mut buf).unwrap(), None);
        assert!(buf.is_empty());
    }

    #[test]
    fn vel2_negative_left_uses_the_negative_type_byte() {
        // left −1 (0xFF), right 0 → pattern 0xFF00 = −256 → 1B 00 01
        let bytes = Command::vel2(-1, 0).to_bytes().unwrap();
        assert_eq!(&bytes[3..7], &[0x20, 0x1B, 0x00, 0x01]);
        // right negative alone keeps the positive type: 0x01FF
        let bytes = Command::vel2(1, -1).to_bytes().unwrap();
        assert_eq!(&bytes[3..7], &[0x20, 0x3B, 0xFF, 0x01]);
        // the extreme pattern 0x8000 has magnitude 32768
        let c = Command::vel2(-128, 0);
        let p = c.to_packet().unwrap();
        assert_eq!(p.data(), &[0x1B, 0x00, 0x80]);
        let back = Command::from_packet(&p).unwrap();
        assert_eq!(back.vel2_bytes(), Some((-128, 0)));
    }

    #[test]
    fn checksum_handles_odd_lengths() {
        assert_eq!(checksum(&[]), 0);
        assert_eq!(checksum(&[0x12]), 0x0012);
        assert_eq!(checksum(&[0x12, 0x34, 0x56]), 0x1234 ^ 0x56);
        assert_eq!(checksum(&[0xFF, 0xFF, 0x00, 0x02]), 0x0001);
    }

    #[test]
    fn decoder_skips_garbage_and_waits_for_more() {
        let mut dec = PacketDecoder::new();
        let mut buf = BytesMut::from(&[0x00, 0x11, 0xFA][..]);
        assert_eq!(dec.decode(&mut buf).unwrap(), None);
        assert_eq!(&buf[..], &[0xFA], "a trailing FA is kept");
        buf.extend_from_slice(&[0xFB, 0x03]);
        assert_eq!(dec.decode(&mut buf).unwrap(), None);
        buf.extend_from_slice(&[0x00, 0x00]);
        assert_eq!(dec.decode(&mut buf).unwrap(), None);
        buf.extend_from_slice(&[0x00]);
        let p = dec.decode(&mut buf).unwrap().unwrap();
        assert_eq!(p.id(), 0);
        assert_eq!(dec.skipped(), 2);
    }

    #[test]
    fn decoder_rejects_bad_length_and_checksum() {
        let mut dec = PacketDecoder::new();
        let mut buf = BytesMut::from(&hex("FA FB 02 00 00")[..]);
        assert_eq!(dec.decode(&mut buf), Err(CodecError::BadLength { n: 2 }));
        let mut buf = BytesMut::from(&hex("FA FB C9 00")[..]);
        assert_eq!(dec.decode(&mut buf), Err(CodecError::BadLength { n: 201 }));
        let mut buf = BytesMut::from(&hex("FA FB 06 0B 3B C8 00 D3 3C FA FB 03 00 00 00")[..]);
        assert_eq!(
            dec.decode(&mut buf),
            Err(CodecError::BadChecksum {
                computed: 0xD33B,
                received: 0xD33C
            })
        );
        let p = dec.decode(&mut buf).unwrap().unwrap();
        assert_eq!(p.id(), 0);
    }

    #[test]
    fn packet_size_limits() {
        assert!(Packet::new(0, vec![0; MAX_PAYLOAD - 1]).is_ok());
        assert!(Packet::new(0, vec![0; MAX_PAYLOAD]).is_err());
        let max = Command {
            id: 9,
            arg: Arg::Str(vec![b'a'; MAX_STRING]),
        };
        let bytes = max.to_bytes().unwrap();
        assert_eq!(bytes[2], MAX_COUNT);
        let over = Command {
            id: 9,
            arg: Arg::Str(vec![b'a'; MAX_STRING + 1]),
        };
        assert!(over.to_bytes().is_err());
        let big = Command {
            id: 9,
            arg: Arg::Int(65_536),
        };
        assert_eq!(
            big.to_bytes(),
            Err(CodecError::IntOutOfRange { value: 65_536 })
        );
    }

    #[test]
    fn malformed_arguments_are_typed_errors() {
        for data in [
            vec![0x3B, 1],
            vec![0x1B, 1, 2, 3],
            vec![0x2B, 3, b'a'],
            vec![0x77],
        ] {
            let p = Packet::new(4, data).unwrap();
            assert!(matches!(
                Command::from_packet(&p),
                Err(CodecError::MalformedArgument { id: 4, .. })
            ));
        }
    }

    /// Decodes everything in `bytes`, collecting packets and errors.
    fn decode_all(bytes: &[u8]) -> (Vec<Packet>, usize) {
        let mut dec = PacketDecoder::new();
        let mut buf = BytesMut::from(bytes);
        let mut packets = Vec::new();
        let mut errors = 0;
        loop {
            match dec.decode(&mut buf) {
                Ok(Some(p)) => packets.push(p),
                Ok(None) => break,
                Err(_) => errors += 1,
            }
        }
        (packets, errors)
    }

    /// Whether `p`'s frame occurs verbatim in `stream` with a checksum that verifies by an
    /// independent computation (u32 sum, no shared code): the only way a packet other than
    /// the ones sent may be accepted is such a collision.
    fn occurs_validly(stream: &[u8], p: &Packet) -> bool {
        let frame = p.to_bytes();
        let n = frame.len();
        let payload = &frame[3..n - 2];
        let mut sum: u32 = 0;
        let mut i = 0;
        while i + 1 < payload.len() {
            sum += ((payload[i] as u32) << 8) | payload[i + 1] as u32;
            i += 2;
        }
        let mut ck = (sum & 0xFFFF) as u16;
        if i < payload.len() {
            ck ^= payload[i] as u16;
        }
        ck == u16::from_be_bytes([frame[n - 2], frame[n - 1]])
            && frame[2] as usize == n - 3
            && stream.windows(n).any(|w| w == frame.as_slice())
    }

    fn arb_command() -> impl Strategy<Value = Command> {
        let arg = prop_oneof![
            Just(Arg::None),
            (-65_535i32..=65_535).prop_map(Arg::Int),
            proptest::collection::vec(any::<u8>(), 0..=MAX_STRING).prop_map(Arg::Str),
        ];
        (any::<u8>(), arg).prop_map(|(id, arg)| Command { id, arg })
    }

    proptest! {
        #[test]
        fn command_round_trip(cmd in arb_command()) {
            let bytes = cmd.to_bytes().unwrap();
            prop_assert_eq!(bytes[2] as usize, bytes.len() - 3);
            let (packets, errors) = decode_all(&bytes);
            prop_assert_eq!(errors, 0);
            prop_assert_eq!(packets.len(), 1);
            prop_assert_eq!(Command::from_packet(&packets[0]).unwrap(), cmd);
        }

        #[test]
        fn vel2_round_trip(left in any::<i8>(), right in any::<i8>()) {
            let cmd = Command::vel2(left, right);
            let (packets, _) = decode_all(&cmd.to_bytes().unwrap());
            let back = Command::from_packet(&packets[0]).unwrap();
            prop_assert_eq!(back.vel2_bytes(), Some((left, right)));
            // the sign byte follows the left wheel's sign
            let ty = packets[0].data()[0];
            prop_assert_eq!(ty == ARG_INT_NEG, left < 0);
        }

        #[test]
        fn packet_round_trip(id in any::<u8>(), data in proptest::collection::vec(any::<u8>(), 0..MAX_PAYLOAD)) {
            let p = Packet::new(id, data).unwrap();
            let mut bytes = vec![0x13, 0xFA, 0x00];
            bytes.extend(p.to_bytes());
            let (packets, _) = decode_all(&bytes);
            prop_assert_eq!(packets, vec![p]);
        }

        #[test]
        fn checksum_matches_word_sum(payload in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut sum: u64 = 0;
            for pair in payload.chunks(2) {
                if pair.len() == 2 {
                    sum += u64::from(pair[0]) * 256 + u64::from(pair[1]);
                }
            }
            let mut expected = (sum % 65_536) as u16;
            if payload.len() % 2 == 1 {
                expected ^= u16::from(*payload.last().unwrap());
            }
            prop_assert_eq!(checksum(&payload), expected);
        }

        /// A single corrupted byte anywhere after the header: never a wrong packet
        /// accepted (unless its checksum independently verifies, a collision), and the
        /// decoder resynchronises on the packets that follow.
        #[test]
        fn corrupted_byte_is_rejected_or_resynced(
            cmd in arb_command(),
            pos_seed in any::<usize>(),
            flip in 1u8..=255,
        ) {
            let good = cmd.to_bytes().unwrap();
            let pos = 2 + pos_seed % (good.len() - 2); // N, payload or checksum
            let mut bad = good.clone();
            bad[pos] ^= flip;
            let trailer = Command::pulse().to_packet().unwrap();
            let mut stream = bad.clone();
            // enough trailing packets to outlast any declared N ≤ 200
            for _ in 0..45 {
                stream.extend(trailer.to_bytes());
            }
            let (packets, errors) = decode_all(&stream);
            for p in packets.iter().filter(|p| **p != trailer) {
                // a flip after N changes the checksum's input or the checksum itself
                prop_assert!(pos == 2 || p.to_bytes() != good, "corrupted packet accepted as the original");
                prop_assert!(occurs_validly(&stream, p), "accepted a packet not validly in the stream: {:?}", p);
            }
            if pos >= 3 {
                prop_assert!(errors >= 1);
            }
            prop_assert!(packets.iter().filter(|p| **p == trailer).count() >= 40, "did not resync");
        }

        /// Corrupting N or a checksum byte specifically (the cases the brief names).
        #[test]
        fn corrupted_count_or_checksum(cmd in arb_command(), which in 0usize..3, flip in 1u8..=255) {
            let good = cmd.to_bytes().unwrap();
            let pos = [2, good.len() - 2, good.len() - 1][which];
            let mut stream = good.clone();
            stream[pos] ^= flip;
            let trailer = Command::pulse().to_packet().unwrap();
            for _ in 0..45 {
                stream.extend(trailer.to_bytes());
            }
            let (packets, errors) = decode_all(&stream);
            prop_assert!(errors >= 1 || pos == 2);
            for p in packets.iter().filter(|p| **p != trailer) {
                prop_assert!(pos == 2 || p.to_bytes() != good, "checksum corruption accepted");
                prop_assert!(occurs_validly(&stream, p));
            }
            prop_assert!(packets.iter().filter(|p| **p == trailer).count() >= 40, "did not resync");
        }

        #[test]
        fn decoder_never_panics(chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..64), 0..16)) {
            let mut dec = PacketDecoder::new();
            let mut buf = BytesMut::new();
            let mut seen = Vec::new();
            for chunk in chunks {
                buf.extend_from_slice(&chunk);
                seen.extend_from_slice(&chunk);
                // bounded: each call consumes or waits
                for _ in 0..2048 {
                    match dec.decode(&mut buf) {
                        Ok(None) => break,
                        Ok(Some(p)) => prop_assert!(occurs_validly(&seen, &p)),
                        Err(_) => {}
                    }
                }
            }
        }

        #[test]
        fn decoder_is_split_invariant(cmds in proptest::collection::vec(arb_command(), 1..6), split_seed in any::<usize>()) {
            let mut bytes = Vec::new();
            for c in &cmds {
                bytes.extend(c.to_bytes().unwrap());
            }
            let split = split_seed % (bytes.len() + 1);
            let mut dec = PacketDecoder::new();
            let mut buf = BytesMut::from(&bytes[..split]);
            let mut out = Vec::new();
            while let Some(p) = dec.decode(&mut buf).unwrap() { out.push(p); }
            buf.extend_from_slice(&bytes[split..]);
            while let Some(p) = dec.decode(&mut buf).unwrap() { out.push(p); }
            let back: Vec<Command> = out.iter().map(|p| Command::from_packet(p).unwrap()).collect();
            prop_assert_eq!(back, cmds);
        }
    }
}
