//! The sample statistics every report of returns uses: the mean, the spread and the
//! standard error of the mean, computed one way for evaluations and for summaries over seeds.

/// A sample's size, mean and sum of squared deviations from the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Values in the sample.
    pub n: usize,
    /// Their mean.
    pub mean: f64,
    /// The sum of their squared deviations from the mean.
    pub squared_deviations: f64,
}

impl Sample {
    /// The statistics of `values` (at least one).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let squared_deviations = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
        Self {
            n: values.len(),
            mean,
            squared_deviations,
        }
    }

    /// The population standard deviation (ddof 0): the spread of the values themselves.
    pub fn population_std(&self) -> f64 {
        (self.squared_deviations / self.n as f64).sqrt()
    }

    /// The standard error of the mean: the sample standard deviation (ddof 1) over the square
    /// root of the size; none for a single value.
    pub fn standard_error(&self) -> Option<f64> {
        let n = self.n as f64;
        (self.n > 1).then(|| (self.squared_deviations / (n - 1.0) / n).sqrt())
    }
}
