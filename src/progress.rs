//! Progress reporting for long jobs. The library only calls a callback; the
//! binary decides what a progress bar looks like.

/// Receives progress events from long-running library functions.
pub trait Progress: Sync {
    /// Work of `total` units is starting; `label` says what it is.
    fn start(&self, _label: &str, _total: u64) {}
    /// `n` more units are done.
    fn advance(&self, _n: u64) {}
    /// A short status line for the current work (loss, recall, ...).
    fn status(&self, _message: &str) {}
    /// A non-fatal problem worth telling the user (a skipped file, a resize).
    fn warn(&self, _message: &str) {}
    /// The work is finished.
    fn finish(&self) {}
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {}
