//! The one writer of a run folder's files, for the command line's runs and the Python
//! package's `save` alike: their names, the run id stamped on each checkpoint and resume
//! file, and the order that keeps a folder whole (each file atomically; a checkpoint's
//! weights, metadata and records before its resume file).

use super::kept_checkpoint_dir;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::records::{evals_csv, scores_csv, EpisodeRecord, EvalRecord};
use crate::run::checkpoint::{self, GameDetails, Metadata};
use crate::run::drive::ResumeState;
use crate::run::resume;
use crate::run::scoreboard::Scoreboard;
use std::path::{Path, PathBuf};

/// Writes the files of the run folder `dir`, whose lock the caller holds
/// ([`super::create_run_folder`], [`super::FolderLock`]).
#[derive(Debug, Clone)]
pub struct RunWriter {
    dir: PathBuf,
    /// Stamped on every checkpoint and resume file, so that readers refuse weights copied
    /// from another run's folder ([`resume::check_belongs`]).
    run_id: String,
    /// Whether each checkpoint is also kept in `checkpoints/step-N/` (`keep_checkpoints`).
    keep_checkpoints: bool,
}

impl RunWriter {
    /// The writer of `dir` for the run `run_id`, keeping a copy of each checkpoint where
    /// `keep_checkpoints`.
    pub fn new(dir: &Path, run_id: &str, keep_checkpoints: bool) -> Self {
        Self {
            dir: dir.to_path_buf(),
            run_id: run_id.to_string(),
            keep_checkpoints,
        }
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `config.toml` of a run of `a2c train GAME`, with a header saying how that command
    /// reads it back.
    pub fn run_config(&self, config: &Config, game: &str) -> Result<()> {
        self.config_with_header(
            config,
            &format!(
                "The full config of this run; `a2c train {game} --config config.toml` reads it back."
            ),
        )
    }

    /// `config.toml`: every setting of `config`, under the one-line comment `header`.
    pub fn config_with_header(&self, config: &Config, header: &str) -> Result<()> {
        let text = format!("# {header}\n{}", config.to_toml());
        write_atomic(&self.dir.join("config.toml"), text.as_bytes())
    }

    /// `evals.csv`: every evaluation so far.
    pub fn evals(&self, evals: &[EvalRecord]) -> Result<()> {
        write_atomic(&self.dir.join("evals.csv"), evals_csv(evals).as_bytes())
    }

    /// A checkpoint: `model`'s weights and `metadata` as `checkpoint.*` (and a kept copy, where
    /// the writer keeps them), then the episodes `records` as `scores.csv`, and last, where
    /// given, the resume file of `resume`. Once a resume file exists the folder holds every
    /// file of its checkpoint; a process killed before it leaves files one checkpoint ahead
    /// of the resume point, which resuming retrains to the same bits and rewrites.
    pub fn checkpoint<D: GameDetails>(
        &self,
        model: &D::Model,
        metadata: &Metadata<D>,
        records: &[EpisodeRecord],
        resume: Option<&ResumeState>,
    ) -> Result<()> {
        let metadata = self.stamped(metadata);
        checkpoint::save(&self.dir, checkpoint::LATEST, model, &metadata)?;
        if self.keep_checkpoints {
            let kept = kept_checkpoint_dir(&self.dir, metadata.progress.steps);
            std::fs::create_dir_all(&kept).map_err(|e| Error::io(&kept, e))?;
            checkpoint::save(&kept, checkpoint::LATEST, model, &metadata)?;
        }
        write_atomic(&self.dir.join("scores.csv"), scores_csv(records).as_bytes())?;
        if let Some(state) = resume {
            let state = ResumeState {
                run_id: Some(self.run_id.clone()),
                ..state.clone()
            };
            resume::save(&self.dir.join(resume::RESUME_FILE), model, &state)?;
        }
        Ok(())
    }

    /// The best-evaluated weights `model` and their `metadata`, as `best.*`.
    pub fn best<D: GameDetails>(&self, model: &D::Model, metadata: &Metadata<D>) -> Result<()> {
        checkpoint::save(&self.dir, checkpoint::BEST, model, &self.stamped(metadata))
    }

    /// `learning_curve.png` of `board`'s episodes and evaluations, titled by the game's
    /// `name`, the algorithm and the seed, with `goals` (the solve threshold and the
    /// evaluation target, where the game has them) marked.
    pub fn learning_curve(
        &self,
        board: &Scoreboard,
        config: &Config,
        name: &str,
        goals: (Option<f64>, Option<f64>),
    ) -> Result<()> {
        let title = format!(
            "{name}, {}, seed {}",
            config.run.algorithm.name(),
            config.run.seed
        );
        crate::report::plot::learning_curve(
            &board.records,
            &board.evals,
            goals.0,
            goals.1,
            config.learner.reward_scale,
            &title,
            &self.dir.join("learning_curve.png"),
        )
    }

    fn stamped<D: GameDetails>(&self, metadata: &Metadata<D>) -> Metadata<D> {
        Metadata {
            run_id: Some(self.run_id.clone()),
            ..metadata.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EnvSpec;
    use crate::run::checkpoint::TrainingProgress;
    use crate::run::pendulum::PendulumDetails;

    #[test]
    fn a_checkpoint_is_stamped_with_the_run_id_and_kept_where_asked() {
        let dir = tempfile::tempdir().unwrap();
        let config = Config::preset("a2c").unwrap();
        let spec = EnvSpec::pendulum_from(&config).unwrap();
        let model = crate::run::new_model(&spec.make(), &config).unwrap();
        let board = Scoreboard::new(&config);
        let progress = TrainingProgress::of(&board, 7);
        let metadata = Metadata::new(PendulumDetails::of(&spec), &config, progress);
        for keep in [false, true] {
            let writer = RunWriter::new(dir.path(), "0123456789abcdef", keep);
            writer
                .checkpoint(&model, &metadata, &board.records, None)
                .unwrap();
            let kept = kept_checkpoint_dir(dir.path(), 7).join(checkpoint::METADATA_FILE);
            assert_eq!(kept.is_file(), keep);
        }
        let saved: checkpoint::Checkpoint<PendulumDetails> = checkpoint::load(dir.path()).unwrap();
        assert_eq!(saved.metadata.run_id.as_deref(), Some("0123456789abcdef"));
        let scores = std::fs::read_to_string(dir.path().join("scores.csv")).unwrap();
        assert_eq!(scores, "episode,steps,score,rolling_mean,wall_seconds\n");
        // No resume state given, no resume file written.
        assert!(!dir.path().join(resume::RESUME_FILE).exists());
    }
}
