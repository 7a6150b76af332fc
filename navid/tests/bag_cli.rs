//! `navid bag recover`'s exit status says what happened: 0 the log was intact and copied whole,
//! 3 damaged places were skipped (the output is a complete log of the rest), 1 nothing could be
//! recovered.

use std::process::Command;

use navid_bag::Bag;

fn recover(input: &std::path::Path, output: &std::path::Path) -> (Option<i32>, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_navid")).args(["bag", "recover"]).arg(input).arg(output).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn recover_exit_status_tells_intact_from_skipped_from_nothing() {
    let bundled = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../bags/sim_indoor_episode.mcap");
    let dir = tempfile::tempdir().unwrap();
    let (_, all) = Bag::open(&bundled).unwrap().read_messages();

    let whole = dir.path().join("whole.mcap");
    let (code, err) = recover(&bundled, &whole);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(Bag::open(&whole).unwrap().read_messages().1.len(), all.len());

    // Cut in the middle: the messages before the cut come back, and the status says so.
    let bytes = std::fs::read(&bundled).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let partial = dir.path().join("partial.mcap");
    let (code, err) = recover(&cut, &partial);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("damaged places skipped"), "{err}");
    let (report, kept) = Bag::open(&partial).unwrap().read_messages();
    assert!(report.damage.is_empty() && !kept.is_empty() && kept.len() < all.len(), "{} of {}", kept.len(), all.len());

    // Only the magic and a little more: nothing to recover.
    let stub = dir.path().join("stub.mcap");
    std::fs::write(&stub, &bytes[..64]).unwrap();
    let (code, err) = recover(&stub, &dir.path().join("none.mcap"));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no intact message"), "{err}");
}
