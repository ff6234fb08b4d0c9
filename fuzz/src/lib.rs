//! rumbo's fuzz targets (issue #9). Each `fuzz_targets/<name>.rs` calls one `run` here:
//!
//! - [`map`] (`map_plan`): a `PlanRequest` through the planner's service edge
//!   (`rumbo_edge` map, footprint and point checks), polygon validation, convex
//!   decomposition, Minkowski growth, the visibility graph, A*/Dijkstra and the response,
//!   exactly as the planner's `Plan` and `PutMap` handlers run them.
//! - [`arcos`] (`arcos_decode`): a byte stream from a robot through the gateway's ARCOS
//!   packet decoder (framing, checksum, resynchronisation), SIP parsing and conversion,
//!   command parsing and the SYNC2 identity.
//! - [`trajectory`] (`trajectory_request`): `GenerateRequest` and `ReferenceRequest`
//!   through the trajectory service's checks, spline fit, timing, clearance check and
//!   repair, sampling and the response.
//!
//! Every target takes its input two ways, chosen by the first byte: the bytes as an encoded
//! protobuf message (what a client can send), or a compact structure built with
//! `arbitrary` and turned into the same message (coordinates on a coarse grid, so that
//! collinear, touching and repeated vertices are common and the fuzzer gets deep into
//! planning). Sizes are bounded so one execution stays fast.

pub mod arcos;
pub mod map;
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
