//! Exit status of the binary.

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitStatus {
    /// Everything worked (exit 0).
    Success,
    /// Some items failed, or nothing could be processed (exit 1).
    Failure,
    /// Fatal or configuration error (exit 2).
    Error,
    /// The run finished and a benchmark metric regressed (`run --fail-on-regression`,
    /// `compare --fail-on-regression`; exit 3).
    Regressed,
    /// Ctrl-C stopped the command after saving its finished work (exit 130, as for SIGINT).
    Interrupted,
}

impl ExitStatus {
    /// The process exit code.
    pub fn code(self) -> u8 {
        match self {
            Self::Success => 0,
            Self::Failure => 1,
            Self::Error => 2,
            Self::Regressed => 3,
            Self::Interrupted => crate::interrupt::INTERRUPTED_EXIT,
        }
    }
}

impl From<ExitStatus> for std::process::ExitCode {
    fn from(s: ExitStatus) -> Self {
        std::process::ExitCode::from(s.code())
    }
}
