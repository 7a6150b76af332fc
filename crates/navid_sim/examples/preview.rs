//! Writes a top-down picture and a camera view of a generated world (development aid).
use navid_sim::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = if args.get(1).map(|s| s.as_str()) == Some("outdoor") { WorldKind::Outdoor } else { WorldKind::Indoor };
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let w = generate::generate(kind, seed, "preview");
    let g = SceneGeometry::new(&w);
    topdown::TopDown::new(&w, 20.0, 1600).save_png("/tmp/topdown.png").unwrap();
    println!("{} walls, {} blocks, {} cylinders", w.walls.len(), w.blocks.len(), w.cylinders.len());
    for b in &w.blocks {
        if b.height > 1.0 {
            println!("{:?} {}", b.polygon, b.height);
        }
    }
    let scene = Scene::new(&g, Appearance::randomised(&g, &Randomisation::default(), seed));
    let mut r = Renderer::new(CameraConfig { width: 320, height: 240, ..Default::default() }).unwrap();
    // Find a free pose near the middle.
    let (mut x, mut y) = (w.bounds.width() * 0.5, w.bounds.height() * 0.5);
    'f: for dy in 0..40 {
        for dx in 0..40 {
            let (px, py) = (x + dx as f32 * 0.5, y + dy as f32 * 0.5 - 10.0);
            if g.clearance(px, py) > 0.5 {
                x = px;
                y = py;
                break 'f;
            }
        }
    }
    let f = r.render(&scene, Pose2::new(x as f64, y as f64, 0.3), 0);
    image::RgbImage::from_raw(f.width, f.height, f.rgb).unwrap().save("/tmp/view.png").unwrap();
    let t = std::time::Instant::now();
    let mut small = Renderer::new(CameraConfig::default()).unwrap();
    let n = 300;
    for i in 0..n {
        let _ = small.render(&scene, Pose2::new(x as f64, y as f64, 0.3 + i as f64 * 0.01), i);
    }
    println!("{:.1} fps at 160x120", n as f64 / t.elapsed().as_secs_f64());
}
