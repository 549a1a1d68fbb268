//! The generator's error type.

use std::path::PathBuf;

/// What went wrong configuring or running the generator.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The configuration file cannot be read or parsed (unknown key, wrong type...).
    #[error("{path}: {reason}")]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What the parser said (names the key).
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("{source_name}: `{key}` {reason}")]
    ConfigValue {
        /// The config file, or "built-in defaults" / "command line".
        source_name: String,
        /// The offending key, dotted (`camera.elevation_deg`).
        key: String,
        /// Why the value is rejected.
        reason: String,
    },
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
