//! What the actor-critics' dense layers have in common: the floors added to a softplus
//! variance head ([`MIN_VARIANCE`]) and to gSDE's variance ([`SDE_MIN_VARIANCE`]), and the
//! checkpoint names of the layers' variables (`named_vars_of`).

use crate::nn::Dense;
use candle_core::Var;

/// Added to the softplus output so the variance never reaches zero.
pub const MIN_VARIANCE: f64 = 1e-4;

/// Added to gSDE's variance (Stable-Baselines3's epsilon), so it stays positive where every
/// feature is zero.
pub const SDE_MIN_VARIANCE: f64 = 1e-6;

/// Every variable of `layers` with its checkpoint name, `{layer}.weight` then `{layer}.bias`
/// for each layer in turn.
pub(crate) fn named_vars_of(layers: &[&Dense]) -> Vec<(String, Var)> {
    layers
        .iter()
        .flat_map(|l| {
            [
                (format!("{}.weight", l.name), l.weight.clone()),
                (format!("{}.bias", l.name), l.bias.clone()),
            ]
        })
        .collect()
}
