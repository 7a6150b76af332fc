//! Seeded procedural worlds. Indoor: an office floor (outer walls, a corridor, rooms on both
//! sides with doors, furniture, bins). Outdoor: a town block (streets and sidewalks as floor
//! regions, buildings, poles, trees with canopies, bins, benches, a perimeter fence).

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::material::{hue_colour, Material, Pattern};
use crate::world::{Block, Bounds, Ceiling, Cylinder, FloorRegion, Sky, Surface, Wall, World, WorldKind};

pub fn generate(kind: WorldKind, seed: u64, name: &str) -> World {
    match kind {
        WorldKind::Indoor => indoor(seed, name),
        WorldKind::Outdoor => outdoor(seed, name),
    }
}

fn rng_for(kind: WorldKind, seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ kind as u64)
}

fn colour(rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> [f32; 3] {
    let base = rng.random_range(lo..hi);
    let tint = hue_colour(rng.random());
    let s = rng.random_range(0.0..0.35);
    [
        (base * (1.0 - s + s * tint[0])).clamp(0.0, 1.0),
        (base * (1.0 - s + s * tint[1])).clamp(0.0, 1.0),
        (base * (1.0 - s + s * tint[2])).clamp(0.0, 1.0),
    ]
}

fn material(rng: &mut ChaCha8Rng, kind: Pattern, lo: f32, hi: f32, scale: (f32, f32)) -> Material {
    let mut m = Material::new(kind, colour(rng, lo, hi));
    m.scale = rng.random_range(scale.0..scale.1);
    m.seed = rng.random_range(0..1_000_000);
    m
}

/// A mapped (not injected) cylinder; arguments in field order, so seeded draws keep their order.
fn cylinder(center: [f32; 2], radius: f32, height: f32, bottom: f32, material: &str) -> Cylinder {
    Cylinder { center, radius, height, bottom, material: material.to_string(), injected: false }
}

fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> Vec<[f32; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

fn overlaps(a: &[f32; 4], b: &[f32; 4], margin: f32) -> bool {
    a[0] < b[2] + margin && b[0] < a[2] + margin && a[1] < b[3] + margin && b[1] < a[3] + margin
}

fn round2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

/// The narrowest indoor room: a door (at most 1.6 m) with 0.6 m of wall on each side.
const MIN_ROOM_WIDTH_M: f32 = 3.0;

fn indoor(seed: u64, name: &str) -> World {
    let mut rng = rng_for(WorldKind::Indoor, seed);
    let width = round2(rng.random_range(30.0..44.0));
    let depth = round2(rng.random_range(18.0..26.0));
    let height = round2(rng.random_range(2.6..3.1));
    let mut materials = BTreeMap::new();
    let wall_kinds = [Pattern::Plaster, Pattern::Posters, Pattern::Bricks, Pattern::Concrete];
    for i in 0..3 {
        let k = wall_kinds[rng.random_range(0..wall_kinds.len())];
        let scale = if k == Pattern::Bricks { (0.2, 0.3) } else { (0.15, 0.4) };
        materials.insert(format!("wall_{i}"), material(&mut rng, k, 0.45, 0.9, scale));
    }
    let floor_kinds = [Pattern::Tiles, Pattern::Wood, Pattern::Concrete, Pattern::Noise];
    let floor_kind = floor_kinds[rng.random_range(0..floor_kinds.len())];
    materials.insert("floor".into(), material(&mut rng, floor_kind, 0.3, 0.75, (0.3, 0.6)));
    materials.insert("ceiling".into(), material(&mut rng, Pattern::Tiles, 0.75, 0.95, (0.5, 0.7)));
    let furniture_kinds = [Pattern::Wood, Pattern::Solid, Pattern::Noise, Pattern::Concrete];
    for i in 0..3 {
        let k = furniture_kinds[rng.random_range(0..furniture_kinds.len())];
        materials.insert(format!("furniture_{i}"), material(&mut rng, k, 0.2, 0.8, (0.1, 0.3)));
    }
    materials.insert("bin".into(), material(&mut rng, Pattern::Solid, 0.2, 0.7, (0.2, 0.3)));

    let wall = |points: Vec<[f32; 2]>, m: usize| Wall {
        points,
        thickness: 0.15,
        height,
        bottom: 0.0,
        material: format!("wall_{m}"),
    };
    let mut walls = vec![wall(vec![[0.0, 0.0], [width, 0.0], [width, depth], [0.0, depth], [0.0, 0.0]], 0)];
    let corridor_w = round2(rng.random_range(1.8..2.6));
    let yc = round2(depth * 0.5 + rng.random_range(-2.0..2.0));
    let (y_lo, y_hi) = (yc - corridor_w * 0.5, yc + corridor_w * 0.5);
    let mut blocks = Vec::new();
    let mut cylinders = Vec::new();
    // Keep-out boxes in front of doors and in the corridor, so furniture never blocks a way.
    let mut keep_out: Vec<[f32; 4]> = vec![[0.0, y_lo - 0.6, width, y_hi + 0.6]];

    for side in [0, 1] {
        // Room boundaries along x.
        let mut xs = vec![0.0f32];
        while *xs.last().unwrap_or(&0.0) < width - 9.0 {
            let last = *xs.last().unwrap_or(&0.0);
            xs.push(round2(last + rng.random_range(4.5..8.5)));
        }
        // The last step can end a few decimetres short of the far wall; a room that narrow has
        // no place for its door, so it joins the room before it.
        if xs.len() > 1 && width - xs[xs.len() - 1] < MIN_ROOM_WIDTH_M {
            xs.pop();
        }
        xs.push(width);
        let (y_wall, y_far) = if side == 0 { (y_lo, 0.0) } else { (y_hi, depth) };
        let m = 1 + side;
        for room in xs.windows(2) {
            let (x0, x1) = (room[0], room[1]);
            let open_plan = rng.random::<f32>() < 0.2;
            if open_plan {
                // A wide opening: short wall stubs at both ends only.
                walls.push(wall(vec![[x0, y_wall], [x0 + 0.8, y_wall]], m));
                walls.push(wall(vec![[x1 - 0.8, y_wall], [x1, y_wall]], m));
            } else {
                let door_w = round2(rng.random_range(1.2..1.6));
                let door_x = round2(rng.random_range(x0 + 0.6..x1 - 0.6 - door_w));
                walls.push(wall(vec![[x0, y_wall], [door_x, y_wall]], m));
                walls.push(wall(vec![[door_x + door_w, y_wall], [x1, y_wall]], m));
                let dy = if side == 0 { -1.6 } else { 1.6 };
                let (ya, yb) = (y_wall.min(y_wall + dy), y_wall.max(y_wall + dy));
                keep_out.push([door_x - 0.3, ya, door_x + door_w + 0.3, yb]);
            }
            if x1 < width {
                // Partition wall to the next room, sometimes with a connecting door.
                if rng.random::<f32>() < 0.3 {
                    let span = (y_wall - y_far).abs();
                    let door_w = 1.3;
                    let start = rng.random_range(0.5..(span - 0.5 - door_w).max(0.6));
                    let dir = if side == 0 { -1.0 } else { 1.0 };
                    let ya = y_wall + dir * start;
                    let yb = ya + dir * door_w;
                    walls.push(wall(vec![[x1, y_wall], [x1, ya]], m));
                    walls.push(wall(vec![[x1, yb], [x1, y_far]], m));
                    keep_out.push([x1 - 1.2, ya.min(yb) - 0.2, x1 + 1.2, ya.max(yb) + 0.2]);
                } else {
                    walls.push(wall(vec![[x1, y_wall], [x1, y_far]], m));
                }
            }
            // Furniture inside the room.
            let (ry0, ry1) = if side == 0 { (0.0, y_lo) } else { (y_hi, depth) };
            let mut placed: Vec<[f32; 4]> = Vec::new();
            let count = rng.random_range(1..=4);
            for _ in 0..count * 6 {
                if placed.len() >= count {
                    break;
                }
                let (w, d, h) = match rng.random_range(0..3) {
                    0 => (rng.random_range(1.2..1.8), rng.random_range(0.6..0.9), 0.75),
                    1 => (rng.random_range(0.4..1.2), rng.random_range(0.4..0.6), rng.random_range(1.2..1.95)),
                    _ => (rng.random_range(0.35..0.7), rng.random_range(0.35..0.7), rng.random_range(0.3..0.8)),
                };
                let (w, d) = if rng.random::<bool>() { (w, d) } else { (d, w) };
                let (lo_x, hi_x) = (x0 + 0.2, x1 - 0.2 - w);
                let (lo_y, hi_y) = (ry0 + 0.2, ry1 - 0.2 - d);
                if hi_x <= lo_x || hi_y <= lo_y {
                    continue;
                }
                let bx = round2(rng.random_range(lo_x..hi_x));
                let by = round2(rng.random_range(lo_y..hi_y));
                let b = [bx, by, round2(bx + w), round2(by + d)];
                if keep_out.iter().any(|k| overlaps(&b, k, 0.0)) || placed.iter().any(|p| overlaps(&b, p, 0.9)) {
                    continue;
                }
                placed.push(b);
                blocks.push(Block {
                    polygon: rect(b[0], b[1], b[2], b[3]),
                    height: round2(h),
                    bottom: 0.0,
                    material: format!("furniture_{}", rng.random_range(0..3)),
                    injected: false,
                });
            }
        }
    }
    // Bins and plants along the corridor walls.
    let mut x = rng.random_range(2.0..6.0);
    while x < width - 2.0 {
        let near_lo = rng.random::<bool>();
        let r = round2(rng.random_range(0.15..0.25));
        let y = if near_lo { y_lo + 0.1 + r } else { y_hi - 0.1 - r };
        let c = [round2(x), round2(y)];
        let clear_of_doors = keep_out[1..].iter().all(|k| !overlaps(&[c[0] - r, c[1] - r, c[0] + r, c[1] + r], k, 0.3));
        if clear_of_doors && corridor_w - 2.0 * r > 1.3 {
            cylinders.push(cylinder(c, r, round2(rng.random_range(0.5..1.1)), 0.0, "bin"));
        }
        x += rng.random_range(4.0..9.0);
    }
    World {
        name: name.to_string(),
        kind: WorldKind::Indoor,
        bounds: Bounds { min: [-0.5, -0.5], max: [width + 0.5, depth + 0.5] },
        materials,
        floor: Surface { material: "floor".into() },
        ceiling: Some(Ceiling { height, material: "ceiling".into() }),
        sky: None,
        floor_regions: Vec::new(),
        walls,
        blocks,
        cylinders,
    }
}

fn outdoor(seed: u64, name: &str) -> World {
    let mut rng = rng_for(WorldKind::Outdoor, seed);
    let width = round2(rng.random_range(50.0..75.0));
    let depth = round2(rng.random_range(50.0..75.0));
    let mut materials = BTreeMap::new();
    materials.insert("asphalt".into(), material(&mut rng, Pattern::Asphalt, 0.18, 0.35, (0.5, 1.0)));
    materials.insert("sidewalk".into(), material(&mut rng, Pattern::Tiles, 0.5, 0.75, (0.4, 0.8)));
    let mut grass = material(&mut rng, Pattern::Grass, 0.35, 0.5, (0.2, 0.4));
    grass.color = [grass.color[0] * 0.6, (grass.color[1] * 1.2).min(1.0), grass.color[2] * 0.4];
    materials.insert("grass".into(), grass);
    let facade_kinds = [Pattern::Bricks, Pattern::Concrete, Pattern::Plaster, Pattern::Posters, Pattern::Tiles];
    for i in 0..4 {
        let k = facade_kinds[rng.random_range(0..facade_kinds.len())];
        materials.insert(format!("facade_{i}"), material(&mut rng, k, 0.35, 0.85, (0.25, 0.6)));
    }
    materials.insert("fence".into(), material(&mut rng, Pattern::Wood, 0.3, 0.6, (0.15, 0.25)));
    materials.insert("pole".into(), material(&mut rng, Pattern::Solid, 0.2, 0.5, (0.2, 0.3)));
    materials.insert("bark".into(), material(&mut rng, Pattern::Wood, 0.2, 0.35, (0.05, 0.1)));
    let mut leaves = material(&mut rng, Pattern::Grass, 0.25, 0.45, (0.1, 0.2));
    leaves.color = [leaves.color[0] * 0.5, leaves.color[1], leaves.color[2] * 0.4];
    materials.insert("leaves".into(), leaves);
    materials.insert("bin".into(), material(&mut rng, Pattern::Solid, 0.2, 0.6, (0.2, 0.3)));
    materials.insert("bench".into(), material(&mut rng, Pattern::Wood, 0.35, 0.6, (0.1, 0.2)));

    // Streets: two or three along each axis, fixed spacing with jitter.
    let mut floor_regions = Vec::new();
    let street_lines = |extent: f32, rng: &mut ChaCha8Rng| -> Vec<(f32, f32)> {
        let n = if extent > 62.0 { 3 } else { 2 };
        (0..n)
            .map(|i| {
                let c = extent * (i as f32 + 0.5) / n as f32 + rng.random_range(-3.0..3.0);
                let half = rng.random_range(2.5..3.5);
                (round2(c), round2(half))
            })
            .collect()
    };
    let streets_x = street_lines(width, &mut rng);
    let streets_y = street_lines(depth, &mut rng);
    let sidewalk = round2(rng.random_range(2.0..3.2));
    for &(c, half) in &streets_x {
        floor_regions.push(FloorRegion {
            polygon: rect(c - half - sidewalk, 0.0, c + half + sidewalk, depth),
            material: "sidewalk".into(),
        });
    }
    for &(c, half) in &streets_y {
        floor_regions.push(FloorRegion {
            polygon: rect(0.0, c - half - sidewalk, width, c + half + sidewalk),
            material: "sidewalk".into(),
        });
    }
    for &(c, half) in &streets_x {
        floor_regions.push(FloorRegion { polygon: rect(c - half, 0.0, c + half, depth), material: "asphalt".into() });
    }
    for &(c, half) in &streets_y {
        floor_regions.push(FloorRegion { polygon: rect(0.0, c - half, width, c + half), material: "asphalt".into() });
    }
    // City blocks between streets hold buildings.
    let cuts = |lines: &[(f32, f32)], extent: f32| -> Vec<(f32, f32)> {
        let mut edges = vec![(0.0f32, 0.0f32)];
        edges.extend(lines.iter().copied());
        edges.push((extent, 0.0));
        edges.windows(2).map(|w| (w[0].0 + w[0].1 + sidewalk, w[1].0 - w[1].1 - sidewalk)).collect()
    };
    let mut blocks = Vec::new();
    let mut cylinders = Vec::new();
    for (x0, x1) in cuts(&streets_x, width) {
        for (y0, y1) in cuts(&streets_y, depth) {
            let (x0, x1, y0, y1) = (x0 + 0.6, x1 - 0.6, y0 + 0.6, y1 - 0.6);
            if x1 - x0 < 4.0 || y1 - y0 < 4.0 {
                continue;
            }
            // Split the block into one to three buildings along its longer side, with gaps
            // (alleys, lawns) between them.
            let along_x = x1 - x0 > y1 - y0;
            let span = if along_x { x1 - x0 } else { y1 - y0 };
            let n = rng.random_range(1..=((span / 9.0) as usize).clamp(1, 3));
            let mut start = 0.0;
            for i in 0..n {
                let part = span / n as f32;
                let gap = if n > 1 { rng.random_range(1.5..3.5) } else { 0.0 };
                let (a, b) = (
                    start + if i > 0 { gap * 0.5 } else { 0.0 },
                    start + part - if i + 1 < n { gap * 0.5 } else { 0.0 },
                );
                start += part;
                let setback = rng.random_range(0.0..1.5);
                let (bx0, bx1, by0, by1) = if along_x {
                    (x0 + a, x0 + b, y0 + setback, y1 - rng.random_range(0.0..1.5))
                } else {
                    (x0 + setback, x1 - rng.random_range(0.0..1.5), y0 + a, y0 + b)
                };
                if bx1 - bx0 < 2.0 || by1 - by0 < 2.0 {
                    continue;
                }
                blocks.push(Block {
                    polygon: rect(round2(bx0), round2(by0), round2(bx1), round2(by1)),
                    height: round2(rng.random_range(4.0..16.0)),
                    bottom: 0.0,
                    material: format!("facade_{}", rng.random_range(0..4)),
                    injected: false,
                });
            }
            floor_regions.insert(
                0,
                FloorRegion { polygon: rect(x0 - 0.6, y0 - 0.6, x1 + 0.6, y1 + 0.6), material: "grass".into() },
            );
        }
    }
    // Street furniture along the sidewalks: poles, trees (trunk + canopy), bins, benches.
    let mut furniture = |c: f32, half: f32, along_x: bool, rng: &mut ChaCha8Rng| {
        for side in [-1.0f32, 1.0] {
            let offset = c + side * (half + sidewalk - 0.5);
            let extent = if along_x { depth } else { width };
            let mut s = rng.random_range(2.0..6.0);
            while s < extent - 2.0 {
                let p = if along_x { [offset, s] } else { [s, offset] };
                let crossing = if along_x { &streets_y } else { &streets_x };
                let q = if along_x { p[1] } else { p[0] };
                let on_crossing = crossing.iter().any(|&(c2, h2)| (q - c2).abs() < h2 + sidewalk + 0.5);
                if !on_crossing {
                    let p = [round2(p[0]), round2(p[1])];
                    match rng.random_range(0..4) {
                        0 => cylinders.push(cylinder(
                            p,
                            round2(rng.random_range(0.06..0.12)),
                            round2(rng.random_range(3.0..5.5)),
                            0.0,
                            "pole",
                        )),
                        1 => {
                            let trunk = round2(rng.random_range(0.12..0.25));
                            let h = round2(rng.random_range(3.0..6.0));
                            cylinders.push(cylinder(p, trunk, h, 0.0, "bark"));
                            cylinders.push(cylinder(
                                p,
                                round2(rng.random_range(0.9..1.6)),
                                round2(h + rng.random_range(0.5..1.5)),
                                round2(rng.random_range(2.2..2.8)),
                                "leaves",
                            ));
                        }
                        2 => cylinders.push(cylinder(
                            p,
                            round2(rng.random_range(0.25..0.35)),
                            round2(rng.random_range(0.8..1.1)),
                            0.0,
                            "bin",
                        )),
                        _ => {
                            let (w, d) = if along_x { (0.5, 1.6) } else { (1.6, 0.5) };
                            blocks.push(Block {
                                polygon: rect(
                                    round2(p[0] - w / 2.0),
                                    round2(p[1] - d / 2.0),
                                    round2(p[0] + w / 2.0),
                                    round2(p[1] + d / 2.0),
                                ),
                                height: 0.5,
                                bottom: 0.0,
                                material: "bench".into(),
                                injected: false,
                            });
                        }
                    }
                }
                s += rng.random_range(4.0..9.0);
            }
        }
    };
    for &(c, half) in &streets_x.clone() {
        furniture(c, half, true, &mut rng);
    }
    for &(c, half) in &streets_y.clone() {
        furniture(c, half, false, &mut rng);
    }
    let fence = Wall {
        points: vec![[0.0, 0.0], [width, 0.0], [width, depth], [0.0, depth], [0.0, 0.0]],
        thickness: 0.2,
        height: 2.0,
        bottom: 0.0,
        material: "fence".into(),
    };
    let sky = Sky {
        horizon: colour(&mut rng, 0.75, 0.92),
        zenith: [rng.random_range(0.3..0.5), rng.random_range(0.45..0.65), rng.random_range(0.75..0.95)],
    };
    World {
        name: name.to_string(),
        kind: WorldKind::Outdoor,
        bounds: Bounds { min: [-0.5, -0.5], max: [width + 0.5, depth + 0.5] },
        materials,
        floor: Surface { material: "grass".into() },
        ceiling: None,
        sky: Some(sky),
        floor_regions,
        walls: vec![fence],
        blocks,
        cylinders,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_worlds_validate_and_are_seeded() {
        // 300 seeds of each kind: indoor seed 112 once ended its last room 0.5 m short of the far
        // wall and panicked drawing a door position from an empty range.
        for kind in [WorldKind::Indoor, WorldKind::Outdoor] {
            for seed in 0..300 {
                let w = generate(kind, seed, "g");
                w.validate().unwrap_or_else(|e| panic!("{kind:?} seed {seed}: {e}"));
                assert_eq!(w, generate(kind, seed, "g"));
            }
            assert_ne!(generate(kind, 1, "g"), generate(kind, 2, "g"));
        }
    }

    #[test]
    fn scales_match_an_office_floor_and_a_town_block() {
        let i = generate(WorldKind::Indoor, 3, "i");
        assert!(i.bounds.width() * i.bounds.height() > 500.0 && i.walls.len() > 10 && !i.blocks.is_empty());
        let o = generate(WorldKind::Outdoor, 3, "o");
        assert!(o.bounds.width() * o.bounds.height() > 2400.0 && o.blocks.len() > 3 && o.cylinders.len() > 5);
        assert!(o.floor_regions.iter().any(|r| r.material == "asphalt"));
    }
}
