//! A client of etcd's v3 API: the generated tonic clients of `etcdserverpb` (KV, Watch,
//! Lease, Maintenance, …) over any tonic channel, and the key-range helper every prefix
//! query needs. The map store built on it is the planner's (docs/map-store.md).

/// etcd's generated API (`etcd/api/etcdserverpb/rpc.proto`).
#[allow(missing_docs, unreachable_pub, clippy::all)]
pub mod etcdserverpb {
    tonic::include_proto!("etcdserverpb");
}

/// Keys, values and events (`etcd/api/mvccpb/kv.proto`).
#[allow(missing_docs, unreachable_pub, clippy::all)]
pub mod mvccpb {
    tonic::include_proto!("mvccpb");
}

/// Users and roles (`etcd/api/authpb/auth.proto`), which the API's auth messages name.
#[allow(missing_docs, unreachable_pub, clippy::all)]
pub mod authpb {
    tonic::include_proto!("authpb");
}

pub use etcdserverpb::kv_client::KvClient;
pub use etcdserverpb::lease_client::LeaseClient;
pub use etcdserverpb::maintenance_client::MaintenanceClient;
pub use etcdserverpb::watch_client::WatchClient;

/// The end of the key range of every key that starts with `prefix` (etcd's `range_end`
/// for a prefix: the prefix with its last byte that is not 0xff incremented, and the
/// bytes after it dropped; `[0]`, all keys, if every byte is 0xff).
pub fn prefix_end(prefix: &[u8]) -> Vec<u8> {
    let mut end = prefix.to_vec();
    while let Some(last) = end.pop() {
        if last < 0xff {
            end.push(last + 1);
            return end;
        }
    }
    vec![0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prefix_ends_at_its_successor() {
        assert_eq!(prefix_end(b"/rumbo/maps/"), b"/rumbo/maps0".to_vec());
        assert_eq!(prefix_end(b"a\xff"), b"b".to_vec());
        assert_eq!(prefix_end(b"\xff\xff"), vec![0]);
    }
}
