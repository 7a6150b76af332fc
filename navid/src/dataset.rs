//! `navid dataset generate`: expert episodes over a set of worlds, one MCAP bag each, in
//! parallel, resumable (an episode whose summary exists is kept), deterministic for a seed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use navid_sim::episode::{run_episode, EpisodeConfig, EpisodeSummary, WorldContext};
use navid_sim::World;
use rayon::prelude::*;
use serde::Serialize;

/// World files named by the arguments: YAML files, or folders searched (not recursively) for them.
pub fn world_files(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    files_named(args, &["yaml", "yml"], "world", "--worlds FILE_OR_FOLDER ...")
}

/// MCAP logs named by the arguments: files, or folders searched (not recursively) for `*.mcap`.
pub fn mcap_files(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    files_named(args, &["mcap"], "log", "--data FILE_OR_FOLDER ...")
}

fn files_named(args: &[PathBuf], extensions: &[&str], what: &str, usage: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for a in args {
        if a.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(a)
                .with_context(|| format!("reading {}", a.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| extensions.iter().any(|e| x == *e)))
                .collect();
            found.sort();
            if found.is_empty() {
                bail!("{}: no {what} files (*.{}) in this folder", a.display(), extensions[0]);
            }
            out.extend(found);
        } else if a.is_file() {
            out.push(a.clone());
        } else {
            bail!("{}: no such {what} file or folder", a.display());
        }
    }
    if out.is_empty() {
        bail!("no {what}s given ({usage})");
    }
    Ok(out)
}

/// Seed of episode `index` in a dataset seeded with `seed` (SplitMix64, stable forever).
pub fn episode_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(index + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[derive(Serialize)]
pub struct DatasetReport {
    pub episodes: u64,
    pub generated_now: u64,
    pub successes: u64,
    pub collisions: u64,
    pub images: u64,
    pub bytes: u64,
    pub driven_km: f64,
    pub sim_hours: f64,
    pub wall_s: f64,
    pub threads: usize,
    pub worlds: Vec<String>,
    pub seed: u64,
    pub command: String,
}

pub struct GenerateArgs<'a> {
    pub worlds: &'a [PathBuf],
    pub episodes: u64,
    pub seed: u64,
    pub out: &'a Path,
    pub config: EpisodeConfig,
    pub jobs: Option<usize>,
    pub command: String,
}

pub fn generate(args: GenerateArgs) -> Result<DatasetReport> {
    let started = Instant::now();
    let files = world_files(args.worlds)?;
    let worlds: Vec<World> = files.iter().map(World::load).collect::<Result<_, _>>()?;
    args.config.schedule().map_err(anyhow::Error::msg)?;
    args.config.sim.validate().map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let threads = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("starting worker threads")?;
    eprintln!("preparing {} worlds ...", worlds.len());
    let contexts: Vec<WorldContext> =
        pool.install(|| worlds.par_iter().map(|w| WorldContext::new(w, &args.config)).collect());

    let bar = crate::progress_bar(args.episodes, "episodes");
    let results: Vec<Result<(EpisodeSummary, bool)>> = pool.install(|| {
        (0..args.episodes)
            .into_par_iter()
            .map(|index| {
                let ctx = &contexts[(index % contexts.len() as u64) as usize];
                let stem = format!("episode_{index:05}");
                let bag = args.out.join(format!("{stem}.mcap"));
                let summary_path = args.out.join(format!("{stem}.json"));
                let result = (|| -> Result<(EpisodeSummary, bool)> {
                    if bag.exists() {
                        if let Ok(text) = std::fs::read_to_string(&summary_path) {
                            if let Ok(s) = serde_json::from_str::<EpisodeSummary>(&text) {
                                return Ok((s, false));
                            }
                        }
                    }
                    let seed = episode_seed(args.seed, index);
                    let s = run_episode(ctx, &args.config, index, seed, &bag)
                        .with_context(|| format!("episode {index} in {}", ctx.name))?;
                    std::fs::write(&summary_path, serde_json::to_string_pretty(&s)?)
                        .with_context(|| format!("writing {}", summary_path.display()))?;
                    Ok((s, true))
                })();
                bar.inc(1);
                result
            })
            .collect()
    });
    bar.finish_and_clear();
    let mut summaries = Vec::new();
    let mut generated_now = 0;
    for r in results {
        let (s, fresh) = r?;
        generated_now += fresh as u64;
        summaries.push(s);
    }
    write_index(args.out, &summaries)?;
    let report = DatasetReport {
        episodes: summaries.len() as u64,
        generated_now,
        successes: summaries.iter().filter(|s| s.success).count() as u64,
        collisions: summaries.iter().map(|s| s.collisions as u64).sum(),
        images: summaries.iter().map(|s| s.images).sum(),
        bytes: summaries.iter().map(|s| s.bytes).sum(),
        driven_km: summaries.iter().map(|s| s.driven_length_m).sum::<f64>() / 1000.0,
        sim_hours: summaries.iter().map(|s| s.duration_s).sum::<f64>() / 3600.0,
        wall_s: started.elapsed().as_secs_f64(),
        threads,
        worlds: worlds.iter().map(|w| w.name.clone()).collect(),
        seed: args.seed,
        command: args.command,
    };
    std::fs::write(args.out.join("dataset.json"), serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", args.out.join("dataset.json").display()))?;
    Ok(report)
}

fn write_index(out: &Path, summaries: &[EpisodeSummary]) -> Result<()> {
    let mut csv = String::from(
        "index,file,world,kind,seed,success,collisions,duration_s,route_length_m,driven_length_m,images,bytes\n",
    );
    for s in summaries {
        csv.push_str(&format!(
            "{},episode_{:05}.mcap,{},{},{},{},{},{:.2},{:.3},{:.3},{},{}\n",
            s.index,
            s.index,
            s.world,
            s.kind,
            s.seed,
            s.success,
            s.collisions,
            s.duration_s,
            s.route_length_m,
            s.driven_length_m,
            s.images,
            s.bytes
        ));
    }
    std::fs::write(out.join("episodes.csv"), csv)
        .with_context(|| format!("writing {}", out.join("episodes.csv").display()))
}

pub fn print_report(r: &DatasetReport) {
    println!(
        "{} episodes ({} generated now) over {} worlds in {:.1} s on {} threads",
        r.episodes,
        r.generated_now,
        r.worlds.len(),
        r.wall_s,
        r.threads
    );
    if r.driven_km == 0.0 && r.images > 0 {
        // `close_views` episodes: views, no drive.
        println!("{} close-up views with their depth, {}", r.images, navid_bag::info::human_bytes(r.bytes));
        return;
    }
    println!(
        "expert success {:.1} %, {} collision events, {} images, {:.2} km driven, {:.2} h of robot time, {}",
        100.0 * r.successes as f64 / r.episodes.max(1) as f64,
        r.collisions,
        r.images,
        r.driven_km,
        r.sim_hours,
        navid_bag::info::human_bytes(r.bytes)
    );
}
