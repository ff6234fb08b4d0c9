//! Encoders of the packets [`crate::packet`] decodes: what a NatNet server (the
//! [`crate::emulator`], the tests, the benchmark and the fuzz corpus) sends, and the
//! client's own requests (NAT_CONNECT, NAT_KEEPALIVE, NAT_REQUEST_MODELDEF).

use crate::packet::{
    FrameSuffix, MAX_NAME, NAT_CONNECT, NAT_FRAMEOFDATA, NAT_KEEPALIVE, NAT_MODELDEF,
    NAT_REQUEST_MODELDEF, NAT_SERVERINFO, RigidBody, RigidBodyDescription, SectionCounts,
    ServerInfo, Version,
};
use crate::wire::Writer;

/// A marker set of a frame: its name and marker positions (m).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerSet {
    /// Its name.
    pub name: String,
    /// Marker positions (m).
    pub markers: Vec<[f32; 3]>,
}

/// A skeleton of a frame: its id and bones.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Skeleton {
    /// Its id.
    pub id: i32,
    /// Its bones, as rigid bodies.
    pub bones: Vec<RigidBody>,
}

/// A labeled marker (also an asset's marker).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LabeledMarker {
    /// Model id (high 16 bits) and marker id (low 16 bits).
    pub id: i32,
    /// Position (m).
    pub position: [f32; 3],
    /// Size (m).
    pub size: f32,
    /// Params bits (occluded, point-cloud solved, model solved).
    pub params: i16,
    /// Residual (m).
    pub residual: f32,
}

/// An asset of a 4.1+ frame: its id, rigid bodies and markers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Asset {
    /// Its id.
    pub id: i32,
    /// Its rigid bodies.
    pub bodies: Vec<RigidBody>,
    /// Its markers.
    pub markers: Vec<LabeledMarker>,
}

/// A force plate or device: its id and per channel its samples of this frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Analog {
    /// Its id.
    pub id: i32,
    /// Per channel, the samples.
    pub channels: Vec<Vec<f32>>,
}

/// Everything a frame of data can carry, for the encoder.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameContent {
    /// Motive's frame number.
    pub frame_number: i32,
    /// Marker sets.
    pub marker_sets: Vec<MarkerSet>,
    /// Unlabeled (legacy "other") markers (m).
    pub unlabeled_markers: Vec<[f32; 3]>,
    /// Rigid bodies.
    pub rigid_bodies: Vec<RigidBody>,
    /// Skeletons.
    pub skeletons: Vec<Skeleton>,
    /// Assets (written in 4.1+ only).
    pub assets: Vec<Asset>,
    /// Labeled markers.
    pub labeled_markers: Vec<LabeledMarker>,
    /// Force plates.
    pub force_plates: Vec<Analog>,
    /// Devices.
    pub devices: Vec<Analog>,
    /// Timecode, timestamps, params (the 3.0+ host timestamps are written as 0 when
    /// `None`, the 4.1+ precision timestamp likewise).
    pub suffix: FrameSuffix,
    /// Write the C SDK's end-of-data tag (an `i32` 0) after the params.
    pub end_tag: bool,
}

fn count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

impl FrameContent {
    /// The [`crate::packet::Frame`] that decoding this content's encoding in `version`
    /// gives.
    pub fn decoded(&self, version: Version) -> crate::packet::Frame {
        let sizes = version.has_section_sizes();
        let mut suffix = self.suffix;
        suffix.camera_mid_exposure = Some(suffix.camera_mid_exposure.unwrap_or(0));
        suffix.camera_data_received = Some(suffix.camera_data_received.unwrap_or(0));
        suffix.transmit = Some(suffix.transmit.unwrap_or(0));
        suffix.precision = sizes.then(|| suffix.precision.unwrap_or((0, 0)));
        crate::packet::Frame {
            frame_number: self.frame_number,
            rigid_bodies: self.rigid_bodies.clone(),
            counts: SectionCounts {
                marker_sets: count(self.marker_sets.len()),
                unlabeled_markers: count(self.unlabeled_markers.len()),
                skeletons: count(self.skeletons.len()),
                assets: if sizes { count(self.assets.len()) } else { 0 },
                labeled_markers: count(self.labeled_markers.len()),
                force_plates: count(self.force_plates.len()),
                devices: count(self.devices.len()),
            },
            suffix,
            size_mismatches: 0,
        }
    }
}

/// Header and payload: `id`, the payload's length, the payload.
fn packet(id: u16, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + payload.len());
    out.extend_from_slice(&id.to_le_bytes());
    let n = u16::try_from(payload.len()).unwrap_or(u16::MAX);
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

fn body(w: &mut Writer, b: &RigidBody) {
    w.i32(b.id);
    w.vec3(b.position);
    b.orientation.into_iter().for_each(|q| w.f32(q));
    w.f32(b.mean_error);
    w.i16(b.params);
}

fn marker(w: &mut Writer, m: &LabeledMarker) {
    w.i32(m.id);
    w.vec3(m.position);
    w.f32(m.size);
    w.i16(m.params);
    w.f32(m.residual);
}

/// Writes a section: the item count, in 4.1+ a byte count, then the items.
fn section<T>(w: &mut Writer, v: Version, items: &[T], mut item: impl FnMut(&mut Writer, &T)) {
    w.count(items.len());
    let at = v.has_section_sizes().then(|| w.begin_size());
    for i in items {
        item(w, i);
    }
    if let Some(at) = at {
        w.end_size(at);
    }
}

fn analog(w: &mut Writer, a: &Analog) {
    w.i32(a.id);
    w.count(a.channels.len());
    for c in &a.channels {
        w.count(c.len());
        c.iter().for_each(|x| w.f32(*x));
    }
}

/// The frame-of-data payload (no header) of `frame` in NatNet `version` (3.x or 4.x).
pub fn frame_payload(frame: &FrameContent, v: Version) -> Vec<u8> {
    let mut w = Writer::with_capacity(64 + frame.rigid_bodies.len() * 38);
    w.i32(frame.frame_number);
    section(&mut w, v, &frame.marker_sets, |w, m| {
        w.cstr(&m.name);
        w.count(m.markers.len());
        m.markers.iter().for_each(|p| w.vec3(*p));
    });
    section(&mut w, v, &frame.unlabeled_markers, |w, p| w.vec3(*p));
    section(&mut w, v, &frame.rigid_bodies, body);
    section(&mut w, v, &frame.skeletons, |w, s| {
        w.i32(s.id);
        w.count(s.bones.len());
        s.bones.iter().for_each(|b| body(w, b));
    });
    if v.has_section_sizes() {
        section(&mut w, v, &frame.assets, |w, a| {
            w.i32(a.id);
            w.count(a.bodies.len());
            a.bodies.iter().for_each(|b| body(w, b));
            w.count(a.markers.len());
            a.markers.iter().for_each(|m| marker(w, m));
        });
    }
    section(&mut w, v, &frame.labeled_markers, marker);
    section(&mut w, v, &frame.force_plates, analog);
    section(&mut w, v, &frame.devices, analog);
    let s = &frame.suffix;
    w.u32(s.timecode);
    w.u32(s.timecode_sub);
    w.f64(s.timestamp);
    w.u64(s.camera_mid_exposure.unwrap_or(0));
    w.u64(s.camera_data_received.unwrap_or(0));
    w.u64(s.transmit.unwrap_or(0));
    if v.has_section_sizes() {
        let (secs, frac) = s.precision.unwrap_or((0, 0));
        w.u32(secs);
        w.u32(frac);
    }
    w.i16(s.params);
    if frame.end_tag {
        w.i32(0);
    }
    w.buf
}

/// A whole NAT_FRAMEOFDATA datagram of `frame` in NatNet `version`.
pub fn frame(frame: &FrameContent, version: Version) -> Vec<u8> {
    packet(NAT_FRAMEOFDATA, &frame_payload(frame, version))
}

/// A NAT_SERVERINFO datagram: the sender block, then clock frequency, data port,
/// multicast flag and group when `info` has them (all four, or the block alone).
pub fn server_info(info: &ServerInfo) -> Vec<u8> {
    let mut w = Writer::with_capacity(crate::packet::SERVER_INFO_LEN);
    w.fixed_str(&info.app_name, MAX_NAME);
    w.buf.extend_from_slice(&info.app_version.to_bytes());
    w.buf.extend_from_slice(&info.natnet_version.to_bytes());
    if let (Some(f), Some(port), Some(multicast), Some(group)) = (
        info.clock_frequency,
        info.data_port,
        info.multicast,
        info.multicast_group,
    ) {
        w.u64(f);
        w.u16(port);
        w.u8(u8::from(multicast));
        w.buf.extend_from_slice(&group);
    }
    packet(NAT_SERVERINFO, &w.buf)
}

/// A NAT_CONNECT datagram from the client `name` (version `app`) asking for NatNet
/// `natnet`: the sender block.
pub fn connect(name: &str, app: Version, natnet: Version) -> Vec<u8> {
    let mut w = Writer::with_capacity(crate::packet::SENDER_LEN);
    w.fixed_str(name, MAX_NAME);
    w.buf.extend_from_slice(&app.to_bytes());
    w.buf.extend_from_slice(&natnet.to_bytes());
    packet(NAT_CONNECT, &w.buf)
}

/// A NAT_KEEPALIVE datagram (no payload).
pub fn keepalive() -> Vec<u8> {
    packet(NAT_KEEPALIVE, &[])
}

/// A NAT_REQUEST_MODELDEF datagram (no payload).
pub fn request_model_def() -> Vec<u8> {
    packet(NAT_REQUEST_MODELDEF, &[])
}

/// A datagram of message `id` with `payload` (any message; no checks).
pub fn raw(id: u16, payload: &[u8]) -> Vec<u8> {
    packet(id, payload)
}

/// A NAT_MODELDEF datagram of NatNet `version` describing `bodies` (rigid bodies without
/// markers) and one marker set per name in `marker_sets`.
pub fn model_def(bodies: &[RigidBodyDescription], marker_sets: &[String], v: Version) -> Vec<u8> {
    let mut w = Writer::with_capacity(64 + bodies.len() * 64);
    w.count(bodies.len() + marker_sets.len());
    for name in marker_sets {
        w.i32(0);
        let at = v.has_section_sizes().then(|| w.begin_size());
        w.cstr(name);
        w.count(0);
        if let Some(at) = at {
            w.end_size(at);
        }
    }
    for b in bodies {
        w.i32(1);
        let at = v.has_section_sizes().then(|| w.begin_size());
        w.cstr(&b.name);
        w.i32(b.id);
        w.i32(b.parent_id);
        w.vec3(b.offset);
        w.count(0);
        if let Some(at) = at {
            w.end_size(at);
        }
    }
    packet(NAT_MODELDEF, &w.buf)
}
