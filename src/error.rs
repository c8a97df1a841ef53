//! Error types. Every rejection names what was wrong (a scene key, a flag, a call).

use crate::sim::Divergence;
use thiserror::Error;

/// A scene that cannot be simulated: a parse error, an unknown key, or an impossible value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// TOML syntax error, unknown key or wrong type; the message carries toml's location.
    #[error("scene file could not be parsed: {0}")]
    Parse(String),
    /// A value that parses but cannot be simulated.
    #[error("scene key `{key}`: {reason}")]
    Invalid {
        /// The scene key at fault, e.g. `fluid.depth`.
        key: String,
        /// Why the value was rejected.
        reason: String,
    },
    /// A file the scene refers to (or the scene itself) could not be read.
    #[error("cannot read `{path}`: {reason}")]
    Io {
        /// Path of the file that could not be read.
        path: String,
        /// The operating system's reason.
        reason: String,
    },
}

impl SceneError {
    /// A [`SceneError::Invalid`] naming `key` and `reason`.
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
    /// The scene (or an override of it) was rejected.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A call that is not legal in the simulation's current state.
    #[error("invalid call: {0}")]
    InvalidCall(String),
    /// A value given through the API (kinematics, step size, ...) that is NaN, infinite or out of range.
    #[error("invalid input `{name}`: {reason}")]
    InvalidInput {
        /// The input at fault, e.g. `tank.theta`.
        name: String,
        /// Why the value was rejected.
        reason: String,
    },
    /// The solver stopped; the state is the last good one at `t_last_good`.
    #[error("solver stopped at t = {t} s: {d}", t = .0.t_last_good, d = .0)]
    Diverged(Divergence),
    /// Saved state that does not belong to this simulation or is corrupt.
    #[error("state cannot be restored: {0}")]
    BadState(String),
    /// An I/O failure, e.g. a recorder that could not write.
    #[error("i/o error: {0}")]
    Io(String),
}

impl SloshError {
    /// A [`SloshError::InvalidInput`] naming `name` and `reason`.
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
