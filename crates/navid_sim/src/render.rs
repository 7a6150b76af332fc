//! Ray-cast renderer for extruded 2-D worlds: RGB and ground-truth depth (metres along the
//! optical axis, REP-118: +inf where the ray meets nothing).
//!
//! Every pixel ray is split into a horizontal direction and a slope (height gained per metre
//! travelled horizontally). Pixels are grouped by horizontal direction into bins; per frame each
//! bin's 2-D ray is intersected once with the solids it can see (their entry and exit
//! distances), and each pixel then walks its bin's sorted crossings with its own slope: it hits a
//! side face when its height at the entry lies within the solid's height range, the top face when
//! it descends to the top inside the footprint, else it passes over or under; the floor and the
//! ceiling close the ray. A level camera's bins are exactly its columns; a pitched camera's pixel
//! directions are binned at a quarter of a column.

use crate::camera::CameraConfig;
use crate::material::hash;
use crate::pose::Pose2;
use crate::scene::{Crossing, Footprint, Scene};
use navid_core::PinholeCamera;

/// One rendered camera frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// rgb8, row-major.
    pub rgb: Vec<u8>,
    /// 32FC1 metres, row-major.
    pub depth: Vec<f32>,
}

#[derive(Clone, Copy)]
struct PixelRay {
    bin: u32,
    /// dz per metre of horizontal travel.
    slope: f32,
    /// Optical-axis depth per metre of horizontal travel.
    depth_per_m: f32,
    /// Sine of the ray's elevation (sky gradient).
    elevation: f32,
}

enum Surface {
    Side { normal: [f32; 2], u: f32, z: f32, material: u16 },
    Top { material: u16 },
    Bottom { material: u16 },
    Floor,
    Ceiling { material: u16 },
    Sky,
}

pub struct Renderer {
    config: CameraConfig,
    intrinsics: PinholeCamera,
    pixels: Vec<PixelRay>,
    /// Unit horizontal direction of each bin in the camera's heading frame (forward, left).
    bin_dir: Vec<[f32; 2]>,
    /// Smallest and largest slope among the bin's pixels.
    bin_slopes: Vec<[f32; 2]>,
    uc0: f32,
    bins_per_column: f32,
    // Per-frame scratch, kept to avoid allocating every frame.
    bin_pieces: Vec<Vec<u32>>,
    bin_hits: Vec<Vec<Crossing>>,
    linear: Vec<[f32; 3]>,
}

impl Renderer {
    pub fn new(config: CameraConfig) -> Result<Renderer, String> {
        config.validate()?;
        let intr = config.intrinsics();
        let (w, h) = (config.width as usize, config.height as usize);
        let pitch = config.pitch_deg.to_radians();
        let (sp, cp) = (pitch.sin(), pitch.cos());
        // Level: pixel directions are columns exactly. Pitched: quarter-column bins.
        let bins_per_column = if config.pitch_deg == 0.0 { 1.0f32 } else { 4.0 };
        let mut rays = Vec::with_capacity(w * h);
        let mut ucs = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let x = ((u as f64 - intr.cx) / intr.fx) as f32;
                let y = ((v as f64 - intr.cy) / intr.fy) as f32;
                // Optical (x right, y down, z forward) -> base (forward, left, up), then pitch.
                let left = -x;
                let (fwd, up) = rotate_pitch(1.0, -y, sp, cp);
                let hnorm = (fwd * fwd + left * left).sqrt();
                let len = (hnorm * hnorm + up * up).sqrt();
                let uc = intr.cx as f32 - intr.fx as f32 * left / fwd;
                ucs.push(uc);
                rays.push((hnorm, up, len));
            }
        }
        let uc0 = ucs.iter().copied().fold(f32::INFINITY, f32::min);
        let uc1 = ucs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let bins = ((uc1 - uc0) * bins_per_column).round() as usize + 1;
        let mut bin_dir = Vec::with_capacity(bins);
        for k in 0..bins {
            let uc = uc0 + k as f32 / bins_per_column;
            let left = (intr.cx as f32 - uc) / intr.fx as f32;
            let n = (1.0 + left * left).sqrt();
            bin_dir.push([1.0 / n, left / n]);
        }
        let mut bin_slopes = vec![[f32::INFINITY, f32::NEG_INFINITY]; bins];
        let mut pixels = Vec::with_capacity(w * h);
        for (i, &(hnorm, up, len)) in rays.iter().enumerate() {
            let bin = (((ucs[i] - uc0) * bins_per_column).round() as usize).min(bins - 1);
            let slope = up / hnorm;
            let s = &mut bin_slopes[bin];
            *s = [s[0].min(slope), s[1].max(slope)];
            // Optical-axis depth: the ray (x, y, 1) has unit depth and horizontal length hnorm.
            pixels.push(PixelRay { bin: bin as u32, slope, depth_per_m: 1.0 / hnorm, elevation: up / len });
        }
        Ok(Renderer {
            config,
            intrinsics: intr,
            pixels,
            bin_dir,
            bin_slopes,
            uc0,
            bins_per_column,
            bin_pieces: vec![Vec::new(); bins],
            bin_hits: vec![Vec::new(); bins],
            linear: Vec::new(),
        })
    }

    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    pub fn intrinsics(&self) -> PinholeCamera {
        self.intrinsics
    }

    /// Render the view from base_link at `pose`; `frame_seed` drives noise and exposure jitter.
    pub fn render(&mut self, scene: &Scene, pose: Pose2, frame_seed: u64) -> Frame {
        let mut frame = Frame {
            width: self.config.width,
            height: self.config.height,
            rgb: vec![0; self.pixels.len() * 3],
            depth: vec![0.0; self.pixels.len()],
        };
        self.render_into(scene, pose, frame_seed, &mut frame);
        frame
    }

    pub fn render_into(&mut self, scene: &Scene, pose: Pose2, frame_seed: u64, frame: &mut Frame) {
        let n = self.pixels.len();
        frame.rgb.resize(n * 3, 0);
        frame.depth.resize(n, 0.0);
        let (cy, sy) = ((pose.yaw as f32).cos(), (pose.yaw as f32).sin());
        let cam = [pose.x as f32 + self.config.forward_m * cy, pose.y as f32 + self.config.forward_m * sy];
        let h = self.config.height_m;
        self.cull(scene, cam, cy, sy);
        self.cross_bins(scene, cam, cy, sy, h);

        let g = scene.geometry;
        let a = &scene.appearance;
        let light = a.lighting;
        let ceiling = g.ceiling;
        let max_range = self.config.max_range_m;
        let salt = (frame_seed ^ (frame_seed >> 32)) as u32;
        let exposure = 1.0 + self.config.exposure_jitter * (2.0 * hash(17, 23, salt) - 1.0);
        let noise = self.config.noise_std * 6f32.sqrt();
        let blur = self.config.blur;
        if blur > 0.0 {
            self.linear.resize(n, [0.0; 3]);
        }
        for (i, px) in self.pixels.iter().enumerate() {
            let hits = &self.bin_hits[px.bin as usize];
            let s = px.slope;
            let (t, surface) = trace(hits, g.pieces.as_slice(), s, h, ceiling, max_range / px.depth_per_m);
            let depth = t * px.depth_per_m;
            let colour = match surface {
                Surface::Sky => sky_colour(&a.sky, px.elevation),
                _ => {
                    let d = self.bin_dir[px.bin as usize];
                    let dir = [d[0] * cy - d[1] * sy, d[0] * sy + d[1] * cy];
                    let (x, y) = (cam[0] + dir[0] * t, cam[1] + dir[1] * t);
                    let (albedo, normal) = match surface {
                        Surface::Side { normal, u, z, material } => {
                            (a.materials[material as usize].albedo(u, z), [normal[0], normal[1], 0.0])
                        }
                        Surface::Top { material } => (a.materials[material as usize].albedo(x, y), [0.0, 0.0, 1.0]),
                        Surface::Bottom { material } => (a.materials[material as usize].albedo(x, y), [0.0, 0.0, -1.0]),
                        Surface::Floor => (a.materials[g.floor_at(x, y) as usize].albedo(x, y), [0.0, 0.0, 1.0]),
                        Surface::Ceiling { material } => {
                            (a.materials[material as usize].albedo(x, y), [0.0, 0.0, -1.0])
                        }
                        Surface::Sky => unreachable!("handled above"),
                    };
                    let lambert = (normal[0] * light.toward_light[0]
                        + normal[1] * light.toward_light[1]
                        + normal[2] * light.toward_light[2])
                        .max(0.0);
                    // Ceilings are lit from below by the room; keep them from going black.
                    let lambert = if normal[2] < 0.0 { 0.35 } else { lambert };
                    let k = light.ambient + light.intensity * lambert;
                    let mut c =
                        [albedo[0] * k * light.tint[0], albedo[1] * k * light.tint[1], albedo[2] * k * light.tint[2]];
                    if light.haze_half_m > 0.0 {
                        let f = 1.0 - 0.5f32.powf(depth / light.haze_half_m);
                        for (ch, hz) in c.iter_mut().zip(a.sky.horizon) {
                            *ch += (hz - *ch) * f;
                        }
                    }
                    c
                }
            };
            frame.depth[i] = if matches!(surface, Surface::Sky) { f32::INFINITY } else { depth };
            if blur > 0.0 {
                self.linear[i] = colour;
            } else {
                write_pixel(&mut frame.rgb[i * 3..i * 3 + 3], colour, exposure, noise, i as u32, salt);
            }
        }
        if blur > 0.0 {
            let (w, hgt) = (self.config.width as usize, self.config.height as usize);
            for v in 0..hgt {
                for u in 0..w {
                    let mut acc = [0.0f32; 3];
                    let mut count = 0.0;
                    for dv in v.saturating_sub(1)..(v + 2).min(hgt) {
                        for du in u.saturating_sub(1)..(u + 2).min(w) {
                            let c = self.linear[dv * w + du];
                            acc = [acc[0] + c[0], acc[1] + c[1], acc[2] + c[2]];
                            count += 1.0;
                        }
                    }
                    let own = self.linear[v * w + u];
                    let c = [
                        own[0] + (acc[0] / count - own[0]) * blur,
                        own[1] + (acc[1] / count - own[1]) * blur,
                        own[2] + (acc[2] / count - own[2]) * blur,
                    ];
                    let i = v * w + u;
                    write_pixel(&mut frame.rgb[i * 3..i * 3 + 3], c, exposure, noise, i as u32, salt);
                }
            }
        }
    }

    /// Put every solid that may be visible into the bins its horizontal extent covers.
    fn cull(&mut self, scene: &Scene, cam: [f32; 2], cy: f32, sy: f32) {
        for b in &mut self.bin_pieces {
            b.clear();
        }
        let bins = self.bin_dir.len();
        let (cx, fx) = (self.intrinsics.cx as f32, self.intrinsics.fx as f32);
        let max_range = self.config.max_range_m;
        let to_cam = |p: [f32; 2]| {
            let (dx, dy) = (p[0] - cam[0], p[1] - cam[1]);
            [dx * cy + dy * sy, -dx * sy + dy * cy]
        };
        for (index, piece) in scene.geometry.pieces.iter().enumerate() {
            let c = to_cam(piece.center);
            let dist = (c[0] * c[0] + c[1] * c[1]).sqrt();
            if dist - piece.radius > max_range || c[0] + piece.radius <= 0.0 {
                continue;
            }
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            let mut all = false;
            match &piece.footprint {
                Footprint::Convex { points, .. } => {
                    let mut behind = 0;
                    for p in points {
                        let q = to_cam(*p);
                        if q[0] <= 1e-3 {
                            behind += 1;
                            continue;
                        }
                        let uc = cx - fx * q[1] / q[0];
                        lo = lo.min(uc);
                        hi = hi.max(uc);
                    }
                    if behind == points.len() {
                        continue;
                    }
                    all = behind > 0;
                }
                Footprint::Circle { radius, .. } => {
                    if c[0] - radius <= 1e-3 || dist <= *radius {
                        all = true;
                    } else {
                        let alpha = c[1].atan2(c[0]);
                        let beta = (radius / dist).asin();
                        let (a0, a1) = (alpha - beta, alpha + beta);
                        if a0 <= -1.55 || a1 >= 1.55 {
                            all = true;
                        } else {
                            lo = cx - fx * a1.tan();
                            hi = cx - fx * a0.tan();
                        }
                    }
                }
            }
            let (k0, k1) = if all {
                (0, bins - 1)
            } else {
                let k0 = ((lo - self.uc0) * self.bins_per_column).floor() - 1.0;
                let k1 = ((hi - self.uc0) * self.bins_per_column).ceil() + 1.0;
                if k1 < 0.0 || k0 > (bins - 1) as f32 {
                    continue;
                }
                (k0.max(0.0) as usize, (k1 as usize).min(bins - 1))
            };
            for k in k0..=k1 {
                self.bin_pieces[k].push(index as u32);
            }
        }
    }

    /// Each bin's crossings with its solids, nearest first, cut after a solid that hides
    /// everything behind it from every pixel of the bin.
    fn cross_bins(&mut self, scene: &Scene, cam: [f32; 2], cy: f32, sy: f32, h: f32) {
        let pieces = &scene.geometry.pieces;
        for k in 0..self.bin_dir.len() {
            let hits = &mut self.bin_hits[k];
            hits.clear();
            let d = self.bin_dir[k];
            let dir = [d[0] * cy - d[1] * sy, d[0] * sy + d[1] * cy];
            for &index in &self.bin_pieces[k] {
                if let Some(c) = pieces[index as usize].cross(cam, dir, index) {
                    hits.push(c);
                }
            }
            hits.sort_unstable_by(|a, b| a.t_in.total_cmp(&b.t_in));
            let [s_min, s_max] = self.bin_slopes[k];
            if let Some(cut) = hits.iter().position(|c| {
                let p = &pieces[c.piece as usize];
                p.bottom <= (h + s_min * c.t_in).max(0.0) && p.top >= h + s_max * c.t_in
            }) {
                hits.truncate(cut + 1);
            }
        }
    }
}

/// Rotating about +y (left) by the pitch takes forward (1, 0) to (cos p, -sin p).
fn rotate_pitch(fwd: f32, up: f32, sp: f32, cp: f32) -> (f32, f32) {
    (fwd * cp + up * sp, -fwd * sp + up * cp)
}

/// The first surface along a pixel ray: `hits` are its bin's crossings, nearest first.
#[inline]
fn trace(
    hits: &[Crossing],
    pieces: &[crate::scene::Piece],
    slope: f32,
    h: f32,
    ceiling: Option<(f32, u16)>,
    max_t: f32,
) -> (f32, Surface) {
    let t_floor = if slope < 0.0 { -h / slope } else { f32::INFINITY };
    let t_ceiling = match ceiling {
        Some((top, _)) if slope > 0.0 => (top - h) / slope,
        _ => f32::INFINITY,
    };
    let t_close = t_floor.min(t_ceiling);
    for c in hits {
        if c.t_in >= t_close || c.t_in > max_t {
            break;
        }
        let p = &pieces[c.piece as usize];
        let z = h + slope * c.t_in;
        if z >= p.bottom && z <= p.top {
            return (c.t_in, Surface::Side { normal: c.normal, u: c.u, z, material: p.material });
        }
        if z > p.top && slope < 0.0 {
            let t = (p.top - h) / slope;
            if t <= c.t_out {
                return (t, Surface::Top { material: p.material });
            }
        } else if z < p.bottom && slope > 0.0 {
            let t = (p.bottom - h) / slope;
            if t <= c.t_out {
                return (t, Surface::Bottom { material: p.material });
            }
        }
    }
    if t_close > max_t {
        return (max_t, Surface::Sky);
    }
    if t_floor <= t_ceiling {
        (t_floor, Surface::Floor)
    } else {
        (t_ceiling, Surface::Ceiling { material: ceiling.map_or(0, |c| c.1) })
    }
}

fn sky_colour(sky: &crate::world::Sky, elevation: f32) -> [f32; 3] {
    let t = elevation.clamp(0.0, 1.0).sqrt();
    [
        sky.horizon[0] + (sky.zenith[0] - sky.horizon[0]) * t,
        sky.horizon[1] + (sky.zenith[1] - sky.horizon[1]) * t,
        sky.horizon[2] + (sky.zenith[2] - sky.horizon[2]) * t,
    ]
}

#[inline]
fn write_pixel(out: &mut [u8], c: [f32; 3], exposure: f32, noise: f32, index: u32, salt: u32) {
    for ch in 0..3 {
        let mut v = c[ch] * exposure * 255.0;
        if noise > 0.0 {
            let key = index.wrapping_mul(3).wrapping_add(ch as u32);
            let r = hash(key as i32, 1, salt) + hash(key as i32, 2, salt) - 1.0;
            v += r * noise;
        }
        out[ch] = v.clamp(0.0, 255.0) as u8;
    }
}
