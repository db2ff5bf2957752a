//! `acro bag check-replay`: deterministic replay of a lock-step recording.
//!
//! A lock-step sim ends every control period with a complete sensor set
//! (every policy input stamped at the period boundary) and waits for the
//! policy's answer. This command plays the bag's sets one at a time into a
//! running lock-step policy node, waits for its `/joint_targets` answer to
//! each, and compares it with the answer recorded for the same stamp.
//! rosbag2 cannot do this (its player is timed, not driven: rosbag2 #1254).

use crate::bag_file::{BagContents, BagMessage};
use crate::play::{Sender, recorded_qos, sender};
use acro_msgs::registry;
use acro_msgs::sensor_msgs::JointState;
use acro_node::graph::EndpointKind;
use acro_node::{AcroNode, QosPreset, Sub};
use anyhow::{Result, bail};
use clap::Args;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

#[derive(Debug, Clone, Args)]
pub struct CheckReplayArgs {
    pub file: std::path::PathBuf,
    /// Largest allowed difference between replayed and recorded targets
    /// (rad). The portable engine (the default for the Acrobotics actor)
    /// replays bit for bit on any CPU; a graph that ONNX Runtime runs gives
    /// targets up to ~3e-6 rad apart between CPUs with AVX2 and with AVX-512
    /// (measured, issue 53): give such a bag recorded elsewhere 1e-5.
    #[arg(long, default_value_t = 1e-6)]
    pub tolerance: f64,
    /// The policy's output topic.
    #[arg(long, default_value = "/joint_targets")]
    pub targets: String,
    /// The inputs that make a complete sensor set.
    #[arg(long, num_args = 1.., default_values_t = acro_robot_io::topics::LOCKSTEP_SENSORS.map(String::from))]
    pub sensors: Vec<String>,
    /// Control period (s): sets are stamped at its multiples.
    #[arg(long, default_value_t = acro_robot::CONTROL_PERIOD)]
    pub period: f64,
    /// Give up on an answer after this long (s).
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
    /// Wait up to this long for the policy node to appear (s).
    #[arg(long, default_value_t = 20.0)]
    pub wait: f64,
}

/// The header stamp of a stamped message [ns], None for other types.
fn stamp_of(type_name: &str, data: &[u8]) -> Option<i64> {
    let value = registry::decode_to_value(type_name, data).ok()?;
    let stamp = value.get("header")?.get("stamp")?;
    Some(stamp.get("sec")?.as_i64()? * 1_000_000_000 + stamp.get("nanosec")?.as_i64()?)
}

/// What the comparison found.
#[derive(Debug, Default)]
pub struct ReplayReport {
    pub sets: usize,
    pub compared: usize,
    pub worst: f64,
    pub worst_at: Option<(i64, String)>,
    /// Sets whose recorded answer is not in the bag.
    pub unrecorded: usize,
}

pub async fn check_replay(node: &mut AcroNode, args: CheckReplayArgs) -> Result<()> {
    let contents = BagContents::read(&args.file)?;
    for d in &contents.damage {
        tracing::warn!("{} is damaged {d}; checking what can be read", args.file.display());
    }
    let period_ns = (args.period * 1e9).round() as i64;
    let sensors: BTreeSet<&str> = args.sensors.iter().map(String::as_str).collect();
    // The recording in arrival order: answers apart, every input with its stamp.
    let mut recorded: Vec<(u64, JointState)> = Vec::new();
    let mut inputs: Vec<(&BagMessage, Option<i64>)> = Vec::new();
    let mut order: Vec<&BagMessage> = contents.messages.iter().collect();
    order.sort_by_key(|m| m.log_time);
    for m in order {
        let channel = &contents.channels[&m.channel];
        if channel.topic == args.targets {
            if let Ok(targets) = acro_msgs::decode::<JointState>(&m.data) {
                recorded.push((m.log_time, targets));
            }
        } else if channel.message_encoding == "cdr" && !channel.topic.starts_with("/policy/") && registry::definition(&channel.schema_name).is_ok() {
            inputs.push((m, stamp_of(&channel.schema_name, &m.data)));
        }
    }
    let topic_of = |m: &BagMessage| contents.channels[&m.channel].topic.as_str();
    // The policy's own trigger rule (acro_robot_io::completes_a_set), applied
    // to the recording: the latest message of every sensor at the same
    // period-boundary stamp, other than the last one acted on.
    let mut latest: BTreeMap<&str, i64> = BTreeMap::new();
    let mut last_trigger: Option<i64> = None;
    let mut sets: Vec<(usize, i64)> = Vec::new(); // (index of the completing input, stamp)
    for (i, (m, stamp)) in inputs.iter().enumerate() {
        let topic = topic_of(m);
        let Some(stamp) = stamp.filter(|_| sensors.contains(topic)) else { continue };
        latest.insert(topic, stamp);
        if latest.len() < sensors.len() {
            continue;
        }
        if let Some(stamp) = acro_robot_io::completes_a_set(latest.values().map(|s| Some(*s)), period_ns, last_trigger) {
            sets.push((i, stamp));
            last_trigger = Some(stamp);
        }
    }
    if sets.is_empty() {
        bail!("{} holds no complete sensor set ({}) at a {} s period boundary: was it recorded from a lock-step sim?", args.file.display(), args.sensors.join(", "), args.period);
    }
    // The recorded answer to each set: the first with its stamp after it, before the next set.
    let mut expected: Vec<Option<&JointState>> = Vec::with_capacity(sets.len());
    for (k, (at, stamp)) in sets.iter().enumerate() {
        let from = inputs[*at].0.log_time;
        let until = sets.get(k + 1).map(|(next, _)| inputs[*next].0.log_time).unwrap_or(u64::MAX);
        expected.push(recorded.iter().find(|(t, a)| *t >= from && *t <= until && a.header.stamp.to_nanos() == *stamp).map(|(_, a)| a));
    }
    let mut report = ReplayReport { sets: sets.len(), ..Default::default() };
    report.unrecorded = expected.iter().filter(|e| e.is_none()).count();

    let mut senders: BTreeMap<u16, Sender> = BTreeMap::new();
    for (m, _) in &inputs {
        if let std::collections::btree_map::Entry::Vacant(e) = senders.entry(m.channel) {
            let channel = &contents.channels[&m.channel];
            e.insert(sender(node, &channel.schema_name, &channel.topic, recorded_qos(&channel.metadata), &m.data)?);
        }
    }
    let answers: Sub<JointState> = node.subscribe(&args.targets, QosPreset::Command)?;
    wait_for_policy(node, &args, &sensors).await?;

    let mut next = 0; // the first input not yet sent
    for (k, (at, set)) in sets.iter().enumerate() {
        // Everything up to the message that completes this set, in recorded
        // order; the rest waits until the policy has answered.
        for (m, _) in &inputs[next..=*at] {
            publish(&senders, m)?;
        }
        next = at + 1;
        let mut resend: BTreeMap<&str, &BagMessage> = BTreeMap::new();
        for (m, s) in inputs[..next].iter().rev() {
            if *s == Some(*set) && sensors.contains(topic_of(m)) {
                resend.entry(topic_of(m)).or_insert(m);
            }
            if resend.len() == sensors.len() {
                break;
            }
        }
        // Sensor data is best effort: send the set again if an answer is slow.
        let answer = await_answer(&answers, *set, &args, || {
            for m in resend.values() {
                let _ = publish(&senders, m);
            }
        })
        .await;
        let Some(answer) = answer else {
            bail!("the policy did not answer the sensor set stamped {:.3} s (set {} of {}) within {} s", *set as f64 * 1e-9, k + 1, sets.len(), args.timeout);
        };
        if let Some(expected) = expected[k] {
            compare(&answer, expected, *set, &mut report)?;
        }
        if acro_node::shutdown_requested() {
            bail!("interrupted after {} of {} sets", k + 1, sets.len());
        }
    }
    drop(answers);
    println!("replayed {} sensor sets; compared {} answers with the recorded {}", report.sets, report.compared, args.targets);
    match &report.worst_at {
        Some((stamp, joint)) => println!("worst difference {:.3e} rad ({joint} at {:.3} s); tolerance {:.1e}", report.worst, *stamp as f64 * 1e-9, args.tolerance),
        None => println!("worst difference 0 rad; tolerance {:.1e}", args.tolerance),
    }
    if report.unrecorded > 0 {
        println!("{} sets have no recorded answer (the recorder had not yet found {}); they were replayed but not compared", report.unrecorded, args.targets);
    }
    if report.compared == 0 {
        bail!("the bag holds no recorded {} to compare with", args.targets);
    }
    if report.worst > args.tolerance {
        bail!("replay differs from the recording by {:.3e} rad (> {:.1e})", report.worst, args.tolerance);
    }
    if report.worst == 0.0 {
        println!("deterministic: every replayed target equals the recording bit for bit");
    } else {
        println!(
            "deterministic within the tolerance, not bit for bit: every replayed target matches the recording within {:.1e} rad (worst {:.3e}; a model run by ONNX Runtime and recorded on another CPU differs so)",
            args.tolerance, report.worst
        );
    }
    Ok(())
}

fn publish(senders: &BTreeMap<u16, Sender>, m: &BagMessage) -> Result<()> {
    senders.get(&m.channel).map(|send| send(&m.data)).unwrap_or(Ok(()))
}

/// Waits until the policy subscribes to every sensor and publishes targets.
async fn wait_for_policy(node: &AcroNode, args: &CheckReplayArgs, sensors: &BTreeSet<&str>) -> Result<()> {
    let give_up = tokio::time::Instant::now() + Duration::from_secs_f64(args.wait);
    loop {
        let subscribed = sensors.iter().all(|t| node.endpoints(t).iter().any(|e| e.kind == EndpointKind::Subscription));
        let publishing = node.endpoints(&args.targets).iter().any(|e| e.kind == EndpointKind::Publisher);
        if subscribed && publishing {
            // Let both sides match before the first sample.
            tokio::time::sleep(Duration::from_millis(500)).await;
            return Ok(());
        }
        if tokio::time::Instant::now() >= give_up {
            bail!("no lock-step policy node appeared within {} s (it must subscribe to {} and publish {})", args.wait, args.sensors.join(", "), args.targets);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn await_answer(answers: &Sub<JointState>, stamp: i64, args: &CheckReplayArgs, resend: impl Fn()) -> Option<JointState> {
    let give_up = tokio::time::Instant::now() + Duration::from_secs_f64(args.timeout);
    loop {
        let now = tokio::time::Instant::now();
        if now >= give_up {
            return None;
        }
        let wait = (give_up - now).min(Duration::from_millis(300));
        match tokio::time::timeout(wait, answers.recv()).await {
            Ok((answer, _)) if answer.header.stamp.to_nanos() == stamp => return Some(answer),
            Ok(_) => {} // an answer to an earlier set, sent again
            Err(_) => resend(),
        }
    }
}

fn compare(answer: &JointState, expected: &JointState, stamp: i64, report: &mut ReplayReport) -> Result<()> {
    for (name, want) in expected.name.iter().zip(&expected.position) {
        let Some(k) = answer.name.iter().position(|n| n == name) else {
            bail!("the replayed answer at {:.3} s has no joint {name}", stamp as f64 * 1e-9);
        };
        let got = answer.position.get(k).copied().unwrap_or(f64::NAN);
        let difference = if got == *want { 0.0 } else { (got - want).abs() };
        let difference = if difference.is_nan() { f64::INFINITY } else { difference };
        if difference > report.worst || report.worst_at.is_none() {
            report.worst = report.worst.max(difference);
            report.worst_at = Some((stamp, name.clone()));
        }
    }
    report.compared += 1;
    Ok(())
}
