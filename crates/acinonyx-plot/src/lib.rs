//! # acinonyx-plot
//!
//! What every chart of the toolkit (the CLI's reprojection and trajectory plots, the ablation chart, the
//! tracker simulator's histograms and traces) shares: plotters draws text with a TrueType font that
//! must be registered first, and machines differ in where (or whether) they have one. [`font_available`]
//! registers the first of `$ACINONYX_FONT` and a few common system paths that exists under the family
//! name [`FONT`]; without one, callers skip their plots or draw them without text.

use plotters::style::{register_font, FontStyle};
use std::sync::OnceLock;

/// The font family name plot text uses (`("sans-serif", size)` in plotters' styles).
pub const FONT: &str = "sans-serif";

/// Where a TrueType font is looked for after `$ACINONYX_FONT`.
const SYSTEM_FONTS: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Register a TrueType font for plot text (once per process); false if none was found.
pub fn font_available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let env: Vec<String> = std::env::var("ACINONYX_FONT").into_iter().collect();
        let candidates = env.iter().map(String::as_str).chain(SYSTEM_FONTS);
        for p in candidates {
            if let Ok(bytes) = std::fs::read(p) {
                // plotters keeps registered font data for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if register_font(FONT, FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}
