//! Backtests of allocation policies with standard performance metrics.
