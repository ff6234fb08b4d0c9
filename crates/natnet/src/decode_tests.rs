//! Decoder tests: hand-built packets of NatNet 3.x and 4.x (bytes pushed field by field
//! from the layout in docs/natnet.md, not through the encoder), every truncation point,
//! oversized and unknown-version packets, corrupt counts, the encoder's round trip.

use crate::encode::{self, Analog, Asset, FrameContent, LabeledMarker, MarkerSet, Skeleton};
use crate::packet::*;

/// A little-endian byte builder for hand-made packets.
#[derive(Default)]
struct Bytes(Vec<u8>);

impl Bytes {
    fn i32(&mut self, v: i32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i16(&mut self, v: i16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32(&mut self, v: f32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
        self
    }
    fn body(&mut self, id: i32, p: [f32; 3], q: [f32; 4], err: f32, params: i16) -> &mut Self {
        self.i32(id);
        p.iter().for_each(|v| {
            self.f32(*v);
        });
        q.iter().for_each(|v| {
            self.f32(*v);
        });
        self.f32(err).i16(params)
    }
    fn packet(&self, id: u16) -> Vec<u8> {
        let mut out = id.to_le_bytes().to_vec();
        out.extend_from_slice(&u16::try_from(self.0.len()).unwrap().to_le_bytes());
        out.extend_from_slice(&self.0);
        out
    }
}

/// A section: count, then (4.1+) the byte count of `items`, then `items`.
fn section(b: &mut Bytes, sizes: bool, count: i32, items: &Bytes) {
    b.i32(count);
    if sizes {
        b.i32(i32::try_from(items.0.len()).unwrap());
    }
    b.0.extend_from_slice(&items.0);
}

const Q90Y: [f32; 4] = [
    0.0,
    std::f32::consts::FRAC_1_SQRT_2,
    0.0,
    std::f32::consts::FRAC_1_SQRT_2,
];

/// A frame with one of everything, by hand, for NatNet 3.x (`sizes` false) or 4.1.
fn hand_built(sizes: bool) -> Vec<u8> {
    let mut b = Bytes::default();
    b.i32(42); // frame number
    let mut ms = Bytes::default();
    ms.str("robot").i32(2);
    for v in [0.1, 0.2, 0.3, 0.4, 0.5, 0.6] {
        ms.f32(v);
    }
    section(&mut b, sizes, 1, &ms);
    let mut un = Bytes::default();
    un.f32(1.0).f32(2.0).f32(3.0);
    section(&mut b, sizes, 1, &un);
    let mut rb = Bytes::default();
    rb.body(3, [1.5, 0.1, -2.0], Q90Y, 0.0003, 0x01);
    rb.body(5, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0.0, 0x00);
    section(&mut b, sizes, 2, &rb);
    let mut sk = Bytes::default();
    sk.i32(9)
        .i32(1)
        .body(90, [0.0; 3], [0.0, 0.0, 0.0, 1.0], 0.0, 1);
    section(&mut b, sizes, 1, &sk);
    if sizes {
        let mut asset = Bytes::default();
        asset
            .i32(11)
            .i32(1)
            .body(110, [0.0; 3], [0.0, 0.0, 0.0, 1.0], 0.0, 1);
        asset
            .i32(1)
            .i32(7)
            .f32(0.0)
            .f32(0.0)
            .f32(0.0)
            .f32(0.01)
            .i16(0)
            .f32(0.0);
        section(&mut b, sizes, 1, &asset);
    }
    let mut lm = Bytes::default();
    lm.i32(0x0003_0001)
        .f32(1.0)
        .f32(1.0)
        .f32(1.0)
        .f32(0.014)
        .i16(0)
        .f32(0.0001);
    section(&mut b, sizes, 1, &lm);
    section(&mut b, sizes, 0, &Bytes::default()); // force plates
    let mut dev = Bytes::default();
    dev.i32(21).i32(1).i32(2).f32(0.5).f32(0.25);
    section(&mut b, sizes, 1, &dev);
    b.u32(7).u32(1).f64(1.25).u64(100).u64(110).u64(120);
    if sizes {
        b.u32(5).u32(6);
    }
    b.i16(0x01).i32(0); // params, end-of-data tag
    b.packet(NAT_FRAMEOFDATA)
}

fn check_hand_built(f: &Frame, sizes: bool) {
    assert_eq!(f.frame_number, 42);
    assert_eq!(f.rigid_bodies.len(), 2);
    let b = f.body(3).unwrap();
    assert_eq!(b.position, [1.5, 0.1, -2.0]);
    assert_eq!(b.orientation, Q90Y);
    assert!((b.mean_error - 0.0003).abs() < 1e-9);
    assert!(b.tracking_valid());
    assert!(!f.body(5).unwrap().tracking_valid());
    let c = f.counts;
    assert_eq!(
        (
            c.marker_sets,
            c.unlabeled_markers,
            c.skeletons,
            c.labeled_markers,
            c.force_plates,
            c.devices
        ),
        (1, 1, 1, 1, 0, 1)
    );
    assert_eq!(c.assets, u32::from(sizes));
    let s = f.suffix;
    assert_eq!((s.timecode, s.timecode_sub), (7, 1));
    assert!((s.timestamp - 1.25).abs() < 1e-12);
    assert_eq!(
        (s.camera_mid_exposure, s.camera_data_received, s.transmit),
        (Some(100), Some(110), Some(120))
    );
    assert_eq!(s.precision, sizes.then_some((5, 6)));
    assert!(s.is_recording());
    assert!(!s.models_changed());
    assert_eq!(f.size_mismatches, 0);
}

#[test]
fn hand_built_frames_of_each_version() {
    for v in [Version::V3_0, Version::V3_1, Version::V4_0] {
        check_hand_built(&decode_frame(&hand_built(false), v).unwrap(), false);
    }
    for v in [Version::V4_1, Version::new(4, 2)] {
        check_hand_built(&decode_frame(&hand_built(true), v).unwrap(), true);
    }
}

#[test]
fn the_wrong_version_is_an_error_not_a_wrong_frame() {
    assert!(decode_frame(&hand_built(true), Version::V3_1).is_err());
    assert!(decode_frame(&hand_built(false), Version::V4_1).is_err());
}

/// A frame with content in every section, through the encoder.
fn full_content() -> FrameContent {
    let body = |id| RigidBody {
        id,
        position: [0.5, 0.1, -0.25],
        orientation: Q90Y,
        mean_error: 0.0001,
        params: 1,
    };
    let marker = LabeledMarker {
        id: 0x0001_0002,
        position: [1.0, 2.0, 3.0],
        size: 0.01,
        params: 2,
        residual: 0.0002,
    };
    FrameContent {
        frame_number: 1234,
        marker_sets: vec![
            MarkerSet {
                name: "all".into(),
                markers: vec![[0.0; 3]; 3],
            },
            MarkerSet {
                name: "robot".into(),
                markers: vec![[1.0; 3]],
            },
        ],
        unlabeled_markers: vec![[0.5; 3]; 2],
        rigid_bodies: (1..=4).map(body).collect(),
        skeletons: vec![Skeleton {
            id: 1,
            bones: vec![body(100), body(101)],
        }],
        assets: vec![Asset {
            id: 2,
            bodies: vec![body(200)],
            markers: vec![marker; 2],
        }],
        labeled_markers: vec![marker; 3],
        force_plates: vec![Analog {
            id: 1,
            channels: vec![vec![1.0, 2.0], vec![3.0]],
        }],
        devices: vec![Analog {
            id: 2,
            channels: vec![vec![4.0; 4]],
        }],
        suffix: FrameSuffix {
            timecode: 1,
            timecode_sub: 2,
            timestamp: 12.5,
            camera_mid_exposure: Some(10),
            camera_data_received: Some(20),
            transmit: Some(30),
            precision: Some((40, 50)),
            params: 0x02,
        },
        end_tag: true,
    }
}

const VERSIONS: [Version; 4] = [Version::V3_0, Version::V3_1, Version::V4_0, Version::V4_1];

#[test]
fn encoder_round_trip_in_every_version() {
    let content = full_content();
    for v in VERSIONS {
        let bytes = encode::frame(&content, v);
        assert_eq!(decode_frame(&bytes, v).unwrap(), content.decoded(v), "{v}");
        let no_tag = FrameContent {
            end_tag: false,
            ..content.clone()
        };
        assert_eq!(
            decode_frame(&encode::frame(&no_tag, v), v).unwrap(),
            no_tag.decoded(v)
        );
    }
}

/// The datagram of `payload` with a header that matches its length.
fn with_header(payload: &[u8]) -> Vec<u8> {
    encode::raw(NAT_FRAMEOFDATA, payload)
}

#[test]
fn every_truncation_point_is_an_error() {
    for v in VERSIONS {
        let full = encode::frame(&full_content(), v);
        // The datagram cut anywhere: the header's length no longer matches.
        for len in 0..full.len() {
            assert!(
                decode_frame(&full[..len], v).is_err(),
                "{v} datagram cut at {len}"
            );
        }
        // The payload cut anywhere, the header fixed up: truncated inside a field. Cutting
        // exactly the optional end-of-data tag leaves a valid frame.
        let payload = &full[HEADER_LEN..];
        for len in 0..payload.len() {
            let r = decode_frame(&with_header(&payload[..len]), v);
            if len == payload.len() - 4 {
                assert!(r.is_ok(), "{v}: without the end tag");
            } else {
                assert!(r.is_err(), "{v} payload cut at {len}: {r:?}");
            }
        }
    }
    assert!(matches!(
        decode_frame(&with_header(&[1, 0]), Version::V4_1),
        Err(DecodeError::Truncated {
            what: "frame number",
            ..
        })
    ));
}

#[test]
fn oversized_packets_are_refused() {
    let mut big = vec![0u8; MAX_PACKET + 1];
    big[0] = 7;
    assert!(matches!(
        decode_frame(&big, Version::V4_1),
        Err(DecodeError::Oversized { .. })
    ));
    // A header declaring more than MAX_PAYLOAD.
    let mut header = vec![7, 0];
    header.extend_from_slice(&u16::try_from(MAX_PAYLOAD + 1).unwrap().to_le_bytes());
    assert!(matches!(
        decode_frame(&header, Version::V4_1),
        Err(DecodeError::Oversized { .. })
    ));
    // The largest packet is still read (and refused for its content, not its size).
    let mut largest = vec![0u8; MAX_PACKET];
    largest[..4].copy_from_slice(&[7, 0, 0xDF, 0xFF]);
    assert!(!matches!(
        decode_frame(&largest, Version::V4_1),
        Err(DecodeError::Oversized { .. })
    ));
}

#[test]
fn unknown_versions_are_refused() {
    let bytes = encode::frame(&full_content(), Version::V4_1);
    for v in [Version::new(0, 0), Version::new(2, 9), Version::new(5, 0)] {
        assert_eq!(
            decode_frame(&bytes, v),
            Err(DecodeError::UnknownVersion {
                major: v.major,
                minor: v.minor
            })
        );
    }
}

#[test]
fn corrupt_counts_are_refused_without_allocating() {
    // Marker-set count −1, then 2³¹−1 rigid bodies.
    let mut b = Bytes::default();
    b.i32(1).i32(-1);
    assert!(matches!(
        decode_frame(&b.packet(NAT_FRAMEOFDATA), Version::V3_1),
        Err(DecodeError::BadCount { count: -1, .. })
    ));
    let mut b = Bytes::default();
    b.i32(1).i32(0).i32(0).i32(i32::MAX);
    b.0.extend_from_slice(&[0; 64]);
    assert!(matches!(
        decode_frame(&b.packet(NAT_FRAMEOFDATA), Version::V3_1),
        Err(DecodeError::BadCount {
            what: "rigid body count",
            ..
        })
    ));
    // A 4.1 section byte count beyond the packet.
    let mut b = Bytes::default();
    b.i32(1).i32(0).i32(1_000_000);
    assert!(matches!(
        decode_frame(&b.packet(NAT_FRAMEOFDATA), Version::V4_1),
        Err(DecodeError::BadCount {
            what: "marker set bytes",
            ..
        })
    ));
}

#[test]
fn other_messages_and_trailing_bytes_are_refused() {
    let mut bytes = encode::frame(&full_content(), Version::V3_1);
    bytes[0] = 5;
    assert!(matches!(
        decode_frame(&bytes, Version::V3_1),
        Err(DecodeError::UnexpectedMessage { found: 5, .. })
    ));
    let mut payload = encode::frame_payload(&full_content(), Version::V3_1);
    payload.extend_from_slice(&[0; 3]);
    assert_eq!(
        decode_frame(&with_header(&payload), Version::V3_1),
        Err(DecodeError::TrailingBytes { bytes: 7 })
    );
    let mut short_header = encode::frame(&full_content(), Version::V3_1);
    short_header[2] = short_header[2].wrapping_sub(1);
    assert!(matches!(
        decode_frame(&short_header, Version::V3_1),
        Err(DecodeError::LengthMismatch { .. })
    ));
}

#[test]
fn section_size_mismatches_are_counted() {
    let mut bytes = hand_built(true);
    // The marker-set section's byte count is at payload offset 8 (after the frame number
    // and the count): make it one too many.
    let at = HEADER_LEN + 8;
    let n = i32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    bytes[at..at + 4].copy_from_slice(&(n + 1).to_le_bytes());
    let f = decode_frame(&bytes, Version::V4_1).unwrap();
    assert_eq!(f.size_mismatches, 1);
    check_hand_built(
        &Frame {
            size_mismatches: 0,
            ..f
        },
        true,
    );
}

#[test]
fn server_info_by_hand() {
    let mut b = Bytes::default();
    let mut name = b"Motive".to_vec();
    name.resize(MAX_NAME, 0);
    b.0.extend_from_slice(&name);
    b.0.extend_from_slice(&[3, 1, 0, 0, 4, 1, 0, 0]);
    let short = b.packet(NAT_SERVERINFO);
    let info = decode_server_info(&short).unwrap();
    assert_eq!(info.app_name, "Motive");
    assert_eq!(info.app_version, Version::new(3, 1));
    assert_eq!(info.natnet_version, Version::V4_1);
    assert_eq!(info.clock_frequency, None);
    b.u64(10_000_000);
    b.0.extend_from_slice(&1511u16.to_le_bytes());
    b.0.push(1);
    b.0.extend_from_slice(&[239, 255, 42, 99]);
    let full = b.packet(NAT_SERVERINFO);
    let info = decode_server_info(&full).unwrap();
    assert_eq!(info.clock_frequency, Some(10_000_000));
    assert_eq!(info.data_port, Some(1511));
    assert_eq!(info.multicast, Some(true));
    assert_eq!(info.multicast_group, Some([239, 255, 42, 99]));
    assert_eq!(encode::server_info(&info), full);
    for len in 0..HEADER_LEN + SENDER_LEN {
        let mut cut = full[..len].to_vec();
        if len >= HEADER_LEN {
            cut[2..4].copy_from_slice(&u16::try_from(len - HEADER_LEN).unwrap().to_le_bytes());
        }
        assert!(decode_server_info(&cut).is_err(), "cut at {len}");
    }
}

#[test]
fn connect_request_is_a_sender_block() {
    let bytes = encode::connect("rumbo", Version::new(0, 1), Version::V4_1);
    assert_eq!(bytes.len(), HEADER_LEN + SENDER_LEN);
    assert_eq!(&bytes[..4], &[0, 0, 8, 1]);
    assert_eq!(&bytes[4..10], b"rumbo\0");
    assert_eq!(&bytes[4 + MAX_NAME..], &[0, 1, 0, 0, 4, 1, 0, 0]);
}

#[test]
fn model_descriptions() {
    let bodies = vec![
        RigidBodyDescription {
            name: "amigo".into(),
            id: 3,
            parent_id: -1,
            offset: [0.0; 3],
            markers: 0,
        },
        RigidBodyDescription {
            name: "box".into(),
            id: 7,
            parent_id: -1,
            offset: [0.1, 0.0, 0.0],
            markers: 0,
        },
    ];
    for v in VERSIONS {
        let bytes = encode::model_def(&bodies, &["all".into()], v);
        let def = decode_model_def(&bytes, v).unwrap();
        assert_eq!(def.rigid_bodies, bodies, "{v}");
        assert_eq!(def.marker_sets, vec!["all".to_owned()]);
        assert_eq!(def.rigid_body_id("amigo"), Some(3));
        for len in 0..bytes.len() - HEADER_LEN {
            let cut = encode::raw(NAT_MODELDEF, &bytes[HEADER_LEN..HEADER_LEN + len]);
            assert!(decode_model_def(&cut, v).is_err(), "{v} cut at {len}");
        }
    }
    // A camera description (type 5) is skipped by its byte count in 4.1, refused before.
    let mut b41 = Bytes::default();
    b41.i32(1).i32(5).i32(3).str("ab");
    assert_eq!(
        decode_model_def(&b41.packet(NAT_MODELDEF), Version::V4_1)
            .unwrap()
            .others,
        1
    );
    let mut b31 = Bytes::default();
    b31.i32(1).i32(5).str("ab");
    assert_eq!(
        decode_model_def(&b31.packet(NAT_MODELDEF), Version::V3_1),
        Err(DecodeError::UnknownDescription { kind: 5, index: 0 })
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

    /// Any bytes, any version: an answer, never a panic.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..512), v in 0usize..4) {
        let _ = decode_frame(&bytes, VERSIONS[v]);
        let _ = decode_frame(&with_header(&bytes), VERSIONS[v]);
        let _ = decode_model_def(&encode::raw(NAT_MODELDEF, &bytes), VERSIONS[v]);
        let _ = decode_server_info(&encode::raw(NAT_SERVERINFO, &bytes));
    }

    /// A valid frame with a byte flipped: an answer, never a panic.
    #[test]
    fn corrupted_frames_never_panic(at in 0usize..2000, value in proptest::num::u8::ANY, v in 0usize..4) {
        let mut bytes = encode::frame(&full_content(), VERSIONS[v]);
        let i = at % bytes.len();
        bytes[i] = value;
        let _ = decode_frame(&bytes, VERSIONS[v]);
    }

    /// Random bodies round-trip through the encoder in every version.
    #[test]
    fn bodies_round_trip(
        bodies in proptest::collection::vec((proptest::num::i32::ANY, -10.0f32..10.0, -1.0f32..1.0, proptest::bool::ANY), 0..60),
        frame_number in proptest::num::i32::ANY, v in 0usize..4,
    ) {
        let content = FrameContent {
            frame_number,
            rigid_bodies: bodies.iter().map(|&(id, p, q, tracked)| RigidBody {
                id, position: [p, -p, 0.5 * p], orientation: [q, 0.0, 0.0, 1.0],
                mean_error: 0.001, params: i16::from(tracked),
            }).collect(),
            ..FrameContent::default()
        };
        let bytes = encode::frame(&content, VERSIONS[v]);
        proptest::prop_assert_eq!(decode_frame(&bytes, VERSIONS[v]).unwrap(), content.decoded(VERSIONS[v]));
    }
}
