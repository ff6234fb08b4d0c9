//! The five services of a rumbo lab: names, binaries and default ports.

/// One service of the stack.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ServiceInfo {
    /// Short name (`planner`).
    pub name: &'static str,
    /// Binary (`rumbo-planner`).
    pub binary: &'static str,
    /// Fully qualified gRPC service name.
    pub grpc: &'static str,
    /// Offset from the base port (docs/design.md, "Contract decisions": 50051 + offset).
    pub offset: u16,
}

/// The default base port: the planner's.
pub(crate) const DEFAULT_BASE_PORT: u16 = 50051;

/// The five services, in the order of their ports.
pub(crate) const SERVICES: [ServiceInfo; 5] = [
    ServiceInfo {
        name: "planner",
        binary: "rumbo-planner",
        grpc: rumbo_proto::SERVICE_NAMES[0],
        offset: 0,
    },
    ServiceInfo {
        name: "trajectory",
        binary: "rumbo-trajectory",
        grpc: rumbo_proto::SERVICE_NAMES[1],
        offset: 1,
    },
    ServiceInfo {
        name: "controller",
        binary: "rumbo-controller",
        grpc: rumbo_proto::SERVICE_NAMES[2],
        offset: 2,
    },
    ServiceInfo {
        name: "gateway",
        binary: "rumbo-gateway",
        grpc: rumbo_proto::SERVICE_NAMES[3],
        offset: 3,
    },
    ServiceInfo {
        name: "simulator",
        binary: "rumbo-simulator",
        grpc: rumbo_proto::SERVICE_NAMES[4],
        offset: 4,
    },
];

/// `host:port` of a service for a base port.
pub(crate) fn address(host: &str, base_port: u16, service: &ServiceInfo) -> anyhow::Result<String> {
    let port = base_port.checked_add(service.offset).ok_or_else(|| {
        anyhow::anyhow!(
            "--base-port {base_port}: port {} + {} overflows",
            base_port,
            service.offset
        )
    })?;
    Ok(format!("{host}:{port}"))
}
