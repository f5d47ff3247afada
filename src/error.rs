//! The one error type of btvol. The C ABI maps each variant to a fixed status code.

use thiserror::Error;

/// Everything that can go wrong in btvol.
#[derive(Debug, Error)]
pub enum Error {
    /// An argument is out of its documented range (zero size, NaN, negative spacing, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A size computation overflowed or asks for more memory than is sensible.
    #[error("too large: {0}")]
    TooLarge(String),
    /// A file could not be read or written.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
    /// A file's contents are not what its format promises.
    #[error("bad file format: {0}")]
    Format(String),
    /// A valid request this build or this machine cannot serve.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// An iterative solver did not converge.
    #[error("did not converge: {0}")]
    NoConvergence(String),
    /// No GPU adapter (or device) is available.
    #[error("no GPU: {0}")]
    NoAdapter(String),
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidArgument`].
pub(crate) fn invalid(msg: impl Into<String>) -> Error {
    Error::InvalidArgument(msg.into())
}

/// Largest number of lattice values one BT Volume may hold (4 G values = 16 GiB of f32).
pub const MAX_LATTICE_VALUES: usize = 1 << 32;

/// Multiplies sizes, failing with [`Error::TooLarge`] on overflow or beyond `limit`.
pub(crate) fn checked_product(dims: &[usize], limit: usize, what: &str) -> Result<usize> {
    let mut n: usize = 1;
    for &d in dims {
        n = n
            .checked_mul(d)
            .ok_or_else(|| Error::TooLarge(format!("{what}: {dims:?} overflows")))?;
    }
    if n > limit {
        return Err(Error::TooLarge(format!(
            "{what}: {dims:?} needs {n} values, more than the limit of {limit}"
        )));
    }
    Ok(n)
}
