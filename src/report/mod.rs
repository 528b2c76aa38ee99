//! What a person looks at: learning-curve plots and the pendulum animation.

pub mod plot;
pub mod render;
pub mod tensorboard;

use std::sync::Once;

/// The bundled font (DejaVu Sans, see `assets/fonts/DejaVu-LICENSE.txt`), so that drawing text
/// needs no system font library.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Makes the bundled font plotters' `sans-serif`; idempotent.
pub(crate) fn register_font() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the bundled font is a valid TrueType file"));
    });
}
