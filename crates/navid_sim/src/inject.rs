//! Obstacle injection for the Obstacle task: new boxes and cylinders on or beside a route, away
//! from its start and goal and from existing solids. They are marked `injected`, so maps and
//! pictures can tell them from the mapped world.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::planner::path_length;
use crate::scene::SceneGeometry;
use crate::world::{Block, Cylinder, World};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InjectionConfig {
    pub count: usize,
    /// No obstacle closer than this to the start or the goal (m).
    pub keep_clear_m: f64,
    /// Largest sideways offset from the route (m).
    pub max_offset_m: f64,
    pub min_size_m: f64,
    pub max_size_m: f64,
    /// Free space kept between a new obstacle and every existing solid (m), so it never closes a
    /// doorway or a corridor: the route stays passable around it.
    pub min_passage_m: f64,
}

impl Default for InjectionConfig {
    fn default() -> Self {
        InjectionConfig {
            count: 3,
            keep_clear_m: 1.5,
            max_offset_m: 0.4,
            min_size_m: 0.3,
            max_size_m: 0.6,
            min_passage_m: 0.8,
        }
    }
}

/// A copy of `world` with up to `config.count` new obstacles along `route`; fewer when the
/// route has no room for them. The material is added to the world if missing.
pub fn inject_obstacles(world: &World, route: &[[f64; 2]], config: &InjectionConfig, seed: u64) -> World {
    let mut out = world.clone();
    let material = "injected_obstacle".to_string();
    out.materials.entry(material.clone()).or_insert_with(|| {
        let mut m = crate::material::Material::new(crate::material::Pattern::Noise, [0.75, 0.35, 0.1]);
        m.scale = 0.1;
        m
    });
    let total = path_length(route);
    if route.len() < 2 || total <= 2.0 * config.keep_clear_m {
        return out;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1_0B57_AC1E);
    let (start, goal) = (route[0], route[route.len() - 1]);
    let mut placed: Vec<([f64; 2], f64)> = Vec::new();
    let scene = SceneGeometry::new(world);
    for _ in 0..config.count * 100 {
        if placed.len() >= config.count {
            break;
        }
        let s = rng.random_range(config.keep_clear_m..total - config.keep_clear_m);
        let (p, normal) = point_at(route, s);
        let offset = rng.random_range(-config.max_offset_m..=config.max_offset_m);
        let c = [p[0] + normal[0] * offset, p[1] + normal[1] * offset];
        let size = rng.random_range(config.min_size_m..=config.max_size_m);
        let r = size * 0.5;
        let far = |q: [f64; 2], d: f64| ((c[0] - q[0]).powi(2) + (c[1] - q[1]).powi(2)).sqrt() > d;
        if !far(start, config.keep_clear_m + r) || !far(goal, config.keep_clear_m + r) {
            continue;
        }
        if placed.iter().any(|(q, rq)| !far(*q, r + rq + 0.8)) {
            continue;
        }
        // The square's corners reach r·√2 from its centre.
        if (scene.clearance(c[0] as f32, c[1] as f32) as f64) < r * std::f64::consts::SQRT_2 + config.min_passage_m {
            continue;
        }
        let height = (rng.random_range(0.4..1.2f64) * 100.0).round() / 100.0;
        let c32 = [((c[0] * 100.0).round() / 100.0) as f32, ((c[1] * 100.0).round() / 100.0) as f32];
        if rng.random::<bool>() {
            out.cylinders.push(Cylinder {
                center: c32,
                radius: r as f32,
                height: height as f32,
                bottom: 0.0,
                material: material.clone(),
                injected: true,
            });
        } else {
            let h = r as f32;
            let (x, y) = (c32[0], c32[1]);
            out.blocks.push(Block {
                polygon: vec![[x - h, y - h], [x + h, y - h], [x + h, y + h], [x - h, y + h]],
                height: height as f32,
                bottom: 0.0,
                material: material.clone(),
                injected: true,
            });
        }
        placed.push((c, r));
    }
    out
}

/// Point and unit left normal at arc length `s` along a polyline.
fn point_at(route: &[[f64; 2]], s: f64) -> ([f64; 2], [f64; 2]) {
    let mut acc = 0.0;
    for seg in route.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if len > 0.0 && acc + len >= s {
            let t = (s - acc) / len;
            let d = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
            return ([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t], [-d[1], d[0]]);
        }
        acc += len;
    }
    (route[route.len() - 1], [0.0, 1.0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::generate;
    use crate::world::WorldKind;

    #[test]
    fn obstacles_land_on_the_route_but_not_at_its_ends() {
        let world = generate(WorldKind::Indoor, 2, "w");
        let config = crate::episode::EpisodeConfig {
            perturbations: crate::expert::Perturbations::NONE,
            min_goal_distance_m: 8.0,
            ..Default::default()
        };
        let ctx = crate::episode::WorldContext::new(&world, &config);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (_, _, route) = ctx.sample_task(&config, &mut rng).unwrap();
        let out = inject_obstacles(&world, &route, &InjectionConfig::default(), 9);
        out.validate().unwrap();
        let injected: Vec<[f32; 2]> = out
            .cylinders
            .iter()
            .filter(|c| c.injected)
            .map(|c| c.center)
            .chain(out.blocks.iter().filter(|b| b.injected).map(|b| b.polygon[0]))
            .collect();
        assert!(!injected.is_empty());
        let (s, g) = (route[0], route[route.len() - 1]);
        for c in &injected {
            let d = |q: [f64; 2]| ((c[0] as f64 - q[0]).powi(2) + (c[1] as f64 - q[1]).powi(2)).sqrt();
            assert!(d(s) > 1.0 && d(g) > 1.0, "{c:?}");
            let near = route.iter().map(|p| d(*p)).fold(f64::INFINITY, f64::min);
            assert!(near < 0.8, "near the route: {c:?} is {near} m away");
        }
        assert_eq!(out, inject_obstacles(&world, &route, &InjectionConfig::default(), 9), "seeded");
        // The obstacles leave a way around them: the expert still finds a route.
        let blocked = crate::episode::WorldContext::new(&out, &config);
        assert!(blocked.grid.astar(s, g, 0.45).is_some(), "the injected obstacles close the route");
    }
}
