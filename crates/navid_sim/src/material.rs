//! Procedural materials: each is a pure function from surface coordinates in metres to a linear
//! RGB albedo, so textures need no image files and can be re-coloured per episode.

use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Pattern {
    Solid,
    Bricks,
    Tiles,
    Wood,
    Plaster,
    /// Plaster with rectangular posters of random colours.
    Posters,
    Grass,
    Asphalt,
    Concrete,
    Noise,
}

impl Pattern {
    pub const ALL: [Pattern; 10] = [
        Pattern::Solid,
        Pattern::Bricks,
        Pattern::Tiles,
        Pattern::Wood,
        Pattern::Plaster,
        Pattern::Posters,
        Pattern::Grass,
        Pattern::Asphalt,
        Pattern::Concrete,
        Pattern::Noise,
    ];
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub kind: Pattern,
    /// Main colour, linear RGB 0..1.
    pub color: [f32; 3],
    /// Second colour: mortar, grout, grain, blades, speckles (defaults to a darker `color`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color2: Option<[f32; 3]>,
    /// Size of one pattern unit in metres (a brick's length, a tile's side, a plank's width).
    #[serde(default = "default_scale")]
    pub scale: f32,
    /// Amount of per-unit colour variation, 0..1.
    #[serde(default = "default_variation")]
    pub variation: f32,
    /// Seed of the pattern's random parts (poster layout, per-brick tint).
    #[serde(default)]
    pub seed: u32,
}

fn default_scale() -> f32 {
    0.25
}
fn default_variation() -> f32 {
    0.15
}

impl Material {
    pub fn new(kind: Pattern, color: [f32; 3]) -> Material {
        Material { kind, color, color2: None, scale: default_scale(), variation: default_variation(), seed: 0 }
    }

    pub fn validate(&self) -> Result<(), String> {
        let colours = self.color.iter().chain(self.color2.iter().flatten());
        if !colours.into_iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err("colours must be in 0..1".into());
        }
        if !(self.scale.is_finite() && (0.01..=100.0).contains(&self.scale)) {
            return Err(format!("scale {} must be within 0.01..100 m", self.scale));
        }
        if !(0.0..=1.0).contains(&self.variation) {
            return Err(format!("variation {} must be within 0..1", self.variation));
        }
        Ok(())
    }

    fn second(&self) -> [f32; 3] {
        self.color2.unwrap_or([self.color[0] * 0.55, self.color[1] * 0.55, self.color[2] * 0.55])
    }

    /// Albedo at surface coordinates (u, v) in metres (along a wall and up it, or x and y on a
    /// floor or a top face).
    pub fn albedo(&self, u: f32, v: f32) -> [f32; 3] {
        let s = 1.0 / self.scale;
        let (x, y) = (u * s, v * s);
        let salt = self.seed.wrapping_mul(0x9E37_79B9);
        let var = self.variation;
        match self.kind {
            Pattern::Solid => self.color,
            Pattern::Bricks => {
                // Bricks are 1 x 0.5 units, each row offset by half a brick.
                let row = (y * 2.0).floor();
                let xs = x + if row as i32 & 1 == 1 { 0.5 } else { 0.0 };
                let (fx, fy) = (xs - xs.floor(), y * 2.0 - row);
                if fx < 0.06 || fy < 0.12 {
                    self.second()
                } else {
                    let t = 1.0 + var * (hash(xs.floor() as i32, row as i32, salt) - 0.5) * 2.0;
                    scale3(self.color, t)
                }
            }
            Pattern::Tiles => {
                let (fx, fy) = (x - x.floor(), y - y.floor());
                if fx < 0.04 || fy < 0.04 {
                    self.second()
                } else {
                    let t = 1.0 + var * (hash(x.floor() as i32, y.floor() as i32, salt) - 0.5);
                    scale3(self.color, t)
                }
            }
            Pattern::Wood => {
                // Planks along u; grain is a stretched noise across each plank.
                let plank = y.floor();
                let grain = value_noise(x * 0.6 + plank * 7.3, (y - plank) * 12.0, salt);
                let joint = (y - plank) < 0.05 || (x + hash(0, plank as i32, salt) * 4.0).rem_euclid(4.0) < 0.02;
                if joint {
                    self.second()
                } else {
                    let t = 0.75 + 0.5 * grain + var * (hash(plank as i32, 1, salt) - 0.5);
                    mix(self.second(), self.color, t.clamp(0.0, 1.2))
                }
            }
            Pattern::Plaster | Pattern::Concrete => {
                let n = value_noise(x * 3.0, y * 3.0, salt) * 0.6 + value_noise(x * 11.0, y * 11.0, salt ^ 7) * 0.4;
                let seams = self.kind == Pattern::Concrete && (x.rem_euclid(6.0) < 0.03 || y.rem_euclid(6.0) < 0.03);
                if seams {
                    self.second()
                } else {
                    scale3(self.color, 1.0 + var * (n - 0.5) * 2.0)
                }
            }
            Pattern::Posters => {
                // One poster slot per 6 x 4 units cell; about half the slots hold a poster.
                let (cx, cy) = ((x / 6.0).floor(), (y / 4.0).floor());
                let (fx, fy) = (x / 6.0 - cx, y / 4.0 - cy);
                let h = hash(cx as i32, cy as i32, salt);
                if h > 0.45 && (0.2..0.8).contains(&fx) && (0.25..0.9).contains(&fy) {
                    let hue = hash(cx as i32, cy as i32, salt ^ 0x55);
                    let stripe = ((fy * 5.0).floor() as i32 & 1) as f32;
                    let c = hue_colour(hue);
                    scale3(c, 0.7 + 0.3 * stripe)
                } else {
                    let n = value_noise(x * 3.0, y * 3.0, salt);
                    scale3(self.color, 1.0 + var * (n - 0.5))
                }
            }
            Pattern::Grass => {
                let n = value_noise(x * 4.0, y * 4.0, salt) * 0.5 + value_noise(x * 17.0, y * 17.0, salt ^ 3) * 0.5;
                mix(self.second(), self.color, n)
            }
            Pattern::Asphalt | Pattern::Noise => {
                let speck = hash((x * 20.0).floor() as i32, (y * 20.0).floor() as i32, salt);
                let n = value_noise(x * 2.0, y * 2.0, salt ^ 11);
                let base = scale3(self.color, 1.0 + var * (n - 0.5) * 2.0);
                if self.kind == Pattern::Asphalt && speck > 0.93 {
                    self.second()
                } else if self.kind == Pattern::Noise {
                    mix(self.second(), base, speck)
                } else {
                    base
                }
            }
        }
    }
}

fn scale3(c: [f32; 3], t: f32) -> [f32; 3] {
    [c[0] * t, c[1] * t, c[2] * t]
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// A saturated colour from a hue in 0..1.
pub(crate) fn hue_colour(h: f32) -> [f32; 3] {
    let f = |n: f32| {
        let k = (n + h * 6.0).rem_euclid(6.0);
        1.0 - (k.min(4.0 - k).clamp(0.0, 1.0)) * 0.85
    };
    [f(5.0), f(3.0), f(1.0)]
}

/// Integer hash to 0..1 (a 32-bit mix; stable across platforms and versions).
pub(crate) fn hash(x: i32, y: i32, salt: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x27d4_eb2d) ^ (y as u32).wrapping_mul(0x1656_67b1) ^ salt;
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth value noise in 0..1.
pub(crate) fn value_noise(x: f32, y: f32, salt: u32) -> f32 {
    let (ix, iy) = (x.floor(), y.floor());
    let (fx, fy) = (x - ix, y - iy);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (i, j) = (ix as i32, iy as i32);
    let a = hash(i, j, salt);
    let b = hash(i + 1, j, salt);
    let c = hash(i, j + 1, salt);
    let d = hash(i + 1, j + 1, salt);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pattern_is_deterministic_and_in_range() {
        for kind in Pattern::ALL {
            let m = Material::new(kind, [0.6, 0.5, 0.4]);
            let mut distinct = std::collections::BTreeSet::new();
            for i in 0..200 {
                let (u, v) = (i as f32 * 0.037, i as f32 * 0.071);
                let a = m.albedo(u, v);
                assert_eq!(a, m.albedo(u, v));
                assert!(a.iter().all(|c| c.is_finite() && *c >= 0.0 && *c <= 1.5), "{kind:?} {a:?}");
                distinct.insert((a[0] * 1000.0) as i32);
            }
            if kind != Pattern::Solid {
                assert!(distinct.len() > 3, "{kind:?} shows a pattern");
            }
        }
    }

    #[test]
    fn validation_rejects_bad_parameters() {
        let mut m = Material::new(Pattern::Bricks, [0.5, 0.5, 0.5]);
        assert!(m.validate().is_ok());
        m.scale = 0.0;
        assert!(m.validate().unwrap_err().contains("scale"));
        m.scale = 0.2;
        m.color = [1.5, 0.0, 0.0];
        assert!(m.validate().unwrap_err().contains("colours"));
    }
}
