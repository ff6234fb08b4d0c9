//! Bearer-token authentication and the two roles.
//!
//! A caller presents `authorization: Bearer <token>`; the token maps to a principal (a name
//! and a role). `observer` may list robots and stream their states; `pilot` may do
//! everything. With auth off every caller is an anonymous pilot.

use crate::lease::constant_time_eq;

/// What a caller may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// ListRobots, StreamState.
    Observer,
    /// Everything.
    Pilot,
}

impl Role {
    /// The role's name in errors and configuration (`observer`, `pilot`).
    pub fn name(self) -> &'static str {
        match self {
            Role::Observer => "observer",
            Role::Pilot => "pilot",
        }
    }
}

/// An authenticated caller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    /// The caller's name (from the token table).
    pub name: String,
    /// What the caller may do.
    pub role: Role,
}

/// Why a call was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// No `authorization` header.
    #[error("missing credentials: send `authorization: Bearer <token>`")]
    Missing,
    /// The header is malformed or its token is unknown; what is wrong.
    #[error("invalid credentials: {0}")]
    Invalid(&'static str),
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
}

/// The token table (or auth off).
#[derive(Debug, Clone)]
pub struct Authenticator {
    /// `None`: auth off.
    tokens: Option<Vec<(String, Principal)>>,
}

impl Authenticator {
    /// Every caller is allowed everything.
    pub fn off() -> Self {
        Self { tokens: None }
    }

    /// Callers must present one of `tokens`.
    pub fn with_tokens(tokens: Vec<(String, Principal)>) -> Self {
        Self {
            tokens: Some(tokens),
        }
    }

    /// Whether auth is off (every caller allowed everything).
    pub fn is_off(&self) -> bool {
        self.tokens.is_none()
    }

    /// Checks the value of the `authorization` header (`None` when absent) for `needed`.
    pub fn check(&self, authorization: Option<&str>, needed: Role) -> Result<Principal, AuthError> {
        let Some(tokens) = &self.tokens else {
            return Ok(Principal {
                name: "anonymous".into(),
                role: Role::Pilot,
            });
        };
        let value = authorization.ok_or(AuthError::Missing)?;
        let (scheme, token) = value
            .trim()
            .split_once(' ')
            .ok_or(AuthError::Invalid("expected `Bearer <token>`"))?;
        if !scheme.eq_ignore_ascii_case("bearer") {
            return Err(AuthError::Invalid("expected the Bearer scheme"));
        }
        let token = token.trim();
        // Compare against every entry, so the time taken does not say which matched.
        let mut found = None;
        for (known, principal) in tokens {
            if constant_time_eq(known.as_bytes(), token.as_bytes()) {
                found = Some(principal);
            }
        }
        let principal = found.ok_or(AuthError::Invalid("unknown token"))?;
        if principal.role < needed {
            return Err(AuthError::Forbidden {
                name: principal.name.clone(),
                role: principal.role,
                needed,
            });
        }
        Ok(principal.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Authenticator {
        Authenticator::with_tokens(vec![
            (
                "obs-secret".into(),
                Principal {
                    name: "screen".into(),
                    role: Role::Observer,
                },
            ),
            (
                "pilot-secret".into(),
                Principal {
                    name: "alice".into(),
                    role: Role::Pilot,
                },
            ),
        ])
    }

    #[test]
    fn roles() {
        let auth = table();
        assert_eq!(
            auth.check(Some("Bearer pilot-secret"), Role::Pilot)
                .unwrap()
                .name,
            "alice"
        );
        assert_eq!(
            auth.check(Some("bearer pilot-secret"), Role::Observer)
                .unwrap()
                .role,
            Role::Pilot
        );
        assert_eq!(
            auth.check(Some("Bearer obs-secret"), Role::Observer)
                .unwrap()
                .name,
            "screen"
        );
        assert_eq!(
            auth.check(Some("Bearer obs-secret"), Role::Pilot),
            Err(AuthError::Forbidden {
                name: "screen".into(),
                role: Role::Observer,
                needed: Role::Pilot
            })
        );
    }

    #[test]
    fn bad_credentials() {
        let auth = table();
        assert_eq!(auth.check(None, Role::Observer), Err(AuthError::Missing));
        assert!(matches!(
            auth.check(Some("Bearer nope"), Role::Observer),
            Err(AuthError::Invalid(_))
        ));
        assert!(matches!(
            auth.check(Some("Basic pilot-secret"), Role::Observer),
            Err(AuthError::Invalid(_))
        ));
        assert!(matches!(
            auth.check(Some("pilot-secret"), Role::Observer),
            Err(AuthError::Invalid(_))
        ));
        assert!(matches!(
            auth.check(Some("Bearer pilot-secre"), Role::Observer),
            Err(AuthError::Invalid(_))
        ));
    }

    #[test]
    fn off_allows_everything() {
        let auth = Authenticator::off();
        assert!(auth.is_off());
        assert_eq!(auth.check(None, Role::Pilot).unwrap().role, Role::Pilot);
    }
}
