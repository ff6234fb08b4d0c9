//! rumbo's fuzz targets (issue #9). Each `fuzz_targets/<name>.rs` calls one `run` here:
//! [`map`] (`map_plan`: a `PlanRequest` as the planner's `Plan` and `PutMap` run it),
//! [`arcos`] (`arcos_decode`: bytes through the gateway's ARCOS decoder and SIP parsing),
//! [`trajectory`] (`trajectory_request`: `GenerateRequest`/`ReferenceRequest` as the trajectory
//! service runs them), [`natnet`] (`natnet_decode`: a datagram through the NatNet decoders),
//! [`gridmap`] (`gridmap_load`: a ROS map_server YAML and image through the import).
//! Each takes its input as encoded protobuf (raw bytes for `natnet_decode`) or as an
//! `arbitrary` structure on a coarse grid (first byte chooses); sizes are bounded. More: docs/testing.md, "Fuzzing".

pub mod arcos;
pub mod gridmap;
pub mod map;
pub mod natnet;
pub mod spec;
pub mod trajectory;

/// How a target reads its input.
pub enum Input<'a> {
    /// An encoded protobuf message.
    Raw(&'a [u8]),
    /// Bytes for `arbitrary`.
    Structured(&'a [u8]),
}

/// Splits off the mode byte: even → raw protobuf, odd → structured.
pub fn input(data: &[u8]) -> Option<Input<'_>> {
    let (&mode, rest) = data.split_first()?;
    Some(if mode & 1 == 0 {
        Input::Raw(rest)
    } else {
        Input::Structured(rest)
    })
}

/// Prints a target's decoded request when `RUMBO_FUZZ_DEBUG` is set (for triage: run the
/// target binary on one artifact with it).
pub fn debug(value: &dyn std::fmt::Debug) {
    if std::env::var_os("RUMBO_FUZZ_DEBUG").is_some() {
        eprintln!("{value:#?}");
    }
}
