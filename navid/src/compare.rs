//! `navid compare`: what the planner saw and chose, cycle by cycle, from recorded runs.
//!
//! For every planning cycle (every n-th, up to `max_frames`) of a log it draws two panels: the
//! camera frame with the candidates projected onto the ground (guided in blue, unguided in
//! grey, the chosen path in green), and a top-down view around the robot in `odom` with the cost
//! map, the executed trajectory (white) and the same paths. With a second log the two runs are
//! stacked, cycle matched to cycle by stamp (for example guided and w/o guidance from the same
//! start). The frames are written as PNGs and into one self-contained HTML page that steps
//! through them; `summary.png` shows each whole run over its last cost map.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use base64::Engine as _;
use image::{Rgb, RgbImage};
use nalgebra::{Isometry3, Point3};
use navid_bag::Bag;
use navid_core::PinholeCamera;
use navid_msgs::cdr::from_cdr;
use navid_msgs::nav_msgs::{OccupancyGrid, Odometry};
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_msgs::visualization_msgs::{Marker, MarkerArray};
use navid_ros::tf::TfTree;

/// One planning cycle's paths in base_link.
#[derive(Debug, Clone, Default)]
pub struct Cycle {
    pub stamp: f64,
    pub guided: Vec<Vec<[f64; 2]>>,
    pub unguided: Vec<Vec<[f64; 2]>>,
    pub chosen: Vec<[f64; 2]>,
}

/// What `navid compare` reads from one log.
pub struct Run {
    pub name: String,
    pub cycles: Vec<Cycle>,
    /// (stamp, [x, y, yaw]) in odom.
    pub odom: Vec<(f64, [f64; 3])>,
    pub grids: Vec<(f64, OccupancyGrid)>,
    pub frames: Vec<(f64, Image)>,
    pub camera: Option<PinholeCamera>,
    /// The camera's optical frame from base_link (from /tf_static), to project paths.
    pub optical_from_base: Option<Isometry3<f64>>,
    /// Messages that did not decode.
    pub damaged: usize,
}

/// A cycle from the planner's /plan/candidates (namespaces guided, unguided, chosen).
pub fn cycle_from_markers(array: &MarkerArray) -> Option<Cycle> {
    let mut cycle = Cycle::default();
    let mut any = false;
    for m in array.markers.iter().filter(|m| m.action == Marker::ADD) {
        any = true;
        cycle.stamp = m.header.stamp.to_secs_f64();
        let points: Vec<[f64; 2]> = m.points.iter().map(|p| [p.x, p.y]).collect();
        match m.ns.as_str() {
            "guided" => cycle.guided.push(points),
            "unguided" => cycle.unguided.push(points),
            "chosen" => cycle.chosen = points,
            _ => {}
        }
    }
    any.then_some(cycle)
}

pub fn load_run(bag_path: &Path) -> Result<Run> {
    let bag = Bag::open(bag_path).with_context(|| format!("opening {}", bag_path.display()))?;
    let name = bag_path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let mut run = Run {
        name,
        cycles: Vec::new(),
        odom: Vec::new(),
        grids: Vec::new(),
        frames: Vec::new(),
        camera: None,
        optical_from_base: None,
        damaged: 0,
    };
    let mut tf = TfTree::default();
    let mut camera_frame = String::new();
    let report = bag.scan(|channel, msg| {
        let ok = match channel.topic.as_str() {
            "/plan/candidates" => from_cdr::<MarkerArray>(msg.data)
                .map(|a| {
                    if let Some(c) = cycle_from_markers(&a) {
                        run.cycles.push(c);
                    }
                })
                .is_ok(),
            "/odom" => from_cdr::<Odometry>(msg.data)
                .map(|o| {
                    let p = &o.pose.pose;
                    run.odom.push((o.header.stamp.to_secs_f64(), [p.position.x, p.position.y, p.orientation.yaw()]));
                })
                .is_ok(),
            "/costmap" => {
                from_cdr::<OccupancyGrid>(msg.data).map(|g| run.grids.push((g.header.stamp.to_secs_f64(), g))).is_ok()
            }
            "/camera/image_raw" => {
                from_cdr::<Image>(msg.data).map(|i| run.frames.push((i.header.stamp.to_secs_f64(), i))).is_ok()
            }
            "/camera/camera_info" if run.camera.is_none() => from_cdr::<CameraInfo>(msg.data)
                .map(|info| {
                    run.camera = PinholeCamera::from_k(&info.k, info.width, info.height).ok();
                    camera_frame = info.header.frame_id.clone();
                })
                .is_ok(),
            "/tf_static" => from_cdr::<TFMessage>(msg.data).map(|t| tf.add(&t.transforms)).is_ok(),
            _ => true,
        };
        run.damaged += usize::from(!ok);
    });
    if run.cycles.is_empty() {
        bail!("{}: no /plan/candidates (record the planner's candidates to compare runs)", bag_path.display());
    }
    run.optical_from_base = tf.lookup("base_link", &camera_frame).map(|base_from_optical| base_from_optical.inverse());
    run.odom.sort_by(|a, b| a.0.total_cmp(&b.0));
    run.grids.sort_by(|a, b| a.0.total_cmp(&b.0));
    run.frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    run.cycles.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    run.damaged += report.damage.len();
    Ok(run)
}

/// The newest element at or before `t` (or the first).
fn at<T>(items: &[(f64, T)], t: f64) -> Option<&T> {
    if items.is_empty() {
        return None;
    }
    let i = items.partition_point(|(s, _)| *s <= t + 1e-6);
    Some(&items[i.saturating_sub(1)].1)
}

const PANEL_PX: u32 = 360;
const PANEL_HALF_M: f64 = 4.5;
const GUIDED: [u8; 3] = [60, 120, 255];
const UNGUIDED: [u8; 3] = [170, 170, 170];
const CHOSEN: [u8; 3] = [40, 230, 60];
const TRACK: [u8; 3] = [255, 255, 255];

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// A polyline in pixel coordinates, `width` pixels wide.
fn polyline(img: &mut RgbImage, points: &[[f64; 2]], width: f64, c: [u8; 3]) {
    let r = (width / 2.0).max(0.5);
    for seg in points.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let steps = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.5).ceil().clamp(1.0, 4000.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
            let ri = r.ceil() as i64;
            for dy in -ri..=ri {
                for dx in -ri..=ri {
                    if ((dx * dx + dy * dy) as f64) <= r * r {
                        put(img, x.round() as i64 + dx, y.round() as i64 + dy, c);
                    }
                }
            }
        }
    }
}

/// Pixel of odom point `p` in a top-down panel centred on `pose` (north up).
fn panel_px(pose: [f64; 3], p: [f64; 2]) -> [f64; 2] {
    let ppm = PANEL_PX as f64 / (2.0 * PANEL_HALF_M);
    [(p[0] - pose[0] + PANEL_HALF_M) * ppm, (PANEL_HALF_M - (p[1] - pose[1])) * ppm]
}

fn to_odom(pose: [f64; 3], p: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose[2].sin_cos();
    [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]]
}

/// The top-down panel around `pose` (odom, north up): cost map, track, the cycle's paths.
pub fn top_down(run: &Run, cycle: &Cycle, pose: [f64; 3]) -> RgbImage {
    let ppm = PANEL_PX as f64 / (2.0 * PANEL_HALF_M);
    let px = |p: [f64; 2]| panel_px(pose, p);
    let mut img = RgbImage::from_pixel(PANEL_PX, PANEL_PX, Rgb([30, 30, 30]));
    if let Some(g) = at(&run.grids, cycle.stamp) {
        let (res, ox, oy) = (g.info.resolution as f64, g.info.origin.position.x, g.info.origin.position.y);
        for v in 0..PANEL_PX {
            for u in 0..PANEL_PX {
                let x = pose[0] + (u as f64 + 0.5) / ppm - PANEL_HALF_M;
                let y = pose[1] + PANEL_HALF_M - (v as f64 + 0.5) / ppm;
                let (i, j) = (((x - ox) / res).floor(), ((y - oy) / res).floor());
                if i < 0.0 || j < 0.0 || i >= g.info.width as f64 || j >= g.info.height as f64 {
                    continue;
                }
                let value = g.data[j as usize * g.info.width as usize + i as usize];
                let c = if value < 0 {
                    [55, 55, 70]
                } else {
                    let k = value as f64 / 100.0;
                    [(60.0 + 195.0 * k) as u8, (90.0 * (1.0 - k) + 40.0) as u8, (60.0 * (1.0 - k) + 30.0) as u8]
                };
                img.put_pixel(u, v, Rgb(c));
            }
        }
    }
    let track: Vec<[f64; 2]> = run.odom.iter().map(|(_, p)| px([p[0], p[1]])).collect();
    polyline(&mut img, &track, 1.5, TRACK);
    let in_panel = |path: &[[f64; 2]]| path.iter().map(|p| px(to_odom(pose, *p))).collect::<Vec<_>>();
    for p in &cycle.unguided {
        polyline(&mut img, &in_panel(p), 1.0, UNGUIDED);
    }
    for p in &cycle.guided {
        polyline(&mut img, &in_panel(p), 1.0, GUIDED);
    }
    polyline(&mut img, &in_panel(&cycle.chosen), 3.0, CHOSEN);
    let robot = px([pose[0], pose[1]]);
    let nose = px(to_odom(pose, [0.3, 0.0]));
    polyline(&mut img, &[robot, nose], 4.0, [255, 220, 0]);
    img
}

/// The camera panel (2x): the frame at the cycle with its paths projected onto the ground.
pub fn camera_view(run: &Run, cycle: &Cycle) -> Option<RgbImage> {
    let frame = at(&run.frames, cycle.stamp)?;
    let pixels = frame.to_pixel_buffer().ok()?;
    let rgb = RgbImage::from_raw(pixels.width, pixels.height, pixels.to_rgb8().ok()?)?;
    let scale = 2u32;
    let mut img =
        image::imageops::resize(&rgb, frame.width * scale, frame.height * scale, image::imageops::FilterType::Nearest);
    if let (Some(cam), Some(optical_from_base)) = (&run.camera, &run.optical_from_base) {
        let cam = cam.scaled_to(frame.width, frame.height);
        let project = |path: &[[f64; 2]]| -> Vec<[f64; 2]> {
            path.iter()
                .filter_map(|p| cam.project(&(optical_from_base * Point3::new(p[0], p[1], 0.0))))
                .map(|[u, v]| [u * scale as f64, v * scale as f64])
                .collect()
        };
        for p in &cycle.unguided {
            polyline(&mut img, &project(p), 1.0, UNGUIDED);
        }
        for p in &cycle.guided {
            polyline(&mut img, &project(p), 1.5, GUIDED);
        }
        polyline(&mut img, &project(&cycle.chosen), 3.0, CHOSEN);
    }
    Some(img)
}

/// One run's row of a frame: camera panel then top-down panel.
fn row(run: &Run, cycle: &Cycle) -> RgbImage {
    let pose = at(&run.odom, cycle.stamp).copied().unwrap_or([0.0; 3]);
    let top = top_down(run, cycle, pose);
    let cam = camera_view(run, cycle);
    let cam_w = cam.as_ref().map(|c| c.width()).unwrap_or(0);
    let h = PANEL_PX.max(cam.as_ref().map(|c| c.height()).unwrap_or(0));
    let mut out = RgbImage::from_pixel(cam_w + 8 + PANEL_PX, h, Rgb([15, 15, 15]));
    if let Some(c) = &cam {
        image::imageops::overlay(&mut out, c, 0, ((h - c.height()) / 2) as i64);
    }
    image::imageops::overlay(&mut out, &top, (cam_w + 8) as i64, 0);
    out
}

fn stack(rows: &[RgbImage]) -> RgbImage {
    let w = rows.iter().map(|r| r.width()).max().unwrap_or(1);
    let h: u32 = rows.iter().map(|r| r.height() + 8).sum();
    let mut out = RgbImage::from_pixel(w, h.max(1), Rgb([15, 15, 15]));
    let mut y = 0;
    for r in rows {
        image::imageops::overlay(&mut out, r, 0, y);
        y += (r.height() + 8) as i64;
    }
    out
}

/// The cycle of `run` nearest in stamp to `t`.
fn nearest(run: &Run, t: f64) -> &Cycle {
    let i = run.cycles.partition_point(|c| c.stamp < t);
    let candidates = [i.saturating_sub(1), i.min(run.cycles.len() - 1)];
    let best = candidates
        .into_iter()
        .min_by(|a, b| (run.cycles[*a].stamp - t).abs().total_cmp(&(run.cycles[*b].stamp - t).abs()));
    &run.cycles[best.unwrap_or(0)]
}

pub struct CompareOptions {
    pub out: PathBuf,
    pub every: usize,
    pub max_frames: usize,
}

pub struct CompareResult {
    pub frames: Vec<PathBuf>,
    pub html: PathBuf,
    pub summary: PathBuf,
}

/// Frames, the HTML page and the summary for one or two runs.
pub fn compare(runs: &[Run], opts: &CompareOptions) -> Result<CompareResult> {
    let first = runs.first().context("no run to compare")?;
    std::fs::create_dir_all(opts.out.join("frames")).with_context(|| format!("creating {}", opts.out.display()))?;
    let every = opts.every.max(1);
    let picked: Vec<&Cycle> = first.cycles.iter().step_by(every).take(opts.max_frames.max(1)).collect();
    let mut frames = Vec::new();
    // The encoded frames, kept for the page (not read back from disk).
    let mut pngs = Vec::new();
    let mut captions = Vec::new();
    for (k, cycle) in picked.iter().enumerate() {
        // The first run's own cycle is the nearest to its stamp.
        let rows: Vec<RgbImage> = runs.iter().map(|r| row(r, nearest(r, cycle.stamp))).collect();
        let mut png = Vec::new();
        stack(&rows)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .context("encoding a frame")?;
        let path = opts.out.join("frames").join(format!("{k:04}.png"));
        std::fs::write(&path, &png).with_context(|| format!("writing {}", path.display()))?;
        frames.push(path);
        pngs.push(png);
        let t0 = first.cycles[0].stamp;
        captions.push(format!("cycle {} of {}, t = {:.2} s", k * every + 1, first.cycles.len(), cycle.stamp - t0));
    }
    let summary = opts.out.join("summary.png");
    summary_picture(runs).save(&summary).with_context(|| format!("writing {}", summary.display()))?;
    let html = opts.out.join("index.html");
    std::fs::write(&html, page(runs, &pngs, &captions)).with_context(|| format!("writing {}", html.display()))?;
    Ok(CompareResult { frames, html, summary })
}

/// Each run over its last cost map: the whole trajectory and every chosen path, in odom.
fn summary_picture(runs: &[Run]) -> RgbImage {
    let rows: Vec<RgbImage> = runs
        .iter()
        .map(|run| {
            let last = run.cycles.last().cloned().unwrap_or_default();
            let pose = run.odom.last().map(|p| p.1).unwrap_or([0.0; 3]);
            let mut img = top_down(run, &Cycle { stamp: last.stamp, ..Default::default() }, pose);
            for c in &run.cycles {
                if let Some(p) = at(&run.odom, c.stamp) {
                    let pts: Vec<[f64; 2]> = c.chosen.iter().map(|w| panel_px(pose, to_odom(*p, *w))).collect();
                    polyline(&mut img, &pts, 1.0, CHOSEN);
                }
            }
            img
        })
        .collect();
    stack(&rows)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A self-contained page (frames inline as data URIs) with a slider and arrow keys.
fn page(runs: &[Run], frames: &[Vec<u8>], captions: &[String]) -> String {
    let mut images = String::new();
    for png in frames {
        let _ = write!(images, "\"data:image/png;base64,{}\",", base64::engine::general_purpose::STANDARD.encode(png));
    }
    let captions_js: Vec<String> = captions.iter().map(|c| format!("{:?}", c)).collect();
    let names: Vec<String> = runs
        .iter()
        .map(|r| {
            format!(
                "{} ({} cycles{})",
                escape(&r.name),
                r.cycles.len(),
                if r.damaged > 0 { format!(", {} damaged messages skipped", r.damaged) } else { String::new() }
            )
        })
        .collect();
    format!(
        r#"<!doctype html>
<html><head><meta charset="utf-8"><title>navid compare</title>
<style>body{{background:#111;color:#ddd;font-family:sans-serif}} img{{image-rendering:pixelated;max-width:100%}}
.k{{display:inline-block;width:12px;height:12px;margin:0 4px 0 12px}}</style></head>
<body><h2>navid compare</h2>
<p>Rows, top to bottom: {rows}. Left: the camera with the paths projected onto the ground; right: top down around the robot in odom (north up, 9 m across), cost map red where high, dark blue-grey unobserved, the executed track in white.
<span class="k" style="background:#3c78ff"></span>guided candidates<span class="k" style="background:#aaaaaa"></span>unguided (same noise)<span class="k" style="background:#28e63c"></span>chosen path<span class="k" style="background:#ffdc00"></span>robot</p>
<p><button id="prev">&larr;</button> <input id="slider" type="range" min="0" max="{last}" value="0" style="width:60%"> <button id="next">&rarr;</button> <span id="caption"></span></p>
<img id="frame">
<script>
const frames=[{images}];
const captions=[{captions}];
const s=document.getElementById('slider'),img=document.getElementById('frame'),cap=document.getElementById('caption');
function show(i){{i=Math.max(0,Math.min(frames.length-1,i));s.value=i;img.src=frames[i];cap.textContent=captions[i];}}
s.oninput=()=>show(+s.value);
document.getElementById('prev').onclick=()=>show(+s.value-1);
document.getElementById('next').onclick=()=>show(+s.value+1);
document.onkeydown=e=>{{if(e.key==='ArrowLeft')show(+s.value-1);if(e.key==='ArrowRight')show(+s.value+1);}};
show(0);
</script>
<h3>Whole runs (every chosen path, over the last cost map)</h3>
<img src="summary.png">
</body></html>
"#,
        rows = names.join("; "),
        last = frames.len().saturating_sub(1),
        captions = captions_js.join(","),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::geometry_msgs::Point;
    use navid_msgs::std_msgs::Header;

    fn strip(ns: &str, points: &[[f64; 2]]) -> Marker {
        Marker {
            header: Header::new(navid_msgs::builtin_interfaces::Time { sec: 3, nanosec: 500_000_000 }, "base_link"),
            ns: ns.into(),
            action: Marker::ADD,
            points: points.iter().map(|p| Point { x: p[0], y: p[1], z: 0.0 }).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn candidates_come_apart_by_namespace() {
        let array = MarkerArray {
            markers: vec![
                Marker { action: Marker::DELETEALL, ..Default::default() },
                strip("guided", &[[0.0, 0.0], [1.0, 0.0]]),
                strip("guided", &[[0.0, 0.0], [1.0, 0.5]]),
                strip("unguided", &[[0.0, 0.0], [1.0, -0.5]]),
                strip("chosen", &[[0.0, 0.0], [0.9, 0.1]]),
            ],
        };
        let c = cycle_from_markers(&array).unwrap();
        assert_eq!((c.guided.len(), c.unguided.len()), (2, 1));
        assert_eq!(c.chosen, vec![[0.0, 0.0], [0.9, 0.1]]);
        assert!((c.stamp - 3.5).abs() < 1e-9);
        let only_delete = MarkerArray { markers: vec![Marker { action: Marker::DELETEALL, ..Default::default() }] };
        assert!(cycle_from_markers(&only_delete).is_none());
    }

    #[test]
    fn a_path_ahead_is_drawn_above_the_robot_in_the_top_down_view() {
        let run = Run {
            name: "r".into(),
            cycles: vec![],
            odom: vec![(0.0, [2.0, 3.0, std::f64::consts::FRAC_PI_2])],
            grids: vec![],
            frames: vec![],
            camera: None,
            optical_from_base: None,
            damaged: 0,
        };
        // Facing +y (north): a chosen path 2 m ahead in base_link goes up in the picture.
        let cycle = Cycle { stamp: 0.0, chosen: vec![[0.5, 0.0], [2.0, 0.0]], ..Default::default() };
        let img = top_down(&run, &cycle, [2.0, 3.0, std::f64::consts::FRAC_PI_2]);
        let centre = PANEL_PX / 2;
        let ppm = PANEL_PX as f64 / (2.0 * PANEL_HALF_M);
        let ahead = (centre as f64 - 1.5 * ppm) as u32;
        assert_eq!(img.get_pixel(centre, ahead).0, CHOSEN, "1.5 m ahead is 1.5 m up");
        assert_ne!(img.get_pixel(centre, (centre as f64 + 1.5 * ppm) as u32).0, CHOSEN, "nothing behind");
    }
}
