//! The logic of `image_probe`: deterministic, self-describing frames and the receiver's checks.
//!
//! Frame `seq` carries `seq` in its first 8 bytes and a pattern derived from `(seed, seq)` after
//! that, so a receiver can rebuild the exact bytes it should have got and detect loss, reordering
//! and corruption without any side channel.

use serde::{Deserialize, Serialize};

use navid_ros::params::{require_within, MAX_PERIOD_S};
use navid_ros::{require, NodeParameters, ParamError};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Publish,
    Receive,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ProbeParams {
    /// `publish` synthetic frames or `receive` and check them.
    pub mode: Mode,
    pub topic: String,
    pub width: i64,
    pub height: i64,
    /// rgb8, bgr8, mono8 or 32FC1.
    pub encoding: String,
    pub rate_hz: f64,
    /// Publish: frames = rate_hz * duration_s. Receive: give up after this long (plus a margin).
    pub duration_s: f64,
    /// Receive: stop once this many frames arrived (0: run for duration_s).
    pub expected_count: i64,
    /// `reliable` (lossless) or `sensor_data` (best effort, what cameras publish).
    pub qos: navid_ros::qos::SubscriptionQos,
    /// `raw` (sensor_msgs/Image on `topic`) or `compressed` (lossless PNG
    /// sensor_msgs/CompressedImage on `topic/compressed`).
    pub transport: navid_ros::ImageTransport,
    pub qos_depth: i64,
    pub frame_id: String,
    pub seed: i64,
    /// Receive: write a JSON report here ("" for none).
    pub report_path: String,
    /// Publish: wait this long for a subscriber before sending the first frame.
    pub wait_for_subscriber_s: f64,
}

impl Default for ProbeParams {
    fn default() -> Self {
        ProbeParams {
            mode: Mode::Publish,
            topic: "/probe/image".into(),
            width: 640,
            height: 480,
            encoding: "rgb8".into(),
            rate_hz: 30.0,
            duration_s: 10.0,
            expected_count: 0,
            qos: navid_ros::qos::SubscriptionQos::Reliable,
            transport: navid_ros::ImageTransport::Raw,
            qos_depth: 30,
            frame_id: "camera_link".into(),
            seed: 1,
            report_path: String::new(),
            wait_for_subscriber_s: 10.0,
        }
    }
}

impl NodeParameters for ProbeParams {
    fn validate(&self) -> Result<(), ParamError> {
        require((1..=8192).contains(&self.width), "width", self.width, "must be in 1..=8192 pixels")?;
        require((1..=8192).contains(&self.height), "height", self.height, "must be in 1..=8192 pixels")?;
        let bpp = navid_msgs::image::PixelEncoding::parse(&self.encoding).map(|e| e.bytes_per_pixel());
        require(bpp.is_ok(), "encoding", &self.encoding, "must be rgb8, bgr8, mono8 or 32FC1")?;
        require(
            self.width * self.height * bpp.unwrap_or(1) as i64 >= 8,
            "width",
            self.width,
            "a frame must hold at least 8 bytes (its sequence number)",
        )?;
        require(
            self.transport == navid_ros::ImageTransport::Raw || matches!(self.encoding.as_str(), "rgb8" | "mono8"),
            "encoding",
            &self.encoding,
            "compressed transport carries rgb8 or mono8",
        )?;
        require(self.rate_hz > 0.0 && self.rate_hz <= 1000.0, "rate_hz", self.rate_hz, "must be in (0, 1000]")?;
        require_within("duration_s", self.duration_s, 1e-3, MAX_PERIOD_S)?;
        require(self.expected_count >= 0, "expected_count", self.expected_count, "must be >= 0")?;
        require((1..=10_000).contains(&self.qos_depth), "qos_depth", self.qos_depth, "must be in 1..=10000")?;
        require_within("wait_for_subscriber_s", self.wait_for_subscriber_s, 0.0, MAX_PERIOD_S)
    }
}

impl ProbeParams {
    pub fn frame_bytes(&self) -> usize {
        let bpp = navid_msgs::image::PixelEncoding::parse(&self.encoding).map(|e| e.bytes_per_pixel()).unwrap_or(1);
        self.width as usize * self.height as usize * bpp
    }

    /// Frames a publisher sends: rate x duration, at least one.
    pub fn frame_count(&self) -> u64 {
        ((self.rate_hz * self.duration_s).round() as u64).max(1)
    }
}

/// The payload of frame `seq`: `seq` little-endian, then xorshift64* output seeded by (seed, seq).
pub fn frame_payload(seed: u64, seq: u64, len: usize) -> Vec<u8> {
    let mut data = vec![0u8; len];
    fill_payload(seed, seq, &mut data);
    data
}

fn fill_payload(seed: u64, seq: u64, data: &mut [u8]) {
    let head = seq.to_le_bytes();
    let n = data.len().min(8);
    data[..n].copy_from_slice(&head[..n]);
    let mut state = (seed ^ 0x9E37_79B9_7F4A_7C15).wrapping_add(seq.wrapping_mul(0xBF58_476D_1CE4_E5B9)) | 1;
    for chunk in data[n..].chunks_mut(8) {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let word = state.wrapping_mul(0x2545_F491_4F6C_DD1D).to_le_bytes();
        chunk.copy_from_slice(&word[..chunk.len()]);
    }
}

/// The sequence number a payload claims to be.
pub fn payload_seq(data: &[u8]) -> Option<u64> {
    data.get(..8).map(|b| u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
}

/// What the receiver saw.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct ReceiveReport {
    pub topic: String,
    pub width: u32,
    pub height: u32,
    pub encoding: String,
    pub frame_bytes: usize,
    pub received: u64,
    /// Frames whose bytes differ from what their sequence number says they must be.
    pub corrupt: u64,
    /// Frames that arrived with a sequence number not greater than the previous one.
    pub out_of_order: u64,
    /// Sequence numbers skipped between the first and the last frame received.
    pub missing: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Publish stamp to receive time, on the same host's wall clock.
    pub latency_ms_p50: f64,
    pub latency_ms_p95: f64,
    pub latency_ms_max: f64,
    /// From the first to the last frame received.
    pub span_s: f64,
    pub frames_per_s: f64,
    pub mib_per_s: f64,
}

/// Accumulates the receiver's checks frame by frame.
#[derive(Debug)]
pub struct FrameChecker {
    seed: u64,
    expected: Vec<u8>,
    report: ReceiveReport,
    latencies_ms: Vec<f64>,
    first_arrival_s: Option<f64>,
    last_arrival_s: f64,
}

impl FrameChecker {
    pub fn new(params: &ProbeParams, topic: String) -> Self {
        FrameChecker {
            seed: params.seed as u64,
            expected: vec![0; params.frame_bytes()],
            report: ReceiveReport {
                topic,
                width: params.width as u32,
                height: params.height as u32,
                encoding: params.encoding.clone(),
                frame_bytes: params.frame_bytes(),
                ..ReceiveReport::default()
            },
            latencies_ms: Vec::new(),
            first_arrival_s: None,
            last_arrival_s: 0.0,
        }
    }

    /// Check one frame: its packed pixel bytes, its stamp and its arrival time (seconds).
    pub fn on_frame(&mut self, data: &[u8], stamp_s: f64, arrival_s: f64) {
        let r = &mut self.report;
        r.received += 1;
        let seq = payload_seq(data);
        let intact = match seq {
            Some(seq) if data.len() == self.expected.len() => {
                fill_payload(self.seed, seq, &mut self.expected);
                data == self.expected.as_slice()
            }
            _ => false,
        };
        if !intact {
            r.corrupt += 1;
        }
        if let Some(seq) = seq.filter(|_| intact) {
            match r.last_seq {
                Some(last) if seq <= last => r.out_of_order += 1,
                Some(last) => {
                    r.missing += seq - last - 1;
                    r.last_seq = Some(seq);
                }
                None => {
                    r.first_seq = Some(seq);
                    r.last_seq = Some(seq);
                }
            }
        }
        self.latencies_ms.push((arrival_s - stamp_s) * 1e3);
        self.first_arrival_s.get_or_insert(arrival_s);
        self.last_arrival_s = arrival_s;
    }

    pub fn received(&self) -> u64 {
        self.report.received
    }

    pub fn finish(mut self) -> ReceiveReport {
        let mut lat = std::mem::take(&mut self.latencies_ms);
        lat.sort_by(f64::total_cmp);
        let pct = |p: f64| if lat.is_empty() { 0.0 } else { lat[((lat.len() - 1) as f64 * p).round() as usize] };
        let r = &mut self.report;
        r.latency_ms_p50 = pct(0.5);
        r.latency_ms_p95 = pct(0.95);
        r.latency_ms_max = lat.last().copied().unwrap_or(0.0);
        r.span_s = self.first_arrival_s.map(|f| self.last_arrival_s - f).unwrap_or(0.0);
        if r.span_s > 0.0 && r.received > 1 {
            r.frames_per_s = (r.received - 1) as f64 / r.span_s;
            r.mib_per_s = r.frames_per_s * r.frame_bytes as f64 / (1024.0 * 1024.0);
        }
        self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ProbeParams {
        ProbeParams { width: 16, height: 4, ..ProbeParams::default() }
    }

    #[test]
    fn payload_is_deterministic_and_carries_its_seq() {
        let a = frame_payload(1, 42, 100);
        assert_eq!(a, frame_payload(1, 42, 100));
        assert_ne!(a, frame_payload(1, 43, 100));
        assert_ne!(a, frame_payload(2, 42, 100));
        assert_eq!(payload_seq(&a), Some(42));
    }

    #[test]
    fn checker_counts_loss_reorder_and_corruption() {
        let p = params();
        let mut c = FrameChecker::new(&p, "/t".into());
        let n = p.frame_bytes();
        c.on_frame(&frame_payload(1, 0, n), 0.0, 0.010);
        c.on_frame(&frame_payload(1, 1, n), 0.1, 0.112);
        c.on_frame(&frame_payload(1, 4, n), 0.4, 0.405); // 2 and 3 lost
        c.on_frame(&frame_payload(1, 3, n), 0.3, 0.450); // late
        let mut bad = frame_payload(1, 5, n);
        bad[20] ^= 1;
        c.on_frame(&bad, 0.5, 0.51);
        let r = c.finish();
        assert_eq!((r.received, r.missing, r.out_of_order, r.corrupt), (5, 2, 1, 1));
        assert_eq!((r.first_seq, r.last_seq), (Some(0), Some(4)));
        assert!((r.latency_ms_p50 - 10.0).abs() < 1e-6, "{}", r.latency_ms_p50);
    }

    #[test]
    fn clean_stream_reports_no_problems() {
        let p = params();
        let mut c = FrameChecker::new(&p, "/t".into());
        for seq in 0..10 {
            c.on_frame(&frame_payload(1, seq, p.frame_bytes()), seq as f64, seq as f64 + 0.001);
        }
        let r = c.finish();
        assert_eq!((r.received, r.missing, r.out_of_order, r.corrupt), (10, 0, 0, 0));
        assert!((r.frames_per_s - 1.0).abs() < 1e-9);
    }

    #[test]
    fn validation_rejects_out_of_range_values() {
        let bad = ProbeParams { rate_hz: -1.0, ..ProbeParams::default() };
        assert_eq!(bad.validate().unwrap_err().to_string(), "parameter 'rate_hz' = '-1': must be in (0, 1000]");
        let bad = ProbeParams { encoding: "yuv".into(), ..ProbeParams::default() };
        assert!(bad.validate().is_err());
        assert!(ProbeParams::default().validate().is_ok());
    }
}
