//! The progress bar a training run shows on a terminal: [`TrainingBar`], for Pendulum runs
//! (`a2c train pendulum`, `a2c resume`) and trading runs (`a2c train trade`).

use crate::config::Config;
use crate::env::portfolio::Reward;
use crate::run::pendulum::PendulumGame;
use crate::run::{Event, Game, ScoreScale};
use indicatif::{ProgressBar, ProgressStyle};

/// The progress bar of a training run: a bar of steps (or episodes), then a status line that
/// follows the run's events.
pub struct TrainingBar {
    bar: ProgressBar,
    status: Status,
}

/// What the status line of a [`TrainingBar`] shows, by game.
enum Status {
    /// A Pendulum run: the last episode's score and rolling mean, and the last evaluation's
    /// mean return; the bar moves by episode records.
    Pendulum {
        /// The bar counts steps (the run is bounded by steps), not episodes.
        by_steps: bool,
        /// The episodes of the rolling mean.
        window: usize,
        /// The run's reward scale, so that scaled scores also show in Pendulum's units.
        scale: ScoreScale,
        /// `  eval X` after the first evaluation, else empty.
        last_eval: String,
    },
    /// A trading run: the day's reward where it is not the Sharpe ratio the game's status
    /// already shows, the episode's score so far, the portfolio's status (20-day Sharpe ratio
    /// and value) and the last finished episode; the bar moves by daily progress reports.
    Trading {
        /// What the day's reward is, where the status does not already show it.
        reward_label: Option<&'static str>,
        /// `  episode N scored X` after the first episode, else empty.
        last_episode: String,
    },
}

impl TrainingBar {
    /// The bar of a Pendulum run of `config`: steps when the run is bounded by steps,
    /// episodes otherwise.
    pub fn pendulum(config: &Config) -> Self {
        let by_steps = config.run.max_steps > 0;
        let (length, unit) = if by_steps {
            (config.run.max_steps, "steps")
        } else {
            (config.run.max_episodes as u64, "episodes")
        };
        let status = Status::Pendulum {
            by_steps,
            window: config.run.solve_window,
            scale: ScoreScale::new(config.learner.reward_scale, PendulumGame::SCORE_UNITS),
            last_eval: String::new(),
        };
        Self::new(length, unit, status)
    }

    /// The bar of a trading run of `total` steps whose reward is `reward`.
    pub fn trading(total: u64, reward: Reward) -> Self {
        // The book's reward is the portfolio's 20-day Sharpe ratio, which the status shows.
        let reward_label = match reward {
            Reward::RollingSharpe => None,
            Reward::LogReturn => Some("log return"),
            Reward::ExcessLogReturn => Some("excess log return"),
            Reward::DifferentialSharpe { .. } => Some("differential Sharpe"),
            Reward::MeanVariance { .. } => Some("mean-variance utility"),
        };
        let status = Status::Trading {
            reward_label,
            last_episode: String::new(),
        };
        Self::new(total, "steps", status)
    }

    /// A bar of `length` `unit`s (steps or episodes) with the status line `status`.
    fn new(length: u64, unit: &str, status: Status) -> Self {
        let bar = ProgressBar::new(length);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:30}} {{pos}}/{{len}} {unit}  {{msg}}  [{{elapsed_precise}}, eta {{eta}}]"
            ))
            .expect("the template is valid"),
        );
        Self { bar, status }
    }

    /// Follows one event of the run.
    pub fn show(&mut self, event: Event<'_>) {
        match (&mut self.status, event) {
            (
                Status::Pendulum {
                    by_steps,
                    window,
                    scale,
                    last_eval,
                },
                Event::Episode(record),
            ) => {
                self.bar.set_position(if *by_steps {
                    record.steps
                } else {
                    record.episode as u64
                });
                self.bar.set_message(format!(
                    "episode {}  score {:8.2}  mean{} {:8.2}{}{}",
                    record.episode,
                    record.score,
                    window,
                    record.rolling_mean,
                    scale.note(&[record.score, record.rolling_mean], 2),
                    last_eval
                ));
            }
            (Status::Pendulum { last_eval, .. }, Event::Evaluation(record)) => {
                *last_eval = format!("  eval {:8.2}", record.mean_return);
            }
            (
                Status::Trading {
                    reward_label,
                    last_episode,
                },
                Event::Step(report),
            ) => {
                self.bar.set_position(report.steps);
                let reward = reward_label
                    .map(|label| format!("{label} {:+8.3}  ", report.reward))
                    .unwrap_or_default();
                self.bar.set_message(format!(
                    "{reward}episode score {:9.2}  {}{}",
                    report.episode_score,
                    report.status.as_deref().unwrap_or(""),
                    last_episode
                ));
            }
            (Status::Trading { last_episode, .. }, Event::Episode(record)) => {
                *last_episode = format!("  episode {} scored {:.2}", record.episode, record.score);
            }
            // A Pendulum bar moves by episodes only; a trading run makes no evaluations; the
            // losses go to TensorBoard.
            (Status::Pendulum { .. }, Event::Step(_))
            | (Status::Trading { .. }, Event::Evaluation(_))
            | (_, Event::Update(_)) => {}
        }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
