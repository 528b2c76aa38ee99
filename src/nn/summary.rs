//! Keras-style textual model summaries: one [`SummaryRow`] per layer, formatted by
//! [`summary`] into a table with the parameter total.

/// One row of a [`summary`] table.
#[derive(Debug, Clone)]
pub struct SummaryRow {
    /// Layer name and kind, e.g. `hidden (Dense, relu)`.
    pub layer: String,
    /// Output shape, e.g. `(batch, 30)`.
    pub output_shape: String,
    /// Trainable parameters of the layer.
    pub parameters: usize,
}

/// Formats a Keras-style summary of a model: one line per layer with its output shape and
/// parameter count, then the total.
pub fn summary(title: &str, rows: &[SummaryRow]) -> String {
    let width = rows
        .iter()
        .map(|r| r.layer.len())
        .chain([5])
        .max()
        .unwrap_or(5)
        + 2;
    let rule = "-".repeat(width + 30);
    let mut out = format!(
        "Model: {title}\n{rule}\n{:<width$}{:<18}{:>12}\n{rule}\n",
        "Layer", "Output shape", "Params"
    );
    for row in rows {
        out.push_str(&format!(
            "{:<width$}{:<18}{:>12}\n",
            row.layer, row.output_shape, row.parameters
        ));
    }
    let total: usize = rows.iter().map(|r| r.parameters).sum();
    out.push_str(&format!("{rule}\nTotal params: {total}\n"));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_lists_layers_and_total() {
        let text = summary(
            "critic",
            &[
                SummaryRow {
                    layer: "hidden".into(),
                    output_shape: "(batch, 30)".into(),
                    parameters: 120,
                },
                SummaryRow {
                    layer: "value".into(),
                    output_shape: "(batch, 1)".into(),
                    parameters: 31,
                },
            ],
        );
        assert!(text.contains("hidden") && text.contains("Total params: 151"));
    }
}
