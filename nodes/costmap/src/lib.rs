//! The logic of `costmap_node`: parameters, and a state machine that fuses each depth image into
//! a local TSDF in the odom frame at the robot's pose for that image's stamp (odometry or TF
//! odom → base_link, interpolated), then derives the cost grid around the robot. Outputs are a
//! `nav_msgs/OccupancyGrid` (0–100, −1 unobserved, for viewers) and a `navid_msgs/CostGrid`
//! (exact costs, for the planner).

use nalgebra::Isometry3;
use navid_core::camera::{optical_mount, planar};
use navid_core::contacts::{BumperConfig, ContactMarks};
use navid_core::costmap::Occupancy;
use navid_core::local_map::{Fusion, LocalMap};
use navid_core::pose_track::PoseTrack;
use navid_core::{CostGrid, CostmapConfig, IntegrationStats, PinholeCamera, TsdfConfig};
use navid_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use navid_msgs::geometry_msgs::{PointStamped, TransformStamped};
use navid_msgs::nav_msgs::{MapMetaData, OccupancyGrid, Odometry};
use navid_msgs::navid::CostGrid as CostGridMsg;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::std_msgs::Header;
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::diagnostics::RejectionCounts;
use navid_ros::params::{require_frame, require_period, require_pose_or_empty, require_within};
use navid_ros::qos::SubscriptionQos;
use navid_ros::tf::{same_frame, TfTree};
use navid_ros::{NodeParameters, ParamError};
use serde::{Deserialize, Serialize};

/// Where depth comes from.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DepthSource {
    /// depth_node's output: depth/image + depth/camera_info.
    #[default]
    Estimated,
    /// The simulator's ground truth: sim/depth + camera/camera_info (ablations).
    GroundTruth,
}

impl DepthSource {
    /// (depth topic, camera info topic)
    pub fn topics(self) -> (&'static str, &'static str) {
        match self {
            DepthSource::Estimated => ("depth/image", "depth/camera_info"),
            DepthSource::GroundTruth => ("sim/depth", "camera/camera_info"),
        }
    }
}

/// Where the robot pose in odom comes from.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// nav_msgs/Odometry on `odom`.
    #[default]
    Odom,
    /// The odom → base_link transform on /tf.
    Tf,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CostmapParams {
    pub depth_source: DepthSource,
    pub depth_qos: SubscriptionQos,
    pub pose_source: PoseSource,
    /// The fixed frame the map lives in.
    pub odom_frame: String,
    pub base_frame: String,
    /// Pose of the camera body frame (x forward, z up) in base_link: [x, y, z, roll, pitch, yaw]
    /// (metres, radians). Empty: from /tf_static (base_link → the depth image's frame).
    pub base_from_camera: Vec<f64>,
    pub fusion: Fusion,
    /// A depth frame stamped up to this long after the newest pose uses that pose; later frames
    /// wait for odometry to catch up.
    pub pose_tolerance_s: f64,
    /// Drop a waiting depth frame when a newer one arrives.
    pub drop_frames: bool,
    pub diagnostics_period_s: f64,
    pub tsdf: TsdfConfig,
    pub costmap: CostmapConfig,
    /// Contact points on `bumper` (geometry_msgs/PointStamped in base_frame) become obstacles.
    pub bumper: BumperConfig,
}

impl Default for CostmapParams {
    fn default() -> Self {
        CostmapParams {
            depth_source: DepthSource::Estimated,
            depth_qos: SubscriptionQos::SensorData,
            pose_source: PoseSource::Odom,
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            base_from_camera: Vec::new(),
            fusion: Fusion::Fused,
            pose_tolerance_s: 0.1,
            drop_frames: true,
            diagnostics_period_s: 1.0,
            // Estimated depth (the default source) is less accurate far away: near views outvote
            // far ones. Ground truth needs no falloff (`tsdf.weight_falloff_m:=0.0`).
            tsdf: TsdfConfig { weight_falloff_m: 2.0, ..TsdfConfig::default() },
            costmap: CostmapConfig::default(),
            bumper: BumperConfig::default(),
        }
    }
}

impl NodeParameters for CostmapParams {
    fn validate(&self) -> Result<(), ParamError> {
        require_pose_or_empty("base_from_camera", &self.base_from_camera)?;
        require_period("diagnostics_period_s", self.diagnostics_period_s)?;
        require_within("pose_tolerance_s", self.pose_tolerance_s, 0.0, 10.0)?;
        require_frame("odom_frame", &self.odom_frame)?;
        require_frame("base_frame", &self.base_frame)?;
        self.tsdf.validate().map_err(|e| ParamError::from(e.within("tsdf")))?;
        self.costmap.validate_at(self.tsdf.voxel_m).map_err(|e| ParamError::from(e.within("costmap")))?;
        require_within("bumper.radius_m", self.bumper.radius_m, 0.0, 1.0)?;
        require_within("bumper.behind_m", self.bumper.behind_m, 0.0, 1.0)?;
        require_within("bumper.keep_s", self.bumper.keep_s, 0.0, 3600.0)?;
        Ok(())
    }
}

impl CostmapParams {
    /// `base_from_camera` as base_link ← optical frame, when given.
    pub fn base_from_optical(&self) -> Option<Isometry3<f64>> {
        optical_mount(&self.base_from_camera)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrameError {
    #[error("waiting for camera_info")]
    NoCameraInfo,
    #[error("depth encoding '{0}' (expected 32FC1 metres)")]
    Encoding(String),
    #[error("depth image: {0}")]
    Image(String),
    #[error("no transform {base} → {frame} (set base_from_camera or publish it on /tf_static)")]
    NoMounting { base: String, frame: String },
    #[error("no robot pose at {stamp:.3} s (poses cover {covered})")]
    NoPose { stamp: f64, covered: String },
    /// Newer than every pose so far: held until odometry passes its stamp.
    #[error("waiting for a robot pose at {stamp:.3} s")]
    WaitingForPose { stamp: f64 },
    #[error("camera_info: {0}")]
    Camera(String),
}

impl FrameError {
    /// The short name /diagnostics counts this rejection under (`frames_rejected.<reason>`).
    pub fn reason(&self) -> &'static str {
        match self {
            FrameError::NoCameraInfo => "no_camera_info",
            FrameError::Encoding(_) => "encoding",
            FrameError::Image(_) => "image",
            FrameError::NoMounting { .. } => "no_mounting",
            FrameError::NoPose { .. } => "no_pose",
            FrameError::WaitingForPose { .. } => "waiting_for_pose",
            FrameError::Camera(_) => "camera_info",
        }
    }
}

/// One published map.
pub struct CostmapOutput {
    pub occupancy_grid: OccupancyGrid,
    pub cost_grid: CostGridMsg,
    pub stats: IntegrationStats,
}

#[derive(Default)]
struct Counters {
    frames: u64,
    rejected: RejectionCounts,
    invalid_pixels: u64,
    used_pixels: u64,
    bumper_contacts: u64,
    bumper_rejected: u64,
}

/// Depth frames kept while waiting for odometry; beyond this the oldest is dropped.
pub const MAX_WAITING_FRAMES: usize = 8;

/// How much newer than the newest pose a bumper contact may be and still use it.
pub const CONTACT_POSE_TOLERANCE_S: f64 = 0.5;

pub struct CostmapCore {
    params: CostmapParams,
    map: LocalMap,
    camera_info: Option<CameraInfo>,
    held: Option<Image>,
    /// Depth frames newer than every pose, oldest first.
    waiting_for_pose: Vec<Image>,
    tf: TfTree,
    poses: PoseTrack,
    contacts: ContactMarks,
    counters: Counters,
    last_error: Option<String>,
    last_integrate_ms: f64,
    last_grid_ms: f64,
}

impl CostmapCore {
    pub fn new(params: CostmapParams) -> Result<Self, String> {
        let map = LocalMap::new(params.tsdf.clone(), params.costmap.clone(), params.fusion)?;
        let contacts = ContactMarks::new(params.bumper.clone());
        Ok(CostmapCore {
            contacts,
            params,
            map,
            camera_info: None,
            held: None,
            waiting_for_pose: Vec::new(),
            tf: TfTree::default(),
            poses: PoseTrack::new(Vec::new()),
            counters: Counters::default(),
            last_error: None,
            last_integrate_ms: 0.0,
            last_grid_ms: 0.0,
        })
    }

    pub fn params(&self) -> &CostmapParams {
        &self.params
    }

    /// The latest calibration. A depth frame that arrived before the first one is fused now.
    pub fn on_camera_info(&mut self, info: CameraInfo) -> Option<Result<CostmapOutput, FrameError>> {
        self.camera_info = Some(info);
        let held = self.held.take()?;
        Some(self.on_depth(&held))
    }

    pub fn on_tf_static(&mut self, msg: &TFMessage) {
        self.tf.add(&msg.transforms);
    }

    /// /tf: with `pose_source: tf`, odom → base_link transforms become robot poses. Returns the
    /// maps of held depth frames the new poses cover.
    pub fn on_tf(&mut self, msg: &TFMessage) -> Vec<Result<CostmapOutput, FrameError>> {
        if self.params.pose_source != PoseSource::Tf {
            return Vec::new();
        }
        for t in &msg.transforms {
            if same_frame(&t.header.frame_id, &self.params.odom_frame)
                && same_frame(&t.child_frame_id, &self.params.base_frame)
            {
                self.add_pose(t.header.stamp.to_secs_f64(), planar_of_transform(t));
            }
        }
        self.release_covered_frames()
    }

    /// Odometry (with `pose_source: odom`). Returns the maps of held depth frames it covers.
    pub fn on_odom(&mut self, odom: &Odometry) -> Vec<Result<CostmapOutput, FrameError>> {
        if self.params.pose_source != PoseSource::Odom {
            return Vec::new();
        }
        let p = &odom.pose.pose;
        self.add_pose(odom.header.stamp.to_secs_f64(), [p.position.x, p.position.y, p.orientation.yaw()]);
        self.release_covered_frames()
    }

    /// A bumper contact (a point of base_frame): marked in odom at the robot's pose for its
    /// stamp, it is an obstacle in every map until `bumper.keep_s` after it was last reported.
    /// Rejected (counted on diagnostics) in another frame or without a pose near its stamp.
    pub fn on_bumper(&mut self, contact: &PointStamped) -> bool {
        let stamp = contact.header.stamp.to_secs_f64();
        // A robot against a solid is not moving, and a contact and its odometry are published
        // together but may arrive in either order: a slightly newer contact takes the newest pose.
        let pose = if same_frame(&contact.header.frame_id, &self.params.base_frame) {
            self.pose_at(stamp, CONTACT_POSE_TOLERANCE_S).ok()
        } else {
            None
        };
        let taken = pose.is_some_and(|[x, y, yaw]| {
            let (s, c) = yaw.sin_cos();
            let p = &contact.point;
            self.contacts.add_touch(stamp, [x, y], [x + c * p.x - s * p.y, y + s * p.x + c * p.y])
        });
        if taken {
            self.counters.bumper_contacts += 1;
        } else if self.params.bumper.enabled {
            self.counters.bumper_rejected += 1;
        }
        taken
    }

    /// Held depth frames whose stamps the poses now cover, fused in stamp order.
    fn release_covered_frames(&mut self) -> Vec<Result<CostmapOutput, FrameError>> {
        let Some(last) = self.poses.last_stamp() else { return Vec::new() };
        let tolerance = self.params.pose_tolerance_s;
        let (ready, waiting): (Vec<Image>, Vec<Image>) = std::mem::take(&mut self.waiting_for_pose)
            .into_iter()
            .partition(|i| i.header.stamp.to_secs_f64() <= last + tolerance);
        self.waiting_for_pose = waiting;
        ready.iter().map(|image| self.on_depth(image)).collect()
    }

    fn add_pose(&mut self, stamp: f64, pose: [f64; 3]) {
        if [stamp, pose[0], pose[1], pose[2]].iter().all(|v| v.is_finite()) {
            self.poses.push(stamp, pose);
            // A few seconds of history is plenty for interpolating depth stamps.
            self.poses.forget_before(stamp - 5.0);
        }
    }

    /// The pose at `stamp`: interpolated, or the newest one when `stamp` is up to `tolerance_s`
    /// newer than it.
    fn pose_at(&self, stamp: f64, tolerance_s: f64) -> Result<[f64; 3], FrameError> {
        if let Some(p) = self.poses.at(stamp) {
            return Ok(p);
        }
        match self.poses.last_stamp() {
            Some(last) if stamp >= last && stamp - last <= tolerance_s => Ok(self.poses.at_clamped(stamp)),
            Some(last) if stamp > last => Err(FrameError::WaitingForPose { stamp }),
            None => Err(FrameError::WaitingForPose { stamp }),
            Some(_) => Err(FrameError::NoPose { stamp, covered: format!("{} poses from later on", self.poses.len()) }),
        }
    }

    /// Fuse one depth image; the map to publish. Before any CameraInfo the newest frame is held
    /// (image and info travel on separate topics), and a frame newer than every pose waits for
    /// odometry to pass its stamp (at most `MAX_WAITING_FRAMES`); the error says which.
    pub fn on_depth(&mut self, image: &Image) -> Result<CostmapOutput, FrameError> {
        if self.camera_info.is_none() {
            self.held = Some(image.clone());
            return Err(FrameError::NoCameraInfo);
        }
        let result = self.integrate(image);
        if let Err(FrameError::WaitingForPose { .. }) = result {
            self.waiting_for_pose.push(image.clone());
            if self.waiting_for_pose.len() > MAX_WAITING_FRAMES {
                let oldest = self.waiting_for_pose.remove(0);
                let e = FrameError::NoPose {
                    stamp: oldest.header.stamp.to_secs_f64(),
                    covered: "no odometry arrives".into(),
                };
                self.counters.rejected.add(e.reason());
                self.last_error = Some(e.to_string());
            }
            return result;
        }
        match &result {
            Ok(out) => {
                self.counters.frames += 1;
                self.counters.used_pixels += out.stats.used as u64;
                self.counters.invalid_pixels += out.stats.invalid as u64;
                self.last_error = None;
            }
            Err(e) => {
                self.counters.rejected.add(e.reason());
                self.last_error = Some(e.to_string());
            }
        }
        result
    }

    fn integrate(&mut self, image: &Image) -> Result<CostmapOutput, FrameError> {
        let info = self.camera_info.as_ref().ok_or(FrameError::NoCameraInfo)?;
        if image.encoding != "32FC1" {
            return Err(FrameError::Encoding(image.encoding.clone()));
        }
        // Before decoding: a frame that has to wait for odometry is decoded once, when it goes.
        let pose = self.pose_at(image.header.stamp.to_secs_f64(), self.params.pose_tolerance_s)?;
        let depth = image.to_pixel_buffer().and_then(|b| b.to_f32()).map_err(|e| FrameError::Image(e.to_string()))?;
        let camera =
            PinholeCamera::from_k(&info.k, info.width, info.height).map_err(|e| FrameError::Camera(e.to_string()))?;
        let camera = if (image.width, image.height) != (camera.width, camera.height) {
            camera.scaled_to(image.width, image.height)
        } else {
            camera
        };
        let base_from_optical = match self.params.base_from_optical() {
            Some(b) => b,
            None => self.tf.lookup(&self.params.base_frame, &image.header.frame_id).ok_or_else(|| {
                FrameError::NoMounting { base: self.params.base_frame.clone(), frame: image.header.frame_id.clone() }
            })?,
        };
        let robot = [pose[0], pose[1]];
        let started = std::time::Instant::now();
        let odom_from_optical = planar(pose[0], pose[1], pose[2]) * base_from_optical;
        let stats = self.map.integrate(&depth, &camera, &odom_from_optical, robot).map_err(FrameError::Image)?;
        self.last_integrate_ms = started.elapsed().as_secs_f64() * 1e3;
        let started = std::time::Instant::now();
        self.contacts.forget_before(image.header.stamp.to_secs_f64());
        let (grid, occupancy) = self.map.grid_with_contacts(robot, &self.contacts);
        self.last_grid_ms = started.elapsed().as_secs_f64() * 1e3;
        let header = Header::new(image.header.stamp, self.params.odom_frame.clone());
        Ok(CostmapOutput {
            occupancy_grid: occupancy_grid_msg(&grid, &occupancy, header.clone(), self.params.costmap.obstacle_cost),
            cost_grid: cost_grid_msg(&grid, header),
            stats,
        })
    }

    pub fn status(&self, node_name: &str, dropped: u64) -> DiagnosticStatus {
        let c = &self.counters;
        let pixels = (c.used_pixels + c.invalid_pixels).max(1);
        let mut values = vec![
            KeyValue::new("fusion", format!("{:?}", self.params.fusion).to_lowercase()),
            KeyValue::new("depth_source", format!("{:?}", self.params.depth_source).to_lowercase()),
            KeyValue::new("frames_integrated", c.frames),
            KeyValue::new("frames_rejected", c.rejected.total()),
            KeyValue::new("frames_dropped", dropped),
            KeyValue::new("invalid_depth_share", format!("{:.3}", c.invalid_pixels as f64 / pixels as f64)),
            KeyValue::new("last_integrate_ms", format!("{:.1}", self.last_integrate_ms)),
            KeyValue::new("last_grid_ms", format!("{:.1}", self.last_grid_ms)),
            KeyValue::new("bumper_contacts", c.bumper_contacts),
            KeyValue::new("bumper_contacts_rejected", c.bumper_rejected),
            KeyValue::new("bumper_marks", self.contacts.len()),
        ];
        values.extend(c.rejected.key_values("frames_rejected"));
        let (level, message) = match (&self.last_error, c.frames) {
            (Some(e), _) => (DiagnosticStatus::ERROR, e.clone()),
            (None, 0) => (DiagnosticStatus::WARN, "no depth frame yet".to_string()),
            (None, n) => (DiagnosticStatus::OK, format!("{n} frames fused")),
        };
        DiagnosticStatus { level, name: format!("{node_name}: costmap"), message, hardware_id: String::new(), values }
    }
}

fn planar_of_transform(t: &TransformStamped) -> [f64; 3] {
    [t.transform.translation.x, t.transform.translation.y, t.transform.rotation.yaw()]
}

pub use navid_ros::cost_grid::{cost_grid_from_msg, cost_grid_msg, grid_origin, GridMessageError};

/// The grid for viewers: cost scaled to 0–100 by `max_cost`, unobserved cells −1.
pub fn occupancy_grid_msg(grid: &CostGrid, occupancy: &Occupancy, header: Header, max_cost: f32) -> OccupancyGrid {
    let data = grid
        .cells
        .iter()
        .zip(&occupancy.observed)
        .map(|(c, seen)| if *seen { (100.0 * (c / max_cost.max(1e-6))).round().clamp(0.0, 100.0) as i8 } else { -1 })
        .collect();
    OccupancyGrid {
        info: MapMetaData {
            map_load_time: header.stamp,
            resolution: grid.resolution_m as f32,
            width: grid.width as u32,
            height: grid.height as u32,
            origin: grid_origin(grid),
        },
        header,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::builtin_interfaces::Time;
    use navid_msgs::geometry_msgs::Quaternion;
    use navid_msgs::image::PixelBuffer;

    fn info() -> CameraInfo {
        CameraInfo {
            header: Header::new(Time::default(), "camera_optical"),
            width: 160,
            height: 120,
            k: [80.0, 0.0, 80.0, 0.0, 80.0, 60.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    fn wall(stamp: Time, z: f32) -> Image {
        PixelBuffer::from_f32(160, 120, &vec![z; 160 * 120]).unwrap().to_image(Header::new(stamp, "camera_optical"))
    }

    fn odom(t: f64, x: f64) -> Odometry {
        let mut o = Odometry::default();
        o.header.stamp = Time::from_nanos((t * 1e9) as i64);
        o.pose.pose.position.x = x;
        o.pose.pose.orientation.w = 1.0;
        o
    }

    fn core() -> CostmapCore {
        let params = CostmapParams { base_from_camera: vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0], ..Default::default() };
        params.validate().unwrap();
        CostmapCore::new(params).unwrap()
    }

    #[test]
    fn a_wall_ahead_becomes_high_cost_at_its_distance() {
        let mut c = core();
        c.on_odom(&odom(0.0, 1.0));
        c.on_odom(&odom(1.0, 1.0));
        // A frame before the calibration waits for it.
        assert_eq!(c.on_depth(&wall(Time::from_nanos(500_000_000), 2.0)).err(), Some(FrameError::NoCameraInfo));
        let out = c.on_camera_info(info()).expect("the held frame").unwrap();
        assert_eq!(out.cost_grid.header.stamp, Time::from_nanos(500_000_000));
        assert!(c.on_camera_info(info()).is_none());
        let g = cost_grid_from_msg(&out.cost_grid).unwrap();
        // Robot at x = 1, the wall 2 m ahead at x = 3: high cost there, low halfway.
        assert!(g.sample([3.0, 0.0]).0 > 0.7, "{}", g.sample([3.0, 0.0]).0);
        assert!(g.sample([2.0, 0.0]).0 < 0.05);
        assert_eq!(out.cost_grid.header.frame_id, "odom");
        assert_eq!(out.occupancy_grid.data.len(), out.cost_grid.data.len());
        // Obstacle cells start 1.5 voxels behind the surface (obstacle_below_sdf_m): the viewer
        // grid peaks just behind the face.
        let cell = g.cell_of([3.06, 0.0]).unwrap();
        assert!(out.occupancy_grid.data[cell.1 * g.width + cell.0] >= 70);
        assert!(out.occupancy_grid.data.contains(&-1), "unobserved cells are unknown");
        let s = c.status("/costmap_node", 0);
        assert_eq!(s.level, DiagnosticStatus::OK);
    }

    fn contact(t: f64, frame: &str, x: f64, y: f64) -> PointStamped {
        PointStamped {
            header: Header::new(Time::from_nanos((t * 1e9) as i64), frame),
            point: navid_msgs::geometry_msgs::Point { x, y, z: 0.0 },
        }
    }

    #[test]
    fn a_bumper_contact_is_an_obstacle_the_camera_did_not_see_until_keep_s_passes() {
        let params = CostmapParams {
            base_from_camera: vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
            bumper: BumperConfig { keep_s: 5.0, behind_m: 0.0, ..BumperConfig::default() },
            ..Default::default()
        };
        let mut c = CostmapCore::new(params).unwrap();
        c.on_camera_info(info());
        // Robot at x = 1 facing +x; the camera sees a wall 4 m ahead, free space before it.
        let odom_at = |c: &mut CostmapCore, t: f64| c.on_odom(&odom(t, 1.0));
        for t in [0.0, 1.0, 2.0] {
            odom_at(&mut c, t);
        }
        let cost_at = |out: &CostmapOutput, p: [f64; 2]| cost_grid_from_msg(&out.cost_grid).unwrap().sample(p).0;
        let before = c.on_depth(&wall(Time::from_nanos(500_000_000), 4.0)).unwrap();
        assert!(cost_at(&before, [1.4, 0.2]) < 0.05);
        // The bumper touched something 0.4 m ahead and 0.2 m to the left (base_link).
        assert!(c.on_bumper(&contact(1.0, "base_link", 0.4, 0.2)));
        assert!(!c.on_bumper(&contact(1.0, "camera_optical", 0.4, 0.2)), "another frame is refused");
        assert!(!c.on_bumper(&contact(9.0, "base_link", 0.4, 0.2)), "no pose near its stamp");
        let after = c.on_depth(&wall(Time::from_nanos(1_500_000_000), 4.0)).unwrap();
        assert!(cost_at(&after, [1.4, 0.2]) > 0.7, "{}", cost_at(&after, [1.4, 0.2]));
        assert!(cost_at(&after, [1.9, -0.5]) < 0.05, "only around the contact");
        let s = c.status("/costmap_node", 0);
        let value = |k: &str| s.values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(value("bumper_contacts").as_deref(), Some("1"));
        assert_eq!(value("bumper_contacts_rejected").as_deref(), Some("2"));
        // Gone keep_s after it was reported.
        for t in [3.0, 4.0, 5.0, 6.0, 7.0] {
            odom_at(&mut c, t);
        }
        let later = c.on_depth(&wall(Time::from_nanos(6_500_000_000), 4.0)).unwrap();
        assert!(cost_at(&later, [1.4, 0.2]) < 0.05);
    }

    #[test]
    fn bad_frames_are_rejected_with_a_reason() {
        let mut c = core();
        c.on_camera_info(info());
        // No pose yet: the frame waits, and odometry past its stamp (or within pose_tolerance_s
        // before it) releases it.
        assert!(matches!(
            c.on_depth(&wall(Time::from_nanos(250_000_000), 2.0)),
            Err(FrameError::WaitingForPose { .. })
        ));
        assert!(c.on_odom(&odom(0.0, 0.0)).is_empty(), "odometry long before the frame does not release it");
        let released = c.on_odom(&odom(0.2, 0.0));
        assert_eq!(released.len(), 1);
        assert_eq!(released[0].as_ref().unwrap().cost_grid.header.stamp, Time::from_nanos(250_000_000));
        // Within the tolerance after the newest pose a frame goes at once.
        assert!(c.on_depth(&wall(Time::from_nanos(280_000_000), 2.0)).is_ok());
        // Older than every pose kept: rejected.
        assert!(matches!(c.on_depth(&wall(Time::from_nanos(-5_000_000_000), 2.0)), Err(FrameError::NoPose { .. })));
        // Without odometry at all, at most MAX_WAITING_FRAMES wait; the oldest is given up.
        for k in 0..MAX_WAITING_FRAMES + 2 {
            let stamp = Time::from_nanos(1_000_000_000 + k as i64 * 100_000_000);
            assert!(matches!(c.on_depth(&wall(stamp, 2.0)), Err(FrameError::WaitingForPose { .. })));
        }
        assert_eq!(c.on_odom(&odom(5.0, 0.0)).len(), MAX_WAITING_FRAMES);
        let mut rgb = wall(Time::from_nanos(0), 2.0);
        rgb.encoding = "rgb8".into();
        assert_eq!(c.on_depth(&rgb).err(), Some(FrameError::Encoding("rgb8".into())));
        let mut short = wall(Time::from_nanos(0), 2.0);
        short.data.truncate(100);
        assert!(matches!(c.on_depth(&short), Err(FrameError::Image(_))));
        // NaN / inf / zero / negative depth is counted, not fused, and the grid stays valid.
        let bad = [f32::NAN, f32::INFINITY, 0.0, -1.0];
        let values: Vec<f32> = (0..160 * 120).map(|i| bad[i % 4]).collect();
        let img = PixelBuffer::from_f32(160, 120, &values)
            .unwrap()
            .to_image(Header::new(Time::from_nanos(0), "camera_optical"));
        let out = c.on_depth(&img).unwrap();
        assert_eq!(out.stats.used, 0);
        assert!(out.cost_grid.data.iter().all(|v| v.is_finite() && *v >= 0.0));
        let status = c.status("/costmap_node", 0);
        assert_eq!(status.level, DiagnosticStatus::OK);
        // Rejections by reason: the frame older than every pose and the two given up waiting
        // are no_pose; one wrong encoding, one short image. Waiting frames are not rejections.
        let value = |k: &str| status.values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(value("frames_rejected.no_pose").as_deref(), Some("3"));
        assert_eq!(value("frames_rejected.encoding").as_deref(), Some("1"));
        assert_eq!(value("frames_rejected.image").as_deref(), Some("1"));
        assert_eq!(value("frames_rejected").as_deref(), Some("5"));
    }

    #[test]
    fn mounting_comes_from_tf_static_when_not_given() {
        let mut c = CostmapCore::new(CostmapParams::default()).unwrap();
        c.on_camera_info(info());
        c.on_odom(&odom(0.0, 0.0));
        let err = c.on_depth(&wall(Time::from_nanos(0), 2.0)).err().unwrap();
        assert!(matches!(err, FrameError::NoMounting { .. }), "{err}");
        let mut t = TransformStamped::default();
        t.header.frame_id = "base_link".into();
        t.child_frame_id = "camera_optical".into();
        t.transform.translation.z = 0.5;
        t.transform.rotation = Quaternion { x: -0.5, y: 0.5, z: -0.5, w: 0.5 };
        c.on_tf_static(&TFMessage { transforms: vec![t] });
        let g = cost_grid_from_msg(&c.on_depth(&wall(Time::from_nanos(0), 2.0)).unwrap().cost_grid).unwrap();
        assert!(g.sample([2.0, 0.0]).0 > 0.7);
    }

    #[test]
    fn cost_grid_messages_round_trip_and_bad_ones_are_refused() {
        let grid = CostGrid {
            resolution_m: 0.05,
            origin: [-1.0, 2.0],
            width: 3,
            height: 2,
            cells: vec![0.0, 0.5, 1.0, 0.1, 0.2, 0.3],
            outside_cost: 0.3,
        };
        let msg = cost_grid_msg(&grid, Header::default());
        let back = cost_grid_from_msg(&msg).unwrap();
        assert_eq!(back.cells, grid.cells);
        assert_eq!(back.origin, grid.origin);
        assert!((back.resolution_m - 0.05).abs() < 1e-7);
        let mut bad = msg.clone();
        bad.data.pop();
        assert!(cost_grid_from_msg(&bad).is_err());
        let mut nan = msg;
        nan.data[0] = f32::NAN;
        assert!(cost_grid_from_msg(&nan).is_err());
    }
}
