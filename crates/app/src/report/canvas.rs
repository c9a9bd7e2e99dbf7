//! Where the figures are drawn: a white RGB buffer behind a plotters [`BitMapBackend`], encoded
//! as an 8-bit RGB PNG and written atomically. Text is drawn with plotters' `ab_glyph` renderer
//! from a font bundled in the binary (egui's Ubuntu Light, from `epaint_default_fonts`), so no
//! system font or fontconfig is needed.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use sinew_core::atomic_write::write_atomic;

/// The font family every figure's text uses (registered by [`register_fonts`]).
pub const FONT: &str = "sans-serif";
/// Title text size (px).
pub const TITLE_SIZE: u32 = 26;
/// Panel caption size (px).
pub const CAPTION_SIZE: u32 = 17;
/// Axis label size (px).
pub const LABEL_SIZE: u32 = 14;

/// The project's motion (blue).
pub const MOTION_COLOUR: RGBColor = RGBColor(31, 119, 180);
/// The user's motion, the reference (orange).
pub const USER_COLOUR: RGBColor = RGBColor(255, 127, 14);
/// ε and other limits (crimson); used for nothing else, so a test can find the ε line.
pub const LIMIT_COLOUR: RGBColor = RGBColor(220, 20, 60);
/// Grid lines.
pub const GRID_COLOUR: RGBColor = RGBColor(225, 225, 225);
/// Series colours for several lines in one panel (matplotlib's tab10 without blue, orange and
/// red, which mean the motion, the user's motion and the limits).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A figure's drawing area.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Registers the bundled font as [`FONT`] (once per process).
pub fn register_fonts() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .map_err(|_| "the bundled font (Ubuntu Light) cannot be read".to_string())
    })
    .clone()
}

/// A plotting error as a message.
pub fn plot_error<E: std::fmt::Display>(e: E) -> String {
    format!("drawing failed: {e}")
}

/// Draws a `width` × `height` figure with `draw` on a white background and writes it to `path`
/// as PNG, atomically. Errors name the file.
pub fn write_png<F>(path: &Path, (width, height): (u32, u32), draw: F) -> Result<(), String>
where
    F: FnOnce(&Area<'_>) -> Result<(), String>,
{
    register_fonts()?;
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root).map_err(|e| format!("{}: {e}", path.display()))?;
        root.present()
            .map_err(|e| format!("{}: {}", path.display(), plot_error(e)))?;
    }
    let bytes = encode_png(&rgb, width, height).map_err(|e| format!("{}: PNG encoding failed: {e}", path.display()))?;
    write_atomic(path, &bytes).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// 8-bit RGB PNG of a `width` × `height` buffer.
fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}

/// A legend entry: a line of the colour and stroke width, and its text.
pub type LegendEntry = (RGBColor, u32, String);

/// One row of legend entries (a line in the colour, then the text) across `area`, vertically
/// centred.
pub fn draw_legend(area: &Area<'_>, entries: &[LegendEntry]) -> Result<(), String> {
    let (_, height) = area.dim_in_pixel();
    let y = (height / 2) as i32;
    let mut x = 20i32;
    let style = (FONT, CAPTION_SIZE + 1).into_text_style(area);
    for (colour, width, text) in entries {
        area.draw(&PathElement::new(
            vec![(x, y), (x + 36, y)],
            colour.stroke_width(*width),
        ))
        .map_err(plot_error)?;
        area.draw(&Text::new(
            text.clone(),
            (x + 46, y - (CAPTION_SIZE as i32) / 2),
            style.clone(),
        ))
        .map_err(plot_error)?;
        let (w, _) = area.estimate_text_size(text, &style).map_err(plot_error)?;
        x += 46 + w as i32 + 40;
    }
    Ok(())
}

/// Legend entries one under another from `(x, y)` (pixels of `area`).
pub fn draw_legend_column(area: &Area<'_>, (x, y): (i32, i32), entries: &[LegendEntry]) -> Result<(), String> {
    let style = (FONT, LABEL_SIZE + 1).into_text_style(area);
    for (k, (colour, width, text)) in entries.iter().enumerate() {
        let y = y + 22 * k as i32;
        area.draw(&PathElement::new(
            vec![(x, y), (x + 28, y)],
            colour.stroke_width(*width),
        ))
        .map_err(plot_error)?;
        area.draw(&Text::new(
            text.clone(),
            (x + 36, y - (LABEL_SIZE as i32) / 2),
            style.clone(),
        ))
        .map_err(plot_error)?;
    }
    Ok(())
}

/// The figure's title across the top, a little below the edge; returns the area below it.
pub fn titled<'a>(root: &Area<'a>, title: &str) -> Result<Area<'a>, String> {
    root.margin(8, 0, 0, 0)
        .titled(title, (FONT, TITLE_SIZE))
        .map_err(plot_error)
}

/// A padded range around `values` (finite ones only): 5 % each side, and at least `min_span`
/// wide, centred, when they are (nearly) constant; `(-1, 1)` when there is none.
pub fn padded_range(values: impl IntoIterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span < min_span {
        let mid = 0.5 * (lo + hi);
        return (mid - 0.5 * min_span, mid + 0.5 * min_span);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Fewest decades a log axis spans.
const MIN_DECADES: i32 = 3;

/// A log axis range for `values`: whole decades from below the smallest positive value to
/// above the largest, each with room (×1.5) from the edge, at least [`MIN_DECADES`], and one
/// more decade of floor when some value is ≤ 0 (drawn on the floor); `(1e-6, 1)` when none is
/// positive.
pub fn log_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi, mut zero) = (f64::INFINITY, 0.0f64, false);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        if v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        } else {
            zero = true;
        }
    }
    if !lo.is_finite() {
        return (1e-6, 1.0);
    }
    let top = (hi * 1.5).log10().ceil() as i32;
    let bottom = ((lo / 1.5).log10().floor() as i32).min(top - MIN_DECADES) - i32::from(zero);
    (10f64.powi(bottom), 10f64.powi(top))
}

/// A tick label of a log axis: plain decimals from 0.001 to 10⁴, else `1e-5` style.
pub fn log_label(v: f64) -> String {
    if (1e-3..1e4).contains(&v) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// `v` with `decimals` decimals, never `-0.00`.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_range_pads_and_widens_flat_data() {
        let (lo, hi) = padded_range([0.0, 10.0], 1.0);
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
        let (lo, hi) = padded_range([2.0, 2.0, f64::NAN], 1.0);
        assert!((lo - 1.5).abs() < 1e-12 && (hi - 2.5).abs() < 1e-12);
        assert_eq!(padded_range([], 1.0), (-1.0, 1.0));
    }

    #[test]
    fn log_ranges_cover_the_values_in_whole_decades() {
        let (lo, hi) = log_range([3e-4, 2.0, 50.0, 1e-2]);
        assert!((lo - 1e-4).abs() < 1e-18 && (hi - 100.0).abs() < 1e-9, "{lo} {hi}");
        // Room above 1, and at least three decades.
        let (lo, hi) = log_range([0.3, 0.9, 1.0]);
        assert!((lo - 1e-2).abs() < 1e-15 && (hi - 10.0).abs() < 1e-12, "{lo} {hi}");
        // Room below a value on a decade too.
        let (lo, hi) = log_range([1.0, 9708.0]);
        assert!((lo - 0.1).abs() < 1e-15 && (hi - 1e5).abs() < 1e-9, "{lo} {hi}");
        // A zero gets a decade of floor below the rest.
        let (lo, _) = log_range([0.0, 5e-3, 1e-2]);
        assert!((lo - 1e-5).abs() < 1e-18, "{lo}");
        assert_eq!(log_range([0.0, f64::NAN]), (1e-6, 1.0));
    }

    #[test]
    fn labels_are_short_and_never_negative_zero() {
        assert_eq!(log_label(1.0), "1");
        assert_eq!(log_label(0.01), "0.01");
        assert_eq!(log_label(1000.0), "1000");
        assert_eq!(log_label(1e-5), "1e-5");
        assert_eq!(log_label(1e6), "1e6");
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(-0.016, 2), "-0.02");
        assert_eq!(fixed(1.5, 0), "2");
    }
}
