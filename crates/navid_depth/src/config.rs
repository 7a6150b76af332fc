//! The model config that sits next to an ONNX depth model (`depth_model.yaml`): what the network
//! expects as input and what its output means.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::DepthError;

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ResizeMode {
    /// Pillow's antialiased bilinear filter (what navid's training uses).
    #[default]
    Bilinear,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ChannelOrder {
    #[default]
    Rgb,
    Bgr,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OutputKind {
    /// Depth along the optical axis in metres.
    MetricDepth,
    /// Disparity up to an unknown scale and shift (Depth Anything V2's relative models);
    /// metric depth comes from a per-frame ground-plane fit (`navid_core::depth_scale`).
    RelativeDisparity,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// The graph's input name; empty: its first input.
    #[serde(default)]
    pub name: String,
    /// A fixed input size (both set), or ...
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// ... scale the image so its shorter side is at least `size` keeping the aspect ratio, then
    /// round both sides to a multiple of `multiple_of` (Depth Anything V2: 518 and 14).
    pub size: Option<u32>,
    #[serde(default = "one")]
    pub multiple_of: u32,
    #[serde(default)]
    pub resize: ResizeMode,
    #[serde(default)]
    pub channel_order: ChannelOrder,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

fn one() -> u32 {
    1
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// The graph's output name; empty: its first output.
    #[serde(default)]
    pub name: String,
    pub kind: OutputKind,
    /// Depths beyond this are unknown (NaN) in the published image.
    pub max_depth_m: f32,
    /// Depths below this are unknown.
    #[serde(default = "min_depth")]
    pub min_depth_m: f32,
    /// A second output with the network's own estimate of each pixel's error, if it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintySpec>,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum UncertaintyKind {
    /// The expected absolute error of log depth, about the relative depth error (0.03: 3 %).
    LogAbsError,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// The graph's output name.
    pub name: String,
    pub kind: UncertaintyKind,
}

fn min_depth() -> f32 {
    0.05
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DepthModelConfig {
    pub name: String,
    pub input: InputSpec,
    pub output: OutputSpec,
    /// Where the model came from (free-form; navid's training writes it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<serde_yaml::Value>,
}

impl DepthModelConfig {
    pub fn from_file(path: &Path) -> Result<Self, DepthError> {
        let text = std::fs::read_to_string(path).map_err(|e| DepthError::Io { path: path.to_path_buf(), source: e })?;
        let config: Self = serde_yaml::from_str(&text)
            .map_err(|e| DepthError::Config { path: path.to_path_buf(), reason: e.to_string() })?;
        config.validate().map_err(|reason| DepthError::Config { path: path.to_path_buf(), reason })?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), String> {
        let i = &self.input;
        match (i.width, i.height, i.size) {
            (Some(w), Some(h), None) if w > 0 && h > 0 => {}
            (None, None, Some(s)) if s > 0 => {}
            _ => return Err("input needs either width and height (both > 0) or size (> 0), not both".into()),
        }
        if i.multiple_of == 0 {
            return Err("input.multiple_of must be at least 1".into());
        }
        if i.std.iter().any(|s| !(s.is_finite() && *s > 0.0)) || i.mean.iter().any(|m| !m.is_finite()) {
            return Err("input.mean must be finite and input.std positive".into());
        }
        let o = &self.output;
        if o.uncertainty.as_ref().is_some_and(|u| u.name.is_empty() || u.name == o.name) {
            return Err("output.uncertainty.name must name a second output of the graph".into());
        }
        if !(o.min_depth_m >= 0.0 && o.max_depth_m > o.min_depth_m && o.max_depth_m.is_finite()) {
            return Err(format!("output depth range {}..{} m is empty", o.min_depth_m, o.max_depth_m));
        }
        Ok(())
    }

    /// The network input size for a camera image of `width` x `height`.
    pub fn input_size(&self, width: u32, height: u32) -> (u32, u32) {
        let i = &self.input;
        if let (Some(w), Some(h)) = (i.width, i.height) {
            return (w, h);
        }
        let size = i.size.unwrap_or(1) as f64;
        let scale = (size / width.max(1) as f64).max(size / height.max(1) as f64);
        let m = i.multiple_of as f64;
        // Depth Anything's "lower bound" rounding: the nearest multiple, or the next one up when
        // the nearest falls below the target size.
        let fit = |x: f64| {
            let y = (x * scale / m).round() * m;
            let y = if y < size { (x * scale / m).ceil() * m } else { y };
            y.max(m) as u32
        };
        (fit(width as f64), fit(height as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dav2() -> DepthModelConfig {
        serde_yaml::from_str(
            "name: dav2\ninput: {size: 518, multiple_of: 14, mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225]}\n\
             output: {kind: relative_disparity, max_depth_m: 20}\n",
        )
        .unwrap()
    }

    #[test]
    fn depth_anything_sizes_are_multiples_of_14_with_the_short_side_at_least_518() {
        let c = dav2();
        c.validate().unwrap();
        assert_eq!(c.input_size(518, 518), (518, 518));
        let (w, h) = c.input_size(640, 480);
        assert_eq!((w % 14, h % 14), (0, 0));
        assert!(h >= 518 && (w as f64 / h as f64 - 640.0 / 480.0).abs() < 0.03, "{w}x{h}");
        assert_eq!(c.output.min_depth_m, 0.05);
        assert_eq!(c.output.uncertainty, None);
    }

    #[test]
    fn fixed_sizes_and_bad_configs() {
        let mut c = dav2();
        c.input.size = None;
        assert!(c.validate().is_err());
        c.input.width = Some(160);
        c.input.height = Some(120);
        c.validate().unwrap();
        assert_eq!(c.input_size(640, 480), (160, 120));
        c.output.uncertainty = Some(UncertaintySpec { name: String::new(), kind: UncertaintyKind::LogAbsError });
        assert!(c.validate().unwrap_err().contains("uncertainty"));
        c.output.uncertainty = Some(UncertaintySpec { name: "error".into(), kind: UncertaintyKind::LogAbsError });
        c.validate().unwrap();
        c.input.std[1] = 0.0;
        assert!(c.validate().unwrap_err().contains("std"));
        let bad: Result<DepthModelConfig, _> = serde_yaml::from_str("name: x\ninput: {size: 1, mean: [0,0,0], std: [1,1,1], colour: rgb}\noutput: {kind: metric_depth, max_depth_m: 5}\n");
        assert!(bad.unwrap_err().to_string().contains("colour"));
    }
}
