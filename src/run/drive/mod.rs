//! The training drivers: the loops that gather experience and hand it to a learner of
//! [`crate::algo`], one file each: [`book`] (one update per environment step on replayed
//! transitions), [`on_policy`] (A2C and PPO: one update per rollout of [`collect`]'s
//! collector) and [`a3c`] (worker threads on shared parameters). Every driver reports each
//! episode and evaluation to an [`Observer`] ([`events`]), stops by the rules of a
//! [`Scoreboard`](crate::run::Scoreboard), hands its complete state ([`state`]) to a [`Saver`]
//! every `checkpoint_every_steps` steps and at the end ([`ledger`]), and (book, A2C and PPO)
//! can start again from such a state.
//!
//! A driver stops early, cleanly and after a checkpoint, when [`request_stop`] was called (the
//! command line does so on Ctrl-C, SIGTERM and SIGHUP).

pub mod a3c;
pub mod book;
pub mod collect;
pub mod events;
pub mod ledger;
pub mod on_policy;
mod ranks;
pub mod replay_keys;
pub mod state;
pub mod stop;

pub use a3c::train_a3c;
pub use book::{train_book, BookRun};
pub use collect::{CollectorState, FinishedEpisode, RolloutCollector};
pub use events::{
    Event, Observer, Saver, Snapshot, SnapshotKind, StepReport, TrainingOutcome, UpdateReport,
};
pub(crate) use ledger::{Ledger, Next};
pub use on_policy::{train_a2c, A2cRun, OnPolicyRun, PpoRun, RolloutLearner};
pub use replay_keys::{KeyedReplay, KeyedTransition};
pub use state::{EpisodeInProgress, LearnerState, ResumeState, RESUME_FORMAT_VERSION};
pub use stop::{
    last_checkpoint, note_checkpoint, request_stop, stop_requested, stop_signal,
    training_in_progress, Training,
};
