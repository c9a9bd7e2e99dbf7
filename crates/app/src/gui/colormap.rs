//! Viridis, the perceptually uniform colormap of matplotlib (Nathaniel J. Smith, Stéfan van der
//! Walt and Eric Firing, 2015; released under CC0 in <https://github.com/BIDS/colormap>,
//! `colormaps.py`, the 256-entry `_viridis_data` table, also matplotlib's `_cm_listed.py`).
//! Kept here: its entries 0, 16, 32, …, 240 and 255, interpolated linearly in between (sRGB).

/// (index into the 256-entry table, sRGB colour).
const VIRIDIS: [(f32, [f32; 3]); 17] = [
    (0.0, [0.267004, 0.004874, 0.329415]),
    (16.0, [0.282327, 0.094955, 0.417331]),
    (32.0, [0.278826, 0.175490, 0.483397]),
    (48.0, [0.258965, 0.251537, 0.524736]),
    (64.0, [0.229739, 0.322361, 0.545706]),
    (80.0, [0.199430, 0.387607, 0.554642]),
    (96.0, [0.172719, 0.448791, 0.557885]),
    (112.0, [0.149039, 0.508051, 0.557250]),
    (128.0, [0.127568, 0.566949, 0.550556]),
    (144.0, [0.120638, 0.625828, 0.533488]),
    (160.0, [0.157851, 0.683765, 0.501686]),
    (176.0, [0.246070, 0.738910, 0.452024]),
    (192.0, [0.369214, 0.788888, 0.382914]),
    (208.0, [0.515992, 0.831158, 0.294279]),
    (224.0, [0.678489, 0.863742, 0.189503]),
    (240.0, [0.845561, 0.887322, 0.099702]),
    (255.0, [0.993248, 0.906157, 0.143936]),
];

/// Viridis at `s` in [0, 1] (clamped; NaN gives the low end), as sRGB.
pub fn viridis(s: f32) -> [f32; 3] {
    let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
    let x = s * 255.0;
    for w in VIRIDIS.windows(2) {
        let ((x0, c0), (x1, c1)) = (w[0], w[1]);
        if x <= x1 {
            let t = (x - x0) / (x1 - x0);
            return [
                c0[0] + (c1[0] - c0[0]) * t,
                c0[1] + (c1[1] - c0[1]) * t,
                c0[2] + (c1[2] - c0[2]) * t,
            ];
        }
    }
    VIRIDIS[VIRIDIS.len() - 1].1
}

/// Viridis at `s` as an egui colour (for the legend).
pub fn viridis_color32(s: f32) -> eframe::egui::Color32 {
    let [r, g, b] = viridis(s);
    eframe::egui::Color32::from_rgb(
        (r * 255.0).round() as u8,
        (g * 255.0).round() as u8,
        (b * 255.0).round() as u8,
    )
}

/// sRGB component to linear (the exact piecewise curve).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// An sRGB colour to linear RGB.
pub fn linear(c: [f32; 3]) -> [f32; 3] {
    [srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_midpoint_match_matplotlib() {
        assert_eq!(viridis(0.0), [0.267004, 0.004874, 0.329415]);
        assert_eq!(viridis(1.0), [0.993248, 0.906157, 0.143936]);
        // matplotlib: viridis(128/255) = (0.127568, 0.566949, 0.550556).
        let mid = viridis(128.0 / 255.0);
        assert!((mid[1] - 0.566949).abs() < 1e-5, "{mid:?}");
        assert_eq!(viridis(f32::NAN), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        // Lightness rises monotonically (the point of a perceptual map).
        let luma = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        let mut last = -1.0;
        for i in 0..=100 {
            let l = luma(viridis(i as f32 / 100.0));
            assert!(l > last, "at {i}");
            last = l;
        }
    }
}
