//! Sim driver real-time factor with every topic on (prints figures; not a
//! timed test): `acro sim --mode fast` for 30 s of sim time on flat ground
//! and on the Barkour course, publishing all streams at their rates, with
//! and without a subscriber on every topic.
//!
//!   cargo bench --bench sim_driver

use std::process::{Command, Stdio};
use std::time::Instant;

fn run(domain: u16, args: &[&str], listen: bool) -> f64 {
    let acro = env!("CARGO_BIN_EXE_acro");
    let mut listeners = Vec::new();
    if listen {
        for topic in ["/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map", "/tf"] {
            listeners.push(Command::new(acro).env("ROS_DOMAIN_ID", domain.to_string()).env("ACRO_LOG", "error").args(["topic", "hz", topic, "--wait", "30"]).stdout(Stdio::null()).spawn().unwrap());
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
    let sim_seconds = 30.0;
    let start = Instant::now();
    let status =
        Command::new(acro).env("ROS_DOMAIN_ID", domain.to_string()).env("ACRO_LOG", "error").args(["sim", "--mode", "fast", "--duration", &sim_seconds.to_string()]).args(args).status().unwrap();
    let wall = start.elapsed().as_secs_f64();
    for mut l in listeners {
        let _ = l.kill();
        let _ = l.wait();
    }
    assert!(status.success());
    sim_seconds / wall
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let course = concat!(env!("CARGO_MANIFEST_DIR"), "/launch_configs/courses/barkour_adapted.toml");
    println!("acro sim --mode fast, 30 s of sim time, all topics published (200 Hz state, 50 Hz tf, 20 Hz 2.5 m elevation map)");
    for (label, args, listen) in [("flat, no subscribers", vec![], false), ("flat, a subscriber per topic", vec![], true), ("Barkour course, no subscribers", vec!["--course", course], false)] {
        let rtf = run(91, &args, listen);
        println!("  {label:<36} real-time factor {rtf:>6.1}");
    }
}
