//! An agent's run folder, written as `a2c train` writes one (by the library's
//! [`RunWriter`]) and read back.

use super::{Agent, Environment, GymnasiumDetails};
use a2c::env::EnvSpec;
use a2c::policy::MlpActorCritic;
use a2c::run::checkpoint::{self, GameDetails, Metadata, TrainingProgress, GYMNASIUM_FORMAT};
use a2c::run::drive::LearnerState;
use a2c::run::folder::{create_run_folder, RunWriter};
use a2c::run::pendulum::{PendulumCheckpoint, PendulumDetails};
use a2c::run::resume::{self, RESUME_FILE};
use std::path::Path;

impl Agent {
    /// Writes the run folder `dir` (see `save`), holding its lock throughout.
    pub(super) fn write_folder(&self, dir: &Path, overwrite: bool) -> a2c::Result<()> {
        let folder = create_run_folder(Some(dir), "", overwrite)?;
        // One id for the folder's files, so that readers refuse weights copied from another.
        let writer = RunWriter::new(&folder.dir, &resume::new_run_id(), false);
        let progress = TrainingProgress::of(&self.board, self.steps);
        match &self.environment {
            Environment::Pendulum => {
                writer.run_config(&self.config, "pendulum")?;
                let details = PendulumDetails::of(&EnvSpec::pendulum_from(&self.config)?);
                self.write_checkpoints(&writer, details, progress)?;
            }
            Environment::Gymnasium(details) => {
                let header = format!(
                    "The full config of an agent trained in Python on {}; `a2c.load` reads \
                     the folder back.",
                    details.env_id
                );
                writer.config_with_header(&self.config, &header)?;
                self.write_checkpoints(&writer, details.clone(), progress)?;
            }
        }
        writer.evals(&self.board.evals)?;
        writer.learning_curve(&self.board, &self.config, &self.env_id(), (None, None))
    }

    /// The checkpoint, with the resume file a continuing `learn` starts from where there is
    /// one, and the best-evaluated weights where the last `learn` evaluated.
    fn write_checkpoints<D: GameDetails<Model = MlpActorCritic>>(
        &self,
        writer: &RunWriter,
        details: D,
        progress: TrainingProgress,
    ) -> a2c::Result<()> {
        let metadata = Metadata::new(details.clone(), &self.config, progress);
        let records = &self.board.records;
        writer.checkpoint(&self.model, &metadata, records, self.carry.as_ref())?;
        if let Some((model, progress)) = &self.best {
            writer.best(
                model,
                &Metadata::new(details, &self.config, progress.clone()),
            )?;
        }
        Ok(())
    }

    /// The agent saved in the run folder `dir` (see `load`).
    pub(super) fn read_folder(dir: &Path) -> a2c::Result<Self> {
        let (mut agent, steps) = if checkpoint::format(dir).as_deref() == Some(GYMNASIUM_FORMAT) {
            let saved: checkpoint::Checkpoint<GymnasiumDetails> = checkpoint::load(dir)?;
            let config = saved.metadata.config.clone();
            let environment = Environment::Gymnasium(saved.metadata.details.clone());
            let steps = saved.metadata.progress.steps;
            (Self::with_model(config, environment, saved.model), steps)
        } else {
            let saved: PendulumCheckpoint = a2c::run::pendulum::load(dir)?;
            let config = saved.metadata.config.clone();
            let steps = saved.metadata.progress.steps;
            (
                Self::with_model(config, Environment::Pendulum, saved.model),
                steps,
            )
        };
        agent.steps = steps;
        let resume_file = dir.join(RESUME_FILE);
        if resume_file.exists() {
            let (_, state) = resume::load(&resume_file)?;
            // The resume file of a run continued by `a2c resume` holds its environments; only
            // the one `save` writes (environments left out) is continued here.
            let carried = matches!(
                &state.learner,
                LearnerState::OnPolicy { collector, .. } if collector.envs.is_empty()
            );
            if carried && state.steps == steps {
                agent.carry = Some(state);
            }
        }
        Ok(agent)
    }
}
