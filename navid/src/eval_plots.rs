//! `navid eval`'s pictures: a bar chart of success and collisions per cell and method (SVG, so
//! its labels need no font on the machine), and top-down trajectories, one PNG per cell, world
//! and method with every trial's track over the world.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use navid_sim::topdown::{Overlay, TopDown};

use crate::eval::{cell_stats, cells, of_method, sorted_distinct, Method, TrialResult};

/// A colour per method, the same in every picture.
pub fn colour(method: Method) -> [u8; 3] {
    match method {
        Method::Guided => [30, 110, 220],
        Method::Unguided => [230, 120, 20],
        Method::FirstSample => [120, 120, 120],
        Method::Route => [40, 160, 80],
    }
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Success rate (left axis, %) and collisions per trial (right panel) for every cell, one bar
/// per method.
pub fn bar_chart_svg(results: &[TrialResult], methods: &[Method]) -> String {
    let groups = cells(results);
    let bar_w = 18.0;
    let group_w = bar_w * methods.len() as f64 + 24.0;
    let plot_h = 160.0;
    let panel_w = 60.0 + group_w * groups.len().max(1) as f64;
    let width = 2.0 * panel_w + 40.0;
    let height = plot_h + 150.0;
    let max_collisions =
        groups.values().flat_map(|rs| methods.iter().map(move |m| bar_values(rs, *m).1)).fold(1.0f64, f64::max).ceil();
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (panel, (title, max)) in [("success (%)", 100.0), ("collisions per trial", max_collisions)].iter().enumerate() {
        let x0 = 50.0 + panel as f64 * (panel_w + 20.0);
        let y0 = 30.0;
        let _ = writeln!(s, "<text x=\"{x0}\" y=\"18\" font-weight=\"bold\">{title}</text>");
        for k in 0..=4 {
            let v = max * k as f64 / 4.0;
            let y = y0 + plot_h * (1.0 - k as f64 / 4.0);
            let _ = writeln!(
                s,
                "<line x1=\"{x0}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{v:.0}</text>",
                x0 + panel_w - 50.0,
                x0 - 4.0,
                y + 4.0
            );
        }
        for (g, ((goal, scene, task), rs)) in groups.iter().enumerate() {
            let gx = x0 + 10.0 + g as f64 * group_w;
            for (i, m) in methods.iter().enumerate() {
                let (rate, collisions) = bar_values(rs, *m);
                let value = if panel == 0 { rate * 100.0 } else { collisions };
                let h = plot_h * (value / max).clamp(0.0, 1.0);
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{bar_w}\" height=\"{h:.1}\" fill=\"{}\"><title>{}: {value:.2}</title></rect>",
                    gx + i as f64 * bar_w,
                    y0 + plot_h - h,
                    hex(colour(*m)),
                    m.label()
                );
            }
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" transform=\"rotate(-40 {:.1} {:.1})\">{} {} {}</text>",
                gx + group_w / 2.0,
                y0 + plot_h + 14.0,
                gx + group_w / 2.0,
                y0 + plot_h + 14.0,
                goal.name(),
                scene,
                task.name()
            );
        }
    }
    for (i, m) in methods.iter().enumerate() {
        let x = 50.0 + i as f64 * 170.0;
        let y = height - 14.0;
        let _ = writeln!(
            s,
            "<rect x=\"{x}\" y=\"{:.1}\" width=\"12\" height=\"12\" fill=\"{}\"/><text x=\"{:.1}\" y=\"{y:.1}\">{}</text>",
            y - 10.0,
            hex(colour(*m)),
            x + 16.0,
            m.label()
        );
    }
    s += "</svg>\n";
    s
}

/// A method's success rate (0..1) and collisions per trial in a cell, from the table's statistics.
fn bar_values(rs: &Vec<&TrialResult>, m: Method) -> (f64, f64) {
    let c = cell_stats(&of_method(Some(rs), m));
    let rate = if c.trials > 0 { c.successes as f64 / c.trials as f64 } else { 0.0 };
    (rate, c.collisions_per_trial)
}

pub fn bar_chart(results: &[TrialResult], methods: &[Method], out: &Path) -> Result<()> {
    std::fs::write(out, bar_chart_svg(results, methods)).with_context(|| format!("writing {}", out.display()))
}

/// One PNG per (cell, world, method) in `dir`: every trial's driven track (the method's colour)
/// over the world as the trial saw it (with its added obstacles for the first trial of an
/// obstacle cell), starts as green discs, goals as red rings of the success radius, and for
/// image goals the route of the trial's topological map (its nodes' map poses) in orange.
pub fn trajectories(results: &[TrialResult], methods: &[Method], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for ((goal, _, task), rs) in cells(results) {
        for world in sorted_distinct(rs.iter().map(|r| r.trial.world.as_str())) {
            for &m in methods {
                let runs: Vec<&&TrialResult> = rs.iter().filter(|r| r.method == m && r.trial.world == world).collect();
                let Some(first) = runs.first() else { continue };
                let shown = trial_world(first, dir);
                let loaded = navid_sim::World::load(&shown).with_context(|| format!("loading {}", shown.display()))?;
                let mut picture = TopDown::new(&loaded, 40.0, 1200);
                for r in &runs {
                    if let Some(route) = map_route(&trial_dir(r, dir).join("topomap")) {
                        picture.draw(&Overlay::Path { points: route, colour: ROUTE_COLOUR, width_px: 1.5 });
                    }
                    let bag = trial_dir(r, dir).join(format!("{}.mcap", m.name()));
                    if let Ok(track) = crate::world_tools::episode_track(&bag) {
                        picture.draw(&Overlay::Path { points: track, colour: colour(m), width_px: 2.0 });
                    }
                    let (s, g) = (r.trial.start, r.trial.goal);
                    picture.draw(&Overlay::Disc { center: [s[0], s[1]], radius_m: 0.12, colour: [40, 170, 60] });
                    picture.draw(&Overlay::Ring { center: g, radius_m: 0.5, colour: [210, 40, 40] });
                }
                let name = Path::new(world).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
                let out = dir.join(format!("{}_{}_{name}_{}.png", goal.name(), task.name(), m.name()));
                picture.save_png(&out).with_context(|| format!("writing {}", out.display()))?;
            }
        }
    }
    Ok(())
}

const ROUTE_COLOUR: [u8; 3] = [235, 140, 20];

/// The map poses of a topological map's nodes, in order; None without a map or its poses.
fn map_route(map_dir: &Path) -> Option<Vec<[f64; 2]>> {
    let map = navid_topomap_node::TopoMap::load_index(map_dir).ok()?;
    let poses = map.map_poses().ok()?;
    Some(poses.iter().map(|p| [p[0], p[1]]).collect())
}

/// The trial's folder (`OUT/trials/<id>`), from the pictures' folder `OUT/trajectories`.
fn trial_dir(r: &TrialResult, pictures: &Path) -> std::path::PathBuf {
    pictures.parent().unwrap_or(Path::new(".")).join("trials").join(&r.trial.id)
}

/// The world a trial drove in: with its added obstacles when it has them.
fn trial_world(r: &TrialResult, pictures: &Path) -> std::path::PathBuf {
    let injected = trial_dir(r, pictures).join("world.yaml");
    if injected.is_file() {
        injected
    } else {
        std::path::PathBuf::from(&r.trial.world)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{sample_result, Task};

    #[test]
    fn the_chart_has_a_bar_per_cell_and_method_with_its_value() {
        let r = |method, reached, collisions| sample_result(Task::Basic, method, reached, collisions, 1.0);
        let results = vec![r(Method::Guided, true, 0), r(Method::Unguided, false, 3)];
        let svg = bar_chart_svg(&results, &[Method::Guided, Method::Unguided]);
        assert!(svg.contains("<title>navid (guided): 100.00</title>"), "{svg}");
        assert!(svg.contains("<title>w/o guidance: 0.00</title>"), "{svg}");
        assert!(svg.contains("<title>w/o guidance: 3.00</title>"), "{svg}");
        assert!(svg.contains("point indoor basic"), "{svg}");
        assert_eq!(svg.matches("<rect x=").count(), 4 + 2, "4 bars and 2 legend swatches");
    }

    #[test]
    fn an_image_trials_route_is_its_maps_node_poses_in_order() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(map_route(dir.path()), None, "no map");
        let node = |x: f64, map: Option<[f64; 3]>| navid_topomap_node::TopoNode {
            image: "0000.png".into(),
            stamp_s: x,
            odom: None,
            map,
        };
        let mut map = navid_topomap_node::TopoMap {
            version: 1,
            source: "test".into(),
            dt_s: 1.0,
            nodes: vec![node(0.0, Some([1.0, 2.0, 0.0])), node(1.0, Some([1.5, 2.0, 0.0]))],
        };
        let write = |m: &navid_topomap_node::TopoMap| {
            std::fs::write(dir.path().join("topomap.yaml"), serde_yaml::to_string(m).unwrap()).unwrap()
        };
        write(&map);
        assert_eq!(map_route(dir.path()), Some(vec![[1.0, 2.0], [1.5, 2.0]]));
        map.nodes.push(node(2.0, None));
        write(&map);
        assert_eq!(map_route(dir.path()), None, "a node without its map pose: no route drawn");
    }
}
