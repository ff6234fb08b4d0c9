//! `natnet_decode`: a datagram from the network (Motive, or anything on the NatNet data or
//! command port) through the gateway's NatNet decoders: the frame of data in every
//! supported version, the server info and the model description.
//!
//! Raw input (even mode byte): the bytes as a datagram, and as the payload of a frame, a
//! model description and a server info with a matching header. Structured input (odd): a
//! frame of rigid bodies, marker sets, skeletons, labeled markers and analog channels from
//! `arbitrary`, encoded in the chosen version.
//!
//! Checks, besides "never panics":
//! - a structured frame decodes to exactly what was encoded, in its version;
//! - that frame cut at any point, with its header fixed up, is an error (the optional
//!   end-of-data tag excepted);
//! - whatever decodes has no more rigid bodies than its bytes could hold, and a decoded
//!   frame re-encodes (in the same version) to a packet that decodes to the same frame.

use arbitrary::{Arbitrary, Unstructured};
use rumbo_natnet::encode::{self, Analog, FrameContent, LabeledMarker, MarkerSet, Skeleton};
use rumbo_natnet::packet::{
    self, FrameSuffix, HEADER_LEN, NAT_FRAMEOFDATA, NAT_MODELDEF, NAT_SERVERINFO, RIGID_BODY_LEN,
    RigidBody, Version,
};

const VERSIONS: [Version; 5] = [
    Version::V3_0,
    Version::V3_1,
    Version::V4_0,
    Version::V4_1,
    Version::new(4, 2),
];

#[derive(Debug, Arbitrary)]
struct Body {
    id: i8,
    position: [i8; 3],
    yaw: i8,
    tracked: bool,
}

#[derive(Debug, Arbitrary)]
struct Structured {
    version: u8,
    frame_number: i32,
    bodies: Vec<Body>,
    marker_sets: Vec<(u8, u8)>,
    unlabeled: u8,
    skeletons: Vec<Vec<Body>>,
    labeled: u8,
    analog: Vec<Vec<u8>>,
    timestamp: u32,
    params: i16,
    end_tag: bool,
}

fn body(b: &Body) -> RigidBody {
    let half = f32::from(b.yaw) * 0.0125;
    RigidBody {
        id: i32::from(b.id),
        position: b.position.map(|v| f32::from(v) * 0.05),
        orientation: [0.0, half.sin(), 0.0, half.cos()],
        mean_error: 0.0001,
        params: i16::from(b.tracked),
    }
}

fn content(s: &Structured) -> FrameContent {
    let take = |n: usize, max: usize| n.min(max);
    FrameContent {
        frame_number: s.frame_number,
        marker_sets: s
            .marker_sets
            .iter()
            .take(8)
            .map(|(name, n)| MarkerSet {
                name: format!("set{name}"),
                markers: vec![[0.1, 0.2, 0.3]; take(usize::from(*n), 40)],
            })
            .collect(),
        unlabeled_markers: vec![[1.0; 3]; take(usize::from(s.unlabeled), 40)],
        rigid_bodies: s.bodies.iter().take(64).map(body).collect(),
        skeletons: s
            .skeletons
            .iter()
            .take(4)
            .enumerate()
            .map(|(i, bones)| Skeleton {
                id: i32::try_from(i).unwrap_or(0),
                bones: bones.iter().take(16).map(body).collect(),
            })
            .collect(),
        assets: Vec::new(),
        labeled_markers: vec![LabeledMarker::default(); take(usize::from(s.labeled), 40)],
        force_plates: s
            .analog
            .iter()
            .take(2)
            .map(|c| Analog {
                id: 1,
                channels: vec![vec![0.5; take(c.len(), 16)]; 2],
            })
            .collect(),
        devices: s
            .analog
            .iter()
            .skip(2)
            .take(2)
            .map(|c| Analog {
                id: 2,
                channels: vec![vec![0.25; take(c.len(), 16)]],
            })
            .collect(),
        suffix: FrameSuffix {
            timestamp: f64::from(s.timestamp) / 240.0,
            params: s.params,
            ..FrameSuffix::default()
        },
        end_tag: s.end_tag,
    }
}

/// Whatever decodes is consistent with its size and survives re-encoding.
fn check_decoded(datagram: &[u8], v: Version) {
    if let Ok(frame) = packet::decode_frame(datagram, v) {
        assert!(frame.rigid_bodies.len() * RIGID_BODY_LEN <= datagram.len());
        let again = FrameContent {
            frame_number: frame.frame_number,
            rigid_bodies: frame.rigid_bodies.clone(),
            suffix: frame.suffix,
            ..FrameContent::default()
        };
        let bytes = encode::frame(&again, v);
        let back = packet::decode_frame(&bytes, v).expect("a re-encoded frame decodes");
        let bits = |b: &RigidBody| {
            (
                b.id,
                b.position.map(f32::to_bits),
                b.orientation.map(f32::to_bits),
                b.mean_error.to_bits(),
                b.params,
            )
        };
        let a: Vec<_> = back.rigid_bodies.iter().map(bits).collect();
        let b: Vec<_> = frame.rigid_bodies.iter().map(bits).collect();
        assert_eq!(a, b);
        assert_eq!(back.frame_number, frame.frame_number);
    }
}

/// Runs one input.
pub fn run(data: &[u8]) {
    match crate::input(data) {
        None => {}
        Some(crate::Input::Raw(bytes)) => {
            let bytes = &bytes[..bytes.len().min(packet::MAX_PAYLOAD)];
            for v in VERSIONS {
                check_decoded(bytes, v);
                check_decoded(&encode::raw(NAT_FRAMEOFDATA, bytes), v);
                let _ = packet::decode_model_def(&encode::raw(NAT_MODELDEF, bytes), v);
            }
            let _ = packet::decode_server_info(bytes);
            let _ = packet::decode_server_info(&encode::raw(NAT_SERVERINFO, bytes));
        }
        Some(crate::Input::Structured(bytes)) => {
            let Ok(s) = Structured::arbitrary(&mut Unstructured::new(bytes)) else {
                return;
            };
            let v = VERSIONS[usize::from(s.version) % VERSIONS.len()];
            let c = content(&s);
            crate::debug(&c);
            let bytes = encode::frame(&c, v);
            let frame = packet::decode_frame(&bytes, v).expect("an encoded frame decodes");
            assert_eq!(frame, c.decoded(v));
            // Cut at a point chosen by the frame number, header fixed up.
            let payload = &bytes[HEADER_LEN..];
            let cut = usize::try_from(s.frame_number.unsigned_abs()).unwrap_or(0) % payload.len();
            let r = packet::decode_frame(&encode::raw(NAT_FRAMEOFDATA, &payload[..cut]), v);
            if !(c.end_tag && cut == payload.len() - 4) {
                assert!(r.is_err(), "cut at {cut} of {} decoded", payload.len());
            }
        }
    }
}
