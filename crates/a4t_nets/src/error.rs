//! Errors of the networks crate.

/// What went wrong when building, running, saving or loading a network.
#[derive(Debug, thiserror::Error)]
pub enum NetsError {
    /// An input tensor does not have the shape a network or operator expects.
    #[error("input `{name}` has shape {actual:?}, expected {expected}")]
    InputShape {
        /// Which input (e.g. `image`, `boxes`).
        name: String,
        /// The expected shape, written with symbols where any size fits (e.g. `[N, 3, H, W]`).
        expected: String,
        /// The shape that was given.
        actual: Vec<i64>,
    },
    /// An input whose values (not its shape) are unusable, e.g. a non-finite box corner.
    #[error("input `{name}`: {reason}")]
    InvalidInput {
        /// Which input.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A configuration that cannot describe a network.
    #[error("invalid configuration: {field}: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A checkpoint lacks a tensor the network needs.
    #[error("checkpoint {path}: missing tensor `{name}` (expected shape {expected:?})")]
    MissingTensor {
        /// The checkpoint file.
        path: String,
        /// The tensor's name (torchvision-style, dot separated).
        name: String,
        /// The shape the network expects.
        expected: Vec<i64>,
    },
    /// A checkpoint tensor has the wrong shape.
    #[error("checkpoint {path}: tensor `{name}` has shape {actual:?}, expected {expected:?}")]
    TensorShape {
        /// The checkpoint file.
        path: String,
        /// The tensor's name.
        name: String,
        /// The shape the network expects.
        expected: Vec<i64>,
        /// The shape found in the checkpoint.
        actual: Vec<i64>,
    },
    /// A checkpoint tensor has the wrong element type.
    #[error("checkpoint {path}: tensor `{name}` has dtype {actual}, expected {expected}")]
    TensorKind {
        /// The checkpoint file.
        path: String,
        /// The tensor's name.
        name: String,
        /// The element type the network expects.
        expected: String,
        /// The element type found.
        actual: String,
    },
    /// A checkpoint tensor holds NaN or infinite values (a diverged training saved it, or the
    /// file is corrupt): loading it would make every prediction NaN.
    #[error(
        "checkpoint {path}: tensor `{name}` holds NaN or infinite values (a diverged training or a corrupt file)"
    )]
    NonFiniteTensor {
        /// The checkpoint file.
        path: String,
        /// The tensor's name.
        name: String,
    },
    /// A checkpoint holds tensors the network does not have (strict loading only).
    #[error("checkpoint {path}: {count} unexpected tensor(s), first `{first}`")]
    UnexpectedTensors {
        /// The checkpoint file.
        path: String,
        /// How many names were not used.
        count: usize,
        /// The first unused name (sorted).
        first: String,
    },
    /// The configuration embedded in a checkpoint is absent, unreadable or differs.
    #[error("checkpoint {path}: {reason}")]
    CheckpointConfig {
        /// The checkpoint file.
        path: String,
        /// What is wrong with the embedded configuration.
        reason: String,
    },
    /// A checkpoint file that cannot be read or written as safetensors.
    #[error("checkpoint {path}: {reason}")]
    CheckpointFormat {
        /// The checkpoint file.
        path: String,
        /// The underlying error.
        reason: String,
    },
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An error raised inside libtorch.
    #[error("libtorch: {source}")]
    Torch {
        /// The underlying error.
        #[from]
        source: tch::TchError,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, NetsError>;
