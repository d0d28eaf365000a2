//! How a run ends badly, and the exit code each way gets.

use std::fmt;

#[derive(Debug, Clone)]
pub enum Failure {
    /// Bad input (scene, flags, paths): exit code 2.
    Input(String),
    /// The run went unstable: exit code 3.
    Unstable(String),
    /// Output or checkpoint I/O failed mid-run: exit code 4.
    Io(String),
}

impl Failure {
    pub fn exit_code(&self) -> i32 {
        match self {
            Failure::Input(_) => 2,
            Failure::Unstable(_) => 3,
            Failure::Io(_) => 4,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Input(m) => write!(f, "error: {m}"),
            Failure::Unstable(m) => write!(f, "unstable: {m}"),
            Failure::Io(m) => write!(f, "i/o error: {m}"),
        }
    }
}

impl From<crate::config::InputError> for Failure {
    fn from(e: crate::config::InputError) -> Self {
        Failure::Input(e.to_string())
    }
}
