//! The explicit mode state machine of an FMI 2.0 co-simulation instance (as in the Modelica
//! Reference FMUs): every call names its operation and is checked against the mode.
//!
//! One leniency, documented in fmi/README.md: a call that returns fmi2Error leaves the mode
//! as it was (the Reference FMUs enter an error state). Every entry point checks arguments
//! and mode before changing anything, so the instance is as before the refused call — except
//! that fmi2Set* of several values applies them in order, so the values before a refused one
//! stay set.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode,
    /// Ready for fmi2DoStep.
    StepComplete,
    /// The solver diverged (fmi2DoStep returned fmi2Discard): fmi2Terminated is true.
    StepFailed,
    /// After fmi2Terminate.
    Terminated,
    /// A panic was caught: only fmi2FreeInstance is legal.
    Fatal,
}

/// What a call wants to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetVariable,
    SetInput,
    SetParameter,
    GetSetFmuState,
    StateBytes,
    DoStep,
    GetStatus,
}

impl Mode {
    pub fn allows(self, op: Op) -> bool {
        use Mode::*;
        use Op::*;
        if self == Fatal {
            return false;
        }
        match op {
            SetDebugLogging | Reset | StateBytes => true,
            SetupExperiment | EnterInitializationMode => self == Instantiated,
            ExitInitializationMode => self == InitializationMode,
            Terminate => matches!(self, StepComplete | StepFailed),
            GetVariable => matches!(
                self,
                InitializationMode | StepComplete | StepFailed | Terminated
            ),
            SetInput => matches!(self, Instantiated | InitializationMode | StepComplete),
            SetParameter => matches!(self, Instantiated | InitializationMode),
            // FMI 2.0 §4.2.4: in every mode but Fatal here (a warm start sets a state into
            // an instance before or during initialization).
            GetSetFmuState => matches!(
                self,
                Instantiated | InitializationMode | StepComplete | StepFailed | Terminated
            ),
            DoStep => self == StepComplete,
            GetStatus => matches!(self, StepComplete | StepFailed | Terminated),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Instantiated => "instantiated",
            Mode::InitializationMode => "initialization mode",
            Mode::StepComplete => "step mode",
            Mode::StepFailed => "step failed (solver stopped)",
            Mode::Terminated => "terminated",
            Mode::Fatal => "fatal error",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_rules() {
        assert!(Mode::Instantiated.allows(Op::EnterInitializationMode));
        assert!(!Mode::Instantiated.allows(Op::DoStep));
        assert!(!Mode::InitializationMode.allows(Op::DoStep));
        assert!(Mode::StepComplete.allows(Op::DoStep));
        assert!(!Mode::StepFailed.allows(Op::DoStep));
        assert!(!Mode::StepComplete.allows(Op::SetParameter));
        assert!(!Mode::Fatal.allows(Op::Reset));
        assert!(Mode::StepFailed.allows(Op::GetSetFmuState));
        assert!(Mode::Instantiated.allows(Op::GetSetFmuState));
        assert!(Mode::InitializationMode.allows(Op::GetSetFmuState));
        assert!(!Mode::Fatal.allows(Op::GetSetFmuState));
    }
}
