//! Compiles the `.proto` contract with protox (no system `protoc`), writes the encoded
//! file descriptor set for server reflection, and generates the tonic/prost code.

use std::path::PathBuf;

use prost::Message;

const FILES: &[&str] = &[
    "rumbo/common/v1/geometry.proto",
    "rumbo/common/v1/robot.proto",
    "rumbo/common/v1/trajectory.proto",
    "rumbo/planner/v1/planner.proto",
    "rumbo/trajectory/v1/trajectory.proto",
    "rumbo/controller/v1/controller.proto",
    "rumbo/gateway/v1/gateway.proto",
    "rumbo/simulator/v1/simulator.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    for file in FILES {
        println!("cargo:rerun-if-changed={}", root.join(file).display());
    }
    let fds = protox::compile(FILES, [&root])?;
    std::fs::write(out.join("rumbo_descriptor.bin"), fds.encode_to_vec())?;
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(true)
        // The simulator has an RPC named `Connect`, which would clash with the generated
        // `connect` constructor; clients are built from a channel (`rumbo_kit::client`).
        .build_transport(false)
        .codec_path("crate::codec::Codec")
        .compile_fds(fds)?;
    Ok(())
}
