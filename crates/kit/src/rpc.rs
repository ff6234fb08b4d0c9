//! Small shared pieces of gRPC handlers.

use std::pin::Pin;

use futures::Stream;
use tonic::Status;

/// The response stream type of every server-streaming handler.
pub type BoxStream<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send + 'static>>;

/// UNIMPLEMENTED for an RPC whose issue has not landed yet, saying so.
pub fn not_yet(rpc: &str, issue: u32) -> Status {
    Status::unimplemented(format!(
        "{rpc} is not implemented yet in this build of rumbo (tracked in issue #{issue})"
    ))
}
