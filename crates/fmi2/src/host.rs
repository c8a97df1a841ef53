//! What every instance has whatever its model: the host's logger, the log categories that
//! are on, the mode, and the storage behind the strings handed to the host.

use crate::machine::{Mode, Op};
use crate::model::{error, FmiResult};
use crate::types::{Fmi2Status, Logger};
use std::collections::HashSet;
use std::ffi::CString;

/// The host side of an instance. A model owns one and hands it out through
/// [`crate::Fmi2Model::host`].
pub struct Host {
    /// The host's logger, with the instance name bound.
    pub log: Logger,
    /// fmi2SetDebugLogging's switch (errors are logged regardless).
    pub logging_on: bool,
    /// The categories informational messages are logged in.
    pub categories: HashSet<String>,
    /// The mode of the state machine.
    pub mode: Mode,
    /// Storage behind the pointers fmi2GetString returns (valid until the next call).
    pub strings: Vec<CString>,
}

impl Host {
    /// A host side in Instantiated mode with every category of `categories` on.
    pub fn new(log: Logger, logging_on: bool, categories: &[(&str, &str)]) -> Host {
        Host {
            log,
            logging_on,
            categories: categories.iter().map(|(n, _)| n.to_string()).collect(),
            mode: Mode::Instantiated,
            strings: Vec::new(),
        }
    }

    /// Logs an informational message when logging is on for `category`.
    pub fn info(&self, category: &str, msg: &str) {
        if self.logging_on && self.categories.contains(category) {
            self.log.log(Fmi2Status::Ok, category, msg);
        }
    }

    /// fmi2Error naming `func` unless the mode allows `op`.
    pub fn check(&self, op: Op, func: &str) -> FmiResult<()> {
        if self.mode.allows(op) {
            Ok(())
        } else {
            error(format!("{func} is not allowed in {}", self.mode.name()))
        }
    }
}
