//! acro bag play's timing: a bag written by rosbags (ros2 MCAP) plays to a
//! Cyclone DDS peer with its values and its recorded spacing. In a test
//! binary of its own, so that no other test's processes share the 2 cores
//! while the spacing is measured.

mod support;

use std::process::Command;
use std::time::Duration;
use support::*;

#[test]
fn a_bag_written_by_rosbags_plays_to_cyclone_with_its_values_and_spacing() {
    let domain = 73;
    let dir = scratch_dir("bag_play");
    let bag_dir = dir.join("rosbags_bag");
    let mut write = Command::new(python());
    write.arg(peer_script("rosbags_write.py")).arg(&bag_dir).arg("30");
    run_ok("rosbags_write.py", write, Duration::from_secs(60));
    let mcap = std::fs::read_dir(&bag_dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.extension().is_some_and(|x| x == "mcap")).expect("rosbags wrote an .mcap");

    let mut receive = command_in_domain(python(), domain);
    receive.arg(peer_script("cyclone_peer.py")).args(["arrivals", "--topic", "/joint_states", "--type", "JointState", "--count", "30", "--timeout", "30"]);
    let receiver = ChildGuard::spawn("cyclone arrivals", receive);
    let mut play = command_in_domain(acro(), domain);
    play.arg("bag").arg("play").arg(&mcap).args(["--wait", "20"]);
    run_ok("acro bag play", play, Duration::from_secs(60));
    let (ok, out, err) = receiver.finish(Duration::from_secs(40));
    assert!(ok, "{err}");
    let arrivals: Vec<serde_json::Value> = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(arrivals.len(), 30, "{out}");
    for (k, a) in arrivals.iter().enumerate() {
        assert_eq!(a["value"]["position"], serde_json::json!([k as f64, -(k as f64)]));
        assert_eq!(a["value"]["header"]["frame_id"], "base");
    }
    // Recorded spacing 50 ms: the median error stays under 1 ms (single
    // outliers are this 2-core VM's stalls, which come in bursts of up to
    // ~60 ms under load: the worst gets 200 ms).
    let mut errors: Vec<f64> = arrivals.windows(2).map(|w| ((w[1]["t"].as_f64().unwrap() - w[0]["t"].as_f64().unwrap()) * 1e3 - 50.0).abs()).collect();
    errors.sort_by(f64::total_cmp);
    assert!(errors[errors.len() / 2] < 1.0, "median spacing error {} ms: {errors:?}", errors[errors.len() / 2]);
    assert!(*errors.last().unwrap() < 200.0, "{errors:?}");
}
