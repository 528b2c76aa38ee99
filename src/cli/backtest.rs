//! The `a2c backtest` command.
