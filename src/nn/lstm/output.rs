//! What an LSTM layer returns: every step's output or the last one ([`LstmOutput`]).

/// What [`Lstm::forward`](super::Lstm::forward) returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LstmOutput {
    /// Every step's output: `(batch, time, units)` (Keras's `return_sequences=True`).
    Sequence,
    /// The last step's output: `(batch, units)`.
    Last,
}
