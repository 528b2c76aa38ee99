//! The Keras-style summary of an [`MlpActorCritic`]: each network's layers, their output
//! shapes and parameter counts.

use super::{MlpActorCritic, SpreadParams};
use crate::nn::{summary, Activation, Dense, SummaryRow};
use crate::policy::layers::MIN_VARIANCE;

/// The summaries of the actor and of the critic, one after the other.
pub(super) fn of(model: &MlpActorCritic) -> String {
    let row = |d: &Dense| {
        let note = match d.activation {
            Activation::Tanh => format!(", x {}", model.shape.action_bound),
            Activation::Softplus => format!(", + {MIN_VARIANCE:e}"),
            _ => String::new(),
        };
        SummaryRow {
            layer: format!("{} (Dense, {}{note})", d.name, d.activation.name()),
            output_shape: format!("(batch, {})", d.outputs()),
            parameters: d.parameter_count(),
        }
    };
    let input = SummaryRow {
        layer: match model.observation_normalizer {
            Some(_) => "input (normalised)".into(),
            None => "input".into(),
        },
        output_shape: format!("(batch, {})", model.shape.observation_size),
        parameters: 0,
    };
    let mut actor: Vec<SummaryRow> = std::iter::once(input.clone())
        .chain(model.actor.layers().into_iter().map(row))
        .collect();
    match &model.actor.spread {
        SpreadParams::LogStd(log_std) => actor.push(SummaryRow {
            layer: "actor.log_std (state-independent)".into(),
            output_shape: format!("({})", model.shape.action_size),
            parameters: log_std.elem_count(),
        }),
        SpreadParams::StateDependent(log_std) => actor.push(SummaryRow {
            layer: "actor.sde_log_std (gSDE exploration matrix)".into(),
            output_shape: format!("{:?}", log_std.dims()),
            parameters: log_std.elem_count(),
        }),
        SpreadParams::Head(_) => {}
    }
    let critic: Vec<SummaryRow> = std::iter::once(input)
        .chain(model.critic.layers().into_iter().map(row))
        .collect();
    format!(
        "{}\n{}",
        summary("actor", &actor),
        summary("critic", &critic)
    )
}
