//! What a [`Portfolio`] saves of itself: its complete state, so that a resumed training run
//! continues exactly ([`Env::snapshot`](crate::env::Env::snapshot)), and short keys for its
//! observations, so that a replay deque of 100-day windows is saved as a window index and a
//! universe per entry rather than as every return of every window
//! ([`Env::observation_key`](crate::env::Env::observation_key)).

use super::{Episode, Portfolio, LOOKBACK};
use crate::market::Market;
use crate::rng::RngState;
use serde::{Deserialize, Serialize};

/// Everything a game in play holds beyond its market and settings (which the run's config and
/// data rebuild).
#[derive(Debug, Serialize, Deserialize)]
struct PortfolioState {
    /// The prices the game played ([`Market::fingerprint`]): a resume on other prices (a data
    /// folder changed since) is refused rather than continued on numbers the run never saw.
    market: String,
    rng: RngState,
    /// The columns of the market in the episode's universe.
    stocks: Vec<usize>,
    /// The episode in play, its fields inlined (as files written before it was one struct
    /// hold them).
    #[serde(flatten)]
    episode: Episode,
}

/// Which window of which universe an observation is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ObservationKey {
    /// The first of the window's [`LOOKBACK`] days, a row of the universe's market.
    window: usize,
    /// The universe's columns of the market; absent when the universe is the whole market.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stocks: Option<Vec<usize>>,
}

impl Portfolio {
    /// The game's state as JSON.
    pub(super) fn saved_state(&self) -> serde_json::Value {
        let state = PortfolioState {
            market: self.market.fingerprint(),
            rng: RngState::of(&self.rng),
            stocks: self.columns.clone(),
            episode: self.episode.clone(),
        };
        serde_json::to_value(state).expect("a portfolio state serialises")
    }

    /// Puts the game in a state from [`Portfolio::saved_state`], after checking that it fits
    /// this game's market and settings.
    pub(super) fn restore_state(&mut self, saved: &serde_json::Value) -> Result<(), String> {
        let state = PortfolioState::deserialize(saved)
            .map_err(|e| format!("not a portfolio game's state: {e}"))?;
        let market = self.market.fingerprint();
        if state.market != market {
            return Err(format!(
                "the run played {}, but the data now holds {market}; resume with the prices the \
                 run started on",
                state.market
            ));
        }
        self.check_universe(&state.stocks)?;
        let rng = state.rng.restore()?;
        self.start_episode(&state.stocks, false);
        let windows = self.windows();
        let episode = &state.episode;
        if episode.window > windows || episode.end > windows || episode.window > episode.end {
            return Err(format!(
                "window {} of an episode ending at {}: the universe has {windows} windows",
                episode.window, episode.end
            ));
        }
        if episode.account.holdings().len() != state.stocks.len() {
            return Err(format!(
                "{} holdings for a universe of {} stocks",
                episode.account.holdings().len(),
                state.stocks.len()
            ));
        }
        let wanted = self.settings.reward.needs_benchmark();
        match &episode.benchmark {
            Some(b) if !wanted || b.stocks() != state.stocks.len() => {
                return Err(format!(
                "an equal-weight benchmark of {} stocks, which this game's reward (reward = {}) \
                     over {} stocks does not keep",
                b.stocks(),
                crate::text::as_toml(&self.settings.reward),
                state.stocks.len()
            ))
            }
            None if wanted => {
                return Err("no equal-weight benchmark, which this game's reward needs".into())
            }
            _ => {}
        }
        self.rng = rng;
        self.episode = state.episode;
        Ok(())
    }

    /// The key of the observation the game shows now.
    pub(super) fn current_key(&self) -> serde_json::Value {
        let whole = self.universe.is_none();
        let key = ObservationKey {
            window: self.episode.window,
            stocks: (!whole).then(|| self.columns.clone()),
        };
        serde_json::to_value(key).expect("an observation key serialises")
    }

    /// The observations of `keys`, in order. Consecutive keys of one universe share its
    /// market, which is selected once.
    pub(super) fn decode_keys(&self, keys: &[serde_json::Value]) -> Result<Vec<Vec<f64>>, String> {
        let mut selected: Option<(Vec<usize>, Market)> = None;
        let mut observations = Vec::with_capacity(keys.len());
        for (i, key) in keys.iter().enumerate() {
            let key = ObservationKey::deserialize(key)
                .map_err(|e| format!("observation key {i} is not a window key: {e}"))?;
            let universe = match &key.stocks {
                None if self.universe_size == self.market.n_stocks() => &self.market,
                None => return Err(format!("observation key {i} lacks its universe's stocks")),
                Some(stocks) => {
                    if selected.as_ref().is_none_or(|(s, _)| s != stocks) {
                        self.check_universe(stocks)
                            .map_err(|e| format!("observation key {i}: {e}"))?;
                        selected = Some((stocks.clone(), self.market.select(stocks)));
                    }
                    &selected.as_ref().expect("selected above").1
                }
            };
            let last_window = universe.n_days() - LOOKBACK - 1;
            if key.window > last_window {
                return Err(format!(
                    "observation key {i}: window {} of a universe with {last_window} windows",
                    key.window
                ));
            }
            observations.push(universe.rows(key.window..key.window + LOOKBACK).to_vec());
        }
        Ok(observations)
    }

    /// Refuses a universe that this game could not have drawn: the wrong size, a column out
    /// of range, or columns out of order or repeated.
    fn check_universe(&self, stocks: &[usize]) -> Result<(), String> {
        let n = self.market.n_stocks();
        let sorted = stocks.windows(2).all(|pair| pair[0] < pair[1]);
        if stocks.len() != self.universe_size || !sorted || stocks.iter().any(|c| *c >= n) {
            return Err(format!(
                "universe {stocks:?}: expected {} distinct increasing columns below {n}",
                self.universe_size
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::market;
    use super::super::{PortfolioSettings, Reward};
    use super::*;
    use crate::env::Env;
    use crate::market::trading::{Allocation, TradingRules};

    /// A game of 3 stocks drawn from 6, with costs, a random start and the differential
    /// Sharpe reward, so that every part of the state matters.
    fn game() -> Portfolio {
        game_with(Reward::DifferentialSharpe { eta: 0.1 }, Allocation::Direct)
    }

    /// [`game`] with another reward and allocation.
    fn game_with(reward: Reward, allocation: Allocation) -> Portfolio {
        let settings = PortfolioSettings {
            universe_size: Some(3),
            trading: TradingRules {
                cost_bps: 10.0,
                ..TradingRules::default()
            },
            allocation,
            exposure_action: false,
            reward,
            random_start: true,
            max_episode_steps: Some(30),
        };
        Portfolio::new(market(160, 6), settings).unwrap()
    }

    /// The action of step `t`: varied, so that holdings and turnover change.
    fn action(t: usize) -> Vec<f64> {
        vec![(t as f64 * 0.7).sin(), -0.3, 0.5 * (t % 3) as f64]
    }

    #[test]
    fn a_restored_game_continues_exactly_mid_episode_and_over_resets() {
        let residual = Allocation::Residual { max_tilt: 0.5 };
        for (reward, allocation) in [
            (Reward::DifferentialSharpe { eta: 0.1 }, Allocation::Direct),
            (Reward::ExcessLogReturn, residual),
        ] {
            continues_exactly(reward, allocation);
        }
        // A state with a benchmark does not restore into a game without one, nor the reverse.
        let mut relative = game_with(Reward::ExcessLogReturn, residual);
        relative.reset(Some(1));
        relative.step(&action(0));
        let e = game().restore(&relative.snapshot().unwrap()).unwrap_err();
        assert!(e.contains("does not keep"), "{e}");
        let mut plain = game();
        plain.reset(Some(1));
        let e = relative.restore(&plain.snapshot().unwrap()).unwrap_err();
        assert!(e.contains("needs"), "{e}");
    }

    fn continues_exactly(reward: Reward, allocation: Allocation) {
        let game = || game_with(reward, allocation);
        let mut env = game();
        env.reset(Some(9));
        for t in 0..25 {
            env.step(&action(t));
        }
        let saved = env.snapshot().unwrap();
        let mut twin = game();
        twin.restore(&saved).unwrap();
        assert_eq!(twin.snapshot().unwrap(), saved);
        // The rest of this episode, then two more with universes drawn by the restored
        // generator.
        for t in 25..100 {
            let (a, b) = (env.step(&action(t)), twin.step(&action(t)));
            assert_eq!(a, b, "step {t}");
            assert_eq!(env.status(), twin.status());
            assert_eq!(env.last_trade(), twin.last_trade());
            if a.done() {
                assert_eq!(env.reset(None), twin.reset(None));
                assert_eq!(env.tickers(), twin.tickers());
            }
        }
    }

    #[test]
    fn keys_rebuild_every_observation_of_drawn_universes_and_of_the_whole_market() {
        let mut env = game();
        let mut keys = vec![];
        let mut observations = vec![env.reset(Some(3))];
        keys.push(env.observation_key().unwrap());
        for t in 0..80 {
            let step = env.step(&action(t));
            observations.push(step.observation.clone());
            keys.push(env.observation_key().unwrap());
            if step.done() {
                observations.push(env.reset(None));
                keys.push(env.observation_key().unwrap());
            }
        }
        assert_eq!(env.observations_from_keys(&keys).unwrap(), observations);
        let universes: std::collections::BTreeSet<String> =
            keys.iter().map(|k| k["stocks"].to_string()).collect();
        assert!(universes.len() > 1, "the keys span several universes");

        let mut whole = Portfolio::new(market(160, 4), PortfolioSettings::default()).unwrap();
        let first = whole.reset(Some(1));
        let key = whole.observation_key().unwrap();
        assert_eq!(
            key,
            serde_json::json!({ "window": 0 }),
            "no universe when it is all"
        );
        let last = loop {
            let step = whole.step(&[0.2, 0.1, 0.0, -0.1]);
            if step.done() {
                break step.observation;
            }
        };
        let final_key = whole.observation_key().unwrap();
        let rebuilt = whole.observations_from_keys(&[key, final_key]).unwrap();
        assert_eq!(rebuilt, vec![first, last], "the final window too");
    }

    #[test]
    fn states_and_keys_that_do_not_fit_the_game_are_refused() {
        let mut env = game();
        env.reset(Some(2));
        env.step(&action(0));
        let saved = env.snapshot().unwrap();
        // Other prices: the fingerprint tells.
        let mut other = Portfolio::new(market(161, 6), *env.settings()).unwrap();
        let e = other.restore(&saved).unwrap_err();
        assert!(e.contains("the run played 6 stocks x 160 days"), "{e}");
        // A universe this game could not draw.
        let mut bad = saved.clone();
        bad["stocks"] = serde_json::json!([4, 1, 2]);
        assert!(game()
            .restore(&bad)
            .unwrap_err()
            .contains("universe [4, 1, 2]"));
        let mut bad = saved.clone();
        bad["window"] = serde_json::json!(10_000);
        assert!(game().restore(&bad).unwrap_err().contains("window 10000"));
        assert!(game().restore(&serde_json::json!({})).is_err());
        let e = env
            .observations_from_keys(&[serde_json::json!({ "window": 1, "stocks": [0, 9, 2] })])
            .unwrap_err();
        assert!(e.contains("observation key 0"), "{e}");
        let e = env
            .observations_from_keys(&[serde_json::json!({ "window": 1 })])
            .unwrap_err();
        assert!(e.contains("lacks its universe"), "{e}");
    }
}
