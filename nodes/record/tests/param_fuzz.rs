//! Every record_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each
//! is refused by name, or the recorder opens its output, records 60 messages (splitting files as
//! its parameters say) and finishes logs that read back complete, within seconds.

use std::path::Path;
use std::time::Duration;

use navid_bag::Bag;
use navid_record::{RecordParams, Recorder};
use navid_ros::param_fuzz::fuzz;
use navid_ros::raw::RawPayload;

const MESSAGES: u64 = 60;

fn record_into(dir: &Path, mut params: RecordParams) -> Result<(), String> {
    // Relative outputs (the fuzz values) land in this test's folder, not the crate's.
    params.output = dir.join(&params.output).display().to_string();
    let mut recorder = Recorder::new(params).map_err(|e| e.to_string())?;
    let topic = recorder.add_topic("/fuzz/bytes", "std_msgs/msg/String", Vec::new());
    for k in 0..MESSAGES {
        // A CDR std_msgs/String of 1 KiB: encapsulation, length, text, NUL.
        let mut cdr = vec![0, 1, 0, 0];
        cdr.extend_from_slice(&1025u32.to_le_bytes());
        cdr.extend(std::iter::repeat_n(b'a' + (k % 26) as u8, 1024));
        cdr.push(0);
        let payload = RawPayload::from_cdr(&cdr).map_err(|e| e.to_string())?;
        recorder.write(topic, 1_000_000_000 + k * 50_000_000, &payload).map_err(|e| e.to_string())?;
        if k % 20 == 0 {
            recorder.flush().map_err(|e| e.to_string())?;
        }
    }
    let summary = recorder.finish().map_err(|e| e.to_string())?;
    let mut read = 0;
    for file in &summary.files {
        let (report, messages) = Bag::open(file).map_err(|e| e.to_string())?.read_messages();
        if !report.damage.is_empty() {
            return Err(format!("{}: {:?}", file.display(), report.damage));
        }
        read += messages.len() as u64;
    }
    if read != MESSAGES {
        return Err(format!("{read} of {MESSAGES} messages read back from {} files", summary.files.len()));
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_recorder_still_records() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let counter = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let exercise = move |params: RecordParams| {
        // A folder per case, so one case's split files never meet another's.
        let n = counter.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        let case_dir = root.join(format!("case_{n}"));
        std::fs::create_dir_all(&case_dir).map_err(|e| e.to_string())?;
        record_into(&case_dir, params)
    };
    let (problems, refused, ran) = fuzz::<RecordParams, _>(&[], Duration::from_secs(20), exercise);
    eprintln!("{refused} refused by name, {ran} accepted and recorded");
    assert!(ran > 0 && refused > 0, "{refused} refused, {ran} ran");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
