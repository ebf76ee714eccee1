//! Agent colours by id: a hue wheel in OKLCH (a perceptually uniform colour space), hues
//! evenly spaced over the team and two alternating lightness levels, so that neighbouring ids
//! differ in hue and lightness and no colour is pale on a white page (every one has at least
//! 3:1 contrast against white, the WCAG level for graphics). The same id has the same colour
//! in every figure of a run.

use plotters::style::RGBColor;

/// Lightness of even and odd ids (OKLab L, 0 black to 1 white).
const LIGHTNESS: [f64; 2] = [0.50, 0.63];
/// Chroma: strong but inside the sRGB gamut for most hues (the rest are clipped).
const CHROMA: f64 = 0.15;
/// Hue of agent 1, in degrees (a red, as the paths' first colour was).
const FIRST_HUE: f64 = 20.0;

/// The colour of agent `i` (0-based) of `n`.
pub fn agent_rgb(i: usize, n: usize) -> RGBColor {
    let hue = FIRST_HUE + 360.0 * i as f64 / n.max(1) as f64;
    let [r, g, b] = oklch_to_srgb(LIGHTNESS[i % 2], CHROMA, hue);
    RGBColor(r, g, b)
}

/// OKLCH (L, C, hue in degrees) to 8-bit sRGB, clipped to the gamut (Ottosson's OKLab matrices).
fn oklch_to_srgb(l: f64, c: f64, hue: f64) -> [u8; 3] {
    let (a, b) = (c * hue.to_radians().cos(), c * hue.to_radians().sin());
    let l_ = l + 0.396_337_777_4 * a + 0.215_803_757_3 * b;
    let m_ = l - 0.105_561_345_8 * a - 0.063_854_172_8 * b;
    let s_ = l - 0.089_484_177_5 * a - 1.291_485_548_0 * b;
    let (l3, m3, s3) = (l_.powi(3), m_.powi(3), s_.powi(3));
    let linear = [
        4.076_741_662_1 * l3 - 3.307_711_591_3 * m3 + 0.230_969_929_2 * s3,
        -1.268_438_004_6 * l3 + 2.609_757_401_1 * m3 - 0.341_319_396_5 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_614_7 * m3 + 1.707_614_701_0 * s3,
    ];
    linear.map(|v| (255.0 * gamma(v.clamp(0.0, 1.0))).round() as u8)
}

/// sRGB transfer function of a linear value in [0, 1].
fn gamma(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// WCAG relative luminance of an 8-bit sRGB colour.
pub fn luminance(c: RGBColor) -> f64 {
    let lin = |u: u8| {
        let v = f64::from(u) / 255.0;
        if v <= 0.040_45 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    0.2126 * lin(c.0) + 0.7152 * lin(c.1) + 0.0722 * lin(c.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contrast_with_white(c: RGBColor) -> f64 {
        1.05 / (luminance(c) + 0.05)
    }

    #[test]
    fn no_colour_is_pale_on_white() {
        for n in [1, 2, 6, 12, 50, 200] {
            for i in 0..n {
                let c = agent_rgb(i, n);
                let k = contrast_with_white(c);
                assert!(k >= 3.0, "agent {i} of {n}: {c:?} contrast {k:.2}");
            }
        }
    }

    /// Neighbouring ids, and every pair of a small team, are told apart.
    #[test]
    fn neighbouring_ids_are_distinguishable() {
        let distance = |a: RGBColor, b: RGBColor| {
            let d = |x: u8, y: u8| (f64::from(x) - f64::from(y)).powi(2);
            (d(a.0, b.0) + d(a.1, b.1) + d(a.2, b.2)).sqrt()
        };
        for n in [6, 50] {
            for i in 0..n {
                let (a, b) = (agent_rgb(i, n), agent_rgb((i + 1) % n, n));
                assert!(distance(a, b) > 25.0, "{i}, {} of {n}: {a:?} {b:?}", i + 1);
            }
        }
        for i in 0..6 {
            for j in i + 1..6 {
                let (a, b) = (agent_rgb(i, 6), agent_rgb(j, 6));
                assert!(distance(a, b) > 60.0, "{i}, {j}: {a:?} {b:?}");
            }
        }
    }

    #[test]
    fn oklch_matches_known_colours() {
        // L = 1 and L = 0 without chroma: white and black; the sRGB red's OKLCH.
        assert_eq!(oklch_to_srgb(1.0, 0.0, 0.0), [255, 255, 255]);
        assert_eq!(oklch_to_srgb(0.0, 0.0, 0.0), [0, 0, 0]);
        let red = oklch_to_srgb(0.627_955, 0.257_683, 29.233_885);
        assert!(red[0] >= 254 && red[1] <= 2 && red[2] <= 2, "{red:?}");
    }
}
