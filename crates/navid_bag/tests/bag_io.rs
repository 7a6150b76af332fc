//! Writing and reading logs, real rosbag2 files, and every kind of damage the reader must survive.

use std::path::{Path, PathBuf};

use navid_bag::{Bag, BagWriter, Compression, OfferedQos, WriterOptions};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::Header;

const IMAGES: u64 = 40;
const ODOMS: u64 = 120;

fn image(i: u64) -> Image {
    Image {
        header: Header::new(Time::from_nanos(i as i64 * 250_000_000), "camera_link"),
        height: 12,
        width: 16,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 48,
        data: (0..576).map(|b| (b as u64 * 7 + i) as u8).collect(),
    }
}

/// A bag of images, odometry and one type navid does not know, in small chunks.
fn write_sample(path: &Path, compression: Compression) {
    let mut w = BagWriter::create(path, &WriterOptions { compression, chunk_size: 4096 }).unwrap();
    let cam = w.add_channel_for::<Image>("/camera/image_raw", &[OfferedQos::default()]).unwrap();
    let odom = w.add_channel_for::<Odometry>("/odom", &[]).unwrap();
    let custom = w.add_channel("/custom", "my_msgs/msg/Blob", "uint8[] payload\n", &[]).unwrap();
    for i in 0..ODOMS {
        let t = i * 83_333_333;
        if i % 3 == 0 {
            w.write(cam, t, t, &image(i / 3)).unwrap();
            w.write_raw(custom, t, t, &[0, 1, 0, 0, 3, 0, 0, 0, 1, 2, i as u8]).unwrap();
        }
        let mut o = Odometry::default();
        o.pose.pose.position.x = i as f64;
        w.write(odom, t, t, &o).unwrap();
    }
    w.write_metadata("episode", [("world".to_string(), "indoor_03".to_string())].into()).unwrap();
    w.finish().unwrap();
}

fn counts(bag: &Bag) -> (std::collections::BTreeMap<String, u64>, navid_bag::ScanReport) {
    let mut counts = std::collections::BTreeMap::new();
    let report = bag.scan(|ch, _| *counts.entry(ch.topic.clone()).or_insert(0) += 1);
    (counts, report)
}

#[test]
fn round_trip_with_every_compression() {
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sample.mcap");
        write_sample(&path, compression);
        let bag = Bag::open(&path).unwrap();
        let (report, messages) = bag.read_messages();
        assert!(report.damage.is_empty(), "{compression:?}: {:?}", report.damage);
        assert!(report.has_summary && report.has_footer);
        assert_eq!(report.profile, "ros2");
        assert_eq!(messages.len() as u64, IMAGES * 2 + ODOMS);
        let expected = match compression {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "",
        };
        assert!(report.compressions.contains(expected), "{:?}", report.compressions);

        let cam = report.channels.values().find(|c| c.topic == "/camera/image_raw").unwrap();
        assert_eq!(cam.type_name(), "sensor_msgs/msg/Image");
        assert!(cam.definition().contains("MSG: std_msgs/Header"));
        assert_eq!(cam.offered_qos().unwrap(), vec![OfferedQos::default()]);
        assert_eq!(cam.message_encoding, "cdr");
        let first_image = messages.iter().find(|m| m.channel_id == cam.id).unwrap();
        assert_eq!(navid_msgs::cdr::from_cdr::<Image>(&first_image.data).unwrap(), image(0));
        let custom = report.channels.values().find(|c| c.topic == "/custom").unwrap();
        let blob = messages.iter().filter(|m| m.channel_id == custom.id).nth(2).unwrap();
        assert_eq!(blob.data, vec![0, 1, 0, 0, 3, 0, 0, 0, 1, 2, 6]);
        assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time));
        assert!(report.metadata.iter().any(|(n, m)| n == "episode" && m["world"] == "indoor_03"));
        let rosbag2 = report.metadata.iter().find(|(n, _)| n == "rosbag2").expect("rosbag2 record");
        assert!(
            rosbag2.1["serialized_metadata"].contains("message_count: 200"),
            "{}",
            rosbag2.1["serialized_metadata"]
        );
        let v = navid_bag::verify::verify(&bag);
        assert!(v.is_ok(), "{:?}", v.problems);
    }
}

/// The rosbag2-written bags copied into this crate's fixtures (see the README there for their origin).
fn rosbag2_written_bags() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rosbag2");
    let mut bags: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    bags.sort();
    bags
}

#[test]
fn every_rosbag2_written_bag_reads_completely() {
    let bags = rosbag2_written_bags();
    assert_eq!(bags.len(), 5);
    for path in bags {
        let bag = Bag::open(&path).unwrap();
        let (counts, report) = counts(&bag);
        assert!(report.damage.is_empty(), "{}: {:?}", path.display(), report.damage);
        let claimed = report.claimed_counts.clone().expect("rosbag2 writes statistics");
        let total: u64 = claimed.values().sum();
        assert_eq!(report.messages, total, "{}", path.display());
        assert!(report.channels.values().all(|c| c.schema.as_ref().is_some_and(|s| s.encoding == "ros2msg")));
        assert!(report.channels.values().all(|c| c.offered_qos().is_ok()), "{}", path.display());
        assert!(counts.values().sum::<u64>() == total);
        assert!(navid_bag::verify::verify(&bag).is_ok(), "{}", path.display());
    }
}

fn copy_with(path: &Path, name: &str, edit: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut bytes = std::fs::read(path).unwrap();
    edit(&mut bytes);
    let out = path.with_file_name(name);
    std::fs::write(&out, bytes).unwrap();
    out
}

/// Offsets of the chunk records of a good file, and the messages each holds.
fn chunk_layout(path: &Path) -> Vec<(u64, u64)> {
    let bag = Bag::open(path).unwrap();
    let mut per_chunk = std::collections::BTreeMap::new();
    bag.scan(|_, m| *per_chunk.entry(m.offset).or_insert(0u64) += 1);
    per_chunk.into_iter().collect()
}

#[test]
fn truncated_file_yields_every_complete_chunk_and_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::Zstd);
    let layout = chunk_layout(&path);
    assert!(layout.len() >= 6, "want many chunks, got {}", layout.len());
    for cut_chunk in [1usize, layout.len() / 2, layout.len() - 1] {
        // Cut in the middle of chunk `cut_chunk`.
        let cut_at = layout[cut_chunk].0 as usize + 20;
        let cut = copy_with(&path, "cut.mcap", |b| b.truncate(cut_at));
        let bag = Bag::open(&cut).unwrap();
        let (report, messages) = bag.read_messages();
        let expected: u64 = layout[..cut_chunk].iter().map(|(_, n)| n).sum();
        assert_eq!(messages.len() as u64, expected, "cut in chunk {cut_chunk}");
        assert_eq!(report.damage.len(), 1, "{:?}", report.damage);
        assert_eq!(report.damage[0].offset, layout[cut_chunk].0);
        assert!(report.damage[0].what.contains("runs past the end of the file"), "{}", report.damage[0]);
    }
}

#[test]
fn flipped_byte_loses_only_its_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::None);
    let layout = chunk_layout(&path);
    let victim = layout.len() / 2;
    // Flip a byte deep inside the victim chunk's (uncompressed) records.
    let at = layout[victim].0 as usize + 200;
    let broken = copy_with(&path, "flipped.mcap", |b| b[at] ^= 0x40);
    let bag = Bag::open(&broken).unwrap();
    let (report, messages) = bag.read_messages();
    let total: u64 = layout.iter().map(|(_, n)| n).sum();
    assert_eq!(messages.len() as u64, total - layout[victim].1);
    assert_eq!(report.damage.len(), 1, "{:?}", report.damage);
    assert_eq!(report.damage[0].offset, layout[victim].0);
    assert!(report.damage[0].what.contains("CRC"), "{}", report.damage[0]);
    let v = navid_bag::verify::verify(&bag);
    assert!(!v.is_ok());
}

#[test]
fn missing_summary_is_read_like_any_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::Zstd);
    let bag = Bag::open(&path).unwrap();
    let data_end = bag.scan(|_, _| {}).data_end.unwrap().0 as usize;
    // What a writer killed before finishing leaves: no data end, summary, footer or magic.
    let killed = copy_with(&path, "killed.mcap", |b| b.truncate(data_end));
    let bag = Bag::open(&killed).unwrap();
    let (report, messages) = bag.read_messages();
    assert_eq!(messages.len() as u64, IMAGES * 2 + ODOMS);
    assert!(!report.has_summary && !report.has_footer);
    assert_eq!(report.damage.len(), 1);
    assert!(report.damage[0].what.contains("without a footer"));
}

#[test]
fn unknown_compression_is_reported_per_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::Zstd);
    let layout = chunk_layout(&path);
    // Rename the codec of the first chunk ("zstd" appears in its header) to one nobody has.
    let start = layout[0].0 as usize;
    let broken = copy_with(&path, "codec.mcap", |b| {
        let rel = b[start..].windows(4).position(|w| w == b"zstd").unwrap();
        b[start + rel..start + rel + 4].copy_from_slice(b"brot");
    });
    let (report, messages) = Bag::open(&broken).unwrap().read_messages();
    let total: u64 = layout.iter().map(|(_, n)| n).sum();
    assert_eq!(messages.len() as u64, total - layout[0].1);
    assert!(report.damage.iter().any(|d| d.offset == layout[0].0 && d.what.contains("brot")), "{:?}", report.damage);
}

#[test]
fn not_an_mcap_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, "hello").unwrap();
    let err = Bag::open(&path).err().unwrap().to_string();
    assert!(err.contains("notes.txt") && err.contains("not an MCAP file"), "{err}");
    assert!(Bag::open(dir.path().join("missing.mcap")).is_err());
}

#[test]
fn garbage_after_the_header_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::Lz4);
    let good = std::fs::read(&path).unwrap();
    // Deterministic pseudo-random corruptions: flip bytes, cut, and insert junk.
    let mut state = 0x1234_5678_9abc_def0u64;
    for round in 0..200 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut bytes = good.clone();
        let at = 8 + (state as usize % (bytes.len() - 8));
        match round % 3 {
            0 => bytes[at] ^= (state >> 32) as u8 | 1,
            1 => bytes.truncate(at),
            _ => bytes.splice(at..at, [0xFFu8; 13]).for_each(drop),
        }
        let p = dir.path().join("fuzzed.mcap");
        std::fs::write(&p, &bytes).unwrap();
        let bag = Bag::open(&p).unwrap();
        let (report, messages) = bag.read_messages();
        assert!(messages.len() as u64 <= IMAGES * 2 + ODOMS);
        let _ = navid_bag::verify::verify(&bag);
        let _ = report;
    }
}

#[test]
fn a_schema_that_does_not_parse_is_reported_and_its_messages_kept() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("schema.mcap");
    let mut w = BagWriter::create(&path, &WriterOptions::default()).unwrap();
    let bad = w.add_channel("/weird", "odd_msgs/msg/Odd", "int32 fine\n%%% not a field\n", &[]).unwrap();
    for i in 0..3u64 {
        w.write_raw(bad, i, i, &[0, 1, 0, 0, i as u8, 0, 0, 0]).unwrap();
    }
    w.finish().unwrap();
    let (report, messages) = Bag::open(&path).unwrap().read_messages();
    assert_eq!(messages.len(), 3);
    assert_eq!(report.damage.len(), 1, "{:?}", report.damage);
    assert!(
        report.damage[0].what.contains("schema 1 (odd_msgs/msg/Odd) does not parse: line 2"),
        "{}",
        report.damage[0]
    );
}

/// A footer whose summary pointers do not name where the summary and its offset records start
/// (a flipped bit, a writer's bug) is damage, in the scan and in `verify`; the messages still
/// read. Each footer field is edited in turn: zero (claims no section) and off by one byte.
#[test]
fn footer_pointers_are_checked_against_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.mcap");
    write_sample(&path, Compression::Zstd);
    let good = std::fs::read(&path).unwrap();
    assert!(Bag::open(&path).unwrap().scan(|_, _| {}).damage.is_empty(), "the good file reads as intact");
    // Footer record: opcode, length (8), summary_start (8), summary_offset_start (8), crc (4),
    // then the closing magic (8).
    let footer = good.len() - 8 - 29;
    let field = |at: usize| u64::from_le_bytes(good[footer + at..footer + at + 8].try_into().unwrap());
    let (summary_start, offsets_start) = (field(9), field(17));
    assert!(summary_start > 0 && offsets_start > summary_start, "the writer writes both sections");
    for (at, name, section) in
        [(9, "summary_start", "summary section"), (17, "summary_offset_start", "summary offset section")]
    {
        for value in [0, field(at) + 1] {
            let edited = copy_with(&path, "footer.mcap", |b| {
                b[footer + at..footer + at + 8].copy_from_slice(&u64::to_le_bytes(value))
            });
            let bag = Bag::open(&edited).unwrap();
            let (report, messages) = bag.read_messages();
            assert_eq!(messages.len() as u64, IMAGES * 2 + ODOMS, "{name} = {value}");
            let said = report.damage.iter().map(|d| d.what.clone()).collect::<Vec<_>>();
            assert!(
                said.iter().any(|w| w.contains(&format!("footer says the {section} starts at {value}"))),
                "{name} = {value}: {said:?}"
            );
            assert!(!navid_bag::verify::verify(&bag).is_ok(), "verify passes a footer with {name} = {value}");
        }
    }
}
