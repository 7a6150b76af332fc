//! A differential-drive (unicycle) robot: velocity and acceleration limits, exact arc
//! integration at a fixed step, parry2d footprint collisions that stop motion into an obstacle and
//! count one collision event per contact, and wheel odometry with optional drift.

use parry2d::shape::Shape;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::pose::{wrap_angle, Pose2};
use crate::scene::{footprint_shape, SceneGeometry};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum FootprintConfig {
    Circle { radius_m: f32 },
    Rectangle { length_m: f32, width_m: f32 },
}

impl FootprintConfig {
    /// Radius of the smallest circle around the footprint.
    pub fn outer_radius_m(&self) -> f32 {
        match *self {
            FootprintConfig::Circle { radius_m } => radius_m,
            FootprintConfig::Rectangle { length_m, width_m } => 0.5 * (length_m * length_m + width_m * width_m).sqrt(),
        }
    }

    /// Half the robot's width (sigma_R of the paper's collision cost).
    pub fn half_width_m(&self) -> f32 {
        match *self {
            FootprintConfig::Circle { radius_m } => radius_m,
            FootprintConfig::Rectangle { width_m, .. } => width_m * 0.5,
        }
    }
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    pub footprint: FootprintConfig,
    pub max_linear_mps: f64,
    pub max_angular_rps: f64,
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_rps2: f64,
    /// Physics step.
    pub step_s: f64,
    /// Odometry drift: relative error of travelled distance and of turned angle (std, drawn
    /// once per episode), and a yaw-rate bias std in rad/s.
    pub odom_linear_scale_std: f64,
    pub odom_angular_scale_std: f64,
    pub odom_yaw_bias_std_rps: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            footprint: FootprintConfig::Circle { radius_m: 0.2 },
            max_linear_mps: 0.5,
            max_angular_rps: 0.4,
            max_linear_accel_mps2: 1.0,
            max_angular_accel_rps2: 2.0,
            step_s: 0.01,
            odom_linear_scale_std: 0.0,
            odom_angular_scale_std: 0.0,
            odom_yaw_bias_std_rps: 0.0,
        }
    }
}

/// The radius a circular footprint may have (metres).
pub const CIRCLE_RADIUS_M: std::ops::RangeInclusive<f32> = 0.02..=2.0;

impl RobotConfig {
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("max_linear_mps", self.max_linear_mps),
            ("max_angular_rps", self.max_angular_rps),
            ("max_linear_accel_mps2", self.max_linear_accel_mps2),
            ("max_angular_accel_rps2", self.max_angular_accel_rps2),
            ("step_s", self.step_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive (got {v})"));
            }
        }
        if self.step_s > 0.1 {
            return Err(format!("step_s {} must be at most 0.1 s", self.step_s));
        }
        let size_ok = match self.footprint {
            FootprintConfig::Circle { radius_m } => CIRCLE_RADIUS_M.contains(&radius_m),
            FootprintConfig::Rectangle { length_m, width_m } => {
                (0.04..=4.0).contains(&length_m) && (0.04..=4.0).contains(&width_m)
            }
        };
        if !size_ok {
            return Err(format!("footprint {:?} must be between 2 cm and 2 m in radius", self.footprint));
        }
        Ok(())
    }
}

/// Robot state: true pose, odometry, velocities and the collision tally.
pub struct Robot {
    pub config: RobotConfig,
    shape: Box<dyn Shape>,
    pub pose: Pose2,
    pub odom: Pose2,
    /// Current linear and angular velocity (after limits and collisions).
    pub v: f64,
    pub w: f64,
    pub collisions: u32,
    pub in_contact: bool,
    /// While in contact, the touched point of the solid (world frame): what a bumper reports.
    pub contact_point: Option<[f64; 2]>,
    /// Time integrated so far.
    pub elapsed_s: f64,
    odom_scale: (f64, f64),
    odom_bias_rps: f64,
}

/// Farther than this from every obstacle, the robot is no longer in contact.
const CONTACT_MARGIN_M: f32 = 0.01;

/// A blocked robot stops this far short of what it hit (see `Robot::stopped_at`).
const STOP_GAP_M: f32 = 0.001;

impl Robot {
    pub fn new(config: RobotConfig, start: Pose2, odom_seed: u64) -> Robot {
        let mut rng = ChaCha8Rng::seed_from_u64(odom_seed ^ 0x0D0_5EED);
        let mut draw = |std: f64| Normal::new(0.0, std.max(0.0)).map(|n| n.sample(&mut rng)).unwrap_or(0.0);
        let odom_scale = (1.0 + draw(config.odom_linear_scale_std), 1.0 + draw(config.odom_angular_scale_std));
        let odom_bias_rps = draw(config.odom_yaw_bias_std_rps);
        Robot {
            shape: footprint_shape(&config.footprint),
            config,
            pose: start,
            odom: Pose2::default(),
            v: 0.0,
            w: 0.0,
            collisions: 0,
            in_contact: false,
            contact_point: None,
            elapsed_s: 0.0,
            odom_scale,
            odom_bias_rps,
        }
    }

    pub fn shape(&self) -> &dyn Shape {
        self.shape.as_ref()
    }

    pub fn collides_at(&self, scene: &SceneGeometry, pose: Pose2) -> bool {
        scene.collides(self.shape.as_ref(), pose.x as f32, pose.y as f32, pose.yaw as f32)
    }

    /// The gap between the footprint at this pose and the nearest solid; `None` when it hits one.
    fn clearance_at(&self, scene: &SceneGeometry, pose: Pose2) -> Option<f32> {
        (!self.collides_at(scene, pose))
            .then(|| scene.footprint_distance(self.shape.as_ref(), pose.x as f32, pose.y as f32, pose.yaw as f32))
    }

    /// Whether motion must stop short of this pose: the footprint there hits something or comes
    /// within [`STOP_GAP_M`] of it. The gap keeps a blocked robot's pose clear of its obstacle by
    /// more than f32 rounding (a few µm at 50 m from the origin), so backing away is never
    /// mistaken for pushing in.
    fn stopped_at(&self, scene: &SceneGeometry, pose: Pose2) -> bool {
        self.clearance_at(scene, pose).is_none_or(|d| d < STOP_GAP_M)
    }

    /// Advance by `duration_s` (a whole number of physics steps) under the command (v, w).
    pub fn advance(&mut self, scene: &SceneGeometry, cmd_v: f64, cmd_w: f64, duration_s: f64) {
        let steps = (duration_s / self.config.step_s).round().max(0.0) as u64;
        for _ in 0..steps {
            self.step(scene, cmd_v, cmd_w);
        }
    }

    /// One physics step.
    pub fn step(&mut self, scene: &SceneGeometry, cmd_v: f64, cmd_w: f64) {
        let c = &self.config;
        let dt = c.step_s;
        let cmd_v = finite_or_zero(cmd_v).clamp(-c.max_linear_mps, c.max_linear_mps);
        let cmd_w = finite_or_zero(cmd_w).clamp(-c.max_angular_rps, c.max_angular_rps);
        let dv = c.max_linear_accel_mps2 * dt;
        let dw = c.max_angular_accel_rps2 * dt;
        self.v += (cmd_v - self.v).clamp(-dv, dv);
        self.w += (cmd_w - self.w).clamp(-dw, dw);

        let target = arc(self.pose, self.v, self.w, dt);
        let target_clearance = self.clearance_at(scene, target);
        let blocked = target_clearance.is_none_or(|d| d < STOP_GAP_M);
        let moved = if !blocked {
            target
        } else {
            // Largest collision-free fraction of this step's arc.
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for _ in 0..10 {
                let mid = 0.5 * (lo + hi);
                if self.stopped_at(scene, arc(self.pose, self.v, self.w, dt * mid)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let partial = arc(self.pose, self.v, self.w, dt * lo);
            self.v = 0.0;
            // Turning in place stays allowed where the footprint permits it. A round one always
            // permits it: it covers the same ground at every yaw, and testing it would let f32
            // rounding at the bisected contact (worse far from the origin) hold it fast.
            let turned = Pose2::new(partial.x, partial.y, wrap_angle(partial.yaw + self.w * dt * (1.0 - lo)));
            let round = matches!(c.footprint, FootprintConfig::Circle { .. });
            if !round && self.collides_at(scene, turned) {
                partial
            } else {
                turned
            }
        };
        let delta = self.pose.inverse_compose(moved);
        self.pose = moved;
        // Wheel odometry sees the motion that happened, scaled by the episode's drift.
        let (ks, ka) = self.odom_scale;
        let measured = Pose2::new(delta.x * ks, delta.y * ks, delta.yaw * ka + self.odom_bias_rps * dt);
        self.odom = self.odom.compose(measured);
        self.elapsed_s += dt;

        // Unblocked, the robot is at the target, whose clearance is already known.
        let touching = blocked || target_clearance.is_some_and(|d| d < CONTACT_MARGIN_M);
        if touching && !self.in_contact {
            self.collisions += 1;
        }
        self.in_contact = touching;
        self.contact_point = if touching {
            let (x, y, yaw) = (moved.x as f32, moved.y as f32, moved.yaw as f32);
            scene.contact_point(self.shape.as_ref(), x, y, yaw, 2.0 * CONTACT_MARGIN_M).map(|p| p.map(f64::from))
        } else {
            None
        };
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// Exact unicycle motion for `dt` at constant (v, w).
pub fn arc(p: Pose2, v: f64, w: f64, dt: f64) -> Pose2 {
    let th = w * dt;
    if th.abs() < 1e-9 {
        let yaw = p.yaw + 0.5 * th;
        return Pose2::new(p.x + v * dt * yaw.cos(), p.y + v * dt * yaw.sin(), wrap_angle(p.yaw + th));
    }
    let r = v / w;
    Pose2::new(
        p.x + r * ((p.yaw + th).sin() - p.yaw.sin()),
        p.y - r * ((p.yaw + th).cos() - p.yaw.cos()),
        wrap_angle(p.yaw + th),
    )
}
