//! ARCOS: the AmigoBot/Pioneer firmware protocol, also spoken by MobileSim/AMRISim over
//! TCP (docs/gateway.md, "ARCOS"). A self-contained backend that the gateway wraps; nothing
//! here names tonic or prost types.
//!
//! - [`codec`]: packet framing (`FA FB | N | ID | args… | CKhi CKlo`), the checksum, the
//!   typed client commands, and an incremental decoder that resynchronises on garbage.
//! - [`sip`]: the server information packet (SIP), its unit conversion to SI, and the
//!   odometry [`Unwrapper`](sip::Unwrapper) that keeps a continuous position across the
//!   15- or 16-bit wraps of X and Y.
//! - [`client`]: an async client (handshake, OPEN, ENABLE, keep-alive PULSE, commands,
//!   CLOSE) over any `AsyncRead + AsyncWrite`, and a reconnecting supervisor.

pub mod client;
pub mod codec;
pub mod sip;
pub mod sonar;

pub use client::{
    ArcosCommander, ArcosConfig, ArcosError, ArcosRobot, ArcosSupervisor, Backoff, LinkStatus,
    RobotIdentity, SyncStep,
};
pub use codec::{Arg, CodecError, Command, Packet, PacketDecoder};
pub use sip::{ArcosUnits, PositionWrap, Sip, SipState, Unwrapper};
