//! A seed ensemble: several trained trading agents played as one policy, which allocates the
//! average of their mean actions.
//!
//! Averaging the actions (rather than the final weights) keeps one allocation rule: the
//! members share their tickers, their allocation (direct, or a tilt away from equal weight)
//! and their exposure limit, so that the average action goes through the same rule each
//! member was trained under. For a residual allocation the weights are affine in the action,
//! so the average action is the average of the members' weights before the exposure limit.
//! An ensemble of one agent is that agent, exactly.

use super::{AgentPolicy, AllocationPolicy, Decision};
use crate::error::{Error, Result};
use crate::run::trading::TradingCheckpoint;
use crate::text::as_toml;

/// The average of several agents' mean actions, allocated by their common rule.
#[derive(Debug)]
pub struct EnsemblePolicy {
    name: String,
    members: Vec<AgentPolicy>,
    /// The average action behind the last weights.
    last_action: Vec<f64>,
}

impl EnsemblePolicy {
    /// The ensemble of `members`, named `name`; `labels` name the members in errors (their run
    /// folders).
    ///
    /// Fails if there is no member, or the members differ in their stocks, their allocation
    /// rule or their exposure limit.
    ///
    /// # Panics
    /// If `labels` and `members` differ in length.
    pub fn new(name: &str, members: Vec<AgentPolicy>, labels: &[String]) -> Result<Self> {
        assert_eq!(
            members.len(),
            labels.len(),
            "an ensemble needs one label per member"
        );
        let Some(first) = members.first() else {
            return Err(Error::Argument(
                "an ensemble needs at least one agent".into(),
            ));
        };
        for (member, label) in members.iter().zip(labels).skip(1) {
            let differs = if member.universe() != first.universe() {
                Some(format!(
                    "allocates over {}, the first over {}",
                    member.universe().unwrap_or_default().join(", "),
                    first.universe().unwrap_or_default().join(", ")
                ))
            } else if member.allocation() != first.allocation() {
                Some(format!(
                    "allocates by allocation = {}, the first by {}",
                    as_toml(&member.allocation()),
                    as_toml(&first.allocation())
                ))
            } else if member.exposure_action() != first.exposure_action() {
                Some(format!(
                    "was trained with exposure_action = {}, the first with {}",
                    member.exposure_action(),
                    first.exposure_action()
                ))
            } else if member.rules() != first.rules() {
                Some(format!(
                    "was trained under max_gross_exposure = {}, the first under {}",
                    as_toml(&member.rules().max_gross_exposure),
                    as_toml(&first.rules().max_gross_exposure)
                ))
            } else {
                None
            };
            if let Some(what) = differs {
                return Err(Error::Argument(format!(
                    "ensemble member {label} {what}; an ensemble averages the actions of agents \
                     that share their stocks, allocation and exposure limit"
                )));
            }
        }
        Ok(Self {
            name: name.to_string(),
            members,
            last_action: Vec::new(),
        })
    }
}

impl EnsemblePolicy {
    /// The ensemble of trained agents' `checkpoints`, named `name`; each member is named in
    /// errors by the metadata file it was read from. Fails as [`new`](Self::new) does.
    pub fn of_checkpoints(name: &str, checkpoints: Vec<TradingCheckpoint>) -> Result<Self> {
        let labels: Vec<String> = checkpoints
            .iter()
            .map(|c| c.path.display().to_string())
            .collect();
        let members = checkpoints
            .into_iter()
            .map(|c| AgentPolicy::new(c, name))
            .collect();
        Self::new(name, members, &labels)
    }
}

impl AllocationPolicy for EnsemblePolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn universe(&self) -> Option<&[String]> {
        self.members[0].universe()
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        // One coordinate per stock, and the exposure's where the members have one.
        let mut sum =
            vec![0.0; decision.tickers.len() + usize::from(self.members[0].exposure_action())];
        for member in &self.members {
            for (s, a) in sum.iter_mut().zip(member.mean_action(decision)?) {
                *s += a;
            }
        }
        let k = self.members.len() as f64;
        self.last_action = sum.into_iter().map(|s| s / k).collect();
        Ok(self.members[0].allocate(&self.last_action, decision.available, decision.observation))
    }

    /// The average of the members' mean actions, before the allocation rule.
    fn last_action(&self) -> Option<&[f64]> {
        Some(&self.last_action)
    }
}
