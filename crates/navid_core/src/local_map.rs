//! The local map behind the collision cost: a TSDF in the odom frame that follows the robot,
//! fused over time (or rebuilt from each frame, as the reference implementation does), and the
//! cost grid around the robot derived from it. Shared by costmap_node and `navid costmap replay`.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::contacts::ContactMarks;
use crate::costmap::{cost_from_occupancy, occupancy, CostmapConfig, Occupancy};
use crate::{CostGrid, IntegrationStats, PinholeCamera, Tsdf, TsdfConfig};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// Every frame integrates into one TSDF that follows the robot.
    #[default]
    Fused,
    /// A fresh TSDF for every frame (the reference implementation's per-frame map).
    SingleFrame,
}

pub struct LocalMap {
    tsdf: Tsdf,
    costmap: CostmapConfig,
    fusion: Fusion,
    frames: u64,
}

impl LocalMap {
    pub fn new(tsdf: TsdfConfig, costmap: CostmapConfig, fusion: Fusion) -> Result<LocalMap, String> {
        costmap.validate_at(tsdf.voxel_m).map_err(|e| e.within("costmap").to_string())?;
        Ok(LocalMap { tsdf: Tsdf::new(tsdf, [0.0, 0.0])?, costmap, fusion, frames: 0 })
    }

    pub fn tsdf(&self) -> &Tsdf {
        &self.tsdf
    }

    pub fn costmap_config(&self) -> &CostmapConfig {
        &self.costmap
    }

    /// Frames integrated so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Integrate one depth image (metres, NaN unknown) taken from `odom_from_optical` while the
    /// robot stood at `robot` (x, y in odom).
    pub fn integrate(
        &mut self,
        depth: &[f32],
        camera: &PinholeCamera,
        odom_from_optical: &Isometry3<f64>,
        robot: [f64; 2],
    ) -> Result<IntegrationStats, String> {
        if self.fusion == Fusion::SingleFrame {
            self.tsdf = Tsdf::new(self.tsdf.config().clone(), robot)?;
        }
        self.tsdf.follow(robot);
        let stats = self.tsdf.integrate(depth, camera, odom_from_optical)?;
        self.frames += 1;
        Ok(stats)
    }

    /// The cost grid centred on `robot`, with the occupancy it came from.
    pub fn grid(&self, robot: [f64; 2]) -> (CostGrid, Occupancy) {
        self.grid_with_contacts(robot, &ContactMarks::default())
    }

    /// [`LocalMap::grid`] with bumper contacts marked as obstacles before the costs are derived
    /// (so they get the same safety distance as what the camera saw).
    pub fn grid_with_contacts(&self, robot: [f64; 2], contacts: &ContactMarks) -> (CostGrid, Occupancy) {
        let (origin, n, mut occ) = occupancy(&self.tsdf, robot, &self.costmap);
        contacts.mark(&mut occ, origin, n, self.tsdf.config().voxel_m);
        let grid = cost_from_occupancy(&occ, origin, n, self.tsdf.config().voxel_m, &self.costmap);
        (grid, occ)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::planar;

    fn wall_depth(cam: &PinholeCamera, z: f32) -> Vec<f32> {
        vec![z; (cam.width * cam.height) as usize]
    }

    #[test]
    fn single_frame_forgets_what_fused_keeps() {
        let cam = PinholeCamera::from_k(&[80.0, 0.0, 80.0, 0.0, 80.0, 60.0, 0.0, 0.0, 1.0], 160, 120).unwrap();
        let mount = planar(0.0, 0.0, 0.0) * crate::camera::body_from_optical();
        let count = |m: &LocalMap| m.grid([0.0, 0.0]).1.obstacle.iter().filter(|o| **o).count();
        for (fusion, keeps) in [(Fusion::Fused, true), (Fusion::SingleFrame, false)] {
            let mut map = LocalMap::new(TsdfConfig::default(), CostmapConfig::default(), fusion).unwrap();
            map.integrate(&wall_depth(&cam, 2.0), &cam, &(Isometry3::translation(0.0, 0.0, 0.5) * mount), [0.0, 0.0])
                .unwrap();
            let seen = count(&map);
            assert!(seen > 20, "{fusion:?}: the wall is an obstacle ({seen} cells)");
            // Then the camera turns away to an empty view (all unknown depth).
            let away = planar(0.0, 0.0, std::f64::consts::PI) * Isometry3::translation(0.0, 0.0, 0.5) * mount;
            map.integrate(&vec![f32::NAN; 160 * 120], &cam, &away, [0.0, 0.0]).unwrap();
            assert_eq!(count(&map) == seen, keeps, "{fusion:?}");
            assert_eq!(map.frames(), 2);
        }
    }
}
