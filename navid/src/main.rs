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
    /// Inspect, check, cut and recover MCAP logs (rosbag2 conventions).
    Bag {
        #[command(subcommand)]
        which: BagCmd,
    },
    /// Benchmarks that print figures (never used as pass/fail checks).
    Bench {
        #[command(subcommand)]
        which: BenchCmd,
    },
}

#[derive(Subcommand)]
enum BagCmd {
    /// Duration, time range, size, compression, and each topic's type, count and frequency.
    Info { file: PathBuf },
    /// Print messages, decoded for known types: one JSON object per line, or YAML documents.
    Cat {
        file: PathBuf,
        /// Only these topics (repeatable).
        #[arg(long = "topic")]
        topics: Vec<String>,
        #[arg(long)]
        yaml: bool,
        /// Print long numeric arrays (image data) in full.
        #[arg(long)]
        full: bool,
    },
    /// Copy a time window and/or some topics into a new log.
    Cut {
        input: PathBuf,
        output: PathBuf,
        /// Start, seconds after the first message.
        #[arg(long)]
        from: Option<f64>,
        /// End, seconds after the first message.
        #[arg(long)]
        to: Option<f64>,
        #[arg(long = "topic")]
        topics: Vec<String>,
        /// zstd, lz4 or none.
        #[arg(long, default_value = "zstd")]
        compression: String,
    },
    /// Check CRCs, indexes and statistics; print what is damaged.
    Verify { file: PathBuf },
    /// Rewrite every intact message of a damaged or unfinished log into a complete one.
    Recover {
        input: PathBuf,
        output: PathBuf,
        #[arg(long, default_value = "zstd")]
        compression: String,
    },
}

#[derive(Subcommand)]
enum BenchCmd {
    /// MCAP write (zstd) and read throughput for image and small-message logs.
    Bag {
        /// 640x480 rgb8 frames in the image log.
        #[arg(long, default_value_t = 300)]
        frames: u64,
        /// Messages in the small-message log.
        #[arg(long, default_value_t = 200_000)]
        small: u64,
        #[arg(long)]
        out: Option<PathBuf>,
    },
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
        Cmd::Bag { which } => bag(which),
        Cmd::Bench { which: BenchCmd::Bag { frames, small, out } } => {
            let scratch = tempfile::tempdir().context("creating a scratch folder")?;
            let rows = navid::bench::bag_benchmark(scratch.path(), frames, small)?;
            let command = format!("navid bench bag --frames {frames} --small {small}");
            let table = navid::bench::bag_table(&rows, &navid::bench::machine_description(), &command);
            println!("{table}");
            if let Some(out) = out {
                std::fs::write(&out, &table).with_context(|| format!("writing {}", out.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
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

/// Exit code of a reading tool: 0 when the log was intact, 1 when anything was skipped.
fn intact(damage: &[navid_bag::Damage], file: &std::path::Path) -> ExitCode {
    for d in damage {
        eprintln!("navid bag: {}: {d}", file.display());
    }
    if damage.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn bag(cmd: BagCmd) -> anyhow::Result<ExitCode> {
    use navid::bag_tools::{self, CatFormat, Selection};
    use navid_bag::{Bag, WriterOptions};
    match cmd {
        BagCmd::Info { file } => {
            let bag = Bag::open(&file)?;
            let info = navid_bag::info::BagInfo::of(&bag);
            print!("{}", info.render(&file.display().to_string()));
            Ok(if info.report.damage.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        BagCmd::Cat { file, topics, yaml, full } => {
            let bag = Bag::open(&file)?;
            let format = if yaml { CatFormat::Yaml } else { CatFormat::JsonLines };
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            let report = match bag_tools::cat(&bag, &topics, format, full, &mut out) {
                Ok(r) => r,
                // A closed pipe (`| head`) is the reader's choice, not an error.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(ExitCode::SUCCESS),
                Err(e) => return Err(e.into()),
            };
            drop(out);
            Ok(intact(&report.damage, &file))
        }
        BagCmd::Cut { input, output, from, to, topics, compression } => {
            let options = WriterOptions { compression: compression.parse()?, ..WriterOptions::default() };
            let outcome =
                bag_tools::copy(&Bag::open(&input)?, &output, &Selection { from_s: from, to_s: to, topics }, &options)?;
            eprintln!("navid bag cut: wrote {} messages to {}", outcome.written, output.display());
            Ok(intact(&outcome.input.damage, &input))
        }
        BagCmd::Verify { file } => {
            let report = navid_bag::verify::verify(&Bag::open(&file)?);
            for check in &report.passed {
                println!("ok      {check}");
            }
            for problem in &report.problems {
                println!("DAMAGED {problem}");
            }
            println!(
                "{}: {} readable messages, {}",
                file.display(),
                report.messages,
                if report.is_ok() { "intact" } else { "damaged" }
            );
            Ok(if report.is_ok() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        BagCmd::Recover { input, output, compression } => {
            let options = WriterOptions { compression: compression.parse()?, ..WriterOptions::default() };
            let outcome = bag_tools::copy(&Bag::open(&input)?, &output, &Selection::default(), &options)?;
            for d in &outcome.input.damage {
                eprintln!("navid bag recover: {}: {d}", input.display());
            }
            eprintln!(
                "navid bag recover: {} intact messages written to {} ({} damaged places skipped)",
                outcome.written,
                output.display(),
                outcome.input.damage.len()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
