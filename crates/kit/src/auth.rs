//! Who is calling, and what they may do: one scheme for every rumbo service (the `[auth]`
//! table). Bearer tokens or mutual-TLS certificates name a principal with a role
//! (observer < pilot < admin) and optionally the robots it may drive; a service acting for
//! its caller forwards the caller's credentials, or names the caller on its own service
//! identity. The design and a lab's table: docs/security.md.

use std::sync::LazyLock;

use serde::{Deserialize, Serialize};
use tonic::metadata::{AsciiMetadataValue, MetadataMap};

use crate::config::ConfigError;

/// The metadata key a service identity names the principal it acts for with.
pub const ON_BEHALF_OF: &str = "x-rumbo-on-behalf-of";

/// What a caller may do, in increasing authority.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Read: list robots and maps, stream states, plan, generate trajectories.
    Observer,
    /// Drive robots: leases, commands, Follow, Navigate.
    Pilot,
    /// Everything, including map edits and the simulator's spawn and reset.
    Admin,
}

impl Role {
    /// The role's name in errors and configuration.
    pub fn name(self) -> &'static str {
        match self {
            Role::Observer => "observer",
            Role::Pilot => "pilot",
            Role::Admin => "admin",
        }
    }
}

/// An authenticated caller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    /// The caller's name: the token's `name`, or the certificate's common name.
    pub name: String,
    /// What the caller may do.
    pub role: Role,
    /// The robots the caller may drive; `None`: every robot.
    pub robots: Option<Vec<String>>,
    /// Whether this identity may act for another principal (a service's own identity).
    pub acts_for: bool,
    /// The service identity that presented this principal (`None`: the caller itself).
    pub via: Option<String>,
}

impl Principal {
    /// The principal of every caller when auth is off.
    pub fn anonymous() -> Self {
        Self {
            name: "anonymous".into(),
            role: Role::Admin,
            robots: None,
            acts_for: false,
            via: None,
        }
    }

    /// Whether the caller may drive `robot`; the error names both.
    pub fn may_drive(&self, robot: &str) -> Result<(), AuthError> {
        match &self.robots {
            Some(robots) if !robots.iter().any(|r| r == robot) => Err(AuthError::Robot {
                name: self.name.clone(),
                robot: robot.to_owned(),
            }),
            _ => Ok(()),
        }
    }

    /// How logs and leases name the caller: `alice`, or `alice (via rumbo-controller)`.
    pub fn display(&self) -> String {
        match &self.via {
            Some(via) => format!("{} (via {via})", self.name),
            None => self.name.clone(),
        }
    }
}

/// Why a call was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// No credentials.
    #[error("missing credentials: send `authorization: Bearer <token>` or a client certificate")]
    Missing,
    /// Malformed or unknown credentials; what is wrong.
    #[error("invalid credentials: {0}")]
    Invalid(String),
    /// The caller's role does not allow the call.
    #[error("{name:?} has role {role}, and this call needs role {needed}", role = .role.name(), needed = .needed.name())]
    Forbidden {
        /// The caller's name.
        name: String,
        /// The caller's role.
        role: Role,
        /// The role the call needs.
        needed: Role,
    },
    /// The caller may not drive this robot.
    #[error("{name:?} may not drive robot {robot:?}")]
    Robot {
        /// The caller's name.
        name: String,
        /// The robot.
        robot: String,
    },
    /// `x-rumbo-on-behalf-of` from an identity that may not act for others.
    #[error("{name:?} may not act for another principal (x-rumbo-on-behalf-of)")]
    NotAService {
        /// The caller's name.
        name: String,
    },
}

impl From<AuthError> for tonic::Status {
    fn from(err: AuthError) -> Self {
        match err {
            AuthError::Missing | AuthError::Invalid(_) => {
                tonic::Status::unauthenticated(err.to_string())
            }
            _ => tonic::Status::permission_denied(err.to_string()),
        }
    }
}

/// The `[auth]` table, the same in every service's configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuthSettings {
    /// `tokens` (every call needs credentials) or `off`; unset: `tokens` when tokens or
    /// certificates are configured, else `off` (with a warning at start).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<AuthMode>,
    /// Bearer tokens, `[[auth.tokens]]`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tokens: Vec<TokenSettings>,
    /// Client certificates (mutual TLS), by their subject's common name,
    /// `[[auth.certificates]]`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub certificates: Vec<CertificateSettings>,
}

/// `auth.mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuthMode {
    /// Every call (but health and reflection) carries credentials; roles decide.
    Tokens,
    /// No authentication: every caller may do everything.
    Off,
}

/// `[[auth.tokens]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenSettings {
    /// Who holds it (in logs, leases and errors).
    pub name: String,
    /// What its holder may do.
    pub role: Role,
    /// The token itself, written in the file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token: Option<String>,
    /// An environment variable holding the token.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token_env: Option<String>,
    /// A file holding the token (surrounding whitespace ignored).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token_file: Option<String>,
    /// The robots its holder may drive; unset: every robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robots: Option<Vec<String>>,
    /// Whether its holder (a service) may act for another principal named in
    /// `x-rumbo-on-behalf-of`.
    #[serde(default)]
    pub acts_for: bool,
}

/// `[[auth.certificates]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertificateSettings {
    /// The common name (CN) of the client certificate's subject; also the principal's name.
    pub common_name: String,
    /// What its holder may do.
    pub role: Role,
    /// The robots its holder may drive; unset: every robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robots: Option<Vec<String>>,
    /// Whether its holder may act for another principal.
    #[serde(default)]
    pub acts_for: bool,
}

impl AuthSettings {
    /// The effective mode.
    pub fn mode(&self) -> AuthMode {
        self.mode
            .unwrap_or(if self.tokens.is_empty() && self.certificates.is_empty() {
                AuthMode::Off
            } else {
                AuthMode::Tokens
            })
    }

    /// Logs once at start that every caller may do everything when auth is off: a warning
    /// when nothing was configured, a note when `mode = "off"` says so on purpose.
    pub fn announce(&self, service: &str) {
        match (self.mode(), self.mode) {
            (AuthMode::Off, None) => tracing::warn!(
                service,
                "no [auth] configured: authentication is OFF, anyone who reaches this port may do everything; configure [[auth.tokens]] (docs/security.md), or set auth.mode = \"off\" to silence this"
            ),
            (AuthMode::Off, Some(_)) => {
                tracing::info!(
                    service,
                    "auth.mode = \"off\": every caller may do everything"
                )
            }
            (AuthMode::Tokens, _) => tracing::info!(
                service,
                tokens = self.tokens.len(),
                certificates = self.certificates.len(),
                "authentication on"
            ),
        }
    }

    /// Whether anything is configured (a table that is all defaults is not).
    pub fn is_set(&self) -> bool {
        *self != Self::default()
    }

    /// The authenticator of these settings, reading every token (from the file, the
    /// environment or a token file). Errors name the setting under `table` (`auth`).
    pub fn authenticator(&self, table: &str) -> Result<Authenticator, ConfigError> {
        if self.mode() == AuthMode::Off {
            return Ok(Authenticator::off());
        }
        let mut tokens: Vec<(String, Principal)> = Vec::new();
        for (i, t) in self.tokens.iter().enumerate() {
            let field = format!("{table}.tokens[{i}]");
            let token = read_token(t, &field)?;
            if tokens.iter().any(|(known, _)| *known == token) {
                return Err(ConfigError::new(
                    format!("{field}.token"),
                    "the same token is configured twice",
                ));
            }
            check_name(&t.name, &format!("{field}.name"))?;
            tokens.push((
                token,
                Principal {
                    name: t.name.clone(),
                    role: t.role,
                    robots: t.robots.clone(),
                    acts_for: t.acts_for,
                    via: None,
                },
            ));
        }
        let mut certificates = Vec::new();
        for (i, c) in self.certificates.iter().enumerate() {
            let field = format!("{table}.certificates[{i}].common_name");
            check_name(&c.common_name, &field)?;
            certificates.push(Principal {
                name: c.common_name.clone(),
                role: c.role,
                robots: c.robots.clone(),
                acts_for: c.acts_for,
                via: None,
            });
        }
        Ok(Authenticator {
            table: Some(Table {
                tokens,
                certificates,
            }),
        })
    }
}

fn check_name(name: &str, field: &str) -> Result<(), ConfigError> {
    if name.is_empty() || name.chars().any(|c| c.is_control() || !c.is_ascii()) {
        return Err(ConfigError::new(
            field,
            format!("{name:?} must be non-empty printable ASCII"),
        ));
    }
    Ok(())
}

fn read_token(t: &TokenSettings, field: &str) -> Result<String, ConfigError> {
    let token = match (&t.token, &t.token_env, &t.token_file) {
        (Some(token), None, None) => token.clone(),
        (None, Some(var), None) => std::env::var(var).map_err(|_| {
            ConfigError::new(
                format!("{field}.token_env"),
                format!("environment variable {var:?} is not set"),
            )
        })?,
        (None, None, Some(path)) => std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(format!("{field}.token_file"), format!("{path:?}: {e}")))?
            .trim()
            .to_owned(),
        _ => {
            return Err(ConfigError::new(
                field,
                "give exactly one of token, token_env, token_file",
            ));
        }
    };
    if token.len() < 8 || token.chars().any(|c| !c.is_ascii_graphic()) {
        return Err(ConfigError::new(
            format!("{field}.token"),
            "must be at least 8 printable ASCII characters, without spaces",
        ));
    }
    Ok(token)
}

#[derive(Debug, Clone)]
struct Table {
    tokens: Vec<(String, Principal)>,
    certificates: Vec<Principal>,
}

/// The credentials table (or auth off).
#[derive(Debug, Clone)]
pub struct Authenticator {
    /// `None`: auth off.
    table: Option<Table>,
}

/// A caller as a service sees it: who, and the credentials to pass on when it calls
/// another service for them.
#[derive(Debug, Clone)]
pub struct Caller {
    /// Who is calling.
    pub principal: Principal,
    /// The caller's own `authorization` header, forwarded as it came.
    authorization: Option<AsciiMetadataValue>,
}

impl Authenticator {
    /// Every caller is allowed everything.
    pub fn off() -> Self {
        Self { table: None }
    }

    /// Callers must present one of `tokens` (with its principal).
    pub fn with_tokens(tokens: Vec<(String, Principal)>) -> Self {
        Self {
            table: Some(Table {
                tokens,
                certificates: Vec::new(),
            }),
        }
    }

    /// Whether auth is off (every caller allowed everything).
    pub fn is_off(&self) -> bool {
        self.table.is_none()
    }

    /// Authenticates `request` for a call that needs `needed`: its bearer token, else its
    /// client certificate; then, from a service identity, the principal it names in
    /// `x-rumbo-on-behalf-of`.
    pub fn check<T>(&self, request: &tonic::Request<T>, needed: Role) -> Result<Caller, AuthError> {
        let certs = request.peer_certs();
        self.check_parts(
            request.metadata(),
            certs.as_ref().map(|c| c.as_slice()),
            needed,
        )
    }

    /// [`Authenticator::check`] on a request's parts.
    pub fn check_parts(
        &self,
        metadata: &MetadataMap,
        peer_certs: Option<&[tonic::transport::CertificateDer<'static>]>,
        needed: Role,
    ) -> Result<Caller, AuthError> {
        let Some(table) = &self.table else {
            // Off here, a caller's credentials still go on: the next service may check them.
            return Ok(Caller {
                principal: Principal::anonymous(),
                authorization: metadata.get("authorization").cloned(),
            });
        };
        let authorization = metadata.get("authorization");
        let direct = match authorization {
            Some(value) => table.by_token(value)?,
            // A client certificate names a principal only where the table lists
            // certificates (elsewhere it is the transport's identity alone).
            None => match peer_certs.and_then(|c| c.first()) {
                Some(leaf) if !table.certificates.is_empty() => table.by_certificate(leaf)?,
                _ => return Err(AuthError::Missing),
            },
        };
        let principal = match metadata.get(ON_BEHALF_OF) {
            None => direct,
            Some(name) => {
                if !direct.acts_for {
                    return Err(AuthError::NotAService { name: direct.name });
                }
                let name = name
                    .to_str()
                    .map_err(|_| AuthError::Invalid(format!("{ON_BEHALF_OF} is not ASCII")))?;
                let mut principal = table.by_name(name).ok_or_else(|| {
                    AuthError::Invalid(format!("{ON_BEHALF_OF}: no principal named {name:?}"))
                })?;
                principal.via = Some(direct.name);
                principal
            }
        };
        if principal.role < needed {
            return Err(AuthError::Forbidden {
                name: principal.name,
                role: principal.role,
                needed,
            });
        }
        Ok(Caller {
            principal,
            authorization: authorization.cloned(),
        })
    }
}

impl Table {
    fn by_token(&self, value: &AsciiMetadataValue) -> Result<Principal, AuthError> {
        let value = value
            .to_str()
            .map_err(|_| AuthError::Invalid("the authorization header is not ASCII".into()))?;
        let (scheme, token) = value
            .trim()
            .split_once(' ')
            .ok_or_else(|| AuthError::Invalid("expected `authorization: Bearer <token>`".into()))?;
        if !scheme.eq_ignore_ascii_case("bearer") {
            return Err(AuthError::Invalid(format!(
                "expected the Bearer scheme, not {scheme:?}"
            )));
        }
        let token = token.trim();
        // Compare against every entry, so the time taken does not say which matched.
        let mut found = None;
        for (known, principal) in &self.tokens {
            if constant_time_eq(known.as_bytes(), token.as_bytes()) {
                found = Some(principal);
            }
        }
        found
            .cloned()
            .ok_or_else(|| AuthError::Invalid("unknown token".into()))
    }

    fn by_certificate(&self, leaf: &[u8]) -> Result<Principal, AuthError> {
        let cn = common_name(leaf).ok_or_else(|| {
            AuthError::Invalid("the client certificate's subject has no common name".into())
        })?;
        self.certificates
            .iter()
            .find(|p| p.name == cn)
            .cloned()
            .ok_or_else(|| {
                AuthError::Invalid(format!(
                    "no [[auth.certificates]] entry for common name {cn:?}"
                ))
            })
    }

    fn by_name(&self, name: &str) -> Option<Principal> {
        self.tokens
            .iter()
            .map(|(_, p)| p)
            .chain(&self.certificates)
            .find(|p| p.name == name)
            .cloned()
    }
}

/// The subject's common name of a DER certificate.
fn common_name(der: &[u8]) -> Option<String> {
    let (_, cert) = x509_parser::parse_x509_certificate(der).ok()?;
    let cn = cert.subject().iter_common_name().next()?;
    cn.as_str().ok().map(str::to_owned)
}

/// Byte-wise equality in time independent of where the inputs differ.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Caller {
    /// The caller when auth is off (or in process).
    pub fn anonymous() -> Self {
        Self {
            principal: Principal::anonymous(),
            authorization: None,
        }
    }

    /// Adds to `request` (a call this service makes for the caller) the credentials that
    /// let the next service decide with the caller's own identity: the caller's bearer
    /// token as it came; or, for a caller known by its certificate, this service's own
    /// `token` (a service identity with `acts_for`) naming the caller in
    /// `x-rumbo-on-behalf-of`. An anonymous caller (auth off) gets nothing: a service never
    /// lends its own authority.
    pub fn authorize<T>(
        &self,
        request: &mut tonic::Request<T>,
        token: Option<&AsciiMetadataValue>,
    ) {
        let metadata = request.metadata_mut();
        if let Some(authorization) = &self.authorization {
            metadata.insert("authorization", authorization.clone());
        } else if self.principal != Principal::anonymous()
            && let Some(token) = token
            && let Ok(name) = self.principal.name.parse::<AsciiMetadataValue>()
        {
            metadata.insert("authorization", token.clone());
            metadata.insert(ON_BEHALF_OF, name);
        }
    }
}

static AUDIT: LazyLock<
    prometheus_client::metrics::family::Family<
        [(&'static str, &'static str); 2],
        prometheus_client::metrics::counter::Counter,
    >,
> = LazyLock::new(|| {
    crate::metrics::counter_family(
        "rumbo_audit_events",
        "Audited actions (leases, stops, follows, missions, map changes) by action and outcome",
    )
});

/// Records an audited action: a log line on target `audit` naming the caller, the action
/// and its object, and the counter `rumbo_audit_events_total{action, outcome}`; `refused`
/// says why it was refused (`None`: allowed).
pub fn audit(caller: &Principal, action: &'static str, object: &str, refused: Option<&str>) {
    let outcome = if refused.is_some() { "refused" } else { "ok" };
    AUDIT
        .get_or_create(&[("action", action), ("outcome", outcome)])
        .inc();
    let who = caller.display();
    let role = caller.role.name();
    match refused {
        None => tracing::info!(target: "audit", %who, role, action, object, "allowed"),
        Some(why) => tracing::warn!(target: "audit", %who, role, action, object, why, "refused"),
    }
}

/// How many audited actions were counted (for tests and `rumbo` status).
pub fn audited(action: &'static str, outcome: &'static str) -> u64 {
    AUDIT
        .get_or_create(&[("action", action), ("outcome", outcome)])
        .get()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> AuthSettings {
        let token = |name: &str, role, secret: &str| TokenSettings {
            name: name.into(),
            role,
            token: Some(secret.into()),
            token_env: None,
            token_file: None,
            robots: None,
            acts_for: false,
        };
        AuthSettings {
            mode: None,
            tokens: vec![
                token("screen", Role::Observer, "obs-secret"),
                TokenSettings {
                    robots: Some(vec!["amigo-1".into()]),
                    ..token("alice", Role::Pilot, "pilot-secret")
                },
                TokenSettings {
                    acts_for: true,
                    ..token("rumbo-controller", Role::Observer, "svc-secret")
                },
            ],
            certificates: vec![],
        }
    }

    fn metadata(pairs: &[(&'static str, &str)]) -> MetadataMap {
        let mut m = MetadataMap::new();
        for (k, v) in pairs {
            m.insert(*k, v.parse().unwrap());
        }
        m
    }

    #[test]
    fn tokens_roles_and_robots() {
        let auth = settings().authenticator("auth").unwrap();
        let check =
            |pairs: &[(&'static str, &str)], role| auth.check_parts(&metadata(pairs), None, role);
        let alice = check(&[("authorization", "Bearer pilot-secret")], Role::Pilot).unwrap();
        assert_eq!(alice.principal.name, "alice");
        assert!(alice.principal.may_drive("amigo-1").is_ok());
        let err = alice.principal.may_drive("amigo-2").unwrap_err();
        assert_eq!(err.to_string(), "\"alice\" may not drive robot \"amigo-2\"");
        assert_eq!(
            tonic::Status::from(err).code(),
            tonic::Code::PermissionDenied
        );
        // The observer may read, not drive; the error names the role needed.
        let err = check(&[("authorization", "bearer obs-secret")], Role::Pilot).unwrap_err();
        assert!(err.to_string().contains("needs role pilot"), "{err}");
        assert_eq!(
            tonic::Status::from(err).code(),
            tonic::Code::PermissionDenied
        );
        assert!(check(&[("authorization", "Bearer obs-secret")], Role::Observer).is_ok());
        // Malformed and missing credentials are UNAUTHENTICATED saying what is wrong.
        for (pairs, says) in [
            (vec![], "missing credentials"),
            (vec![("authorization", "pilot-secret")], "Bearer <token>"),
            (
                vec![("authorization", "Basic pilot-secret")],
                "Bearer scheme",
            ),
            (
                vec![("authorization", "Bearer nope-nope-nope")],
                "unknown token",
            ),
        ] {
            let err = check(&pairs, Role::Observer).unwrap_err();
            assert!(err.to_string().contains(says), "{err}");
            assert_eq!(
                tonic::Status::from(err).code(),
                tonic::Code::Unauthenticated
            );
        }
    }

    #[test]
    fn only_a_service_acts_for_another() {
        let auth = settings().authenticator("auth").unwrap();
        let via = auth
            .check_parts(
                &metadata(&[
                    ("authorization", "Bearer svc-secret"),
                    (ON_BEHALF_OF, "alice"),
                ]),
                None,
                Role::Pilot,
            )
            .unwrap();
        assert_eq!(via.principal.name, "alice");
        assert_eq!(via.principal.display(), "alice (via rumbo-controller)");
        assert!(via.principal.may_drive("amigo-2").is_err());
        // For the observer it acts as the observer.
        let err = auth
            .check_parts(
                &metadata(&[
                    ("authorization", "Bearer svc-secret"),
                    (ON_BEHALF_OF, "screen"),
                ]),
                None,
                Role::Pilot,
            )
            .unwrap_err();
        assert!(
            err.to_string().contains("\"screen\" has role observer"),
            "{err}"
        );
        // A person cannot.
        let err = auth
            .check_parts(
                &metadata(&[
                    ("authorization", "Bearer obs-secret"),
                    (ON_BEHALF_OF, "alice"),
                ]),
                None,
                Role::Observer,
            )
            .unwrap_err();
        assert!(matches!(err, AuthError::NotAService { .. }), "{err}");
    }

    #[test]
    fn forwarding_passes_the_callers_own_credentials() {
        let auth = settings().authenticator("auth").unwrap();
        let caller = auth
            .check_parts(
                &metadata(&[("authorization", "Bearer obs-secret")]),
                None,
                Role::Observer,
            )
            .unwrap();
        let own: AsciiMetadataValue = "Bearer svc-secret".parse().unwrap();
        let mut request = tonic::Request::new(());
        caller.authorize(&mut request, Some(&own));
        assert_eq!(
            request.metadata().get("authorization").unwrap(),
            "Bearer obs-secret"
        );
        assert!(request.metadata().get(ON_BEHALF_OF).is_none());
        // Auth off: nothing is lent.
        let mut request = tonic::Request::new(());
        Caller::anonymous().authorize(&mut request, Some(&own));
        assert!(request.metadata().get("authorization").is_none());
    }

    #[test]
    fn a_client_certificate_names_the_principal_by_its_common_name() {
        let mut s = settings();
        s.certificates.push(CertificateSettings {
            common_name: "lab-laptop".into(),
            role: Role::Pilot,
            robots: None,
            acts_for: false,
        });
        let auth = s.authenticator("auth").unwrap();
        let cert = |cn: &str| {
            let mut params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
            params
                .distinguished_name
                .push(rcgen::DnType::CommonName, cn);
            let key = rcgen::KeyPair::generate().unwrap();
            tonic::transport::CertificateDer::from(params.self_signed(&key).unwrap().der().to_vec())
        };
        let known = [cert("lab-laptop")];
        let caller = auth
            .check_parts(&MetadataMap::new(), Some(&known), Role::Pilot)
            .unwrap();
        assert_eq!(caller.principal.name, "lab-laptop");
        let unknown = [cert("stranger")];
        let err = auth
            .check_parts(&MetadataMap::new(), Some(&unknown), Role::Observer)
            .unwrap_err();
        assert!(err.to_string().contains("\"stranger\""), "{err}");
        // A bearer token wins over the certificate.
        let caller = auth
            .check_parts(
                &metadata(&[("authorization", "Bearer obs-secret")]),
                Some(&known),
                Role::Observer,
            )
            .unwrap();
        assert_eq!(caller.principal.name, "screen");
    }

    #[test]
    fn settings_errors_name_the_field() {
        let mut s = settings();
        s.tokens[1].token = Some("short".into());
        let err = s.authenticator("auth").unwrap_err();
        assert_eq!(err.field, "auth.tokens[1].token");
        let mut s = settings();
        s.tokens[0].token_env = Some("X".into());
        assert_eq!(s.authenticator("auth").unwrap_err().field, "auth.tokens[0]");
        let mut s = settings();
        s.tokens[2].token = Some("obs-secret".into());
        assert!(
            s.authenticator("auth")
                .unwrap_err()
                .message
                .contains("twice")
        );
        assert_eq!(AuthSettings::default().mode(), AuthMode::Off);
        assert!(
            AuthSettings::default()
                .authenticator("auth")
                .unwrap()
                .is_off()
        );
    }
}
