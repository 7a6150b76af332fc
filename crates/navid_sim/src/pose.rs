//! Planar poses (x, y, yaw) in metres and radians.

use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Pose2 {
    pub const fn new(x: f64, y: f64, yaw: f64) -> Pose2 {
        Pose2 { x, y, yaw }
    }

    /// This pose composed with `delta` expressed in this pose's frame.
    pub fn compose(&self, delta: Pose2) -> Pose2 {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        Pose2::new(
            self.x + c * delta.x - s * delta.y,
            self.y + s * delta.x + c * delta.y,
            wrap_angle(self.yaw + delta.yaw),
        )
    }

    /// `other` expressed in this pose's frame.
    pub fn inverse_compose(&self, other: Pose2) -> Pose2 {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        Pose2::new(c * dx + s * dy, -s * dx + c * dy, wrap_angle(other.yaw - self.yaw))
    }

    pub fn distance(&self, other: &Pose2) -> f64 {
        ((self.x - other.x).powi(2) + (self.y - other.y).powi(2)).sqrt()
    }
}

/// Angle in (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_inverse_compose_invert() {
        let pose = Pose2::new(1.5, -2.0, 2.3);
        let p = Pose2::new(0.7, -0.4, 0.0);
        let back = pose.inverse_compose(pose.compose(p));
        assert!((back.x - p.x).abs() < 1e-12 && (back.y - p.y).abs() < 1e-12);
        // Straight ahead of a robot facing +y is +y in the world.
        let w = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2).compose(Pose2::new(1.0, 0.0, 0.0));
        assert!(w.x.abs() < 1e-12 && (w.y - 1.0).abs() < 1e-12);
    }
}
