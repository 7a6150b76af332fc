//! A small TF tree: transforms by child frame (from /tf_static, or the latest of /tf), chained
//! between any two connected frames. Planar robots need no more than this.

use std::collections::HashMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use navid_msgs::geometry_msgs::{Transform, TransformStamped};

/// Whether two frame ids name the same frame (a leading '/', as ROS 1 wrote them, is ignored).
pub fn same_frame(a: &str, b: &str) -> bool {
    a.trim_start_matches('/') == b.trim_start_matches('/')
}

/// `parent_from_child` of a `geometry_msgs/Transform`.
pub fn isometry(t: &Transform) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z));
    Isometry3::from_parts(Translation3::new(t.translation.x, t.translation.y, t.translation.z), q)
}

#[derive(Default, Clone, Debug)]
pub struct TfTree {
    /// child → (parent, parent_from_child)
    edges: HashMap<String, (String, Isometry3<f64>)>,
}

impl TfTree {
    pub fn add(&mut self, transforms: &[TransformStamped]) {
        for t in transforms {
            let child = t.child_frame_id.trim_start_matches('/').to_string();
            let parent = t.header.frame_id.trim_start_matches('/').to_string();
            self.edges.insert(child, (parent, isometry(&t.transform)));
        }
    }

    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// `root_from_child`, walking up from `child`; None when `root` is not above it.
    pub fn lookup(&self, root: &str, child: &str) -> Option<Isometry3<f64>> {
        let root = root.trim_start_matches('/');
        let mut frame = child.trim_start_matches('/').to_string();
        let mut acc = Isometry3::identity();
        for _ in 0..64 {
            if frame == root {
                return Some(acc);
            }
            let (parent, t) = self.edges.get(&frame)?;
            acc = t * acc;
            frame = parent.clone();
        }
        None
    }

    /// Every frame above `frame` (itself first) with `ancestor_from_frame`.
    fn ancestors(&self, frame: &str) -> Vec<(String, Isometry3<f64>)> {
        let mut out = vec![(frame.trim_start_matches('/').to_string(), Isometry3::identity())];
        for _ in 0..64 {
            let (last, acc) = out[out.len() - 1].clone();
            match self.edges.get(&last) {
                Some((parent, t)) => out.push((parent.clone(), t * acc)),
                None => break,
            }
        }
        out
    }

    /// `target_from_source` between any two connected frames (through their lowest common
    /// ancestor, so also downward: odom_from_map from a map → odom edge).
    pub fn transform(&self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let from_source = self.ancestors(source);
        self.ancestors(target).into_iter().find_map(|(frame, frame_from_target)| {
            from_source
                .iter()
                .find(|(f, _)| *f == frame)
                .map(|(_, frame_from_source)| frame_from_target.inverse() * frame_from_source)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::geometry_msgs::{Quaternion as Q, Vector3};
    use navid_msgs::std_msgs::Header;

    #[test]
    fn a_leading_slash_names_the_same_frame() {
        assert!(same_frame("/odom", "odom") && same_frame("odom", "odom"));
        assert!(!same_frame("odom", "map") && !same_frame("base_link", "/base"));
    }

    fn edge(parent: &str, child: &str, x: f64, yaw: f64) -> TransformStamped {
        TransformStamped {
            header: Header::new(Default::default(), parent),
            child_frame_id: child.into(),
            transform: Transform { translation: Vector3 { x, y: 0.0, z: 0.0 }, rotation: Q::from_yaw(yaw) },
        }
    }

    #[test]
    fn chains_through_intermediate_frames() {
        let mut tf = TfTree::default();
        tf.add(&[
            edge("base_link", "camera_link", 0.1, std::f64::consts::FRAC_PI_2),
            edge("camera_link", "/camera_optical", 1.0, 0.0),
        ]);
        let t = tf.lookup("base_link", "camera_optical").unwrap();
        assert!((t.translation.vector - nalgebra::Vector3::new(0.1, 1.0, 0.0)).norm() < 1e-12);
        assert_eq!(tf.lookup("camera_optical", "camera_optical"), Some(Isometry3::identity()));
        assert!(tf.lookup("map", "camera_optical").is_none());
    }

    #[test]
    fn transforms_go_down_the_tree_too() {
        let mut tf = TfTree::default();
        tf.add(&[edge("map", "odom", 2.0, std::f64::consts::FRAC_PI_2), edge("map", "other", -1.0, 0.0)]);
        // A point at map (2, 1) is odom (1, 0): odom sits at map x = 2, yawed +90°.
        let odom_from_map = tf.transform("odom", "map").unwrap();
        let p = odom_from_map * nalgebra::Point3::new(2.0, 1.0, 0.0);
        assert!((p - nalgebra::Point3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{p}");
        // Siblings meet at map.
        let p = tf.transform("other", "odom").unwrap() * nalgebra::Point3::origin();
        assert!((p - nalgebra::Point3::new(3.0, 0.0, 0.0)).norm() < 1e-12, "{p}");
        assert!(tf.transform("odom", "nowhere").is_none());
    }
}
