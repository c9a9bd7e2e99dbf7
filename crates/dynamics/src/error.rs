//! Errors of the dynamics: models it cannot handle and states it cannot evaluate.

use std::fmt;

/// What went wrong, in words that name the body, joint or index concerned.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicsError(pub String);

impl fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for DynamicsError {}

/// Result alias.
pub type DynamicsResult<T> = Result<T, DynamicsError>;

pub(crate) fn err<T>(message: impl Into<String>) -> DynamicsResult<T> {
    Err(DynamicsError(message.into()))
}
