//! The `navid` command's logic: launching nodes, benchmarks and tools.

pub mod bag_tools;
pub mod bench;
pub mod bench_report;
pub mod compare;
pub mod costmap_score;
pub mod costmap_tools;
pub mod dataset;
pub mod demo;
pub mod eval;
pub mod eval_plots;
pub mod executables;
pub mod in_process;
pub mod launch;
pub mod localisation_score;
pub mod model_bench;
pub mod model_eval;
pub mod model_tools;
pub mod perception_bench;
pub mod pipeline_bench;
pub mod planner_bench;
pub mod run_outcome;
pub mod run_report;
pub mod topomap_tools;
pub mod world_tools;

/// A progress bar in navid's style: elapsed, bar, count of `unit`, ETA and a message.
pub fn progress_bar(len: u64, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit}  eta {{eta}}  {{msg}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}
