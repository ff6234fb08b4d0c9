//! `arcos_decode`: bytes from a robot (or anything on its TCP port) through the gateway's
//! ARCOS stack: the incremental [`PacketDecoder`] fed in fuzzer-chosen chunks (as TCP
//! delivers them), then each packet as the link reads it: a SIP parsed and converted to
//! SI with the odometry unwrappers, a SYNC2 reply as the robot's identity, and any packet
//! as a client command (what a robot emulator does with it).
//!
//! Checks, besides "never panics":
//! - chunked decoding yields the same packets and errors as decoding the whole stream at
//!   once, and every byte is accounted for (in a packet, skipped, or still buffered);
//! - every decoded packet re-encodes to the bytes it was framed in, and decodes back;
//! - `Sip::parse(sip.to_packet()) == sip` for every parsed SIP, and the converted state
//!   is finite;
//! - a parsed command re-encodes to its packet (the one lossy case, `-0`, excepted).

use arbitrary::{Arbitrary, Unstructured};
use bytes::BytesMut;
use rumbo_gateway::arcos::RobotIdentity;
use rumbo_gateway::arcos::codec::{
    ARG_INT_NEG, Arg, CodecError, Command, Packet, PacketDecoder, id,
};
use rumbo_gateway::arcos::sip::{ArcosUnits, PositionWrap, Sip, SipState, Unwrapper};

/// Decodes `stream` delivered in chunks whose sizes are taken from `sizes` (cycled; 0
/// means "one byte"); returns the packets and errors in order, the decoder's skipped count
/// and what is left buffered.
fn decode_chunked(stream: &[u8], sizes: &[u8]) -> (Vec<Result<Packet, CodecError>>, u64, usize) {
    let mut decoder = PacketDecoder::new();
    let mut buf = BytesMut::new();
    let mut out = Vec::new();
    let mut at = 0;
    let mut k = 0;
    while at < stream.len() {
        let size = if sizes.is_empty() {
            stream.len()
        } else {
            usize::from(sizes[k % sizes.len()]).max(1)
        };
        k += 1;
        let end = (at + size).min(stream.len());
        buf.extend_from_slice(&stream[at..end]);
        at = end;
        // As the link's `next_buffered`: drain until the decoder needs more bytes.
        loop {
            match decoder.decode(&mut buf) {
                Ok(Some(p)) => out.push(Ok(p)),
                Ok(None) => break,
                Err(e) => out.push(Err(e)),
            }
        }
    }
    (out, decoder.skipped(), buf.len())
}

/// One piece of a structured stream.
#[derive(Debug, Arbitrary)]
enum Piece {
    /// A well-framed packet (correct checksum).
    Packet { id: u8, data: Vec<u8> },
    /// A SIP built from its fields, as a robot sends it.
    Sip(Box<SipSpec>),
    /// A command as the client sends it.
    Command { id: u8, arg: ArgSpec },
    /// A framed packet with one byte changed (bad checksum, bad length, …).
    Corrupt {
        id: u8,
        data: Vec<u8>,
        at: u8,
        xor: u8,
    },
    /// Bytes as they come.
    Garbage(Vec<u8>),
}

#[derive(Debug, Arbitrary)]
enum ArgSpec {
    None,
    Int(i32),
    Str(Vec<u8>),
}

#[derive(Debug, Arbitrary)]
struct SipSpec {
    moving: bool,
    x: u16,
    y: u16,
    th: i16,
    left_vel: i16,
    right_vel: i16,
    battery: u8,
    stall_bumpers: u16,
    control: i16,
    flags: u16,
    compass: u8,
    sonars: Vec<(u8, u16)>,
    optional: Vec<u8>,
    battery_x10: Option<u16>,
    extra: Vec<u8>,
}

impl SipSpec {
    fn sip(&self) -> Sip {
        let opt = |k: usize| self.optional.get(k).copied();
        Sip {
            id: if self.moving {
                id::SIP_MOVING
            } else {
                id::SIP_STOPPED
            },
            x: self.x,
            y: self.y,
            th: self.th,
            left_vel: self.left_vel,
            right_vel: self.right_vel,
            battery: self.battery,
            stall_bumpers: self.stall_bumpers,
            control: self.control,
            flags: self.flags,
            compass: self.compass,
            sonars: self.sonars.iter().take(60).copied().collect(),
            grip_state: opt(0),
            analog_port: opt(1),
            analog: opt(2),
            digital_in: opt(3),
            digital_out: opt(4),
            battery_x10: self.battery_x10,
            extra: self.extra.clone(),
        }
    }
}

/// A structured stream: pieces framed and concatenated; then the chunk sizes.
fn structured(bytes: &[u8]) -> Option<(Vec<u8>, Vec<u8>)> {
    let mut u = Unstructured::new(bytes);
    let pieces: Vec<Piece> = u.arbitrary().ok()?;
    let sizes: Vec<u8> = u.arbitrary().ok()?;
    let mut stream = Vec::new();
    for piece in pieces.iter().take(64) {
        match piece {
            Piece::Packet { id, data } => {
                if let Ok(p) = Packet::new(*id, data.clone()) {
                    stream.extend(p.to_bytes());
                }
            }
            Piece::Sip(spec) => {
                let sip = spec.sip();
                if let Ok(p) = sip.to_packet() {
                    // What a robot sends parses back to what it meant (fields written up
                    // to the first missing optional one).
                    if let Ok(parsed) = Sip::parse(&p) {
                        assert_eq!(parsed.x, sip.x);
                        assert_eq!(parsed.sonars, sip.sonars);
                        assert_eq!(parsed.grip_state, sip.grip_state);
                    }
                    stream.extend(p.to_bytes());
                }
            }
            Piece::Command { id, arg } => {
                let arg = match arg {
                    ArgSpec::None => Arg::None,
                    ArgSpec::Int(v) => Arg::Int(*v),
                    ArgSpec::Str(s) => Arg::Str(s.clone()),
                };
                let cmd = Command { id: *id, arg };
                if let Ok(bytes) = cmd.to_bytes() {
                    stream.extend(bytes);
                }
            }
            Piece::Corrupt { id, data, at, xor } => {
                if let Ok(p) = Packet::new(*id, data.clone()) {
                    let mut b = p.to_bytes();
                    let k = usize::from(*at) % b.len();
                    b[k] ^= xor | 1;
                    stream.extend(b);
                }
            }
            Piece::Garbage(g) => stream.extend(g.iter().take(256)),
        }
    }
    Some((sizes.into_iter().take(16).collect(), stream))
}

pub fn run(data: &[u8]) {
    // First byte: even → raw (then the number of chunk sizes, the sizes, the stream); odd
    // → structured.
    let Some((&mode, data)) = data.split_first() else {
        return;
    };
    if mode & 1 == 1 {
        if let Some((sizes, stream)) = structured(data) {
            check(&stream, &sizes);
        }
        return;
    }
    let Some((&n, rest)) = data.split_first() else {
        return;
    };
    let n = usize::from(n % 16).min(rest.len());
    let (sizes, stream) = rest.split_at(n);
    check(stream, sizes);
}

/// Decodes `stream` whole and in chunks of `sizes` and checks everything decoded.
fn check(stream: &[u8], sizes: &[u8]) {
    let (whole, skipped_whole, left_whole) = decode_chunked(stream, &[]);
    let (chunked, skipped, left) = decode_chunked(stream, sizes);
    assert_eq!(whole, chunked, "chunking changed what was decoded");
    assert_eq!((skipped_whole, left_whole), (skipped, left));
    let framed: usize = chunked
        .iter()
        .filter_map(|r| r.as_ref().ok())
        .map(|p| p.data().len() + 6)
        .sum();
    assert_eq!(
        framed + skipped as usize + left,
        stream.len(),
        "bytes unaccounted for"
    );

    let units = ArcosUnits::amigo();
    let (mut ux, mut uy) = (
        Unwrapper::new(PositionWrap::Bits15),
        Unwrapper::new(PositionWrap::Bits15),
    );
    let (mut ux16, mut uy16) = (
        Unwrapper::new(PositionWrap::Bits16),
        Unwrapper::new(PositionWrap::Bits16),
    );
    let now = std::time::Instant::now();
    for (seq, packet) in chunked.iter().filter_map(|r| r.as_ref().ok()).enumerate() {
        packet_roundtrip(packet);
        if Sip::is_sip(packet) {
            match Sip::parse(packet) {
                Ok(sip) => {
                    let again = sip.to_packet().expect("a parsed SIP fits a packet");
                    assert_eq!(Sip::parse(&again).as_ref(), Ok(&sip), "SIP round trip");
                    let state =
                        SipState::from_sip(sip.clone(), &units, &mut ux, &mut uy, seq as u64, now);
                    let s16 = SipState::from_sip(
                        sip,
                        &ArcosUnits::amigo_sh(),
                        &mut ux16,
                        &mut uy16,
                        seq as u64,
                        now,
                    );
                    for st in [&state, &s16] {
                        for v in [
                            st.pose.x,
                            st.pose.y,
                            st.pose.theta,
                            st.v,
                            st.omega,
                            st.battery_v,
                        ] {
                            assert!(v.is_finite(), "{st:?}");
                        }
                        assert!(st.pose.theta.abs() <= std::f64::consts::PI);
                    }
                }
                Err(e) => {
                    let _ = e.to_string();
                }
            }
        } else if packet.id() == 2 {
            let id = RobotIdentity::parse(packet.data());
            assert!(id.name.len() + id.class.len() + id.subclass.len() <= 3 * packet.data().len());
        }
        match Command::from_packet(packet) {
            Ok(cmd) => {
                let negative_zero =
                    matches!(cmd.arg, Arg::Int(0)) && packet.data().first() == Some(&ARG_INT_NEG);
                let again = cmd.to_packet().expect("a parsed command encodes");
                if !negative_zero {
                    assert_eq!(&again, packet, "command round trip");
                }
                let _ = cmd.vel2_bytes();
            }
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
}

/// A decoded packet re-frames to what it was framed in and decodes back to itself.
fn packet_roundtrip(packet: &Packet) {
    let bytes = packet.to_bytes();
    assert_eq!(bytes.len(), packet.data().len() + 6);
    let mut buf = BytesMut::from(&bytes[..]);
    let mut decoder = PacketDecoder::new();
    assert_eq!(decoder.decode(&mut buf), Ok(Some(packet.clone())));
    assert!(buf.is_empty());
    assert_eq!(decoder.skipped(), 0);
    let rebuilt = Packet::new(packet.id(), packet.data().to_vec()).expect("a decoded packet fits");
    assert_eq!(&rebuilt, packet);
}
