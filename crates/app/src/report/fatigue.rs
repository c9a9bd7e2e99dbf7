//! Figure 5, `fatigue.png`: a `sinew fatigue` report over the repetitions, one panel per series
//! the report has: the peak height of the tracked point (m), max K (log scale, ε-free), the
//! objective, and each group's lowest f^N (the normalized force capacity left to the group's
//! most fatigued muscle, 1 = fresh).
//!
//! The reader is tolerant: every key is optional, values that are missing, null or not finite
//! numbers are skipped, and unknown keys are ignored. What it reads:
//! - the repetitions: the array under `repetitions` (or the document itself when it is an
//!   array), one object per repetition;
//! - per repetition: `repetition` (its number; else its 1-based position), `peak_height` (or
//!   `peak_height_m`, `peak_ankle_height`), `max_k` (or `final_max_k`), `objective` (or
//!   `final_objective`), and the lowest f^N per group under `group_fatigue` (what `sinew
//!   fatigue` writes; or `lowest_fn`, `lowest_normalized_force`, `min_fn`): either an object
//!   `{group: value}` or an array of objects `{"group" (or "name"): …, "lowest" (or "value",
//!   "lowest_fn", "fn"): …}`.
//!
//! Of many groups the figure draws the [`MAX_GROUPS`] most fatigued (lowest f^N at any
//! repetition). A report none of whose repetitions has one of these series is an error naming
//! the file.

use std::path::Path;

use plotters::prelude::*;
use serde_json::Value;

use super::canvas::{
    CAPTION_SIZE, FONT, GRID_COLOUR, LABEL_SIZE, MOTION_COLOUR, PALETTE, log_label, log_range, padded_range,
    plot_error, titled, write_png,
};

/// Keys of the repetition's number.
pub const REPETITION_KEYS: [&str; 1] = ["repetition"];
/// Keys of the peak height (m).
pub const PEAK_HEIGHT_KEYS: [&str; 3] = ["peak_height", "peak_height_m", "peak_ankle_height"];
/// Keys of max K (N²·m²).
pub const MAX_K_KEYS: [&str; 2] = ["max_k", "final_max_k"];
/// Keys of the objective.
pub const OBJECTIVE_KEYS: [&str; 2] = ["objective", "final_objective"];
/// Keys of the lowest f^N per group.
pub const LOWEST_FN_KEYS: [&str; 4] = ["group_fatigue", "lowest_fn", "lowest_normalized_force", "min_fn"];
/// The most groups drawn (the most fatigued ones).
pub const MAX_GROUPS: usize = 6;
/// Width (px).
pub const WIDTH: u32 = 1200;
/// One series' panel height (px).
pub const PANEL_HEIGHT: u32 = 280;
/// The title strip (px).
pub const HEADER_HEIGHT: u32 = 60;

/// One series over the repetitions: (repetition, value) where the report has a value.
pub type Series = Vec<(f64, f64)>;

/// What the figure draws from a fatigue report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FatigueSeries {
    /// Repetitions in the report.
    pub repetitions: usize,
    /// Peak height (m).
    pub peak_height: Series,
    /// max K (N²·m²).
    pub max_k: Series,
    /// The objective.
    pub objective: Series,
    /// The lowest f^N of the most fatigued groups ([`MAX_GROUPS`] at most), the most fatigued
    /// first; with fewer groups, all in the order they first appear.
    pub lowest_fn: Vec<(String, Series)>,
    /// How many groups the report has.
    pub groups: usize,
}

impl FatigueSeries {
    /// The number of panels drawn.
    pub fn panels(&self) -> usize {
        [&self.peak_height, &self.max_k, &self.objective]
            .iter()
            .filter(|s| !s.is_empty())
            .count()
            + usize::from(!self.lowest_fn.is_empty())
    }
}

/// The figure's size for `panels` panels.
pub fn figure_size(panels: usize) -> (u32, u32) {
    (WIDTH, HEADER_HEIGHT + panels.max(1) as u32 * PANEL_HEIGHT)
}

fn number(object: &serde_json::Map<String, Value>, keys: &[&str]) -> Option<f64> {
    keys.iter()
        .find_map(|k| object.get(*k).and_then(Value::as_f64))
        .filter(|v| v.is_finite())
}

/// The group → lowest f^N pairs of one repetition.
fn lowest_fn(object: &serde_json::Map<String, Value>) -> Vec<(String, f64)> {
    let Some(value) = LOWEST_FN_KEYS.iter().find_map(|k| object.get(*k)) else {
        return Vec::new();
    };
    match value {
        Value::Object(map) => map
            .iter()
            .filter_map(|(g, v)| v.as_f64().filter(|v| v.is_finite()).map(|v| (g.clone(), v)))
            .collect(),
        Value::Array(items) => items
            .iter()
            .filter_map(|item| {
                let item = item.as_object()?;
                let group = ["group", "name"].iter().find_map(|k| item.get(*k)?.as_str())?;
                let v = number(item, &["lowest", "value", "lowest_fn", "fn"])?;
                Some((group.to_string(), v))
            })
            .collect(),
        _ => Vec::new(),
    }
}

/// Reads the series of a fatigue report's text (see the module doc); `source` names it in errors.
pub fn parse(text: &str, source: &str) -> Result<FatigueSeries, String> {
    let doc: Value = serde_json::from_str(text).map_err(|e| format!("{source}: not JSON: {e}"))?;
    let reps = match &doc {
        Value::Array(items) => items,
        Value::Object(map) => match map.get("repetitions") {
            Some(Value::Array(items)) => items,
            Some(_) => return Err(format!("{source}: field `repetitions` is not an array")),
            None => {
                return Err(format!(
                    "{source}: no `repetitions` array (is it a `sinew fatigue` report?)"
                ));
            }
        },
        _ => return Err(format!("{source}: expected an object with a `repetitions` array")),
    };
    let mut out = FatigueSeries {
        repetitions: reps.len(),
        ..Default::default()
    };
    for (i, rep) in reps.iter().enumerate() {
        let Some(rep) = rep.as_object() else { continue };
        let n = number(rep, &REPETITION_KEYS).unwrap_or((i + 1) as f64);
        if let Some(v) = number(rep, &PEAK_HEIGHT_KEYS) {
            out.peak_height.push((n, v));
        }
        if let Some(v) = number(rep, &MAX_K_KEYS) {
            out.max_k.push((n, v));
        }
        if let Some(v) = number(rep, &OBJECTIVE_KEYS) {
            out.objective.push((n, v));
        }
        for (group, v) in lowest_fn(rep) {
            match out.lowest_fn.iter_mut().find(|(g, _)| *g == group) {
                Some((_, series)) => series.push((n, v)),
                None => out.lowest_fn.push((group, vec![(n, v)])),
            }
        }
    }
    out.groups = out.lowest_fn.len();
    if out.groups > MAX_GROUPS {
        let lowest = |s: &Series| s.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        out.lowest_fn.sort_by(|a, b| lowest(&a.1).total_cmp(&lowest(&b.1)));
        out.lowest_fn.truncate(MAX_GROUPS);
    }
    if out.panels() == 0 {
        return Err(format!(
            "{source}: none of its {} repetitions has a value under {}, {}, {} or {}",
            reps.len(),
            PEAK_HEIGHT_KEYS.join("/"),
            MAX_K_KEYS.join("/"),
            OBJECTIVE_KEYS.join("/"),
            LOWEST_FN_KEYS.join("/")
        ));
    }
    Ok(out)
}

/// Reads the fatigue report at `path`.
pub fn read(path: &Path) -> Result<FatigueSeries, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    parse(&text, &path.display().to_string())
}

/// Writes the figure to `path`.
pub fn write(path: &Path, series: &FatigueSeries) -> Result<(), String> {
    let n_reps = series.repetitions.max(1) as f64;
    write_png(path, figure_size(series.panels()), |root| {
        let body = titled(root, &format!("Fatigue over {} repetitions", series.repetitions))?;
        let panels = body.split_evenly((series.panels().max(1), 1));
        let mut next = panels.iter();
        let x_range = 0.5..(n_reps + 0.5);
        for (s, title, unit, log) in [
            (&series.peak_height, "peak height", "m", false),
            (&series.max_k, "max K", "N²·m²", true),
            (&series.objective, "objective", "", false),
        ] {
            if s.is_empty() {
                continue;
            }
            let Some(area) = next.next() else { break };
            let caption = if unit.is_empty() {
                title.to_string()
            } else {
                format!("{title} ({unit})")
            };
            let mut builder = ChartBuilder::on(area);
            builder
                .caption(caption, (FONT, CAPTION_SIZE + 2))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80);
            let line = MOTION_COLOUR.stroke_width(2);
            if log {
                let (lo, hi) = log_range(s.iter().map(|p| p.1));
                let mut chart = builder
                    .build_cartesian_2d(x_range.clone(), (lo..hi).log_scale())
                    .map_err(plot_error)?;
                chart
                    .configure_mesh()
                    .x_desc("repetition")
                    .x_label_formatter(&repetition_label)
                    .y_label_formatter(&|v| log_label(*v))
                    .label_style((FONT, LABEL_SIZE + 1))
                    .axis_desc_style((FONT, LABEL_SIZE + 1))
                    .light_line_style(GRID_COLOUR.mix(0.5))
                    .bold_line_style(GRID_COLOUR)
                    .draw()
                    .map_err(plot_error)?;
                let points: Vec<(f64, f64)> = s.iter().map(|&(n, v)| (n, v.max(lo))).collect();
                chart
                    .draw_series(LineSeries::new(points.clone(), line))
                    .map_err(plot_error)?;
                chart
                    .draw_series(points.into_iter().map(|p| Circle::new(p, 3, MOTION_COLOUR.filled())))
                    .map_err(plot_error)?;
            } else {
                let (lo, hi) = padded_range(s.iter().map(|p| p.1), 1e-3);
                let mut chart = builder
                    .build_cartesian_2d(x_range.clone(), lo..hi)
                    .map_err(plot_error)?;
                chart
                    .configure_mesh()
                    .x_desc("repetition")
                    .x_label_formatter(&repetition_label)
                    .label_style((FONT, LABEL_SIZE + 1))
                    .axis_desc_style((FONT, LABEL_SIZE + 1))
                    .light_line_style(GRID_COLOUR.mix(0.5))
                    .bold_line_style(GRID_COLOUR)
                    .draw()
                    .map_err(plot_error)?;
                chart
                    .draw_series(LineSeries::new(s.clone(), line))
                    .map_err(plot_error)?;
                chart
                    .draw_series(s.iter().map(|&p| Circle::new(p, 3, MOTION_COLOUR.filled())))
                    .map_err(plot_error)?;
            }
        }
        if !series.lowest_fn.is_empty()
            && let Some(area) = next.next()
        {
            // From the lowest value to fresh (1), so that a few per cent of fatigue shows.
            let (lo, hi) = padded_range(
                series
                    .lowest_fn
                    .iter()
                    .flat_map(|(_, s)| s.iter().map(|p| p.1))
                    .chain([1.0]),
                1e-3,
            );
            let caption = if series.groups > series.lowest_fn.len() {
                format!(
                    "lowest f^N of the {} most fatigued of {} groups (1 = fresh)",
                    series.lowest_fn.len(),
                    series.groups
                )
            } else {
                "lowest f^N per group (1 = fresh)".to_string()
            };
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FONT, CAPTION_SIZE + 2))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(x_range.clone(), lo.max(0.0)..hi)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .x_desc("repetition")
                .x_label_formatter(&repetition_label)
                .y_desc("f^N")
                .label_style((FONT, LABEL_SIZE + 1))
                .axis_desc_style((FONT, LABEL_SIZE + 1))
                .light_line_style(GRID_COLOUR.mix(0.5))
                .bold_line_style(GRID_COLOUR)
                .draw()
                .map_err(plot_error)?;
            for (k, (group, s)) in series.lowest_fn.iter().enumerate() {
                let colour = PALETTE[k % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(s.clone(), colour.stroke_width(2)))
                    .map_err(plot_error)?
                    .label(group.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .label_font((FONT, LABEL_SIZE + 1))
                .draw()
                .map_err(plot_error)?;
        }
        Ok(())
    })
}

/// Whole repetition numbers only (the axis's other ticks stay unlabelled).
fn repetition_label(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round())
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_known_keys_and_skips_the_rest() {
        let text = r#"{"repetitions": [
            {"repetition": 1, "peak_height": 1.10, "max_k": 0.001, "lowest_fn": {"vasti_r": 0.9, "glut_med_l": 0.95}},
            {"repetition": 2, "peak_height_m": 1.05, "final_max_k": null, "lowest_fn": {"vasti_r": 0.8}},
            {"peak_height": "high", "lowest_normalized_force": [{"group": "glut_med_l", "value": 0.85}]},
            7
        ], "unknown": true}"#;
        let s = parse(text, "f.json").expect("parse");
        assert_eq!(s.repetitions, 4);
        assert_eq!(s.peak_height, vec![(1.0, 1.10), (2.0, 1.05)]);
        assert_eq!(s.max_k, vec![(1.0, 0.001)]);
        assert!(s.objective.is_empty());
        assert_eq!(
            s.lowest_fn[0],
            ("glut_med_l".to_string(), vec![(1.0, 0.95), (3.0, 0.85)])
        );
        assert_eq!(s.lowest_fn[1], ("vasti_r".to_string(), vec![(1.0, 0.9), (2.0, 0.8)]));
        assert_eq!(s.panels(), 3);
    }

    #[test]
    fn reads_what_sinew_fatigue_writes_and_keeps_the_most_fatigued_groups() {
        let groups = |values: &[f64]| {
            let items: Vec<String> = values
                .iter()
                .enumerate()
                .map(|(g, v)| format!(r#"{{"group": "g{g}", "lowest": {v}, "muscle": "m{g}"}}"#))
                .collect();
            format!("[{}]", items.join(","))
        };
        let a = groups(&[1.0, 0.99, 1.0, 0.97, 0.995, 1.0, 0.98, 0.999]);
        let b = groups(&[1.0, 0.98, 1.0, 0.95, 0.99, 1.0, 0.97, 0.998]);
        let text = format!(
            r#"{{"command": "fatigue", "repetitions": [
                {{"repetition": 1, "peak_height": 0.82, "group_fatigue": {a}, "lowest_fatigue": 0.97}},
                {{"repetition": 2, "peak_height": 0.81, "group_fatigue": {b}, "lowest_fatigue": 0.95}}
            ]}}"#
        );
        let s = parse(&text, "report.json").expect("parse");
        assert_eq!(s.groups, 8);
        let names: Vec<&str> = s.lowest_fn.iter().map(|(g, _)| g.as_str()).collect();
        assert_eq!(names, ["g3", "g6", "g1", "g4", "g7", "g0"]);
        assert_eq!(s.lowest_fn[0].1, vec![(1.0, 0.97), (2.0, 0.95)]);
    }

    #[test]
    fn reports_without_the_series_are_errors_naming_the_file() {
        for text in [
            "[1, 2",
            r#"{"x": 1}"#,
            r#"{"repetitions": 3}"#,
            r#"{"repetitions": [{"a": 1}]}"#,
        ] {
            let e = parse(text, "bad.json").expect_err(text);
            assert!(e.starts_with("bad.json: "), "{e}");
        }
        // A bare array of repetitions is read too.
        assert_eq!(
            parse(r#"[{"max_k": 2.0}]"#, "a.json").expect("array").max_k,
            vec![(1.0, 2.0)]
        );
    }
}
