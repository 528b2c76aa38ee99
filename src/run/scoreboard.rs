//! The scoreboard: the records of a run so far and its stopping rules.

use super::eval::EvalSummary;
use crate::config::Config;
use crate::records::{EpisodeRecord, EvalRecord};
use std::collections::VecDeque;
use std::time::Instant;

/// The records of a run so far and its stopping rules: stop when the rolling mean score
/// exceeds `solve_threshold`, when an evaluation reaches `target_eval_return`, after
/// `max_episodes` episodes, or after `max_steps` environment steps.
#[derive(Debug, Clone)]
pub struct Scoreboard {
    window: VecDeque<f64>,
    solve_window: usize,
    solve_threshold: Option<f64>,
    target_eval_return: Option<f64>,
    max_episodes: usize,
    max_steps: u64,
    start: Instant,
    /// Seconds run before this process took over (a resumed run).
    earlier_seconds: f64,
    /// One record per episode.
    pub records: Vec<EpisodeRecord>,
    /// One record per evaluation.
    pub evals: Vec<EvalRecord>,
    /// The episode at which the rolling mean first exceeded the threshold.
    pub solved_at_episode: Option<usize>,
    /// The training steps after which an evaluation first reached the target.
    pub target_reached_at_step: Option<u64>,
}

impl Scoreboard {
    /// An empty scoreboard with the stopping rules of `config`; the clock starts now.
    pub fn new(config: &Config) -> Self {
        Self {
            window: VecDeque::with_capacity(config.run.solve_window.min(4096)),
            solve_window: config.run.solve_window,
            solve_threshold: config.run.solve_threshold,
            target_eval_return: config.target_eval_return(),
            max_episodes: config.run.max_episodes,
            max_steps: config.run.max_steps,
            start: Instant::now(),
            earlier_seconds: 0.0,
            records: Vec::new(),
            evals: Vec::new(),
            solved_at_episode: None,
            target_reached_at_step: None,
        }
    }

    /// Seconds since the start of the run (over all its processes, for a resumed run).
    pub fn elapsed(&self) -> f64 {
        self.earlier_seconds + self.start.elapsed().as_secs_f64()
    }

    /// What a resumed run needs of the scoreboard.
    pub fn state(&self) -> BoardState {
        BoardState {
            window: self.window.iter().copied().collect(),
            records: self.records.clone(),
            evals: self.evals.clone(),
            solved_at_episode: self.solved_at_episode,
            target_reached_at_step: self.target_reached_at_step,
            elapsed_seconds: self.elapsed(),
        }
    }

    /// A scoreboard with the rules of `config` that continues from `state`.
    pub fn restored(config: &Config, state: BoardState) -> Self {
        let mut board = Self::new(config);
        board.window = state.window.into_iter().collect();
        board.records = state.records;
        board.evals = state.evals;
        board.solved_at_episode = state.solved_at_episode;
        board.target_reached_at_step = state.target_reached_at_step;
        board.earlier_seconds = state.elapsed_seconds;
        board
    }

    /// Records an episode that scored `score` and ended after `steps` steps of the run.
    pub fn episode(&mut self, score: f64, steps: u64) -> &EpisodeRecord {
        if self.window.len() == self.solve_window {
            self.window.pop_front();
        }
        self.window.push_back(score);
        let rolling_mean = self.window.iter().sum::<f64>() / self.window.len() as f64;
        let episode = self.records.len() + 1;
        if self.solved_at_episode.is_none()
            && self.solve_threshold.is_some_and(|t| rolling_mean > t)
        {
            self.solved_at_episode = Some(episode);
        }
        self.records.push(EpisodeRecord {
            episode,
            steps,
            score,
            rolling_mean,
            wall_seconds: self.elapsed(),
        });
        self.records.last().expect("just pushed")
    }

    /// The evaluation with the highest mean return so far (the earliest of equals).
    pub fn best_evaluation(&self) -> Option<&EvalRecord> {
        self.evals
            .iter()
            .fold(None, |best: Option<&EvalRecord>, e| match best {
                Some(b) if b.mean_return >= e.mean_return => Some(b),
                _ => Some(e),
            })
    }

    /// Whether `summary` would be the best evaluation so far (higher than every earlier mean
    /// return).
    pub fn is_best_evaluation(&self, summary: &EvalSummary) -> bool {
        self.best_evaluation()
            .is_none_or(|best| summary.mean_return > best.mean_return)
    }

    /// Records an evaluation made after `steps` steps of training.
    pub fn evaluation(&mut self, steps: u64, summary: &EvalSummary) -> &EvalRecord {
        if self.target_reached_at_step.is_none()
            && self
                .target_eval_return
                .is_some_and(|t| summary.mean_return >= t)
        {
            self.target_reached_at_step = Some(steps);
        }
        self.evals.push(EvalRecord {
            steps,
            mean_return: summary.mean_return,
            std_return: summary.std_return,
            episodes: summary.episodes,
            standard_error: summary.standard_error,
            wall_seconds: self.elapsed(),
        });
        self.evals.last().expect("just pushed")
    }

    /// Whether a stopping rule holds after `steps` steps.
    pub fn should_stop(&self, steps: u64) -> bool {
        self.solved_at_episode.is_some()
            || self.target_reached_at_step.is_some()
            || self.records.len() >= self.max_episodes
            || (self.max_steps > 0 && steps >= self.max_steps)
    }

    /// Whether the run stops after `steps` steps because of its step or episode limit only
    /// (a larger limit would let it go on), not because it was solved or reached its target.
    pub fn stopped_by_a_limit(&self, steps: u64) -> bool {
        self.should_stop(steps)
            && self.solved_at_episode.is_none()
            && self.target_reached_at_step.is_none()
    }

    /// Why the run stopped after `steps` steps, in words, with the solve threshold's score
    /// also in the environment's units where `scale` scales it.
    pub fn stop_reason(&self, steps: u64, scale: &ScoreScale) -> String {
        if let Some(episode) = self.solved_at_episode {
            let threshold = self.solve_threshold.unwrap_or_default();
            format!(
                "solved at episode {episode}: the mean of the last {} scores is above {threshold}{}",
                self.solve_window,
                scale.note(&[threshold], 0)
            )
        } else if let Some(at) = self.target_reached_at_step {
            format!(
                "reached the target eval return {} after {at} steps",
                self.target_eval_return.unwrap_or_default()
            )
        } else {
            let limit = if self.max_steps > 0 && steps >= self.max_steps {
                "the step limit"
            } else {
                "the episode limit"
            };
            let stopped = format!(
                "stopped at {limit} after {} episodes and {steps} steps",
                self.records.len()
            );
            match (self.solve_threshold, self.target_eval_return) {
                (Some(_), _) => format!("not solved: {stopped}"),
                (None, Some(target)) => {
                    format!("target eval return {target} not reached: {stopped}")
                }
                (None, None) => stopped,
            }
        }
    }
}

/// How a run's scores compare with its environment's own returns: a score is the sum of an
/// episode's rewards times `reward_scale`, while evaluations (`a2c eval`, `evals.csv`) are in
/// the environment's units, unscaled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreScale {
    factor: f64,
    units: &'static str,
}

impl ScoreScale {
    /// The scores of a run whose rewards were multiplied by `factor` (its `reward_scale`), in
    /// an environment whose returns are in `units` (`"Pendulum's units"`).
    pub fn new(factor: f64, units: &'static str) -> Self {
        Self { factor, units }
    }

    /// Where the scores are scaled, what `scores` (shown with `decimals` decimals) are in the
    /// environment's units, to follow them: ` (x0.1 reward scale; -1311.4 and -1200.0 in
    /// Pendulum's units)`. Empty where the factor is 1.
    pub fn note(&self, scores: &[f64], decimals: usize) -> String {
        if self.factor == 1.0 || scores.is_empty() {
            return String::new();
        }
        // As many significant digits as the scaled score shows.
        let shift = self.factor.log10().round() as i64;
        let places = (decimals as i64 + shift).clamp(0, 8) as usize;
        let unscaled: Vec<String> = scores
            .iter()
            .map(|score| format!("{:.places$}", score / self.factor))
            .collect();
        format!(
            " (x{} reward scale; {} in {})",
            self.factor,
            unscaled.join(" and "),
            self.units
        )
    }
}

/// The part of a [`Scoreboard`] a resumed run needs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardState {
    /// The scores in the rolling window.
    pub window: Vec<f64>,
    /// Every episode so far.
    pub records: Vec<EpisodeRecord>,
    /// Every evaluation so far.
    pub evals: Vec<EvalRecord>,
    /// See [`Scoreboard::solved_at_episode`].
    pub solved_at_episode: Option<usize>,
    /// See [`Scoreboard::target_reached_at_step`].
    pub target_reached_at_step: Option<u64>,
    /// Seconds run so far.
    pub elapsed_seconds: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_evaluation_is_the_highest_mean_and_the_earliest_of_equals() {
        let mut board = Scoreboard::new(&Config::preset("a2c").unwrap());
        let mut bests = Vec::new();
        for (steps, mean) in [
            (10, -300.0),
            (20, -200.0),
            (30, -250.0),
            (40, -200.0),
            (50, -150.0),
        ] {
            let summary = EvalSummary::from_returns(vec![mean - 1.0, mean + 1.0]);
            bests.push(board.is_best_evaluation(&summary));
            board.evaluation(steps, &summary);
        }
        // A tie is no improvement: the earlier weights stay the best.
        assert_eq!(bests, [true, true, false, false, true]);
        assert_eq!(board.best_evaluation().unwrap().steps, 50);
        board.evals.pop();
        assert_eq!(board.best_evaluation().unwrap().steps, 20);
    }

    #[test]
    fn the_stop_reason_names_the_rule_that_stopped_the_run() {
        let a2c = Config::preset("a2c")
            .unwrap()
            .apply_override("max_steps=400")
            .unwrap();
        let unscaled = ScoreScale::new(a2c.learner.reward_scale, "Pendulum's units");
        let mut board = Scoreboard::new(&a2c);
        board.episode(-100.0, 200);
        board.episode(-90.0, 400);
        assert_eq!(
            board.stop_reason(400, &unscaled),
            "stopped at the step limit after 2 episodes and 400 steps"
        );
        let book = Config::preset("book")
            .unwrap()
            .apply_override("max_episodes=1")
            .unwrap();
        let book_scale = ScoreScale::new(book.learner.reward_scale, "Pendulum's units");
        let mut board = Scoreboard::new(&book);
        board.episode(-100.0, 200);
        assert_eq!(
            board.stop_reason(200, &book_scale),
            "not solved: stopped at the episode limit after 1 episodes and 200 steps"
        );
        let target = a2c.apply_override("target_eval_return=-150").unwrap();
        let board = Scoreboard::new(&target);
        assert!(board
            .stop_reason(400, &unscaled)
            .starts_with("target eval return -150 not reached"));
        // A solved book run gives its threshold in Pendulum's units too.
        let mut board = Scoreboard::new(&Config::preset("book").unwrap());
        board.episode(-19.0, 200);
        assert_eq!(
            board.stop_reason(200, &book_scale),
            "solved at episode 1: the mean of the last 10 scores is above -20 \
             (x0.1 reward scale; -200 in Pendulum's units)"
        );
    }

    #[test]
    fn scaled_scores_are_also_given_in_the_environments_units() {
        let book = ScoreScale::new(0.1, "Pendulum's units");
        assert_eq!(
            book.note(&[-131.14, -120.0], 2),
            " (x0.1 reward scale; -1311.4 and -1200.0 in Pendulum's units)"
        );
        assert_eq!(
            book.note(&[-131.1], 1),
            " (x0.1 reward scale; -1311 in Pendulum's units)"
        );
        let trading = ScoreScale::new(100.0, "the reward's units");
        assert_eq!(
            trading.note(&[-38.26], 2),
            " (x100 reward scale; -0.3826 in the reward's units)"
        );
        assert_eq!(
            ScoreScale::new(1.0, "Pendulum's units").note(&[-150.0], 2),
            ""
        );
    }

    #[test]
    fn the_target_is_reached_only_by_an_evaluation() {
        let config = Config::preset("a2c")
            .unwrap()
            .apply_override("target_eval_return=-200")
            .unwrap();
        let mut board = Scoreboard::new(&config);
        // Episodes far above the target do not stop the run; an evaluation below it neither.
        for _ in 0..20 {
            board.episode(-10.0, 200);
        }
        board.evaluation(1000, &EvalSummary::from_returns(vec![-250.0, -210.0]));
        assert!(!board.should_stop(1000));
        board.evaluation(2000, &EvalSummary::from_returns(vec![-190.0, -200.0]));
        assert!(board.should_stop(2000));
        assert_eq!(board.target_reached_at_step, Some(2000));
    }
}
