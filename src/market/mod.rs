//! Market data: folders of daily price files turned into an aligned matrix of daily returns.
