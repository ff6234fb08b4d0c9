//! NatNet packets: the header, the frame of data (message 7) of NatNet 3.x and 4.x, the
//! server info (message 1) and the model description (message 5). Layouts and the
//! sources they were read from: docs/natnet.md, "Packets".
//!
//! Every decoder takes the whole datagram and checks every read against its length: a
//! short, oversized, inconsistent or unknown-version packet is a [`DecodeError`], never a
//! panic, and no count makes it allocate more than the packet could hold.

use crate::wire::Reader;

/// NAT_CONNECT: a client's hello on the command channel (answered by NAT_SERVERINFO).
pub const NAT_CONNECT: u16 = 0;
/// NAT_SERVERINFO: the server's name, its version and its NatNet version.
pub const NAT_SERVERINFO: u16 = 1;
/// NAT_REQUEST: a text command.
pub const NAT_REQUEST: u16 = 2;
/// NAT_RESPONSE: the answer to a text command.
pub const NAT_RESPONSE: u16 = 3;
/// NAT_REQUEST_MODELDEF: asks for the model description.
pub const NAT_REQUEST_MODELDEF: u16 = 4;
/// NAT_MODELDEF: the model description (marker sets, rigid bodies, skeletons, …).
pub const NAT_MODELDEF: u16 = 5;
/// NAT_REQUEST_FRAMEOFDATA: asks for one frame.
pub const NAT_REQUEST_FRAMEOFDATA: u16 = 6;
/// NAT_FRAMEOFDATA: one frame of motion-capture data.
pub const NAT_FRAMEOFDATA: u16 = 7;
/// NAT_MESSAGESTRING: a text message.
pub const NAT_MESSAGESTRING: u16 = 8;
/// NAT_DISCONNECT: a client's goodbye.
pub const NAT_DISCONNECT: u16 = 9;
/// NAT_KEEPALIVE: a unicast client's keep-alive.
pub const NAT_KEEPALIVE: u16 = 10;
/// NAT_UNRECOGNIZED_REQUEST: the server's answer to a request it does not know.
pub const NAT_UNRECOGNIZED_REQUEST: u16 = 100;

/// Bytes of the header (message id and payload length, both `u16`).
pub const HEADER_LEN: usize = 4;
/// The largest payload (bytes after the header): the SDK's MAX_PACKETSIZE, 65503, which
/// with the header is 65507, the largest UDP payload over IPv4.
pub const MAX_PAYLOAD: usize = 65503;
/// The largest datagram: header and payload.
pub const MAX_PACKET: usize = HEADER_LEN + MAX_PAYLOAD;
/// Length of the fixed name fields (`szName[256]`).
pub const MAX_NAME: usize = 256;

/// Bytes of one rigid body in a frame (3.x and 4.x): id, position, orientation, mean error,
/// params.
pub const RIGID_BODY_LEN: usize = 4 + 12 + 16 + 4 + 2;
/// Bytes of one labeled marker (3.x and 4.x): id, position, size, params, residual.
const LABELED_MARKER_LEN: usize = 4 + 12 + 4 + 2 + 4;
/// Bytes of one asset marker (4.1+): id, position, size, params, residual.
const ASSET_MARKER_LEN: usize = LABELED_MARKER_LEN;

/// Why a packet was not decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The packet ends before `what` (at byte `offset` of the payload; the header counts
    /// from the datagram's start).
    #[error("truncated: {what} at byte {offset} needs {needed} bytes, {available} left")]
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Where (bytes into the payload, or the datagram for the header).
        offset: usize,
        /// Bytes it needs.
        needed: usize,
        /// Bytes that were left.
        available: usize,
    },
    /// The datagram or its declared payload is larger than NatNet's maximum.
    #[error("oversized: {len} bytes (at most {max})")]
    Oversized {
        /// Its length (bytes).
        len: usize,
        /// The maximum (bytes).
        max: usize,
    },
    /// The header's payload length disagrees with the datagram's.
    #[error("length mismatch: the header says {declared} payload bytes, the datagram has {actual}")]
    LengthMismatch {
        /// The header's payload length.
        declared: usize,
        /// The datagram's payload length.
        actual: usize,
    },
    /// Not the message this decoder reads.
    #[error("message {found}, expected {expected}")]
    UnexpectedMessage {
        /// The message id found.
        found: u16,
        /// The message id expected.
        expected: u16,
    },
    /// A NatNet version this crate does not decode (3.x and 4.x only).
    #[error("unsupported NatNet version {major}.{minor}")]
    UnknownVersion {
        /// Major version.
        major: u8,
        /// Minor version.
        minor: u8,
    },
    /// A negative count, or more items than the rest of the packet could hold.
    #[error("bad count: {what} = {count} at byte {offset}")]
    BadCount {
        /// What was counted.
        what: &'static str,
        /// Where (bytes into the payload).
        offset: usize,
        /// The count read.
        count: i64,
    },
    /// Bytes left after the frame's end (a wrong NatNet version, or a corrupt packet).
    #[error("{bytes} bytes after the end of the frame")]
    TrailingBytes {
        /// How many.
        bytes: usize,
    },
    /// A model description of a kind this decoder cannot skip (no byte count before it).
    #[error("model description of unknown type {kind} (dataset {index})")]
    UnknownDescription {
        /// Its type.
        kind: i32,
        /// Its place in the packet.
        index: usize,
    },
}

impl DecodeError {
    /// A short stable name of the error's kind (for counters and logs).
    pub fn kind(&self) -> &'static str {
        match self {
            DecodeError::Truncated { .. } => "truncated",
            DecodeError::Oversized { .. } => "oversized",
            DecodeError::LengthMismatch { .. } => "length_mismatch",
            DecodeError::UnexpectedMessage { .. } => "unexpected_message",
            DecodeError::UnknownVersion { .. } => "unknown_version",
            DecodeError::BadCount { .. } => "bad_count",
            DecodeError::TrailingBytes { .. } => "trailing_bytes",
            DecodeError::UnknownDescription { .. } => "unknown_description",
        }
    }
}

/// A NatNet protocol version (`major.minor.build.revision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Version {
    /// Major version (3 or 4 are decoded).
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Build.
    pub build: u8,
    /// Revision.
    pub revision: u8,
}

impl Version {
    /// NatNet 3.0 (Motive 2.0).
    pub const V3_0: Version = Version::new(3, 0);
    /// NatNet 3.1 (Motive 2.1–2.3).
    pub const V3_1: Version = Version::new(3, 1);
    /// NatNet 4.0 (Motive 3.0).
    pub const V4_0: Version = Version::new(4, 0);
    /// NatNet 4.1 (Motive 3.1 and later): per-section byte counts, assets, precision
    /// timestamps.
    pub const V4_1: Version = Version::new(4, 1);

    /// `major.minor.0.0`.
    pub const fn new(major: u8, minor: u8) -> Self {
        Self {
            major,
            minor,
            build: 0,
            revision: 0,
        }
    }

    /// From the four bytes of a server info or sender block.
    pub const fn from_bytes(b: [u8; 4]) -> Self {
        Self {
            major: b[0],
            minor: b[1],
            build: b[2],
            revision: b[3],
        }
    }

    /// The four bytes of a server info or sender block.
    pub const fn to_bytes(self) -> [u8; 4] {
        [self.major, self.minor, self.build, self.revision]
    }

    /// Whether this crate decodes frames of this version (3.x, 4.x).
    pub const fn is_supported(self) -> bool {
        matches!(self.major, 3 | 4)
    }

    /// NatNet 4.1 and later: a byte count follows each section's item count, the frame has
    /// an asset section and precision timestamps, each model description a byte count.
    pub const fn has_section_sizes(self) -> bool {
        self.major > 4 || (self.major == 4 && self.minor >= 1)
    }

    /// Parses `"3"`, `"3.1"`, `"4.1.0.0"`, ….
    pub fn parse(text: &str) -> Option<Self> {
        let mut parts = [0u8; 4];
        let mut n = 0;
        for (i, p) in text.split('.').enumerate() {
            if i >= 4 {
                return None;
            }
            parts[i] = p.parse().ok()?;
            n += 1;
        }
        (n >= 1).then_some(Self::from_bytes(parts))
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}.{}.{}.{}",
            self.major, self.minor, self.build, self.revision
        )
    }
}

/// Splits a datagram into its message id and payload, checking the header: at least 4
/// bytes, a payload length no more than [`MAX_PAYLOAD`] that is exactly what follows.
pub fn split(datagram: &[u8]) -> Result<(u16, &[u8]), DecodeError> {
    if datagram.len() > MAX_PACKET {
        return Err(DecodeError::Oversized {
            len: datagram.len(),
            max: MAX_PACKET,
        });
    }
    let mut r = Reader::new(datagram);
    let id = r.u16("message id")?;
    let declared = usize::from(r.u16("payload length")?);
    if declared > MAX_PAYLOAD {
        return Err(DecodeError::Oversized {
            len: declared,
            max: MAX_PAYLOAD,
        });
    }
    let actual = datagram.len() - HEADER_LEN;
    if declared != actual {
        return Err(DecodeError::LengthMismatch { declared, actual });
    }
    Ok((id, &datagram[HEADER_LEN..]))
}

/// The message id of a datagram, if it has a header.
pub fn message_id(datagram: &[u8]) -> Option<u16> {
    datagram.get(..2).map(|b| u16::from_le_bytes([b[0], b[1]]))
}

/// One rigid body of a frame, in Motive's frame (m; Y up by default, docs/natnet.md).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RigidBody {
    /// The rigid body's streaming id (Motive's "Streaming ID").
    pub id: i32,
    /// Position (x, y, z) in Motive's frame (m).
    pub position: [f32; 3],
    /// Orientation as a unit quaternion (qx, qy, qz, qw), body to Motive frame.
    pub orientation: [f32; 4],
    /// Mean marker error (m).
    pub mean_error: f32,
    /// Params bits: 0x01 tracking valid in this frame.
    pub params: i16,
}

impl RigidBody {
    /// Bit 0x01 of the params: Motive tracked the body in this frame (otherwise its pose is
    /// stale or zero).
    pub fn tracking_valid(&self) -> bool {
        self.params & 0x01 != 0
    }
}

/// How many items the sections this decoder skips held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SectionCounts {
    /// Marker sets.
    pub marker_sets: u32,
    /// Unlabeled ("other") markers, the legacy list.
    pub unlabeled_markers: u32,
    /// Skeletons.
    pub skeletons: u32,
    /// Assets (4.1+).
    pub assets: u32,
    /// Labeled markers.
    pub labeled_markers: u32,
    /// Force plates.
    pub force_plates: u32,
    /// Devices.
    pub devices: u32,
}

/// The frame suffix: timecode, timestamps and the frame's params.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSuffix {
    /// SMPTE timecode (packed).
    pub timecode: u32,
    /// Timecode subframe.
    pub timecode_sub: u32,
    /// Motive's frame timestamp (s since its clock's start).
    pub timestamp: f64,
    /// Host ticks at the cameras' mid-exposure (3.0+; ticks of the server's high-resolution
    /// clock, see [`ServerInfo::clock_frequency`]).
    pub camera_mid_exposure: Option<u64>,
    /// Host ticks when the camera data reached Motive (3.0+).
    pub camera_data_received: Option<u64>,
    /// Host ticks just before the frame was sent (3.0+).
    pub transmit: Option<u64>,
    /// Precision (e.g. PTP) timestamp: whole seconds and fractional part (4.1+; zero when
    /// the server has none).
    pub precision: Option<(u32, u32)>,
    /// Params bits: 0x01 recording, 0x02 the tracked model list changed.
    pub params: i16,
}

impl FrameSuffix {
    /// Motive is recording.
    pub fn is_recording(&self) -> bool {
        self.params & 0x01 != 0
    }
    /// The actively tracked model list changed (ask for the model description again).
    pub fn models_changed(&self) -> bool {
        self.params & 0x02 != 0
    }
}

/// One frame of data (message 7).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Motive's frame number.
    pub frame_number: i32,
    /// The rigid bodies (not the skeletons' bones), in the packet's order.
    pub rigid_bodies: Vec<RigidBody>,
    /// The sizes of the skipped sections.
    pub counts: SectionCounts,
    /// Timecode, timestamps and params.
    pub suffix: FrameSuffix,
    /// 4.1+: sections whose declared byte count differs from the bytes their layout took
    /// (the frame is still decoded by layout, as the SDK's own depacketizing clients do;
    /// docs/natnet.md, "Section byte counts").
    pub size_mismatches: u8,
}

impl Frame {
    /// The rigid body with streaming id `id`.
    pub fn body(&self, id: i32) -> Option<&RigidBody> {
        self.rigid_bodies.iter().find(|b| b.id == id)
    }
}

/// Reads the byte count that follows a section's item count in 4.1+ (`None` before).
fn section_size(
    r: &mut Reader<'_>,
    v: Version,
    what: &'static str,
) -> Result<Option<usize>, DecodeError> {
    if !v.has_section_sizes() {
        return Ok(None);
    }
    let at = r.pos();
    let n = r.i32(what)?;
    match usize::try_from(n) {
        Ok(n) if n <= r.remaining() => Ok(Some(n)),
        _ => Err(DecodeError::BadCount {
            what,
            offset: at,
            count: i64::from(n),
        }),
    }
}

/// Compares a section's declared byte count with what its layout took.
fn check_size(declared: Option<usize>, start: usize, r: &Reader<'_>, mismatches: &mut u8) {
    if let Some(n) = declared
        && r.pos() - start != n
    {
        *mismatches = mismatches.saturating_add(1);
    }
}

fn rigid_body(r: &mut Reader<'_>) -> Result<RigidBody, DecodeError> {
    let b = r.take(RIGID_BODY_LEN, "rigid body")?;
    let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    Ok(RigidBody {
        id: i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        position: [f(4), f(8), f(12)],
        orientation: [f(16), f(20), f(24), f(28)],
        mean_error: f(32),
        params: i16::from_le_bytes([b[36], b[37]]),
    })
}

fn u32_count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The names of an analog section's fields (force plates, devices), for errors.
struct AnalogNames {
    count: &'static str,
    bytes: &'static str,
    id: &'static str,
    channels: &'static str,
    values: &'static str,
}

const FORCE_PLATE: AnalogNames = AnalogNames {
    count: "force plate count",
    bytes: "force plate bytes",
    id: "force plate id",
    channels: "force plate channel count",
    values: "force plate channel values",
};

const DEVICE: AnalogNames = AnalogNames {
    count: "device count",
    bytes: "device bytes",
    id: "device id",
    channels: "device channel count",
    values: "device channel values",
};

/// Skips a force plate or device section; returns its item count.
fn analog_section(
    r: &mut Reader<'_>,
    v: Version,
    names: &AnalogNames,
    mismatches: &mut u8,
) -> Result<u32, DecodeError> {
    let n = r.count(names.count, 8)?;
    let size = section_size(r, v, names.bytes)?;
    let start = r.pos();
    for _ in 0..n {
        r.skip(4, names.id)?;
        let channels = r.count(names.channels, 4)?;
        for _ in 0..channels {
            let values = r.count(names.values, 4)?;
            r.skip(values * 4, names.values)?;
        }
    }
    check_size(size, start, r, mismatches);
    Ok(u32_count(n))
}

/// Decodes a frame of data (message 7) of NatNet `version` (3.x or 4.x) from a whole
/// datagram. O(bytes); one allocation (the rigid bodies).
pub fn decode_frame(datagram: &[u8], version: Version) -> Result<Frame, DecodeError> {
    if !version.is_supported() {
        return Err(DecodeError::UnknownVersion {
            major: version.major,
            minor: version.minor,
        });
    }
    let (id, payload) = split(datagram)?;
    if id != NAT_FRAMEOFDATA {
        return Err(DecodeError::UnexpectedMessage {
            found: id,
            expected: NAT_FRAMEOFDATA,
        });
    }
    decode_frame_payload(payload, version)
}

/// [`decode_frame`] of a payload without its header.
pub fn decode_frame_payload(payload: &[u8], v: Version) -> Result<Frame, DecodeError> {
    if !v.is_supported() {
        return Err(DecodeError::UnknownVersion {
            major: v.major,
            minor: v.minor,
        });
    }
    let mut r = Reader::new(payload);
    let mut frame = Frame {
        frame_number: r.i32("frame number")?,
        ..Frame::default()
    };
    let mut mismatches = 0u8;

    // Marker sets: name, count, positions.
    let n = r.count("marker set count", 5)?;
    let size = section_size(&mut r, v, "marker set bytes")?;
    let start = r.pos();
    for _ in 0..n {
        r.skip_cstr("marker set name")?;
        let markers = r.count("marker set marker count", 12)?;
        r.skip(markers * 12, "marker set markers")?;
    }
    check_size(size, start, &r, &mut mismatches);
    frame.counts.marker_sets = u32_count(n);

    // Unlabeled (legacy "other") markers: positions.
    let n = r.count("unlabeled marker count", 12)?;
    let size = section_size(&mut r, v, "unlabeled marker bytes")?;
    let start = r.pos();
    r.skip(n * 12, "unlabeled markers")?;
    check_size(size, start, &r, &mut mismatches);
    frame.counts.unlabeled_markers = u32_count(n);

    // Rigid bodies.
    let n = r.count("rigid body count", RIGID_BODY_LEN)?;
    let size = section_size(&mut r, v, "rigid body bytes")?;
    let start = r.pos();
    frame.rigid_bodies.reserve_exact(n);
    for _ in 0..n {
        frame.rigid_bodies.push(rigid_body(&mut r)?);
    }
    check_size(size, start, &r, &mut mismatches);

    // Skeletons: id, bone count, bones as rigid bodies.
    let n = r.count("skeleton count", 8)?;
    let size = section_size(&mut r, v, "skeleton bytes")?;
    let start = r.pos();
    for _ in 0..n {
        r.skip(4, "skeleton id")?;
        let bones = r.count("skeleton bone count", RIGID_BODY_LEN)?;
        r.skip(bones * RIGID_BODY_LEN, "skeleton bones")?;
    }
    check_size(size, start, &r, &mut mismatches);
    frame.counts.skeletons = u32_count(n);

    // Assets (4.1+): id, rigid bodies, markers.
    if v.has_section_sizes() {
        let n = r.count("asset count", 12)?;
        let size = section_size(&mut r, v, "asset bytes")?;
        let start = r.pos();
        for _ in 0..n {
            r.skip(4, "asset id")?;
            let bodies = r.count("asset rigid body count", RIGID_BODY_LEN)?;
            r.skip(bodies * RIGID_BODY_LEN, "asset rigid bodies")?;
            let markers = r.count("asset marker count", ASSET_MARKER_LEN)?;
            r.skip(markers * ASSET_MARKER_LEN, "asset markers")?;
        }
        check_size(size, start, &r, &mut mismatches);
        frame.counts.assets = u32_count(n);
    }

    // Labeled markers: id, position, size, params, residual.
    let n = r.count("labeled marker count", LABELED_MARKER_LEN)?;
    let size = section_size(&mut r, v, "labeled marker bytes")?;
    let start = r.pos();
    r.skip(n * LABELED_MARKER_LEN, "labeled markers")?;
    check_size(size, start, &r, &mut mismatches);
    frame.counts.labeled_markers = u32_count(n);

    // Force plates, then devices: id, channel count, per channel a frame count and floats.
    frame.counts.force_plates = analog_section(&mut r, v, &FORCE_PLATE, &mut mismatches)?;
    frame.counts.devices = analog_section(&mut r, v, &DEVICE, &mut mismatches)?;

    // Suffix.
    let s = &mut frame.suffix;
    s.timecode = r.u32("timecode")?;
    s.timecode_sub = r.u32("timecode subframe")?;
    s.timestamp = r.f64("timestamp")?;
    s.camera_mid_exposure = Some(r.u64("camera mid-exposure timestamp")?);
    s.camera_data_received = Some(r.u64("camera data received timestamp")?);
    s.transmit = Some(r.u64("transmit timestamp")?);
    if v.has_section_sizes() {
        let secs = r.u32("precision timestamp seconds")?;
        let frac = r.u32("precision timestamp fraction")?;
        s.precision = Some((secs, frac));
    }
    s.params = r.i16("frame params")?;
    // The SDK's C++ depacketizer reads an end-of-data tag (an i32, 0) after the params; its
    // Python one does not: either ending is accepted.
    match r.remaining() {
        0 => {}
        4 => r.skip(4, "end of data tag")?,
        bytes => return Err(DecodeError::TrailingBytes { bytes }),
    }
    frame.size_mismatches = mismatches;
    Ok(frame)
}

/// What NAT_SERVERINFO says about the server.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ServerInfo {
    /// The server application's name (e.g. "Motive").
    pub app_name: String,
    /// The application's version.
    pub app_version: Version,
    /// The NatNet version of its stream.
    pub natnet_version: Version,
    /// Ticks per second of the server's high-resolution clock (the frame's host
    /// timestamps), when sent.
    pub clock_frequency: Option<u64>,
    /// The data port, when sent.
    pub data_port: Option<u16>,
    /// Whether the server streams multicast, when sent.
    pub multicast: Option<bool>,
    /// The multicast group, when sent.
    pub multicast_group: Option<[u8; 4]>,
}

/// Bytes of the sender block (`szName[256]`, version, NatNet version).
pub const SENDER_LEN: usize = MAX_NAME + 4 + 4;
/// Bytes of the server's sender block with its clock and data-channel fields.
pub const SERVER_INFO_LEN: usize = SENDER_LEN + 8 + 2 + 1 + 4;

fn fixed_name(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Decodes NAT_SERVERINFO (message 1) from a whole datagram: the sender block, then (when
/// present) the clock frequency, data port, multicast flag and group.
pub fn decode_server_info(datagram: &[u8]) -> Result<ServerInfo, DecodeError> {
    let (id, payload) = split(datagram)?;
    if id != NAT_SERVERINFO {
        return Err(DecodeError::UnexpectedMessage {
            found: id,
            expected: NAT_SERVERINFO,
        });
    }
    let mut r = Reader::new(payload);
    let name = r.take(MAX_NAME, "server name")?;
    let app_version =
        Version::from_bytes(r.take(4, "server version")?.try_into().expect("4 bytes"));
    let natnet_version =
        Version::from_bytes(r.take(4, "NatNet version")?.try_into().expect("4 bytes"));
    let mut info = ServerInfo {
        app_name: fixed_name(name),
        app_version,
        natnet_version,
        ..ServerInfo::default()
    };
    if r.remaining() >= SERVER_INFO_LEN - SENDER_LEN {
        info.clock_frequency = Some(r.u64("clock frequency")?);
        info.data_port = Some(r.u16("data port")?);
        info.multicast = Some(r.u8("multicast flag")? != 0);
        info.multicast_group = Some(r.take(4, "multicast group")?.try_into().expect("4 bytes"));
    }
    Ok(info)
}

/// A rigid body's description in the model description.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RigidBodyDescription {
    /// Its name in Motive.
    pub name: String,
    /// Its streaming id (the frames' [`RigidBody::id`]).
    pub id: i32,
    /// Its parent's id (-1: none).
    pub parent_id: i32,
    /// Offset from the parent (m).
    pub offset: [f32; 3],
    /// Its markers' count.
    pub markers: u32,
}

/// What the model description (message 5) says: rigid bodies, and the names of the other
/// datasets it skipped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelDef {
    /// Rigid bodies (not skeleton bones).
    pub rigid_bodies: Vec<RigidBodyDescription>,
    /// Marker set names.
    pub marker_sets: Vec<String>,
    /// Datasets of other types (skeletons, force plates, devices, cameras, assets).
    pub others: u32,
}

impl ModelDef {
    /// The id of the rigid body named `name`.
    pub fn rigid_body_id(&self, name: &str) -> Option<i32> {
        self.rigid_bodies
            .iter()
            .find(|b| b.name == name)
            .map(|b| b.id)
    }
}

fn rigid_body_description(
    r: &mut Reader<'_>,
    v: Version,
) -> Result<RigidBodyDescription, DecodeError> {
    let name = r.cstr("rigid body name")?;
    let id = r.i32("rigid body id")?;
    let parent_id = r.i32("rigid body parent id")?;
    let offset = r.vec3("rigid body offset")?;
    let markers = r.count("rigid body marker count", 16)?;
    r.skip(markers * 12, "rigid body marker positions")?;
    r.skip(markers * 4, "rigid body marker labels")?;
    if v.major >= 4 {
        for _ in 0..markers {
            r.skip_cstr("rigid body marker name")?;
        }
    }
    Ok(RigidBodyDescription {
        name,
        id,
        parent_id,
        offset,
        markers: u32_count(markers),
    })
}

/// Decodes the model description (message 5) of NatNet `version`: marker sets and rigid
/// bodies are read, skeletons too (their bones are not listed); in 4.1+ any other dataset
/// is skipped by its byte count, before 4.1 one of another type is
/// [`DecodeError::UnknownDescription`].
pub fn decode_model_def(datagram: &[u8], version: Version) -> Result<ModelDef, DecodeError> {
    if !version.is_supported() {
        return Err(DecodeError::UnknownVersion {
            major: version.major,
            minor: version.minor,
        });
    }
    let (id, payload) = split(datagram)?;
    if id != NAT_MODELDEF {
        return Err(DecodeError::UnexpectedMessage {
            found: id,
            expected: NAT_MODELDEF,
        });
    }
    let mut r = Reader::new(payload);
    let mut def = ModelDef::default();
    let n = r.count("dataset count", 4)?;
    for index in 0..n {
        let kind = r.i32("dataset type")?;
        let size = section_size(&mut r, version, "dataset bytes")?;
        let start = r.pos();
        match kind {
            0 => {
                def.marker_sets.push(r.cstr("marker set name")?);
                let markers = r.count("marker set marker count", 1)?;
                for _ in 0..markers {
                    r.skip_cstr("marker name")?;
                }
            }
            1 => def
                .rigid_bodies
                .push(rigid_body_description(&mut r, version)?),
            2 => {
                r.skip_cstr("skeleton name")?;
                r.skip(4, "skeleton id")?;
                let bones = r.count("skeleton bone count", 1)?;
                for _ in 0..bones {
                    rigid_body_description(&mut r, version)?;
                }
                def.others += 1;
            }
            _ => match size {
                Some(n) => {
                    r.skip(n, "dataset")?;
                    def.others += 1;
                }
                None => return Err(DecodeError::UnknownDescription { kind, index }),
            },
        }
        // With a byte count, the next dataset starts where it says.
        if let Some(n) = size {
            let used = r.pos() - start;
            if used > n {
                return Err(DecodeError::BadCount {
                    what: "dataset bytes",
                    offset: start,
                    count: i64::try_from(n).unwrap_or(i64::MAX),
                });
            }
            r.skip(n - used, "dataset")?;
        }
    }
    Ok(def)
}
