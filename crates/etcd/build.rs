//! Generates the etcd v3 API clients (`etcdserverpb`, `mvccpb`, `authpb`) from the
//! vendored protos (proto/README.md) with protox: no system `protoc`.

use std::path::PathBuf;

const FILE: &str = "etcd/api/etcdserverpb/rpc.proto";
const GENERATED: &[&str] = &[
    "etcd/api/etcdserverpb/rpc.proto",
    "etcd/api/mvccpb/kv.proto",
    "etcd/api/authpb/auth.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?).join("proto");
    println!("cargo:rerun-if-changed={}", root.display());
    let mut fds = protox::compile([FILE], [&root])?;
    fds.file.retain(|f| GENERATED.contains(&f.name()));
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(false)
        .build_transport(false)
        .compile_fds(fds)?;
    Ok(())
}
