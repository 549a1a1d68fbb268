//! The generator's error type.

/// What went wrong configuring or running the generator.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The configuration cannot be read or parsed, or a value is out of range.
    #[error(transparent)]
    Config(#[from] a4t_io::config::ConfigError),
    /// A run argument is out of range (e.g. zero scenes).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument.
        name: String,
        /// Why it is rejected.
        reason: String,
    },
    /// Writing an output failed.
    #[error(transparent)]
    Io(#[from] a4t_io::IoError),
}
