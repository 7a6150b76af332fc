//! `navid bench perception`: depth inference per frame (a depth model at several camera sizes,
//! through the chosen backend — one per process) and TSDF integration + cost grid per frame, on
//! synthetic frames. Prints medians and 95th percentiles; never asserted in tests.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use navid_core::camera::{body_from_optical, planar};
use navid_core::depth_scale::GroundFitConfig;
use navid_core::local_map::{Fusion, LocalMap};
use navid_core::{CostmapConfig, PinholeCamera, TsdfConfig};
use navid_depth::{Augmentation, DepthEstimator, RuntimeOptions};
use serde::Serialize;

use crate::bench::quantile;

#[derive(Serialize, Debug, Clone)]
pub struct PerceptionRow {
    pub stage: String,
    pub size: String,
    pub p50_ms: f64,
    pub p95_ms: f64,
}

impl PerceptionRow {
    fn new(stage: impl Into<String>, (w, h): (u32, u32), (p50_ms, p95_ms): (f64, f64)) -> Self {
        PerceptionRow { stage: stage.into(), size: format!("{w}x{h}"), p50_ms, p95_ms }
    }
}

fn timed(repeats: usize, mut f: impl FnMut() -> Result<()>) -> Result<(f64, f64)> {
    f()?; // warm-up
    let mut ms = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok((quantile(&ms, 0.5), quantile(&ms, 0.95)))
}

/// A textured synthetic camera frame.
fn frame(w: u32, h: u32) -> Vec<u8> {
    (0..h)
        .flat_map(|y| {
            (0..w).flat_map(move |x| [((x * 7 + y * 3) % 256) as u8, ((x + 2 * y) % 256) as u8, ((x ^ y) % 256) as u8])
        })
        .collect()
}

fn camera(w: u32, h: u32) -> PinholeCamera {
    let f = w as f64 / 2.0; // 90 degrees horizontal field of view
    PinholeCamera::from_k(&[f, 0.0, w as f64 / 2.0, 0.0, f, h as f64 / 2.0, 0.0, 0.0, 1.0], w, h).expect("valid camera")
}

pub fn depth_rows(
    model: &Path,
    runtime: &RuntimeOptions,
    augmentation: Augmentation,
    sizes: &[(u32, u32)],
    repeats: usize,
) -> Result<(String, Vec<PerceptionRow>)> {
    let mut estimator = DepthEstimator::load(model, runtime)?;
    estimator.set_augmentation(augmentation)?;
    let name = format!(
        "{} on {}, test-time augmentation {} ({} passes)",
        estimator.config().name,
        estimator.runtime(),
        augmentation.mode.as_str(),
        augmentation.mode.views().len()
    );
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let rgb = frame(w, h);
        let (iw, ih) = estimator.config().input_size(w, h);
        let times = timed(repeats, || {
            estimator.estimate(&rgb, w, h, None, &GroundFitConfig::default())?;
            Ok(())
        })?;
        rows.push(PerceptionRow::new(format!("depth ({iw}x{ih} network input)"), (w, h), times));
    }
    Ok((name, rows))
}

/// Decoding a camera frame as the nodes receive it: JPEG (`CompressedImage`, quality 90) and raw
/// rgb8 (`Image` to pixels), on a textured frame of each size.
pub fn decode_rows(sizes: &[(u32, u32)], repeats: usize) -> Result<Vec<PerceptionRow>> {
    use navid_msgs::sensor_msgs::{CompressedImage, Image};
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let pixels: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                let n = (x.wrapping_mul(7919) ^ y.wrapping_mul(104_729)) % 61;
                [(x * 255 / w) as u8, (y * 255 / h) as u8, (n * 4) as u8]
            })
            .collect();
        let rgb = image::RgbImage::from_raw(w, h, pixels.clone()).context("test frame")?;
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&rgb)
            .context("encoding the test frame")?;
        let compressed = CompressedImage { format: "jpeg".into(), data: jpeg, ..Default::default() };
        let times = timed(repeats, || {
            std::hint::black_box(compressed.decode().map_err(|e| anyhow::anyhow!("{e}"))?);
            Ok(())
        })?;
        rows.push(PerceptionRow::new("image decode (JPEG)", (w, h), times));
        let raw =
            Image { height: h, width: w, encoding: "rgb8".into(), step: w * 3, data: pixels, ..Default::default() };
        let times = timed(repeats, || {
            std::hint::black_box(raw.to_pixel_buffer().map_err(|e| anyhow::anyhow!("{e}"))?);
            Ok(())
        })?;
        rows.push(PerceptionRow::new("image decode (raw rgb8)", (w, h), times));
    }
    Ok(rows)
}

/// TSDF integration and cost grid for a view of a floor with a wall 3 m ahead.
pub fn map_rows(sizes: &[(u32, u32)], repeats: usize) -> Result<Vec<PerceptionRow>> {
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let cam = camera(w, h);
        let mount = planar(0.0, 0.0, 0.0) * nalgebra::Isometry3::translation(0.0, 0.0, 0.5) * body_from_optical();
        // Floor below the horizon (camera 0.5 m up), a wall at 3 m above it.
        let depth: Vec<f32> = (0..h)
            .flat_map(|v| {
                let dv = (v as f64 + 0.5 - h as f64 / 2.0) / cam.fy;
                (0..w).map(move |_| if dv > 0.5 / 3.0 { (0.5 / dv) as f32 } else { 3.0 })
            })
            .collect();
        let mut map = LocalMap::new(TsdfConfig::default(), CostmapConfig::default(), Fusion::Fused)
            .map_err(anyhow::Error::msg)?;
        let mut k = 0u32;
        let times = timed(repeats, || {
            // The robot creeps forward so the window keeps following.
            k += 1;
            let x = 0.02 * k as f64;
            map.integrate(&depth, &cam, &(planar(x, 0.0, 0.0) * mount), [x, 0.0]).map_err(anyhow::Error::msg)?;
            Ok(())
        })?;
        rows.push(PerceptionRow::new("TSDF integration", (w, h), times));
        let times = timed(repeats, || {
            std::hint::black_box(map.grid([0.0, 0.0]));
            Ok(())
        })?;
        rows.push(PerceptionRow::new("cost grid (240x240 cells)", (w, h), times));
    }
    Ok(rows)
}

pub fn table(rows: &[PerceptionRow], title: &str) -> String {
    let mut s = format!("{title}\n\n| stage | camera frame | p50 | p95 |\n|---|---|---|---|\n");
    for r in rows {
        s += &format!("| {} | {} | {:.1} ms | {:.1} ms |\n", r.stage, r.size, r.p50_ms, r.p95_ms);
    }
    s
}

/// Everything `navid bench perception` measures: decoding, depth per model, and (unless
/// `depth_only`) the local map, as Markdown sections ending with the command, with every row
/// for summaries.
pub fn report(
    models: &[std::path::PathBuf],
    runtime: &RuntimeOptions,
    augmentation: Augmentation,
    sizes: &[(u32, u32)],
    repeats: usize,
    depth_only: bool,
) -> Result<(String, Vec<PerceptionRow>)> {
    let mut all = decode_rows(sizes, repeats)?;
    let mut text = table(&all, "Camera frame decoding");
    for model in models {
        let (name, rows) = depth_rows(model, runtime, augmentation, sizes, repeats)
            .with_context(|| format!("depth model {}", model.display()))?;
        text += &table(&rows, &format!("\nDepth: {name}"));
        all.extend(rows);
    }
    if !depth_only {
        let rows = map_rows(sizes, repeats)?;
        text += &table(&rows, "\nLocal map (default TSDF and cost settings)");
        all.extend(rows);
    }
    let model_args: String = models.iter().map(|m| format!(" --model {}", m.display())).collect();
    text += &format!(
        "\n`navid bench perception --backend {} --augmentation {} --threads {}{model_args} --repeats {repeats}{}`\n",
        runtime.backend.as_str(),
        augmentation.mode.as_str(),
        runtime.threads,
        if depth_only { " --depth-only" } else { "" }
    );
    Ok((text, all))
}
