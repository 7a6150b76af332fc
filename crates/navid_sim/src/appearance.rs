//! How a world looks in one episode: lighting and material colours, either nominal or drawn
//! from a seed (domain randomisation), so that models trained on some worlds transfer to others.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::material::Material;
use crate::scene::SceneGeometry;
use crate::world::{Sky, WorldKind};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Light reaching every surface, 0..1.
    pub ambient: f32,
    /// Unit vector towards the main light (the sun, or the ceiling lights indoors).
    pub toward_light: [f32; 3],
    pub intensity: f32,
    /// Colour of the light (white is [1, 1, 1]).
    pub tint: [f32; 3],
    /// Distance (m) at which haze hides half of a surface's own colour (outdoors), 0 = none.
    pub haze_half_m: f32,
}

impl Lighting {
    pub fn nominal(kind: WorldKind) -> Lighting {
        match kind {
            WorldKind::Indoor => Lighting {
                ambient: 0.55,
                toward_light: normalise([0.2, 0.3, 0.93]),
                intensity: 0.5,
                tint: [1.0, 0.98, 0.94],
                haze_half_m: 0.0,
            },
            WorldKind::Outdoor => Lighting {
                ambient: 0.45,
                toward_light: normalise([0.5, 0.35, 0.8]),
                intensity: 0.65,
                tint: [1.0, 0.97, 0.9],
                haze_half_m: 120.0,
            },
        }
    }
}

/// Strength of the per-episode randomisation (0 turns one part off).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Randomisation {
    /// Relative spread of each material's brightness.
    pub brightness: f32,
    /// Spread of each colour channel, relative.
    pub colour: f32,
    /// Relative spread of texture scale.
    pub texture_scale: f32,
    /// Spread of ambient light and light intensity, relative.
    pub light: f32,
    /// Chance of swapping a material's pattern for another one.
    pub pattern_swap: f32,
}

impl Default for Randomisation {
    fn default() -> Self {
        Randomisation { brightness: 0.25, colour: 0.15, texture_scale: 0.3, light: 0.3, pattern_swap: 0.1 }
    }
}

impl Randomisation {
    pub const OFF: Randomisation =
        Randomisation { brightness: 0.0, colour: 0.0, texture_scale: 0.0, light: 0.0, pattern_swap: 0.0 };
}

#[derive(Clone, Debug, PartialEq)]
pub struct Appearance {
    pub lighting: Lighting,
    pub sky: Sky,
    /// One entry per world material, in the geometry's material order.
    pub materials: Vec<Material>,
}

impl Appearance {
    pub fn nominal(geometry: &SceneGeometry) -> Appearance {
        Appearance {
            lighting: Lighting::nominal(geometry.kind()),
            sky: geometry.sky,
            materials: geometry.nominal_materials(),
        }
    }

    /// A seeded variation of the nominal look.
    pub fn randomised(geometry: &SceneGeometry, r: &Randomisation, seed: u64) -> Appearance {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA11E_A2A9_C0DE_0001);
        let mut a = Appearance::nominal(geometry);
        let spread = |s: f32, rng: &mut ChaCha8Rng| 1.0 + if s > 0.0 { rng.random_range(-s..=s) } else { 0.0 };
        for m in &mut a.materials {
            let b = spread(r.brightness, &mut rng);
            for c in &mut m.color {
                *c = (*c * b * spread(r.colour, &mut rng)).clamp(0.0, 1.0);
            }
            if let Some(c2) = &mut m.color2 {
                for c in c2 {
                    *c = (*c * b * spread(r.colour, &mut rng)).clamp(0.0, 1.0);
                }
            }
            m.scale = (m.scale * spread(r.texture_scale, &mut rng)).clamp(0.01, 100.0);
            m.seed = rng.random();
            if r.pattern_swap > 0.0 && rng.random::<f32>() < r.pattern_swap {
                m.kind = crate::material::Pattern::ALL[rng.random_range(1..crate::material::Pattern::ALL.len())];
            }
        }
        let l = &mut a.lighting;
        l.ambient = (l.ambient * spread(r.light, &mut rng)).clamp(0.15, 0.9);
        l.intensity = (l.intensity * spread(r.light, &mut rng)).clamp(0.1, 1.0);
        let azimuth: f32 = rng.random_range(0.0..std::f32::consts::TAU);
        let elevation: f32 = match geometry.kind() {
            WorldKind::Indoor => rng.random_range(1.1..1.5),
            WorldKind::Outdoor => rng.random_range(0.35..1.3),
        };
        l.toward_light = [elevation.cos() * azimuth.cos(), elevation.cos() * azimuth.sin(), elevation.sin()];
        let warm = spread(r.light * 0.3, &mut rng);
        l.tint = [warm.min(1.1), 1.0, (2.0 - warm).min(1.1)];
        for c in a.sky.horizon.iter_mut().chain(a.sky.zenith.iter_mut()) {
            *c = (*c * spread(r.colour, &mut rng)).clamp(0.0, 1.0);
        }
        a
    }
}

pub(crate) fn normalise(v: [f32; 3]) -> [f32; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-9);
    [v[0] / n, v[1] / n, v[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::generate;

    #[test]
    fn randomisation_is_seeded_and_off_means_nominal_colours() {
        let g = SceneGeometry::new(&generate(WorldKind::Outdoor, 2, "o"));
        let r = Randomisation::default();
        let (a, b, c) =
            (Appearance::randomised(&g, &r, 1), Appearance::randomised(&g, &r, 1), Appearance::randomised(&g, &r, 2));
        assert_eq!(a, b);
        assert_ne!(a.materials, c.materials);
        assert_ne!(a.lighting, c.lighting);
        let off = Appearance::randomised(&g, &Randomisation::OFF, 5);
        let nominal = Appearance::nominal(&g);
        for (x, y) in off.materials.iter().zip(&nominal.materials) {
            assert_eq!((x.kind, x.color, x.scale), (y.kind, y.color, y.scale));
        }
        for m in &a.materials {
            assert!(m.validate().is_ok(), "{m:?}");
        }
    }
}
