//! Bags that survive what happens to recordings: kill -9, long runs split
//! into files, damaged files (the 30 s full-rate test is tests/bag_no_loss.rs).

mod support;

use std::process::Command;
use std::time::Duration;
use support::*;

fn acro_bag(args: &[&str]) -> (bool, String, String, Option<i32>) {
    let output = Command::new(acro()).arg("bag").args(args).output().expect("acro bag");
    (output.status.success(), String::from_utf8_lossy(&output.stdout).into(), String::from_utf8_lossy(&output.stderr).into(), output.status.code())
}

#[test]
fn kill_9_loses_at_most_the_open_chunk_and_recover_writes_a_complete_bag() {
    let domain = 75;
    let dir = scratch_dir("bag_kill9");
    let bag = dir.join("crashed.mcap");
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--duration", "8"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    let mut record = command_in_domain(acro(), domain);
    record.args(["bag", "record", "--all", "--flush-interval", "0.5", "-o", bag.to_str().unwrap()]);
    let recorder = ChildGuard::spawn("acro bag record", record);
    std::thread::sleep(Duration::from_secs(4));
    recorder.signal(9);
    let _ = recorder.finish(Duration::from_secs(10));
    drop(sim);

    let (ok, info, err, _) = acro_bag(&["info", bag.to_str().unwrap()]);
    assert!(ok, "info on a crashed recording: {err}");
    assert!(info.contains("Damaged:") && info.contains("did not finish"), "{info}");
    let count = |text: &str, topic: &str| -> u64 {
        let line = text.lines().find(|l| l.contains(&format!("Topic: {topic} |"))).unwrap_or_else(|| panic!("{topic} in {text}"));
        line.split("Count: ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap()
    };
    // ~3 s of recording at 200 Hz; at most 0.5 s (one flush interval) is lost.
    let states = count(&info, "/joint_states");
    assert!(states >= 300, "{states} joint states recovered\n{info}");

    let recovered = dir.join("recovered.mcap");
    let (ok, out, err, _) = acro_bag(&["recover", bag.to_str().unwrap(), "-o", recovered.to_str().unwrap()]);
    assert!(ok, "{out}\n{err}");
    let (ok, info2, _, _) = acro_bag(&["info", recovered.to_str().unwrap()]);
    assert!(ok && !info2.contains("Damaged"), "{info2}");
    assert_eq!(count(&info2, "/joint_states"), states);
    // Independent readers open the recovered file and agree on every message.
    let read = bag_read(&recovered);
    assert_eq!(read["profile"], "ros2");
    assert_eq!(read["counts"]["/joint_states"].as_u64().unwrap(), states);
    assert_eq!(read["mismatches"], serde_json::json!([]));
}

#[test]
fn a_recording_splits_by_duration_and_by_size_into_complete_files() {
    let domain = 76;
    let dir = scratch_dir("bag_split");
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--duration", "7"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    let by_time = dir.join("by_time.mcap");
    let by_size = dir.join("by_size.mcap");
    let mut r1 = command_in_domain(acro(), domain);
    r1.args(["bag", "record", "--all", "--max-bag-duration", "2", "-o", by_time.to_str().unwrap()]);
    let r1 = ChildGuard::spawn("record by time", r1);
    let mut r2 = command_in_domain(acro(), domain);
    r2.args(["bag", "record", "--all", "--max-bag-size", "200000", "--chunk-size", "65536", "-o", by_size.to_str().unwrap()]);
    let r2 = ChildGuard::spawn("record by size", r2);
    let (ok, _, err) = sim.finish(Duration::from_secs(40));
    assert!(ok, "{err}");
    std::thread::sleep(Duration::from_millis(500));
    r1.interrupt();
    r2.interrupt();
    for (recorder, stem, check) in [(r1, "by_time", "time"), (r2, "by_size", "size")] {
        let (ok, out, err) = recorder.finish(Duration::from_secs(20));
        assert!(ok, "{out}\n{err}");
        let table = recorder_table(&out);
        let total: u64 = table.values().map(|t| t.0).sum();
        let files: Vec<_> = (0..20).map(|k| dir.join(format!("{stem}_{k}.mcap"))).filter(|p| p.exists()).collect();
        assert!(files.len() >= 3, "{check}: {} files\n{out}", files.len());
        let mut read_total = 0;
        for file in &files {
            let read = bag_read(file);
            // Each file stands alone: profile, schemas and channels of its own.
            assert_eq!(read["profile"], "ros2", "{}", file.display());
            assert!(read["channels"]["/joint_states"]["schema_encoding"] == "ros2msg", "{}", file.display());
            read_total += read["counts"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum::<u64>();
            if check == "size" {
                let size = std::fs::metadata(file).unwrap().len();
                assert!(size <= 200_000 + 4096, "{} is {size} bytes", file.display());
            }
        }
        assert_eq!(read_total, total, "{check}: files hold what the recorder counted");
    }
}

#[test]
fn zero_length_truncated_and_corrupted_bags_give_clear_errors_and_no_panic() {
    let dir = scratch_dir("bag_damaged");
    let mut write = Command::new(python());
    let bag_dir = dir.join("rosbags_bag");
    write.arg(peer_script("rosbags_write.py")).arg(&bag_dir).arg("400");
    run_ok("rosbags_write.py", write, Duration::from_secs(60));
    let good = std::fs::read_dir(&bag_dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.extension().is_some_and(|x| x == "mcap")).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let truncated = dir.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let corrupted = dir.join("corrupted.mcap");
    let mut bad = bytes.clone();
    // Break the data section (the first chunk's payload) and drop the summary.
    for b in &mut bad[200..260] {
        *b ^= 0x5A;
    }
    bad.truncate(bytes.len() * 3 / 4);
    std::fs::write(&corrupted, &bad).unwrap();

    for (file, expected) in [(&empty, "empty (0 bytes)"), (&truncated, "truncated"), (&corrupted, "at byte")] {
        for command in ["info", "play"] {
            let (ok, out, err, code) = acro_bag(&[command, file.to_str().unwrap()]);
            let text = format!("{out}{err}");
            assert_ne!(code, Some(101), "{command} {} panicked: {text}", file.display());
            assert!(!text.contains("panicked"), "{text}");
            assert!(text.contains(expected), "{command} {}: expected '{expected}' in\n{text}", file.display());
            if !ok {
                assert!(text.contains(file.to_str().unwrap()), "the error names the file: {text}");
            }
        }
    }
    // rosbags' writer records no chunk CRC: --check says it cannot verify them.
    let (ok, rosbags_info, err, _) = acro_bag(&["info", "--check", good.to_str().unwrap()]);
    assert!(ok && rosbags_info.contains("chunks carry no CRC"), "{rosbags_info}{err}");
    // A damaged chunk in a file whose summary is intact (our recording,
    // zstd chunks with CRCs): plain info trusts the summary and says it did
    // not check; --check finds the damage, with its offset.
    let good = repo_root().join("bags/barkour_lockstep.mcap");
    let mut flipped = std::fs::read(&good).unwrap();
    let middle = flipped.len() / 3;
    for b in &mut flipped[middle..middle + 64] {
        *b ^= 0x5A;
    }
    let summary_intact = dir.join("summary_intact.mcap");
    std::fs::write(&summary_intact, &flipped).unwrap();
    let (ok, info, err, _) = acro_bag(&["info", summary_intact.to_str().unwrap()]);
    assert!(ok && info.contains("Checked:           no"), "{info}{err}");
    let (_, checked, err, code) = acro_bag(&["info", "--check", summary_intact.to_str().unwrap()]);
    let text = format!("{checked}{err}");
    assert_ne!(code, Some(101), "{text}");
    assert!(text.contains("at byte") && (text.contains("Damaged:") || text.contains("holds no readable message")), "{text}");
    let (ok, good_info, err, _) = acro_bag(&["info", "--check", good.to_str().unwrap()]);
    assert!(ok && good_info.contains("chunk CRCs verified: no damage"), "{good_info}{err}");

    // A truncated file keeps its finished chunks: info and recover say what survives.
    let (ok, info, err, _) = acro_bag(&["info", truncated.to_str().unwrap()]);
    if ok {
        assert!(info.contains("Damaged:") && info.contains("truncated"), "{info}");
    } else {
        assert!(err.contains("holds no readable message"), "{err}");
    }
}
