//! `navid model eval`: an offline score of a policy on episode logs of known worlds. At every
//! `every`-th camera frame it draws unguided samples — goal hidden (exploration) and goal seen
//! (the frame `goal_offset` steps ahead) — and compares them with what the expert did next:
//! endpoint error to the true future position, best of N, and the share of samples whose
//! footprint would hit the true geometry. A model that takes point goals is also given the
//! expert's position `goal_offset` frames ahead, and the episode's last position (its final
//! goal), as point goals in base_link. The expert's own future is scored the same way as a
//! reference. The truth is the model's own kind of label (`waypoint_labels`: the next frames'
//! positions, or points along the expert's path). Frames where the expert turns in place before
//! it drives on (its next frames' positions all within `TURN_IN_PLACE_M`) are scored once more on
//! their own, the goal-seen samples against the way the expert drives after the turn: a model
//! that learnt nothing there heads straight on. Localisation is scored as topomap_node localises: each episode becomes a map of
//! nodes every `node_spacing_s`, and at each cycle the distance head ranks the nodes within
//! topomap_node's default radius of the node truly nearest the robot.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor};
use navid_bag::Bag;
use navid_core::ddpm::DdpmScheduler;
use navid_model::config::WaypointLabels;
use navid_model::preprocess::{frames_to_tensor, resize_rgb};
use navid_model::sampling::{sample_actions, Conditioning};
use navid_model::{load_policy, GoalInput, ModelConfig, ObsTokenCache};
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::image::PixelEncoding;
use navid_msgs::sensor_msgs::CompressedImage;
use navid_sim::{Pose2, SceneGeometry, World};

use navid_core::actions::points_along_path;
use navid_core::pose_track::PoseTrack;
use rand::SeedableRng;
use serde::Serialize;

/// The expert turns in place at a frame when its next `trajectory_length` positions all stay
/// this close to where it is.
pub const TURN_IN_PLACE_M: f64 = 0.2;

pub struct EvalOptions {
    pub every: usize,
    pub samples: usize,
    pub goal_offset: usize,
    pub seed: u64,
    pub robot_radius_m: f32,
    pub max_episodes: Option<usize>,
    /// Log time between the nodes of the localisation score's maps (`navid eval --dt`).
    pub node_spacing_s: f64,
    /// Classifier-free guidance scale on the seen goals, image and point (planner_node's
    /// `image_goal_cfg_scale` / `point_goal_cfg_scale`; 1: the network as trained).
    pub cfg_scale: f32,
}

/// How the distance head localises: at each cycle, the node it ranks nearest among the window
/// around the node truly nearest the robot.
#[derive(Serialize, Default, Clone, Debug, PartialEq)]
pub struct LocalisationOffline {
    pub cycles: usize,
    /// The top-ranked node is the true nearest one.
    pub first_share: f64,
    /// The top-ranked node is within one node of it.
    pub within_one_share: f64,
    /// Nodes on each side of the true one that are ranked.
    pub window_radius: usize,
    pub node_spacing_s: f64,
}

/// Scores of one kind of sample (explore, goal, or the expert's own future).
#[derive(Serialize, Default, Clone, Debug)]
pub struct Score {
    pub samples: usize,
    pub endpoint_error_m: f64,
    pub best_of_n_endpoint_error_m: f64,
    pub collision_share: f64,
}

#[derive(Serialize, Debug)]
pub struct EvalReport {
    pub model: String,
    pub episodes: usize,
    pub cycles: usize,
    pub samples_per_cycle: usize,
    /// The classifier-free guidance scale of the goal-seen samples.
    pub cfg_scale: f32,
    pub explore: Score,
    pub goal: Score,
    /// Point goals (models that take them): the expert's position `goal_offset` frames ahead,
    /// and the episode's last position.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_near: Option<Score>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_final: Option<Score>,
    pub expert: Score,
    /// Goal-seen samples at the frames where the expert turns in place, against the points along
    /// the path it drives after the turn.
    pub turn_in_place: Score,
    /// Mean |predicted - true| temporal distance (steps) to the seen goal.
    pub distance_mae_steps: f64,
    pub localisation: LocalisationOffline,
    pub network_ms_per_cycle: f64,
    pub wall_s: f64,
}

struct Episode {
    world: String,
    /// (stamp, resized RGB8) in stamp order.
    frames: Vec<(f64, Vec<u8>)>,
    /// Ground truth (`/sim/pose`).
    poses: PoseTrack,
}

fn read_episode(path: &Path, size: [usize; 2]) -> Result<Episode> {
    let bag = Bag::open(path)?;
    let mut frames = Vec::new();
    let mut poses = Vec::new();
    let mut errors = Vec::new();
    let report = bag.scan(|channel, msg| match channel.topic.as_str() {
        "/camera/image_raw/compressed" => match from_cdr::<CompressedImage>(msg.data)
            .map_err(|e| e.to_string())
            .and_then(|c| Ok((c.header.stamp.to_secs_f64(), c.decode().map_err(|e| e.to_string())?)))
        {
            Ok((t, px)) if px.encoding == PixelEncoding::Rgb8 => {
                match resize_rgb(&px.data, px.width as usize, px.height as usize, size[0], size[1]) {
                    Ok(small) => frames.push((t, small)),
                    Err(e) => errors.push(e.to_string()),
                }
            }
            Ok(_) => errors.push("camera frame is not RGB".into()),
            Err(e) => errors.push(e),
        },
        "/sim/pose" => match from_cdr::<PoseStamped>(msg.data) {
            Ok(p) => poses
                .push((p.header.stamp.to_secs_f64(), [p.pose.position.x, p.pose.position.y, p.pose.orientation.yaw()])),
            Err(e) => errors.push(e.to_string()),
        },
        _ => {}
    });
    if let Some(e) = errors.first() {
        bail!("{}: {} undecodable messages, first: {e}", path.display(), errors.len());
    }
    let world = report
        .metadata
        .iter()
        .find(|(n, _)| n == "navid_episode")
        .and_then(|(_, m)| m.get("world").cloned())
        .with_context(|| format!("{}: no navid_episode metadata naming the world", path.display()))?;
    frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    if frames.len() < 2 || poses.len() < 2 {
        bail!("{}: needs camera frames and /sim/pose", path.display());
    }
    Ok(Episode { world, frames, poses: PoseTrack::new(poses) })
}

/// Does the footprint hit anything along the path (waypoints and midpoints between them)?
fn path_collides(
    geometry: &SceneGeometry,
    footprint: &dyn parry2d::shape::Shape,
    pose: Pose2,
    path: &[[f64; 2]],
) -> bool {
    let mut prev = [0.0, 0.0];
    path.iter().any(|&p| {
        let mid = [(prev[0] + p[0]) / 2.0, (prev[1] + p[1]) / 2.0];
        prev = p;
        [mid, p].iter().any(|&q| {
            let w = pose.compose(Pose2::new(q[0], q[1], 0.0));
            geometry.collides(footprint, w.x as f32, w.y as f32, 0.0)
        })
    })
}

#[derive(Default)]
struct Tally {
    samples: usize,
    cycles: usize,
    err: f64,
    best: f64,
    hits: usize,
}

impl Tally {
    fn add(&mut self, paths: &[Vec<[f64; 2]>], truth: [f64; 2], hits: usize) {
        let errs: Vec<f64> = paths
            .iter()
            .map(|p| p.last().map(|e| ((e[0] - truth[0]).powi(2) + (e[1] - truth[1]).powi(2)).sqrt()).unwrap_or(0.0))
            .collect();
        self.samples += paths.len();
        self.cycles += 1;
        self.err += errs.iter().sum::<f64>();
        self.best += errs.iter().copied().fold(f64::INFINITY, f64::min);
        self.hits += hits;
    }

    fn score(&self) -> Score {
        let n = self.samples.max(1) as f64;
        Score {
            samples: self.samples,
            endpoint_error_m: self.err / n,
            best_of_n_endpoint_error_m: self.best / self.cycles.max(1) as f64,
            collision_share: self.hits as f64 / n,
        }
    }
}

#[derive(Default)]
struct RankTally {
    cycles: usize,
    first: usize,
    within_one: usize,
}

impl RankTally {
    fn add(&mut self, ranked_first: usize, truth: usize) {
        self.cycles += 1;
        self.first += usize::from(ranked_first == truth);
        self.within_one += usize::from(ranked_first.abs_diff(truth) <= 1);
    }

    fn score(&self, window_radius: usize, node_spacing_s: f64) -> LocalisationOffline {
        let n = self.cycles.max(1) as f64;
        LocalisationOffline {
            cycles: self.cycles,
            first_share: self.first as f64 / n,
            within_one_share: self.within_one as f64 / n,
            window_radius,
            node_spacing_s,
        }
    }
}

/// Normalised samples (flat (n, horizon, 2)) → paths in metres in base_link.
fn paths(config: &ModelConfig, normalised: &[f32], n: usize) -> Vec<Vec<[f64; 2]>> {
    let h = config.trajectory_length;
    (0..n)
        .map(|k| {
            let pts: Vec<[f32; 2]> =
                (0..h).map(|j| [normalised[(k * h + j) * 2], normalised[(k * h + j) * 2 + 1]]).collect();
            navid_core::waypoints_from_normalised(&pts, &config.action_stats, config.metric_waypoint_spacing_m)
        })
        .collect()
}

/// Evaluate `model` on every episode log under `data` (worlds looked up by name in `worlds`).
pub fn evaluate(model: &Path, data: &[PathBuf], worlds: &Path, opts: &EvalOptions) -> Result<EvalReport> {
    let started = Instant::now();
    navid_model::denormals::flush_denormals();
    let device = Device::Cpu;
    let (config, policy) = load_policy(model, &device).with_context(|| format!("loading {}", model.display()))?;
    let mut logs = crate::dataset::mcap_files(data)?;
    if let Some(n) = opts.max_episodes {
        logs.truncate(n);
    }
    let scheduler = DdpmScheduler::nomad();
    let footprint = parry2d::shape::Ball::new(opts.robot_radius_m);
    let ctx = config.context_size;
    let h = config.trajectory_length;
    let (mut explore, mut goal, mut expert) = (Tally::default(), Tally::default(), Tally::default());
    let mut turn_in_place = Tally::default();
    let spacing = config.metric_waypoint_spacing_m;
    let (mut point_near, mut point_final) = (Tally::default(), Tally::default());
    let points = policy.takes_point_goals();
    let (mut dist_err, mut net_s, mut cycles) = (0.0, 0.0, 0usize);
    let radius = navid_core::topomap::LocaliserConfig::default().radius;
    let mut ranked = RankTally::default();
    let bar = crate::progress_bar(logs.len() as u64, "episodes");
    let mut geometries: std::collections::BTreeMap<String, SceneGeometry> = Default::default();
    for (e, log) in logs.iter().enumerate() {
        let ep = read_episode(log, config.image_size)?;
        if !geometries.contains_key(&ep.world) {
            let path = worlds.join(format!("{}.yaml", ep.world));
            let world = World::load(&path).with_context(|| format!("world {} of {}", ep.world, log.display()))?;
            geometries.insert(ep.world.clone(), SceneGeometry::new(&world));
        }
        let geometry = &geometries[&ep.world];
        let n = ep.frames.len();
        let mut tokens = ObsTokenCache::new(4 * (ctx + 1));
        let nodes = crate::topomap_tools::node_frames(ep.frames.iter().map(|f| f.0), opts.node_spacing_s);
        let node_poses: Vec<[f64; 3]> = nodes.iter().map(|&k| ep.poses.at_clamped(ep.frames[k].0)).collect();
        let node_images: Vec<&[u8]> = nodes.iter().map(|&k| ep.frames[k].1.as_slice()).collect();
        for i in (ctx..n.saturating_sub(1)).step_by(opts.every.max(1)) {
            let [x, y, yaw] = ep.poses.at_clamped(ep.frames[i].0);
            let pose = Pose2::new(x, y, yaw);
            // Where the robot is at frame k, in base_link at frame i.
            let in_base = |k: usize| {
                let [fx, fy, _] = ep.poses.at_clamped(ep.frames[k].0);
                let local = pose.inverse_compose(Pose2::new(fx, fy, 0.0));
                [local.x, local.y]
            };
            let next_frames: Vec<[f64; 2]> = (1..=h).map(|j| in_base((i + j).min(n - 1))).collect();
            // Only the frames up to the horizon's length along the path: the same points as the
            // whole remainder, without walking it at every cycle.
            let mut ahead = vec![in_base(i)];
            let mut walked = 0.0;
            for j in i + 1..n {
                let (p, q) = (ahead[ahead.len() - 1], in_base(j));
                walked += (q[0] - p[0]).hypot(q[1] - p[1]);
                ahead.push(q);
                if walked >= h as f64 * spacing {
                    break;
                }
            }
            let along_path = points_along_path(&ahead, h, spacing);
            let after_turn = along_path[h - 1];
            // Standing (turning) now, and driving on for at least half the horizon afterwards
            // (not the stop at the episode's end).
            let turning = next_frames.iter().all(|p| p[0].hypot(p[1]) < TURN_IN_PLACE_M)
                && after_turn[0].hypot(after_turn[1]) > 0.5 * h as f64 * spacing;
            let truth = match config.waypoint_labels {
                WaypointLabels::Time => next_frames,
                WaypointLabels::Path => along_path,
            };
            let goal_index = (i + opts.goal_offset).min(n - 1);
            let obs_frames: Vec<&[u8]> = (i - ctx..=i).map(|k| ep.frames[k].1.as_slice()).collect();
            let obs = frames_to_tensor(&obs_frames, config.image_size, &config.normalisation, &device)?;
            let goal_img =
                frames_to_tensor(&[&ep.frames[goal_index].1], config.image_size, &config.normalisation, &device)?;
            let t0 = Instant::now();
            let obs2 = Tensor::cat(&[&obs, &obs], 0)?;
            let goal2 = Tensor::cat(&[&goal_img, &goal_img], 0)?;
            let condition = policy.encode(&obs2, &goal2, &[true, false])?;
            let distance: Vec<f32> =
                policy.dist_pred_net.forward(&condition.narrow(0, 1, 1)?)?.flatten_all()?.to_vec1()?;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                opts.seed
                    ^ (e as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ (i as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9),
            );
            let masked = condition.narrow(0, 0, 1)?;
            // Unguided samples; a seen goal (image or point) with the configured classifier-free
            // scale against the masked condition. One generator, drawn in a fixed order.
            let mut draw =
                |c: Conditioning<'_>| sample_actions(&policy, &scheduler, c, opts.samples, h, &mut rng, |_| {});
            let explore_s = draw(Conditioning::from(&masked))?;
            let seen = condition.narrow(0, 1, 1)?;
            let goal_s = draw(Conditioning::classifier_free(&seen, &masked, opts.cfg_scale))?;
            net_s += t0.elapsed().as_secs_f64();
            cycles += 1;
            let end = truth[h - 1];
            // Each kind of sample as paths in metres, with how many of them collide.
            let in_metres = |s: &[f32]| {
                let paths = paths(&config, s, opts.samples);
                let hits = paths.iter().filter(|p| path_collides(geometry, &footprint, pose, p)).count();
                (paths, hits)
            };
            let goal_paths = in_metres(&goal_s);
            if turning {
                turn_in_place.add(&goal_paths.0, after_turn, goal_paths.1);
            }
            let mut scored = vec![(&mut explore, in_metres(&explore_s)), (&mut goal, goal_paths)];
            if points {
                let keys: Vec<u64> = (i - ctx..=i).map(|k| k as u64).collect();
                let frame = |j: usize| Ok(obs.narrow(1, 3 * j, 3)?);
                let t0 = Instant::now();
                for (tally, k) in [(&mut point_near, goal_index), (&mut point_final, n - 1)] {
                    let c = policy.encode_frames(&keys, frame, GoalInput::Point(in_base(k)), &mut tokens)?;
                    let s = draw(Conditioning::classifier_free(&c, &masked, opts.cfg_scale))?;
                    scored.push((tally, in_metres(&s)));
                }
                net_s += t0.elapsed().as_secs_f64();
            }
            for (tally, (paths, hits)) in scored {
                tally.add(&paths, end, hits);
            }
            let hit = usize::from(path_collides(geometry, &footprint, pose, &truth));
            expert.add(std::slice::from_ref(&truth), end, hit);
            dist_err += (distance[0] as f64 - (goal_index - i) as f64).abs();
            let truth_node = navid_core::topomap::nearest_node(&node_poses, nodes.len(), [x, y, yaw]).unwrap_or(0);
            let window = truth_node.saturating_sub(radius)..=(truth_node + radius).min(nodes.len() - 1);
            // One goal per batch row (frames_to_tensor stacks its frames along the channels).
            let goals: Vec<Tensor> = node_images[window.clone()]
                .iter()
                .map(|g| frames_to_tensor(&[*g], config.image_size, &config.normalisation, &device))
                .collect::<Result<_, _>>()?;
            let goals = Tensor::cat(&goals, 0)?;
            let d: Vec<f32> =
                policy.dist_pred_net.forward(&policy.encode_against_goals(&obs, &goals)?)?.flatten_all()?.to_vec1()?;
            let best = d.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|(k, _)| window.start() + k);
            ranked.add(best.unwrap_or(usize::MAX), truth_node);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(EvalReport {
        model: config.name.clone(),
        episodes: logs.len(),
        cycles,
        samples_per_cycle: opts.samples,
        cfg_scale: opts.cfg_scale,
        explore: explore.score(),
        goal: goal.score(),
        point_near: points.then(|| point_near.score()),
        point_final: points.then(|| point_final.score()),
        expert: expert.score(),
        turn_in_place: turn_in_place.score(),
        distance_mae_steps: dist_err / cycles.max(1) as f64,
        localisation: ranked.score(radius, opts.node_spacing_s),
        network_ms_per_cycle: 1e3 * net_s / cycles.max(1) as f64,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The report as a Markdown table.
pub fn markdown(r: &EvalReport) -> String {
    let row = |name: &str, s: &Score| {
        format!(
            "| {name} | {} | {:.3} | {:.3} | {:.1} % |\n",
            s.samples,
            s.endpoint_error_m,
            s.best_of_n_endpoint_error_m,
            100.0 * s.collision_share
        )
    };
    let mut out = format!(
        "{} on {} episodes, {} cycles, {} samples per cycle and goal mode{}\n\n\
         | samples | count | endpoint error (m) | best of N (m) | collide with the true geometry |\n|---|---|---|---|---|\n",
        r.model,
        r.episodes,
        r.cycles,
        r.samples_per_cycle,
        if r.cfg_scale == 1.0 {
            String::new()
        } else {
            format!(", seen goals with classifier-free guidance scale {}", r.cfg_scale)
        }
    );
    out += &row("unguided, goal hidden", &r.explore);
    out += &row("unguided, goal seen", &r.goal);
    if let Some(s) = &r.point_near {
        out += &row("unguided, point goal (the goal frame's position)", s);
    }
    if let Some(s) = &r.point_final {
        out += &row("unguided, point goal (the episode's end)", s);
    }
    out += &row("expert's own future", &r.expert);
    out += &row("goal seen, where the expert turns in place (against the way it then drives)", &r.turn_in_place);
    out += &format!(
        "\nlocalisation ({} cycles; nodes every {:.1} s, ranked within {} nodes of the true one): the true node first {:.0} %, within one node {:.0} %\n",
        r.localisation.cycles,
        r.localisation.node_spacing_s,
        r.localisation.window_radius,
        100.0 * r.localisation.first_share,
        100.0 * r.localisation.within_one_share
    );
    out += &format!(
        "\ndistance head: mean absolute error {:.2} steps; network {:.1} ms per cycle ({} x {} samples); {:.0} s in all\n",
        r.distance_mae_steps,
        r.network_ms_per_cycle,
        if r.point_near.is_some() { 4 } else { 2 },
        r.samples_per_cycle,
        r.wall_s
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_average_over_samples_and_cycles() {
        let mut t = Tally::default();
        t.add(&[vec![[1.0, 0.0]], vec![[3.0, 0.0]]], [1.0, 0.0], 1);
        t.add(&[vec![[0.0, 0.0]], vec![[0.0, 2.0]]], [0.0, 1.0], 0);
        let s = t.score();
        assert_eq!(s.samples, 4);
        assert!((s.endpoint_error_m - (0.0 + 2.0 + 1.0 + 1.0) / 4.0).abs() < 1e-12);
        assert!((s.best_of_n_endpoint_error_m - (0.0 + 1.0) / 2.0).abs() < 1e-12);
        assert_eq!(s.collision_share, 0.25);
    }

    #[test]
    fn ranking_counts_exact_and_one_off_hits() {
        let mut r = RankTally::default();
        r.add(3, 3);
        r.add(4, 3);
        r.add(7, 3);
        r.add(usize::MAX, 0);
        let s = r.score(4, 1.0);
        assert_eq!((s.cycles, s.first_share, s.within_one_share), (4, 0.25, 0.5));
    }
}
