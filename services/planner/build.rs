//! Generates the planner's own copy of the `rumbo.planner.v1.PlannerService` server, in
//! which `Plan` takes a [`wire::PlanRequest`](src/wire.rs) (an inline map kept encoded)
//! and answers with a `wire::PlanResponse` (its grown obstacles pre-encoded): the same
//! messages on the wire as the contract crate's. Every other type is `rumbo_proto`'s.

use std::path::PathBuf;

const FILE: &str = "rumbo/planner/v1/planner.proto";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?).join("../../proto");
    println!("cargo:rerun-if-changed={}", root.join(FILE).display());
    let mut fds = protox::compile([FILE], [&root])?;
    // Only the service: the messages of every package come from rumbo_proto.
    fds.file.retain(|f| f.name() == FILE);
    tonic_prost_build::configure()
        .build_client(false)
        .build_server(true)
        .build_transport(false)
        .codec_path("::rumbo_proto::codec::Codec")
        .extern_path(".rumbo", "::rumbo_proto")
        .extern_path(
            ".rumbo.planner.v1.PlanResponse",
            "crate::wire::PlanResponse",
        )
        .extern_path(".rumbo.planner.v1.PlanRequest", "crate::wire::PlanRequest")
        .compile_fds(fds)?;
    Ok(())
}
