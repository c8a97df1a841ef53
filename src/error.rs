//! Error types. Every rejection names what was wrong (a scene key, a flag, a call).

use thiserror::Error;

/// A scene that cannot be simulated: a parse error, an unknown key, or an impossible value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// TOML syntax error, unknown key or wrong type; the message carries toml's location.
    #[error("scene file could not be parsed: {0}")]
    Parse(String),
    /// A value that parses but cannot be simulated.
    #[error("scene key `{key}`: {reason}")]
    Invalid { key: String, reason: String },
    /// A file the scene refers to (or the scene itself) could not be read.
    #[error("cannot read `{path}`: {reason}")]
    Io { path: String, reason: String },
}

impl SceneError {
    pub fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        SceneError::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Errors of a running simulation or of a call into it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SloshError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A call that is not legal in the simulation's current state.
    #[error("invalid call: {0}")]
    InvalidCall(String),
    /// A value given through the API (kinematics, step size, ...) that is NaN, infinite or out of range.
    #[error("invalid input `{name}`: {reason}")]
    InvalidInput { name: String, reason: String },
    /// The solver stopped; the state is the last good one at `t_last_good`.
    #[error("solver stopped at t = {t_last_good} s: {reason}")]
    Diverged { reason: String, t_last_good: f64 },
    /// Saved state that does not belong to this simulation or is corrupt.
    #[error("state cannot be restored: {0}")]
    BadState(String),
    #[error("i/o error: {0}")]
    Io(String),
}

impl SloshError {
    pub fn input(name: impl Into<String>, reason: impl Into<String>) -> Self {
        SloshError::InvalidInput {
            name: name.into(),
            reason: reason.into(),
        }
    }
}

impl From<std::io::Error> for SloshError {
    fn from(e: std::io::Error) -> Self {
        SloshError::Io(e.to_string())
    }
}
