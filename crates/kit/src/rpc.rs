//! Small shared pieces of gRPC handlers: the streaming response type, UNIMPLEMENTED for
//! RPCs not landed yet, and running CPU-bound work with one mapping of its failure.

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

/// Awaits CPU-bound work that runs off the async threads (a service's own pool, or
/// [`blocking`]) and maps its outcome once for every service: the work's error through the
/// service's mapping to `Status`; a join failure (the work panicked, or its pool dropped
/// it) to INTERNAL `"{service} task failed; see its log"`, with the cause logged, not sent.
pub async fn joined<T, E, J>(
    service: &str,
    work: impl Future<Output = Result<Result<T, E>, J>>,
) -> Result<T, Status>
where
    E: Into<Status>,
    J: std::fmt::Display,
{
    match work.await {
        Ok(result) => result.map_err(Into::into),
        Err(err) => {
            tracing::error!(service, error = %err, "task failed");
            Err(Status::internal(format!(
                "{service} task failed; see its log"
            )))
        }
    }
}

/// Runs CPU-bound work on tokio's blocking threads ([`tokio::task::spawn_blocking`]) and
/// maps its outcome as [`joined`] does. The global layer's deadline still answers the
/// caller on time; work that has started then finishes in the background.
pub async fn blocking<T, E>(
    service: &str,
    f: impl FnOnce() -> Result<T, E> + Send + 'static,
) -> Result<T, Status>
where
    T: Send + 'static,
    E: Into<Status> + Send + 'static,
{
    joined(service, tokio::task::spawn_blocking(f)).await
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    #[tokio::test]
    async fn the_work_s_error_goes_through_the_service_s_mapping() {
        let status = blocking("navigator", || -> Result<(), Status> {
            Err(Status::not_found("map \"x\" not found"))
        })
        .await
        .unwrap_err();
        assert_eq!(status.code(), Code::NotFound);
        assert_eq!(status.message(), "map \"x\" not found");
        assert_eq!(
            blocking("navigator", || Ok::<_, Status>(7)).await.unwrap(),
            7
        );
    }

    #[tokio::test]
    async fn a_panic_is_internal_and_names_the_service() {
        let status = blocking("navigator", || -> Result<(), Status> { panic!("a bug") })
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::Internal);
        assert_eq!(status.message(), "navigator task failed; see its log");
    }

    #[tokio::test]
    async fn a_join_failure_of_another_pool_is_internal_too() {
        let dropped = async { Err::<Result<(), Status>, _>("the job was dropped") };
        let status = joined("planner", dropped).await.unwrap_err();
        assert_eq!(status.code(), Code::Internal);
        assert_eq!(status.message(), "planner task failed; see its log");
    }
}
