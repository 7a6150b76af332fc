//! Worlds as YAML: a floor area, walls (polylines with a thickness), convex blocks and cylinders,
//! each extruded between a bottom and a top height and given a named material; a ceiling
//! (indoor) or a sky (outdoor). Validated on load, so a typo is an error naming the element.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::material::Material;

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a valid world file: {source}")]
    Yaml { path: String, source: serde_yaml::Error },
    #[error("world '{world}': {what}")]
    Invalid { world: String, what: String },
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WorldKind {
    Indoor,
    Outdoor,
}

impl WorldKind {
    pub fn as_str(self) -> &'static str {
        match self {
            WorldKind::Indoor => "indoor",
            WorldKind::Outdoor => "outdoor",
        }
    }
}

/// Axis-aligned floor area in metres; the robot and every element must lie inside it.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub min: [f32; 2],
    pub max: [f32; 2],
}

impl Bounds {
    pub fn width(&self) -> f32 {
        self.max[0] - self.min[0]
    }
    pub fn height(&self) -> f32 {
        self.max[1] - self.min[1]
    }
    pub fn contains(&self, p: [f32; 2]) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Surface {
    pub material: String,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Ceiling {
    pub height: f32,
    pub material: String,
}

/// Sky colours (linear RGB 0..1) from the horizon up to the zenith.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sky {
    pub horizon: [f32; 3],
    pub zenith: [f32; 3],
}

/// A floor patch with its own material (a street, a sidewalk, a rug); later ones paint over
/// earlier ones. It has no height and does not block the robot.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FloorRegion {
    pub polygon: Vec<[f32; 2]>,
    pub material: String,
}

/// A wall: a polyline swept to `thickness`, from `bottom` up to `height`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub points: Vec<[f32; 2]>,
    #[serde(default = "default_wall_thickness")]
    pub thickness: f32,
    pub height: f32,
    #[serde(default)]
    pub bottom: f32,
    pub material: String,
}

fn default_wall_thickness() -> f32 {
    0.15
}

/// A block (furniture, a building, a box): a convex polygon extruded from `bottom` to `height`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Block {
    pub polygon: Vec<[f32; 2]>,
    pub height: f32,
    #[serde(default)]
    pub bottom: f32,
    pub material: String,
    /// Added by obstacle injection (not part of the mapped world).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub injected: bool,
}

/// A pole, a tree trunk, a bin.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    pub center: [f32; 2],
    pub radius: f32,
    pub height: f32,
    #[serde(default)]
    pub bottom: f32,
    pub material: String,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub injected: bool,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct World {
    pub name: String,
    pub kind: WorldKind,
    pub bounds: Bounds,
    pub materials: BTreeMap<String, Material>,
    pub floor: Surface,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ceiling: Option<Ceiling>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sky: Option<Sky>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub floor_regions: Vec<FloorRegion>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub walls: Vec<Wall>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub blocks: Vec<Block>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cylinders: Vec<Cylinder>,
}

impl World {
    pub fn load(path: impl AsRef<Path>) -> Result<World, WorldError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| WorldError::Io { path: path.display().to_string(), source })?;
        World::from_yaml(&text, &path.display().to_string())
    }

    /// Parse and validate; `origin` names the text in errors (a path).
    pub fn from_yaml(text: &str, origin: &str) -> Result<World, WorldError> {
        let world: World =
            serde_yaml::from_str(text).map_err(|source| WorldError::Yaml { path: origin.to_string(), source })?;
        world.validate()?;
        Ok(world)
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).unwrap_or_default()
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), WorldError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_yaml())
            .map_err(|source| WorldError::Io { path: path.display().to_string(), source })
    }

    /// Tallest element or the ceiling: nothing a ray meets lies above this.
    pub fn max_height(&self) -> f32 {
        let tops = self
            .walls
            .iter()
            .map(|w| w.height)
            .chain(self.blocks.iter().map(|b| b.height))
            .chain(self.cylinders.iter().map(|c| c.height));
        tops.fold(self.ceiling.as_ref().map_or(0.0, |c| c.height), f32::max)
    }

    pub fn validate(&self) -> Result<(), WorldError> {
        let bad = |what: String| Err(WorldError::Invalid { world: self.name.clone(), what });
        let b = &self.bounds;
        if !(b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()) && b.max[0] > b.min[0] && b.max[1] > b.min[1]) {
            return bad(format!("bounds {:?}..{:?} must be finite with max > min", b.min, b.max));
        }
        if b.width() > 2000.0 || b.height() > 2000.0 {
            return bad("bounds larger than 2 km; use metres".into());
        }
        for (name, m) in &self.materials {
            m.validate().map_err(|e| WorldError::Invalid {
                world: self.name.clone(),
                what: format!("material '{name}': {e}"),
            })?;
        }
        let material = |what: &str, name: &str| -> Result<(), WorldError> {
            if self.materials.contains_key(name) {
                Ok(())
            } else {
                Err(WorldError::Invalid {
                    world: self.name.clone(),
                    what: format!("{what} uses material '{name}', which is not in `materials`"),
                })
            }
        };
        material("floor", &self.floor.material)?;
        match (&self.ceiling, &self.sky) {
            (Some(c), None) => {
                material("ceiling", &c.material)?;
                if !(c.height.is_finite() && c.height > 0.5) {
                    return bad(format!("ceiling height {} must be above 0.5 m", c.height));
                }
            }
            (None, Some(s)) => {
                if !s.horizon.iter().chain(s.zenith.iter()).all(|v| (0.0..=1.0).contains(v)) {
                    return bad("sky colours must be in 0..1".into());
                }
            }
            _ => return bad("exactly one of `ceiling` (indoor) or `sky` (outdoor) is required".into()),
        }
        let inside = |what: &str, p: [f32; 2]| -> Result<(), WorldError> {
            if p.iter().all(|v| v.is_finite()) && b.contains(p) {
                Ok(())
            } else {
                Err(WorldError::Invalid {
                    world: self.name.clone(),
                    what: format!("{what}: point {p:?} is outside bounds"),
                })
            }
        };
        let heights = |what: &str, bottom: f32, height: f32| -> Result<(), WorldError> {
            if bottom.is_finite() && height.is_finite() && bottom >= 0.0 && height > bottom && height < 500.0 {
                Ok(())
            } else {
                Err(WorldError::Invalid {
                    world: self.name.clone(),
                    what: format!("{what}: needs 0 <= bottom < height (got bottom {bottom}, height {height})"),
                })
            }
        };
        for (i, r) in self.floor_regions.iter().enumerate() {
            let what = format!("floor_regions[{i}]");
            material(&what, &r.material)?;
            if r.polygon.len() < 3 {
                return bad(format!("{what}: a polygon needs at least 3 points"));
            }
            for p in &r.polygon {
                inside(&what, *p)?;
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            let what = format!("walls[{i}]");
            material(&what, &w.material)?;
            heights(&what, w.bottom, w.height)?;
            if w.points.len() < 2 {
                return bad(format!("{what}: a wall needs at least 2 points"));
            }
            if !(w.thickness.is_finite() && w.thickness >= 0.01) {
                return bad(format!("{what}: thickness {} must be at least 0.01 m", w.thickness));
            }
            for p in &w.points {
                inside(&what, *p)?;
            }
            if w.points.windows(2).any(|s| dist(s[0], s[1]) < 1e-3) {
                return bad(format!("{what}: two consecutive points coincide"));
            }
        }
        for (i, blk) in self.blocks.iter().enumerate() {
            let what = format!("blocks[{i}]");
            material(&what, &blk.material)?;
            heights(&what, blk.bottom, blk.height)?;
            for p in &blk.polygon {
                inside(&what, *p)?;
            }
            if let Err(e) = check_convex(&blk.polygon) {
                return bad(format!("{what}: {e}"));
            }
        }
        for (i, c) in self.cylinders.iter().enumerate() {
            let what = format!("cylinders[{i}]");
            material(&what, &c.material)?;
            heights(&what, c.bottom, c.height)?;
            inside(&what, c.center)?;
            if !(c.radius.is_finite() && c.radius >= 0.01) {
                return bad(format!("{what}: radius {} must be at least 0.01 m", c.radius));
            }
        }
        Ok(())
    }
}

pub(crate) fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Blocks must be convex (split an L-shaped block into two): the renderer and the collision
/// shapes rely on it. Either winding is accepted.
fn check_convex(poly: &[[f32; 2]]) -> Result<(), String> {
    if poly.len() < 3 {
        return Err("a polygon needs at least 3 points".into());
    }
    let n = poly.len();
    let mut sign = 0.0f32;
    let mut area = 0.0f32;
    for i in 0..n {
        let (a, b, c) = (poly[i], poly[(i + 1) % n], poly[(i + 2) % n]);
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        area += a[0] * b[1] - b[0] * a[1];
        if cross.abs() < 1e-6 {
            continue;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return Err("polygon is not convex; split it into convex blocks".into());
        }
    }
    if area.abs() * 0.5 < 1e-4 {
        return Err("polygon has no area".into());
    }
    Ok(())
}

/// Counter-clockwise copy of a convex polygon.
pub(crate) fn ccw(poly: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let n = poly.len();
    let area: f32 = (0..n).map(|i| poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1]).sum();
    let mut out = poly.to_vec();
    if area < 0.0 {
        out.reverse();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name: t
kind: indoor
bounds: {min: [0, 0], max: [10, 10]}
materials:
  plaster: {kind: plaster, color: [0.8, 0.8, 0.8]}
floor: {material: plaster}
ceiling: {height: 2.5, material: plaster}
walls:
  - {points: [[1, 1], [9, 1]], height: 2.5, material: plaster}
blocks:
  - {polygon: [[4, 4], [5, 4], [5, 5], [4, 5]], height: 0.5, material: plaster}
"#;

    #[test]
    fn a_minimal_world_loads_and_round_trips() {
        let w = World::from_yaml(MINIMAL, "mem").unwrap();
        assert_eq!(w.walls[0].thickness, 0.15);
        let again = World::from_yaml(&w.to_yaml(), "again").unwrap();
        assert_eq!(w, again);
    }

    #[test]
    fn errors_name_the_element() {
        let e = World::from_yaml(&MINIMAL.replace("material: plaster}\nblocks", "material: wood}\nblocks"), "m")
            .unwrap_err()
            .to_string();
        assert!(e.contains("walls[0]") && e.contains("'wood'"), "{e}");
        let e =
            World::from_yaml(&MINIMAL.replace("[5, 5], [4, 5]", "[4.5, 4.2], [4, 5]"), "m").unwrap_err().to_string();
        assert!(e.contains("blocks[0]") && e.contains("not convex"), "{e}");
        let e = World::from_yaml(&MINIMAL.replace("[9, 1]", "[19, 1]"), "m").unwrap_err().to_string();
        assert!(e.contains("outside bounds"), "{e}");
        let e = World::from_yaml(&MINIMAL.replace("height: 0.5", "height: -1"), "m").unwrap_err().to_string();
        assert!(e.contains("bottom < height"), "{e}");
        let e = World::from_yaml(&MINIMAL.replace("kind: indoor", "kind: indoor\ncolour: red"), "m").unwrap_err();
        assert!(matches!(e, WorldError::Yaml { .. }), "{e}");
        let e = World::from_yaml(&MINIMAL.replace("ceiling: {height: 2.5, material: plaster}", ""), "m")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ceiling"), "{e}");
    }
}
