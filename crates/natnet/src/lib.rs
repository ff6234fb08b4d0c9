//! A NatNet client for OptiTrack Motive (docs/natnet.md): the frame-of-data decoder of
//! NatNet 3.x and 4.x and the command channel's minimum ([`packet`]), their encoders
//! ([`encode`]), planar poses for the `map` frame ([`pose`]), the UDP receiver
//! ([`receiver`], unicast and multicast) and, behind the `emulator` feature, a NatNet
//! server for tests ([`emulator`]). Pure Rust over Tokio's UDP sockets; no gRPC here.

#[cfg(any(test, feature = "emulator"))]
pub mod emulator;
pub mod encode;
pub mod packet;
pub mod pose;
pub mod receiver;
mod wire;

#[cfg(test)]
mod decode_tests;
#[cfg(test)]
mod roundtrip_tests;

pub use packet::{
    DecodeError, Frame, FrameSuffix, ModelDef, RigidBody, ServerInfo, Version, decode_frame,
};
pub use pose::{Axis, Calibration, PlanarPose, PoseError, UpAxis};
pub use receiver::{BodySample, Received, Receiver, ReceiverConfig, Stats};
