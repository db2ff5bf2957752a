//! The README's table of topics and types agrees with what the running
//! sim, policy and course nodes announce over DDS.

mod support;

use acro_node::{AcroNode, NodeSettings};
use std::collections::BTreeSet;
use std::time::Duration;
use support::*;

/// The `index`-th table of the README's "Nodes and topics" section.
fn readme_table_at(index: usize) -> BTreeSet<(String, String)> {
    let readme = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    let start = readme.find("## Nodes and topics").expect("README has the table section");
    let mut section = &readme[start..];
    for _ in 0..index {
        let next = section.find("| topic").expect("another table") + 1;
        section = &section[next..];
        section = &section[section.find("\n\n").expect("end of table")..];
    }
    section
        .lines()
        .skip_while(|l| !l.starts_with("| topic"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(|c| c.trim().trim_matches('`')).collect();
            (cells[1].to_string(), cells[2].to_string())
        })
        .collect()
}

fn readme_table() -> BTreeSet<(String, String)> {
    readme_table_at(0)
}

/// Every topic and type announced in `domain` within 10 s (discovery
/// converges within seconds), ROS 2's own topics aside: not ours to document.
fn announced(domain: u16) -> BTreeSet<(String, String)> {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let seen = runtime.block_on(async {
        let mut settings = NodeSettings::new("table_check");
        settings.domain_id = Some(domain);
        let node = AcroNode::new(settings).unwrap();
        let mut seen = BTreeSet::new();
        for _ in 0..40 {
            tokio::time::sleep(Duration::from_millis(250)).await;
            seen.extend(node.discovered_topics().into_iter().map(|t| (t.name, t.type_name)));
        }
        node.close().await;
        seen
    });
    seen.into_iter().filter(|(t, _)| t != "/rosout" && t != "/parameter_events").collect()
}

#[test]
fn readme_deployment_table_matches_the_sim_robot_launch() {
    let domain = 87;
    let table = readme_table_at(1);
    assert!(table.len() >= 15, "{table:?}");
    let mut launch = command_in_domain(acro(), domain);
    launch.current_dir(repo_root()).args(["launch", "launch_configs/sim_robot.toml"]);
    let launch = ChildGuard::spawn("acro launch sim_robot.toml", launch);
    let ours = announced(domain);
    launch.interrupt();
    let _ = launch.finish(Duration::from_secs(30));
    let missing: Vec<_> = ours.difference(&table).collect();
    let stale: Vec<_> = table.difference(&ours).collect();
    assert!(missing.is_empty() && stale.is_empty(), "announced but not in the README: {missing:?}\nin the README but not announced: {stale:?}");
}

#[test]
fn readme_topic_table_matches_the_running_nodes() {
    topic_table_matches(69, "rapier");
}

/// The policy node cannot tell the engines apart: the same topics and types.
#[test]
fn readme_topic_table_matches_the_running_nodes_on_mujoco() {
    topic_table_matches(70, "mujoco");
}

fn topic_table_matches(domain: u16, engine: &str) {
    let table = readme_table();
    assert!(table.len() >= 10, "{table:?}");
    let mut sim = command_in_domain(acro(), domain);
    // Under a realism profile, so that /ground_truth/odometry is there too
    // and the course takes it.
    sim.args(["sim", "--mode", "lockstep", "--engine", engine, "--realism", "full"]);
    let _sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--mode", "lockstep", "--model", repo_root().join("policy_models/stand_still.onnx").to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let mut course = command_in_domain(acro(), domain);
    course.args(["course", "--runs", "1", "--timeout-factor", "0.5", "--scoring-odometry", "ground_truth", "--output-dir", scratch_dir(&format!("topics_table_{engine}")).to_str().unwrap()]);
    course.current_dir(repo_root());
    let _course = ChildGuard::spawn("acro course", course);
    let ours = announced(domain);
    let missing: Vec<_> = ours.difference(&table).collect();
    let stale: Vec<_> = table.difference(&ours).collect();
    assert!(missing.is_empty() && stale.is_empty(), "announced but not in the README: {missing:?}\nin the README but not announced: {stale:?}");
}

/// The core's topic table (what the nodes subscribe and publish through) is
/// the README's first table, name for name and type for type; the bridge's
/// own topics are in the deployment table.
#[test]
fn readme_topic_table_is_the_cores_topic_table() {
    let core: BTreeSet<(String, String)> = acro_robot_io::topics::sim_stack().iter().map(|r| (r.absolute(), r.type_name.clone())).collect();
    let readme = readme_table();
    assert_eq!(core, readme, "core table vs README: only in the core {:?}, only in the README {:?}", core.difference(&readme).collect::<Vec<_>>(), readme.difference(&core).collect::<Vec<_>>());
    let deployment = readme_table_at(1);
    for row in acro_robot_io::topics::bridge() {
        let pair = (row.absolute(), row.type_name.clone());
        assert!(deployment.contains(&pair), "{pair:?} missing from the deployment table");
    }
}
