//! A world compiled for rendering and collision queries: every solid becomes a convex prism or a
//! cylinder with its height range, the floor regions become a material grid, and the solids the
//! robot can hit become one parry2d compound shape.

use std::borrow::Cow;
use std::collections::BTreeMap;

use parry2d::math::{Isometry, Point, Real};
use parry2d::query;
use parry2d::shape::{Ball, Compound, ConvexPolygon, Cuboid, Shape, SharedShape};

use crate::appearance::Appearance;
use crate::material::Material;
use crate::world::{ccw, Sky, World, WorldKind};

/// Cell size of the floor material grid.
const FLOOR_CELL_M: f32 = 0.1;
/// Solids whose bottom lies above this height pass over the robot.
pub const ROBOT_CLEARANCE_M: f32 = 1.0;

#[derive(Clone, Debug)]
pub(crate) enum Footprint {
    /// Counter-clockwise vertices with outward edge normals, offsets (n·v) and the texture
    /// coordinate where each edge starts (its distance along the perimeter).
    Convex {
        points: Vec<[f32; 2]>,
        normals: Vec<[f32; 2]>,
        offsets: Vec<f32>,
        perimeter_at: Vec<f32>,
    },
    Circle {
        center: [f32; 2],
        radius: f32,
    },
}

#[derive(Clone, Debug)]
pub(crate) struct Piece {
    pub footprint: Footprint,
    pub bottom: f32,
    pub top: f32,
    pub material: u16,
    /// Bounding circle, for culling.
    pub center: [f32; 2],
    pub radius: f32,
}

/// One ray's passage through a piece: entry and exit distances, the entry face normal and the
/// texture coordinate along the face.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Crossing {
    pub t_in: f32,
    pub t_out: f32,
    pub normal: [f32; 2],
    pub u: f32,
    pub piece: u32,
}

impl Piece {
    /// The ray `origin + t * dir` (`dir` unit length) through this piece's footprint.
    #[inline]
    pub(crate) fn cross(&self, origin: [f32; 2], dir: [f32; 2], index: u32) -> Option<Crossing> {
        match &self.footprint {
            Footprint::Convex { points, normals, offsets, perimeter_at } => {
                let (mut t_in, mut t_out, mut edge) = (f32::NEG_INFINITY, f32::INFINITY, usize::MAX);
                for i in 0..normals.len() {
                    let n = normals[i];
                    let denom = n[0] * dir[0] + n[1] * dir[1];
                    let num = offsets[i] - (n[0] * origin[0] + n[1] * origin[1]);
                    if denom.abs() < 1e-9 {
                        if num < 0.0 {
                            return None;
                        }
                        continue;
                    }
                    let t = num / denom;
                    if denom < 0.0 {
                        if t > t_in {
                            t_in = t;
                            edge = i;
                        }
                    } else if t < t_out {
                        t_out = t;
                    }
                    if t_in > t_out {
                        return None;
                    }
                }
                if t_out <= 1e-4 || edge == usize::MAX {
                    return None;
                }
                let p = [origin[0] + dir[0] * t_in, origin[1] + dir[1] * t_in];
                let a = points[edge];
                let n = normals[edge];
                // A CCW polygon's edge with outward normal n runs along (-n.y, n.x).
                let along = (p[1] - a[1]) * n[0] - (p[0] - a[0]) * n[1];
                Some(Crossing { t_in: t_in.max(0.0), t_out, normal: n, u: perimeter_at[edge] + along, piece: index })
            }
            Footprint::Circle { center, radius } => {
                let (ox, oy) = (origin[0] - center[0], origin[1] - center[1]);
                let b = ox * dir[0] + oy * dir[1];
                let c = ox * ox + oy * oy - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let (t_in, t_out) = (-b - s, -b + s);
                if t_out <= 1e-4 {
                    return None;
                }
                let t = t_in.max(0.0);
                let n = [(ox + dir[0] * t) / radius, (oy + dir[1] * t) / radius];
                Some(Crossing { t_in: t, t_out, normal: n, u: n[1].atan2(n[0]) * radius, piece: index })
            }
        }
    }
}

/// A footprint's placement at (x, y, yaw) in the world frame.
fn placed(x: f32, y: f32, yaw: f32) -> Isometry<f32> {
    Isometry::new(nalgebra::Vector2::new(x, y), yaw)
}

/// World geometry, independent of appearance (shared by every episode in a world).
pub struct SceneGeometry {
    pub world: World,
    pub(crate) pieces: Vec<Piece>,
    /// Material index per floor cell (row-major from bounds.min), `u16::MAX` for the default floor.
    floor_grid: Vec<u16>,
    floor_cols: usize,
    floor_rows: usize,
    pub(crate) material_names: Vec<String>,
    pub(crate) floor_material: u16,
    pub(crate) ceiling: Option<(f32, u16)>,
    pub(crate) sky: Sky,
    /// Solids the robot can hit, as one parry2d shape (None in an empty world).
    obstacles: Option<Compound>,
}

impl SceneGeometry {
    pub fn new(world: &World) -> SceneGeometry {
        let material_names: Vec<String> = world.materials.keys().cloned().collect();
        let index: BTreeMap<&str, u16> =
            material_names.iter().enumerate().map(|(i, n)| (n.as_str(), i as u16)).collect();
        let mat = |name: &str| index.get(name).copied().unwrap_or(0);
        let mut pieces = Vec::new();
        for w in &world.walls {
            let half = w.thickness * 0.5;
            for seg in w.points.windows(2) {
                let (a, b) = (seg[0], seg[1]);
                let len = crate::world::dist(a, b);
                let d = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
                let n = [-d[1] * half, d[0] * half];
                // Extended by half the thickness at both ends so that corners close.
                let (a, b) = ([a[0] - d[0] * half, a[1] - d[1] * half], [b[0] + d[0] * half, b[1] + d[1] * half]);
                let quad = [
                    [a[0] - n[0], a[1] - n[1]],
                    [b[0] - n[0], b[1] - n[1]],
                    [b[0] + n[0], b[1] + n[1]],
                    [a[0] + n[0], a[1] + n[1]],
                ];
                pieces.push(convex_piece(&quad, w.bottom, w.height, mat(&w.material)));
            }
        }
        for b in &world.blocks {
            pieces.push(convex_piece(&b.polygon, b.bottom, b.height, mat(&b.material)));
        }
        for c in &world.cylinders {
            pieces.push(Piece {
                footprint: Footprint::Circle { center: c.center, radius: c.radius },
                bottom: c.bottom,
                top: c.height,
                material: mat(&c.material),
                center: c.center,
                radius: c.radius,
            });
        }
        let obstacle_shapes: Vec<(Isometry<Real>, SharedShape)> =
            pieces.iter().filter(|p| p.bottom < ROBOT_CLEARANCE_M).filter_map(piece_shape).collect();
        let obstacles = if obstacle_shapes.is_empty() { None } else { Some(Compound::new(obstacle_shapes)) };

        let floor_cols = (world.bounds.width() / FLOOR_CELL_M).ceil() as usize + 1;
        let floor_rows = (world.bounds.height() / FLOOR_CELL_M).ceil() as usize + 1;
        let mut floor_grid = vec![u16::MAX; floor_cols * floor_rows];
        for region in &world.floor_regions {
            rasterise(
                region_points(&region.polygon),
                mat(&region.material),
                world,
                floor_cols,
                floor_rows,
                &mut floor_grid,
            );
        }
        let sky = world.sky.unwrap_or(Sky { horizon: [0.8, 0.85, 0.9], zenith: [0.4, 0.55, 0.85] });
        SceneGeometry {
            world: world.clone(),
            pieces,
            floor_grid,
            floor_cols,
            floor_rows,
            floor_material: mat(&world.floor.material),
            ceiling: world.ceiling.as_ref().map(|c| (c.height, mat(&c.material))),
            sky,
            material_names,
            obstacles,
        }
    }

    pub fn kind(&self) -> WorldKind {
        self.world.kind
    }

    /// Material index of the floor at a point.
    #[inline]
    pub(crate) fn floor_at(&self, x: f32, y: f32) -> u16 {
        let b = &self.world.bounds;
        let (c, r) = (((x - b.min[0]) / FLOOR_CELL_M) as isize, ((y - b.min[1]) / FLOOR_CELL_M) as isize);
        if c < 0 || r < 0 || c as usize >= self.floor_cols || r as usize >= self.floor_rows {
            return self.floor_material;
        }
        match self.floor_grid[r as usize * self.floor_cols + c as usize] {
            u16::MAX => self.floor_material,
            m => m,
        }
    }

    /// Does a robot footprint at this pose overlap a solid it can hit (or leave the bounds)?
    pub fn collides(&self, footprint: &dyn Shape, x: f32, y: f32, yaw: f32) -> bool {
        let b = &self.world.bounds;
        let aabb = footprint.compute_aabb(&placed(x, y, yaw));
        if aabb.mins.x < b.min[0] || aabb.mins.y < b.min[1] || aabb.maxs.x > b.max[0] || aabb.maxs.y > b.max[1] {
            return true;
        }
        match &self.obstacles {
            None => false,
            Some(c) => {
                query::intersection_test(&placed(x, y, yaw), footprint, &Isometry::identity(), c).unwrap_or(true)
            }
        }
    }

    /// Is the point inside a solid the robot can hit?
    pub fn contains(&self, x: f32, y: f32) -> bool {
        use parry2d::query::PointQuery;
        self.obstacles.as_ref().is_some_and(|c| c.contains_point(&Isometry::identity(), &Point::new(x, y)))
    }

    /// Gap between a footprint at this pose and the nearest solid it can hit.
    pub fn footprint_distance(&self, footprint: &dyn Shape, x: f32, y: f32, yaw: f32) -> f32 {
        match &self.obstacles {
            None => f32::INFINITY,
            Some(c) => query::distance(&placed(x, y, yaw), footprint, &Isometry::identity(), c).unwrap_or(0.0),
        }
    }

    /// The point of the nearest solid within `margin_m` of the footprint at this pose (world
    /// frame): where a bumper touching it would report the contact. `None` when nothing is that
    /// close, or when the footprint already overlaps a solid (no single closest point).
    pub fn contact_point(&self, footprint: &dyn Shape, x: f32, y: f32, yaw: f32, margin_m: f32) -> Option<[f32; 2]> {
        let solids = self.obstacles.as_ref()?;
        match query::closest_points(&placed(x, y, yaw), footprint, &Isometry::identity(), solids, margin_m) {
            Ok(query::ClosestPoints::WithinMargin(_, on_solid)) => Some([on_solid.x, on_solid.y]),
            _ => None,
        }
    }

    /// Distance from a point to the nearest solid the robot can hit (or the bounds).
    pub fn clearance(&self, x: f32, y: f32) -> f32 {
        let b = &self.world.bounds;
        let to_bounds = (x - b.min[0]).min(y - b.min[1]).min(b.max[0] - x).min(b.max[1] - y);
        self.footprint_distance(&Ball::new(1e-3), x, y, 0.0).min(to_bounds)
    }

    /// The first solid along a 2-D ray through parry2d (reference for tests, and for tools).
    pub fn cast_ray(&self, origin: [f32; 2], dir: [f32; 2], max_m: f32) -> Option<f32> {
        let ray = parry2d::query::Ray::new(Point::new(origin[0], origin[1]), nalgebra::Vector2::new(dir[0], dir[1]));
        use parry2d::query::RayCast;
        self.obstacles.as_ref().and_then(|c| c.cast_ray(&Isometry::identity(), &ray, max_m, true))
    }

    pub fn material_names(&self) -> &[String] {
        &self.material_names
    }

    pub(crate) fn nominal_materials(&self) -> Vec<Material> {
        self.material_names.iter().map(|n| self.world.materials[n].clone()).collect()
    }
}

fn region_points(poly: &[[f32; 2]]) -> Vec<Point<Real>> {
    poly.iter().map(|p| Point::new(p[0], p[1])).collect()
}

fn rasterise(poly: Vec<Point<Real>>, material: u16, world: &World, cols: usize, rows: usize, grid: &mut [u16]) {
    let b = &world.bounds;
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for p in &poly {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    let c0 = ((lo[0] - b.min[0]) / FLOOR_CELL_M).floor().max(0.0) as usize;
    let c1 = (((hi[0] - b.min[0]) / FLOOR_CELL_M).ceil() as usize).min(cols - 1);
    let r0 = ((lo[1] - b.min[1]) / FLOOR_CELL_M).floor().max(0.0) as usize;
    let r1 = (((hi[1] - b.min[1]) / FLOOR_CELL_M).ceil() as usize).min(rows - 1);
    for r in r0..=r1 {
        for c in c0..=c1 {
            let p = Point::new(b.min[0] + (c as f32 + 0.5) * FLOOR_CELL_M, b.min[1] + (r as f32 + 0.5) * FLOOR_CELL_M);
            if parry2d::utils::point_in_poly2d(&p, &poly) {
                grid[r * cols + c] = material;
            }
        }
    }
}

fn convex_piece(poly: &[[f32; 2]], bottom: f32, top: f32, material: u16) -> Piece {
    let points = ccw(poly);
    let n = points.len();
    let (mut normals, mut offsets, mut perimeter_at) =
        (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let mut perimeter = 0.0;
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        let len = crate::world::dist(a, b).max(1e-9);
        let normal = [(b[1] - a[1]) / len, -(b[0] - a[0]) / len];
        normals.push(normal);
        offsets.push(normal[0] * a[0] + normal[1] * a[1]);
        perimeter_at.push(perimeter);
        perimeter += len;
    }
    let center =
        [points.iter().map(|p| p[0]).sum::<f32>() / n as f32, points.iter().map(|p| p[1]).sum::<f32>() / n as f32];
    let radius = points.iter().map(|p| crate::world::dist(*p, center)).fold(0.0, f32::max);
    Piece {
        footprint: Footprint::Convex { points, normals, offsets, perimeter_at },
        bottom,
        top,
        material,
        center,
        radius,
    }
}

fn piece_shape(p: &Piece) -> Option<(Isometry<Real>, SharedShape)> {
    match &p.footprint {
        Footprint::Convex { points, .. } => {
            let pts: Vec<Point<Real>> = points.iter().map(|q| Point::new(q[0], q[1])).collect();
            ConvexPolygon::from_convex_polyline(pts).map(|s| (Isometry::identity(), SharedShape::new(s)))
        }
        Footprint::Circle { center, radius } => {
            Some((Isometry::translation(center[0], center[1]), SharedShape::new(Ball::new(*radius))))
        }
    }
}

/// The robot's footprint as a parry2d shape, centred on base_link.
pub fn footprint_shape(footprint: &crate::robot::FootprintConfig) -> Box<dyn Shape> {
    match *footprint {
        crate::robot::FootprintConfig::Circle { radius_m } => Box::new(Ball::new(radius_m)),
        crate::robot::FootprintConfig::Rectangle { length_m, width_m } => {
            Box::new(Cuboid::new(nalgebra::Vector2::new(length_m * 0.5, width_m * 0.5)))
        }
    }
}

/// Geometry plus one episode's appearance: what the renderer draws. The appearance is owned or
/// borrowed, so a simulator can render every frame without copying its materials.
pub struct Scene<'g> {
    pub geometry: &'g SceneGeometry,
    pub appearance: Cow<'g, Appearance>,
}

impl<'g> Scene<'g> {
    pub fn new(geometry: &'g SceneGeometry, appearance: Appearance) -> Scene<'g> {
        Scene::checked(geometry, Cow::Owned(appearance))
    }

    pub fn borrowed(geometry: &'g SceneGeometry, appearance: &'g Appearance) -> Scene<'g> {
        Scene::checked(geometry, Cow::Borrowed(appearance))
    }

    /// An appearance made for another world (a different material count) is replaced by this
    /// world's nominal look rather than indexing out of range while rendering.
    fn checked(geometry: &'g SceneGeometry, appearance: Cow<'g, Appearance>) -> Scene<'g> {
        let appearance = if appearance.materials.len() == geometry.material_names.len() {
            appearance
        } else {
            Cow::Owned(Appearance::nominal(geometry))
        };
        Scene { geometry, appearance }
    }
}
