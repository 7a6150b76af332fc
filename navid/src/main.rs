//! The `navid` command. Glue only: each subcommand calls into the navid library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "navid", version, about = "NaviDiffusor visual navigation for ROS 2: tools and launcher")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Start the nodes of a launch config (YAML), each in its own process.
    Launch {
        /// The launch config, e.g. launch_configs/probe_loopback.yaml.
        config: Option<PathBuf>,
        /// List the node kinds a launch config can use, and exit.
        #[arg(long)]
        list_kinds: bool,
    },
    /// Benchmarks that print figures (never used as pass/fail checks).
    Bench {
        #[command(subcommand)]
        which: BenchCmd,
    },
}

#[derive(Subcommand)]
enum BenchCmd {
    /// Image throughput and latency over DDS between two processes on loopback.
    Dds {
        /// Seconds per case.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// ROS domain of the first case (each case uses its own).
        #[arg(long, default_value_t = 90)]
        domain_id: u16,
        /// Also write the table to this Markdown file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("navid: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Cmd::Launch { list_kinds: true, .. } => {
            for k in navid::executables::NODE_KINDS {
                println!("{:<12} package {:<16} executable {}", k.kind, k.package, k.executable);
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Launch { config: Some(path), .. } => {
            let config = navid::launch::load(&path)?;
            let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
            let outcome = runtime.block_on(navid::launch::run(config))?;
            eprintln!("[launch] finished: {outcome:?}");
            Ok(ExitCode::from(outcome.exit_code()))
        }
        Cmd::Launch { config: None, .. } => anyhow::bail!("navid launch needs a launch config (or --list-kinds)"),
        Cmd::Bench { which: BenchCmd::Dds { seconds, domain_id, out } } => {
            let scratch = tempfile::tempdir().context("creating a scratch folder")?;
            let mut results = Vec::new();
            let mut domain = domain_id;
            for &(width, height) in navid::bench::IMAGE_SIZES {
                for rate_hz in [30.0, 1000.0] {
                    let case = navid::bench::DdsCase { width, height, rate_hz, seconds };
                    eprintln!(
                        "navid bench dds: {width}x{height} at {} ...",
                        if rate_hz >= 1000.0 { "max rate".into() } else { format!("{rate_hz} Hz") }
                    );
                    results.push(navid::bench::run_dds_case(&case, domain, scratch.path())?);
                    domain += 1;
                }
            }
            let command = format!("navid bench dds --seconds {seconds}");
            let table = navid::bench::dds_table(&results, &navid::bench::machine_description(), &command);
            println!("{table}");
            if let Some(out) = out {
                std::fs::write(&out, &table).with_context(|| format!("writing {}", out.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
