//! Every sim topic at full rate for 30 s loses nothing: the sim's publish
//! counts against the bag. In a test binary of its own, so that no other test's sim
//! competes for the 2 cores (the sensor topics are best effort, as on a robot).

mod support;

use std::collections::BTreeMap;
use std::time::Duration;
use support::*;

#[test]
fn recording_every_sim_topic_at_full_rate_for_30_s_accounts_for_every_sample() {
    let domain = 77;
    let dir = scratch_dir("bag_no_loss");
    let bag = dir.join("full_rate.mcap");
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--duration", "30"]).env("ACRO_LOG", "info");
    let sim = ChildGuard::spawn("acro sim", sim);
    let mut record = command_in_domain(acro(), domain);
    record.args(["bag", "record", "--all", "-o", bag.to_str().unwrap()]);
    let recorder = ChildGuard::spawn("acro bag record", record);
    let (ok, sim_out, sim_err) = sim.finish(Duration::from_secs(90));
    assert!(ok, "{sim_err}");
    std::thread::sleep(Duration::from_secs(1));
    recorder.interrupt();
    let (ok, out, err) = recorder.finish(Duration::from_secs(30));
    assert!(ok, "{out}\n{err}");
    // The sim's own count of what it published, per topic.
    let logs = format!("{sim_out}{sim_err}");
    let published: BTreeMap<String, u64> = logs
        .lines()
        .find_map(|l| l.split("published ").nth(1))
        .unwrap_or_else(|| panic!("the sim reports its counts:\n{logs}"))
        .split_whitespace()
        .map(|kv| {
            let (k, v) = kv.split_once('=').unwrap();
            (k.to_string(), v.parse().unwrap())
        })
        .collect();
    let table = recorder_table(&out);
    for (topic, sent) in &published {
        let (recorded, lost, first_seq) = table.get(topic).copied().unwrap_or_else(|| panic!("{topic} not recorded\n{out}"));
        // Samples before the recorder subscribed carry sequence numbers
        // 1..first_seq; from there on the bag holds every one that arrived,
        // and the gaps in the writer's sequence numbers are all that is missing.
        assert_eq!(recorded + lost, sent - (first_seq - 1), "{topic}: published {sent}, first recorded #{first_seq}, {lost} lost\n{out}");
        // Nothing lost. (At a sensor writer depth of 5 this lost 7 of 5900
        // samples per 200 Hz topic while training shared the cores: samples
        // evicted from the writer's history before its event loop sent them.)
        eprintln!("{topic}: {recorded} recorded, {lost} lost");
        assert_eq!(lost, 0, "{topic}: {lost} of {} lost\n{out}", recorded + lost);
        if topic == "/joint_states" {
            assert!(recorded > 5000, "{recorded}");
        }
    }
    let read = bag_read(&bag);
    assert_eq!(read["counts"]["/joint_states"].as_u64().unwrap(), table["/joint_states"].0);
}
