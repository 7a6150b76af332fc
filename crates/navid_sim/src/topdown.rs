//! Top-down pictures of a world with trajectories, goals and obstacles drawn on it (PNG).
//!
//! The drawing primitives are a few lines each (scanline polygon fill, disc-stamped thick lines);
//! imageproc would pull a second nalgebra and rand into the build for them.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::scene::ROBOT_CLEARANCE_M;
use crate::world::World;

/// Something drawn over the world.
#[derive(Clone, Debug)]
pub enum Overlay {
    /// A polyline in world metres.
    Path { points: Vec<[f64; 2]>, colour: [u8; 3], width_px: f32 },
    /// A filled disc (a start, a goal) of the given radius in metres.
    Disc { center: [f64; 2], radius_m: f64, colour: [u8; 3] },
    /// A ring (a goal radius).
    Ring { center: [f64; 2], radius_m: f64, colour: [u8; 3] },
    /// An oriented robot marker: a disc with a heading tick.
    Robot { pose: crate::Pose2, radius_m: f64, colour: [u8; 3] },
}

pub struct TopDown {
    pub pixels_per_m: f32,
    origin: [f32; 2],
    image: RgbImage,
}

impl TopDown {
    /// Draw the world at `pixels_per_m`, shrunk if needed so the longer side is at most
    /// `max_side_px`.
    pub fn new(world: &World, pixels_per_m: f32, max_side_px: u32) -> TopDown {
        let b = world.bounds;
        let longest = b.width().max(b.height());
        let ppm = pixels_per_m.min(max_side_px as f32 / longest).max(1.0);
        let (w, h) = ((b.width() * ppm).ceil() as u32 + 1, (b.height() * ppm).ceil() as u32 + 1);
        let floor = mean_colour(world, &world.floor.material);
        let mut t = TopDown { pixels_per_m: ppm, origin: b.min, image: RgbImage::from_pixel(w, h, Rgb(floor)) };
        for r in &world.floor_regions {
            let c = mean_colour(world, &r.material);
            t.fill_polygon(&r.polygon, c);
        }
        // Walls, then blocks, then cylinders; canopies (solids the robot passes under) are drawn
        // as rings so that what lies beneath them stays visible.
        for wall in &world.walls {
            let c = shade(mean_colour(world, &wall.material), 0.55);
            for seg in wall.points.windows(2) {
                t.line(
                    [seg[0][0] as f64, seg[0][1] as f64],
                    [seg[1][0] as f64, seg[1][1] as f64],
                    (wall.thickness * ppm).max(2.0),
                    c,
                );
            }
        }
        for blk in &world.blocks {
            let c = if blk.injected { [220, 40, 40] } else { shade(mean_colour(world, &blk.material), 0.8) };
            t.fill_polygon(&blk.polygon, c);
            t.outline(&blk.polygon, shade(c, 0.5));
        }
        for cyl in &world.cylinders {
            let center = [cyl.center[0] as f64, cyl.center[1] as f64];
            if cyl.bottom >= ROBOT_CLEARANCE_M {
                t.ring(center, cyl.radius as f64, shade(mean_colour(world, &cyl.material), 0.8));
            } else {
                let c = if cyl.injected { [220, 40, 40] } else { shade(mean_colour(world, &cyl.material), 0.8) };
                t.disc(center, cyl.radius as f64, c);
            }
        }
        t
    }

    pub fn draw(&mut self, overlay: &Overlay) {
        match overlay {
            Overlay::Path { points, colour, width_px } => {
                for seg in points.windows(2) {
                    self.line(seg[0], seg[1], *width_px, *colour);
                }
            }
            Overlay::Disc { center, radius_m, colour } => self.disc(*center, *radius_m, *colour),
            Overlay::Ring { center, radius_m, colour } => self.ring(*center, *radius_m, *colour),
            Overlay::Robot { pose, radius_m, colour } => {
                self.disc([pose.x, pose.y], *radius_m, *colour);
                let tip = [pose.x + pose.yaw.cos() * radius_m * 1.8, pose.y + pose.yaw.sin() * radius_m * 1.8];
                self.line([pose.x, pose.y], tip, 2.0, [20, 20, 20]);
            }
        }
    }

    pub fn image(&self) -> &RgbImage {
        &self.image
    }

    pub fn into_image(self) -> RgbImage {
        self.image
    }

    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), image::ImageError> {
        self.image.save_with_format(path, image::ImageFormat::Png)
    }

    /// World metres to pixel coordinates (y up in the world is up in the picture).
    pub fn to_px(&self, p: [f64; 2]) -> [f32; 2] {
        let h = self.image.height() as f32;
        [
            (p[0] as f32 - self.origin[0]) * self.pixels_per_m,
            h - 1.0 - (p[1] as f32 - self.origin[1]) * self.pixels_per_m,
        ]
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.image.width() && (y as u32) < self.image.height() {
            self.image.put_pixel(x as u32, y as u32, Rgb(c));
        }
    }

    fn fill_polygon(&mut self, poly: &[[f32; 2]], c: [u8; 3]) {
        let pts: Vec<[f32; 2]> = poly.iter().map(|p| self.to_px([p[0] as f64, p[1] as f64])).collect();
        let y0 = pts.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min).floor().max(0.0) as i64;
        let y1 =
            pts.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max).ceil().min(self.image.height() as f32) as i64;
        let mut xs = Vec::new();
        for y in y0..y1 {
            let yc = y as f32 + 0.5;
            xs.clear();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                if (a[1] <= yc) != (b[1] <= yc) {
                    xs.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f32::total_cmp);
            for pair in xs.chunks(2) {
                if let [xa, xb] = pair {
                    for x in (xa.round() as i64)..(xb.round() as i64) {
                        self.put(x, y, c);
                    }
                }
            }
        }
    }

    fn outline(&mut self, poly: &[[f32; 2]], c: [u8; 3]) {
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            self.line([a[0] as f64, a[1] as f64], [b[0] as f64, b[1] as f64], 1.0, c);
        }
    }

    fn stamp(&mut self, p: [f32; 2], radius_px: f32, c: [u8; 3]) {
        let r = radius_px.max(0.5);
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if ((dx * dx + dy * dy) as f32) <= r * r {
                    self.put(p[0].round() as i64 + dx, p[1].round() as i64 + dy, c);
                }
            }
        }
    }

    fn line(&mut self, a: [f64; 2], b: [f64; 2], width_px: f32, c: [u8; 3]) {
        let (pa, pb) = (self.to_px(a), self.to_px(b));
        let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let t = i as f32 / steps as f32;
            self.stamp([pa[0] + (pb[0] - pa[0]) * t, pa[1] + (pb[1] - pa[1]) * t], width_px * 0.5, c);
        }
    }

    fn disc(&mut self, center: [f64; 2], radius_m: f64, c: [u8; 3]) {
        let p = self.to_px(center);
        self.stamp(p, (radius_m as f32 * self.pixels_per_m).max(1.5), c);
    }

    fn ring(&mut self, center: [f64; 2], radius_m: f64, c: [u8; 3]) {
        let n = 48;
        let pts: Vec<[f64; 2]> = (0..=n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                [center[0] + radius_m * a.cos(), center[1] + radius_m * a.sin()]
            })
            .collect();
        for seg in pts.windows(2) {
            self.line(seg[0], seg[1], 1.5, c);
        }
    }
}

fn mean_colour(world: &World, material: &str) -> [u8; 3] {
    let Some(m) = world.materials.get(material) else { return [128, 128, 128] };
    let mut acc = [0.0f32; 3];
    let n = 64;
    for i in 0..n {
        let a = m.albedo(i as f32 * 0.173, i as f32 * 0.311);
        for k in 0..3 {
            acc[k] += a[k];
        }
    }
    acc.map(|v| (v / n as f32 * 255.0).clamp(0.0, 255.0) as u8)
}

fn shade(c: [u8; 3], k: f32) -> [u8; 3] {
    c.map(|v| (v as f32 * k) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::generate;
    use crate::world::WorldKind;

    #[test]
    fn overlays_land_where_their_world_coordinates_say() {
        let mut world = generate(WorldKind::Indoor, 1, "t");
        world.blocks.push(crate::world::Block {
            polygon: vec![[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]],
            height: 0.5,
            bottom: 0.0,
            material: "floor".into(),
            injected: true,
        });
        let mut t = TopDown::new(&world, 20.0, 2000);
        let (w, h) = (t.image().width(), t.image().height());
        assert_eq!(w, (world.bounds.width() * 20.0).ceil() as u32 + 1);
        let px = |t: &TopDown, p: [f64; 2]| {
            let q = t.to_px(p);
            t.image().get_pixel(q[0].round() as u32, q[1].round() as u32).0
        };
        assert_eq!(px(&t, [3.5, 3.5]), [220, 40, 40], "injected obstacles are red");
        let path = vec![[1.0, 1.0], [1.0, 2.0]];
        assert_ne!(px(&t, [1.0, 1.5]), [10, 200, 10]);
        t.draw(&Overlay::Path { points: path, colour: [10, 200, 10], width_px: 3.0 });
        assert_eq!(px(&t, [1.0, 1.5]), [10, 200, 10]);
        // World y grows upwards in the picture.
        assert!(t.to_px([0.0, 1.0])[1] < t.to_px([0.0, 0.0])[1]);
        assert!(h > 10);
    }
}
