//! The error type of a4t_eval.

/// What went wrong computing a metric or building a table.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Two inputs that must have the same size do not.
    #[error(transparent)]
    SizeMismatch(#[from] a4t_core::SizeMismatch),
    /// An input value is outside its allowed range.
    #[error("{what}: value {value} at index {index} is invalid: {reason}")]
    InvalidValue {
        /// Which input.
        what: &'static str,
        /// Linear index of the value.
        index: usize,
        /// The value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// A metric needs foreground in the ground truth and there is none.
    #[error("{what}: the ground truth has no foreground pixel")]
    EmptyGroundTruth {
        /// Which metric.
        what: &'static str,
    },
    /// A table row does not have one value per column.
    #[error("table row {row:?} has {actual} values, the table has {expected} columns")]
    RowLength {
        /// Row name.
        row: String,
        /// Columns in the table.
        expected: usize,
        /// Values given.
        actual: usize,
    },
}

/// Fails unless `actual` equals `expected`.
pub(crate) fn check_size(
    what: &'static str,
    expected: a4t_core::ImageSize,
    actual: a4t_core::ImageSize,
) -> Result<(), EvalError> {
    Ok(a4t_core::SizeMismatch::check(what, expected, actual)?)
}
