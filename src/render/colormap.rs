//! Colours, computed in linear light (the render target is sRGB: the GPU encodes on write).
//!
//! - Orientation: a cyclic map over θ mod π (θ and θ + π are the same ellipse), perceptually even
//!   by construction: the OKLCH hue wheel at constant lightness and constant chroma (the largest
//!   chroma that stays inside sRGB at every hue), hue = 2θ.
//! - Contact number: eight steps of viridis (0, 1, …, 6, 7 or more), a perceptually uniform
//!   sequential palette.

/// A linear-light RGBA colour.
pub type Linear = [f32; 4];

/// sRGB-encoded component (0–1) to linear light.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// Linear light (0–1) to an sRGB-encoded component.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// An sRGB hex colour (0xRRGGBB) in linear light.
pub fn hex(rgb: u32) -> Linear {
    let ch = |s: u32| srgb_to_linear(((rgb >> s) & 0xff) as f32 / 255.0);
    [ch(16), ch(8), ch(0), 1.0]
}

/// OKLCH (lightness, chroma, hue in radians) to linear sRGB (unclamped).
pub fn oklch_to_linear(l: f32, c: f32, h: f32) -> [f32; 3] {
    let (a, b) = (c * h.cos(), c * h.sin());
    let l_ = l + 0.396_337_78 * a + 0.215_803_76 * b;
    let m_ = l - 0.105_561_346 * a - 0.063_854_17 * b;
    let s_ = l - 0.089_484_18 * a - 1.291_485_5 * b;
    let (l3, m3, s3) = (l_ * l_ * l_, m_ * m_ * m_, s_ * s_ * s_);
    [
        4.076_741_7 * l3 - 3.307_711_6 * m3 + 0.230_969_94 * s3,
        -1.268_438 * l3 + 2.609_757_4 * m3 - 0.341_319_38 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_6 * m3 + 1.707_614_7 * s3,
    ]
}

/// Lightness of the orientation wheel.
pub const WHEEL_LIGHTNESS: f32 = 0.74;

fn in_gamut(rgb: [f32; 3]) -> bool {
    rgb.iter().all(|&v| (-1e-4..=1.0 + 1e-4).contains(&v))
}

/// The largest chroma in gamut at every hue for lightness l.
pub fn max_even_chroma(l: f32) -> f32 {
    let mut c_max = f32::MAX;
    for k in 0..360 {
        let h = (k as f32).to_radians();
        let (mut lo, mut hi) = (0.0f32, 0.4f32);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if in_gamut(oklch_to_linear(l, mid, h)) { lo = mid } else { hi = mid }
        }
        c_max = c_max.min(lo);
    }
    c_max
}

/// The orientation colour map: a table of `n` colours over θ ∈ [0, π).
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationMap {
    table: Vec<Linear>,
}

impl OrientationMap {
    /// A 256-entry wheel.
    pub fn new() -> Self {
        let n = 256;
        let chroma = 0.98 * max_even_chroma(WHEEL_LIGHTNESS);
        let table = (0..n)
            .map(|k| {
                let hue = std::f32::consts::TAU * k as f32 / n as f32;
                let [r, g, b] = oklch_to_linear(WHEEL_LIGHTNESS, chroma, hue);
                [r.clamp(0.0, 1.0), g.clamp(0.0, 1.0), b.clamp(0.0, 1.0), 1.0]
            })
            .collect();
        OrientationMap { table }
    }

    /// Colour of an ellipse whose major axis points along (cos θ, sin θ): hue 2θ.
    pub fn colour(&self, cos: f32, sin: f32) -> Linear {
        // 2θ from the direction without trigonometry of θ: (cos 2θ, sin 2θ) = (c² − s², 2cs).
        let two_theta = (2.0 * cos * sin).atan2(cos * cos - sin * sin);
        let t = two_theta.rem_euclid(std::f32::consts::TAU) / std::f32::consts::TAU;
        let k = ((t * self.table.len() as f32) as usize).min(self.table.len() - 1);
        self.table[k]
    }

    /// Colour at angle θ (radians).
    pub fn at_angle(&self, theta: f32) -> Linear {
        self.colour(theta.cos(), theta.sin())
    }
}

impl Default for OrientationMap {
    fn default() -> Self {
        Self::new()
    }
}

/// Viridis at eight steps (sRGB), for 0, 1, …, 6 and 7+ contacts.
pub const CONTACT_PALETTE_SRGB: [u32; 8] =
    [0x440154, 0x46327e, 0x365c8d, 0x277f8e, 0x1fa187, 0x4ac16d, 0xa0da39, 0xfde725];

/// Colour for a contact count.
pub fn contact_colour(contacts: u8) -> Linear {
    hex(CONTACT_PALETTE_SRGB[(contacts as usize).min(CONTACT_PALETTE_SRGB.len() - 1)])
}

/// Wall particles: neutral grey.
pub const WALL_SRGB: u32 = 0x9a9a9a;
/// Particles when colouring is off.
pub const PLAIN_SRGB: u32 = 0xc8c8d0;
/// Background.
pub const BACKGROUND_SRGB: u32 = 0xfafafa;
/// Force-network lines.
pub const FORCE_SRGB: u32 = 0x202020;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for v in [0.0f32, 0.02, 0.2, 0.5, 0.9, 1.0] {
            assert!((linear_to_srgb(srgb_to_linear(v)) - v).abs() < 1e-5);
        }
    }

    #[test]
    fn orientation_map_is_cyclic_in_pi_and_even() {
        let map = OrientationMap::new();
        for k in 0..36 {
            let t = k as f32 * 0.1;
            assert_eq!(map.at_angle(t), map.at_angle(t + std::f32::consts::PI));
        }
        // Constant OKLab lightness: all entries have (nearly) the same luminance in OKLab terms;
        // check their linear luminance Y stays within a narrow band.
        let ys: Vec<f32> =
            map.table.iter().map(|c| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]).collect();
        let (lo, hi) = ys.iter().fold((f32::MAX, f32::MIN), |(l, h), &y| (l.min(y), h.max(y)));
        assert!(hi - lo < 0.12, "luminance varies {lo}..{hi}");
        // Distinct hues around the wheel.
        assert_ne!(map.at_angle(0.0), map.at_angle(std::f32::consts::FRAC_PI_2));
    }
}
