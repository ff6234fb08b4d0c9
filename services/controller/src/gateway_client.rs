//! The controller's client of the robot gateway: one lazily connected channel shared by
//! every Follow (HTTP/2 multiplexes their streams), its calls for a Follow's caller with
//! the caller's credentials (the shared fleet stream with the controller's own), and the reverse map of the gateway's statuses to the controller's errors
//! ([`GatewayClient::error`]) and to a Follow's abort reasons ([`failure_reason`]).

use std::time::Duration;

use gw::robot_gateway_service_client::RobotGatewayServiceClient;
use rumbo_kit::config::ConfigError;
use rumbo_proto::gateway::v1 as gw;
use tonic::metadata::AsciiMetadataValue;
use tonic::transport::Channel;
use tonic::{Code, Request, Status, Streaming};

use rumbo_kit::auth::Caller;

use crate::error::ControllerError;
use crate::gateway_robot::GatewayRobot;
use crate::settings::ControllerSettings;

/// Deadline of each unary gateway call, and the slack beyond the hold for a Control reply.
pub const CALL_TIMEOUT: Duration = Duration::from_secs(5);
/// Deadline of the best-effort ReleaseLease.
const RELEASE_TIMEOUT: Duration = Duration::from_secs(2);

/// The gateway as the controller calls it. Cheap to clone (one shared channel).
#[derive(Debug, Clone)]
pub struct GatewayClient {
    client: RobotGatewayServiceClient<Channel>,
    address: String,
    token: Option<AsciiMetadataValue>,
}

impl GatewayClient {
    /// A client of `controller.gateway_address` over a lazily connected channel. Needs a
    /// tokio runtime. Errors: a malformed address, TLS setting or token.
    pub fn new(settings: &ControllerSettings) -> Result<Self, ConfigError> {
        let channel =
            rumbo_kit::client::endpoint_with(&settings.gateway_address, &settings.gateway_tls)
                .map_err(|e| ConfigError::new("controller.gateway_address", e.to_string()))?
                .connect_timeout(Duration::from_secs(1))
                .tcp_nodelay(true)
                .http2_keep_alive_interval(Duration::from_secs(1))
                .keep_alive_timeout(Duration::from_secs(2))
                .keep_alive_while_idle(true)
                .connect_lazy();
        let token = rumbo_kit::client::bearer(&settings.gateway_token)
            .map_err(|m| ConfigError::new("controller.gateway_token", m))?;
        Ok(Self {
            client: RobotGatewayServiceClient::new(channel),
            address: settings.gateway_address.clone(),
            token,
        })
    }

    /// `message` for `caller` (its credentials passed on, docs/security.md), with the
    /// trace context and `timeout`.
    fn request<T>(&self, message: T, timeout: Option<Duration>, caller: &Caller) -> Request<T> {
        let mut request = rumbo_kit::client::authorized(message, None, timeout);
        caller.authorize(&mut request, self.token.as_ref());
        request
    }

    /// The controller's error for the gateway's `status` on `call`.
    pub fn error(&self, call: &str, status: &Status) -> ControllerError {
        match status.code() {
            Code::NotFound => ControllerError::NotFound(status.message().to_owned()),
            Code::FailedPrecondition => {
                ControllerError::Precondition(format!("the gateway: {}", status.message()))
            }
            Code::InvalidArgument => ControllerError::invalid("robot_id", status.message()),
            // The gateway judged the caller's own credentials: its verdict is the caller's.
            Code::Unauthenticated => ControllerError::Unauthenticated(format!(
                "the gateway at {} refused {call}: {}",
                self.address,
                status.message()
            )),
            Code::PermissionDenied => ControllerError::PermissionDenied(format!(
                "the gateway at {} refused {call}: {}",
                self.address,
                status.message()
            )),
            _ => ControllerError::Unavailable(format!(
                "the gateway at {} is unreachable ({call}): {} ({:?})",
                self.address,
                status.message(),
                status.code()
            )),
        }
    }

    /// The robot `robot_id` as the gateway lists it (ListRobots). Errors: NOT_FOUND for
    /// a robot the gateway does not serve, and the gateway's refusals.
    pub async fn robot(
        &self,
        robot_id: &str,
        caller: &Caller,
    ) -> Result<GatewayRobot, ControllerError> {
        let robots = self
            .client
            .clone()
            .list_robots(self.request(
                gw::ListRobotsRequest {
                    robot_ids: vec![robot_id.to_owned()],
                },
                Some(CALL_TIMEOUT),
                caller,
            ))
            .await
            .map_err(|s| self.error("ListRobots", &s))?
            .into_inner()
            .robots;
        robots
            .iter()
            .find(|r| r.robot_id == robot_id)
            .map(GatewayRobot::from)
            .ok_or_else(|| {
                ControllerError::NotFound(format!(
                    "robot_id: the gateway at {} has no robot {robot_id:?}",
                    self.address
                ))
            })
    }

    /// Takes the robot's lease for `holder` (AcquireLease); answers its token. Errors:
    /// FAILED_PRECONDITION naming the holder of a leased robot, and the gateway's
    /// refusals.
    pub async fn acquire_lease(
        &self,
        robot_id: &str,
        holder: &str,
        ttl: f64,
        caller: &Caller,
    ) -> Result<String, ControllerError> {
        Ok(self
            .client
            .clone()
            .acquire_lease(self.request(
                gw::AcquireLeaseRequest {
                    robot_id: robot_id.to_owned(),
                    holder: holder.to_owned(),
                    ttl,
                },
                Some(CALL_TIMEOUT),
                caller,
            ))
            .await
            .map_err(|s| self.error("AcquireLease", &s))?
            .into_inner()
            .lease
            .map(|l| l.token)
            .unwrap_or_default())
    }

    /// Opens a Control stream of `commands` (one reply per command) for `caller`.
    pub async fn control<S>(
        &self,
        commands: S,
        caller: &Caller,
    ) -> Result<Streaming<gw::ControlResponse>, Status>
    where
        S: tokio_stream::Stream<Item = gw::ControlRequest> + Send + 'static,
    {
        Ok(self
            .client
            .clone()
            .control(self.request(commands, None, caller))
            .await?
            .into_inner())
    }

    /// Opens the ControlFleet stream of `requests`, on the controller's own credentials
    /// (`controller.gateway_token`): it carries the commands of every real-time Follow,
    /// each under a lease its caller acquired with their own identity.
    pub async fn control_fleet<S>(
        &self,
        requests: S,
    ) -> Result<Streaming<gw::ControlFleetResponse>, Status>
    where
        S: tokio_stream::Stream<Item = gw::ControlFleetRequest> + Send + 'static,
    {
        Ok(self
            .client
            .clone()
            .control_fleet(rumbo_kit::client::authorized(
                requests,
                self.token.as_ref(),
                None,
            ))
            .await?
            .into_inner())
    }

    /// Gives the lease back (the gateway stops the robot). Best effort, bounded in time.
    pub async fn release_lease(&self, robot_id: &str, lease: &str, caller: &Caller) {
        let request = self.request(
            gw::ReleaseLeaseRequest {
                robot_id: robot_id.to_owned(),
                token: lease.to_owned(),
            },
            Some(RELEASE_TIMEOUT),
            caller,
        );
        if let Err(status) = self.client.clone().release_lease(request).await {
            tracing::debug!(robot = %robot_id, error = %status.message(), "release lease failed");
        }
    }
}

/// Why a refusal or a stream's end stops a Follow, as its abort reason.
pub fn failure_reason(status: &Status) -> String {
    match status.code() {
        Code::FailedPrecondition => format!("lease lost: {}", status.message()),
        Code::InvalidArgument => format!("command refused by the gateway: {}", status.message()),
        code => format!("gateway lost: {} ({code:?})", status.message()),
    }
}
