//! How one call of a training loop starts and when it stops.

/// Start a run afresh (the folder must not hold one) or continue the one in the folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// A new run (refused in a folder that holds one).
    Fresh,
    /// Continue the run in the folder from its newest usable checkpoint.
    Resume,
}

/// How one call of a training loop runs: how it starts, and when it stops early (with a
/// checkpoint, to resume later) before the config's step count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Session {
    /// Fresh or resume.
    pub start: Start,
    /// At most this many steps in this call.
    pub max_steps: Option<usize>,
    /// Stop after the first step that ends past this many seconds of this call.
    pub max_seconds: Option<f64>,
}

impl Session {
    /// A call that starts as `start` and runs to the config's step count.
    pub fn to_end(start: Start) -> Self {
        Session { start, max_steps: None, max_seconds: None }
    }
}
