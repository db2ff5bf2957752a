//! The bridge node's wiring: robot state in (renamed for the policy by the
//! intake step, `crate::intake`), policy targets in, one safety cycle per
//! period (`crate::cycle`), one robot command out.

use crate::config::{BridgeConfig, CommandOutput};
use crate::cycle::{BridgeCycle, BridgeInputs, CycleReport};
use crate::intake::{BridgeEvent, Forward, Intake};
use crate::interface::{RobotCommand, command};
use acro_msgs::acrobotics_msgs::{BridgeStatus, FootContacts, JointPdCommand};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::{Bool, Float64MultiArray, Header};
use acro_msgs::trajectory_msgs::JointTrajectory;
use acro_node::rt::LoopCounters;
use acro_node::{AcroNode, Events, NodeSettings, Pub, QosPreset, Sub};
use acro_node::{RealtimeReport, RtLoop, SubscriptionStats};
use acro_robot_io::topics;
use acro_safety::{SafetyLayer, Transition};
use anyhow::Result;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

enum CommandPub {
    Forward(Pub<Float64MultiArray>),
    Trajectory(Pub<JointTrajectory>),
    Pd(Pub<JointPdCommand>),
}

impl CommandPub {
    fn publish(&self, command: RobotCommand) {
        match (self, command) {
            (CommandPub::Forward(p), RobotCommand::Forward(m)) => p.publish(m),
            (CommandPub::Trajectory(p), RobotCommand::Trajectory(m)) => p.publish(m),
            (CommandPub::Pd(p), RobotCommand::Pd(m)) => p.publish(m),
            _ => unreachable!("the command shape follows config.output"),
        }
    }
}

fn report(transition: &Transition) {
    if transition.to == "FAULT" {
        tracing::error!("{} -> {}: {}", transition.from, transition.to, transition.reason);
    } else {
        tracing::info!("{} -> {}: {}", transition.from, transition.to, transition.reason);
    }
}

/// Refused messages, read by the publishing thread: robot state (undecodable
/// or unusable, a missing joint say) and policy targets.
struct Refusals {
    state: Arc<SubscriptionStats>,
    targets: Arc<SubscriptionStats>,
}

impl Refusals {
    fn counts(&self) -> (u64, u64) {
        let (j, t) = (self.state.snapshot(), self.targets.snapshot());
        (j.malformed + j.dropped, t.malformed + t.dropped)
    }
}

fn status(report: &CycleReport, stamp: Time, refused: (u64, u64), rt: &RealtimeReport, counters: &LoopCounters) -> BridgeStatus {
    BridgeStatus {
        header: Header::new(stamp, ""),
        state: report.state,
        state_name: report.state_name.into(),
        reason: report.reason.to_string(),
        estop_latched: report.estop_latched,
        soft_start_progress: report.soft_start_progress,
        commands_forwarded: report.commands_forwarded,
        targets_clipped: report.targets_clipped,
        faults: report.faults,
        damping_values_gated: report.damping_values_gated,
        state_messages_refused: refused.0,
        target_messages_refused: refused.1,
        loop_scheduling: rt.scheduling.clone(),
        memory_locked: rt.memory_locked,
        period_error_max_us: counters.take_max_lateness().as_secs_f64() * 1e6,
        deadlines_missed: counters.skipped.load(Ordering::Relaxed),
    }
}

/// The DDS side and the real-time safety cycle. Robot state goes on to the
/// policy as it arrives (not at the next cycle); the newest state, command
/// and request counts go to the cycle through a triple buffer; each cycle's
/// report goes the same way to a publishing thread, which sends the robot
/// command, logs transitions and publishes /bridge/status.
pub async fn run(config: BridgeConfig, settings: NodeSettings) -> Result<()> {
    config.validate()?;
    let order = config.controller_order()?;
    let robot_names = config.robot_names();
    let safety = SafetyLayer::new(config.safety.clone())?;
    // The DDS threads (which send the robot command) on real-time scheduling below the cycle.
    let mut node = acro_node::rt::spawning_threads_at(acro_node::rt::dds_priority(config.thread_priority), || AcroNode::new(settings))?;
    let ns = config.policy_namespace.trim_end_matches('/').to_string();
    let policy_topic = |t: &str| format!("{ns}/{t}");
    let r = &config.robot;
    let robot_joints: Sub<JointState> = node.subscribe(&r.joint_states, topics::JOINT_STATES.qos)?;
    let robot_imu: Sub<Imu> = node.subscribe(&r.imu, topics::IMU.qos)?;
    let robot_odometry: Sub<Odometry> = node.subscribe(&r.odometry, topics::ODOMETRY.qos)?;
    let robot_map: Sub<GridMap> = node.subscribe(&r.elevation_map, topics::ELEVATION_MAP.qos)?;
    let robot_feet: Sub<FootContacts> = node.subscribe(&r.foot_contacts, topics::FOOT_CONTACTS.qos)?;
    let to_policy_joints: Pub<JointState> = node.publisher(&policy_topic(topics::JOINT_STATES.name), topics::JOINT_STATES.qos)?;
    let to_policy_imu: Pub<Imu> = node.publisher(&policy_topic(topics::IMU.name), topics::IMU.qos)?;
    let to_policy_odometry: Pub<Odometry> = node.publisher(&policy_topic(topics::ODOMETRY.name), topics::ODOMETRY.qos)?;
    let to_policy_map: Pub<GridMap> = node.publisher(&policy_topic(topics::ELEVATION_MAP.name), topics::ELEVATION_MAP.qos)?;
    let to_policy_feet: Pub<FootContacts> = node.publisher(&policy_topic(topics::FOOT_CONTACTS.name), topics::FOOT_CONTACTS.qos)?;
    let policy_targets: Sub<JointState> = node.subscribe(&policy_topic(topics::JOINT_TARGETS.name), topics::JOINT_TARGETS.qos)?;
    let arm: Sub<Bool> = node.subscribe_to(&topics::BRIDGE_ARM)?;
    let estop: Sub<Bool> = node.subscribe_to(&topics::BRIDGE_ESTOP)?;
    let status_pub: Pub<BridgeStatus> = node.publisher_for(&topics::BRIDGE_STATUS)?;
    // The model the policy drives, latched for RViz and Foxglove (a real
    // robot's own description, if it publishes one, is the robot's business).
    let description: Pub<acro_msgs::std_msgs::StringMsg> = node.publisher_for(&topics::ROBOT_DESCRIPTION)?;
    description.publish(acro_msgs::std_msgs::StringMsg { data: acro_robot::ANYMAL_C_URDF.to_string() });
    // Every leg link on /tf from the robot's joint states, as robot_state_publisher
    // would; odom -> base is the robot's state estimator's.
    let tf_pub: Pub<acro_msgs::tf2_msgs::TFMessage> = node.publisher_for(&topics::TF)?;
    let command_pub = match config.output {
        CommandOutput::JointTrajectory => CommandPub::Trajectory(node.publisher(&config.command_topic, QosPreset::Command)?),
        CommandOutput::PdCommand => CommandPub::Pd(node.publisher(&config.command_topic, QosPreset::Command)?),
        CommandOutput::ForwardPosition => CommandPub::Forward(node.publisher(&config.command_topic, QosPreset::Command)?),
    };
    tracing::info!(
        "bridge: {} on {} at {} Hz; robot joints {:?}; policy topics under {ns}/; disarmed (arm on /bridge/arm)",
        config.output,
        config.command_topic,
        config.rate_hz,
        config.robot.joint_names
    );
    let started = Instant::now();
    let refusals = Refusals { state: robot_joints.shared_stats(), targets: policy_targets.shared_stats() };
    let mut inputs = BridgeInputs::default();
    let (mut inputs_in, mut inputs_out) = acro_node::rt::latest(inputs);
    let (mut reports_in, mut reports_out) = acro_node::rt::latest(CycleReport::default());
    // Bounded: its buffer is allocated here, so a send on the cycle's thread
    // allocates nothing (transitions are rare; a full queue drops from the log
    // only: the status topic still has the count and the last reason).
    let (transitions_tx, transitions_rx) = std::sync::mpsc::sync_channel::<Transition>(64);
    let stop = Arc::new(AtomicBool::new(false));
    let loop_setup = Arc::new(std::sync::OnceLock::<(RealtimeReport, Arc<LoopCounters>)>::new());
    let (publisher_stop, publisher_setup) = (stop.clone(), loop_setup.clone());
    let realtime = config.realtime();
    let publisher_config = config.clone();
    let initial = status(&CycleReport::default(), node.now(), (0, 0), &RealtimeReport { scheduling: "starting".into(), memory_locked: false, warning: None }, &LoopCounters::default());
    status_pub.publish(initial);
    // The publishing thread, just below the cycle: the command out waits for nothing but the cycle.
    let (publisher, wake) = acro_node::rt::spawn_publisher("bridge-out", realtime, move |wake| {
        let (mut last_cycle, mut last_transitions) = (0, 0);
        let mut last_status = Instant::now();
        while !publisher_stop.load(Ordering::Acquire) {
            wake.wait(Duration::from_millis(100));
            reports_out.update();
            let report = reports_out.output_buffer_mut();
            if report.cycle == last_cycle {
                continue;
            }
            last_cycle = report.cycle;
            // Without any robot state a position-only interface gets nothing (a
            // pose it never reported is no damping); kp 0 needs no pose.
            if report.have_state || publisher_config.output == CommandOutput::PdCommand {
                command_pub.publish(command(&publisher_config, &order, &report.output, report.stamp));
            }
            for t in transitions_rx.try_iter() {
                self::report(&t);
            }
            let changed = report.transitions != last_transitions;
            if (changed || last_status.elapsed() >= Duration::from_millis(100))
                && let Some((rt, counters)) = publisher_setup.get()
            {
                status_pub.publish(status(report, acro_node::clock::wall_now(), refusals.counts(), rt, counters));
                last_status = Instant::now();
                last_transitions = report.transitions;
            }
        }
        (status_pub, command_pub)
    })?;
    let mut cycle = BridgeCycle::new(safety, config.arm_after);
    let rt = RtLoop::spawn("bridge-rt", Duration::from_secs_f64(1.0 / config.rate_hz), realtime, move |tick| {
        let now = started.elapsed().as_secs_f64();
        let report = reports_in.input_buffer_mut();
        cycle.step(inputs_out.read(), now, report, &mut |t| {
            let _ = transitions_tx.try_send(t);
        });
        report.cycle = tick.index;
        report.stamp = acro_node::clock::wall_now();
        reports_in.publish();
        wake.wake();
        true
    })?;
    rt.log("bridge safety cycle");
    let _ = loop_setup.set((rt.report.clone(), rt.counters.clone()));
    // The DDS side: one merged event stream through the intake step.
    let intake = Intake { robot_names, model: acro_robot::RobotModel::anymal_c() };
    let mut events = Events::new()
        .input(&robot_joints, |m, _| Some(BridgeEvent::Joints(m)))
        .input(&robot_imu, |m, _| Some(BridgeEvent::Imu(m)))
        .input(&robot_odometry, |m, _| Some(BridgeEvent::Odometry(m)))
        .input(&robot_map, |m, _| Some(BridgeEvent::Map(m)))
        .input(&robot_feet, |m, _| Some(BridgeEvent::Feet(m)))
        .input(&policy_targets, |m, _| Some(BridgeEvent::Targets(m)))
        .input(&arm, |m, _| Some(BridgeEvent::Arm(m)))
        .input(&estop, |m, _| Some(BridgeEvent::EStop(m)))
        .on_shutdown(BridgeEvent::Shutdown);
    loop {
        let delivered = events.next().await;
        if matches!(delivered.event, BridgeEvent::Shutdown) {
            break;
        }
        let now = started.elapsed().as_secs_f64();
        match intake.take_in(&mut inputs, delivered.event, now) {
            Ok(Forward::Joints(joints, tf)) => {
                to_policy_joints.publish(joints);
                tf_pub.publish(tf);
            }
            Ok(Forward::Imu(m)) => to_policy_imu.publish(m),
            Ok(Forward::Odometry(m)) => to_policy_odometry.publish(m),
            Ok(Forward::Map(m)) => to_policy_map.publish(m),
            Ok(Forward::Feet(m)) => to_policy_feet.publish(m),
            Ok(Forward::Nothing) => {}
            Err(reason) => delivered.from.refuse(&reason),
        }
        inputs_in.write(inputs);
    }
    drop(events);
    rt.stop();
    stop.store(true, Ordering::Release);
    let (status_pub, command_pub) = publisher.join().map_err(|_| anyhow::anyhow!("the publishing thread panicked"))?;
    drop((robot_joints, robot_imu, robot_odometry, robot_map, robot_feet, policy_targets, arm, estop));
    drop((to_policy_joints, to_policy_imu, to_policy_odometry, to_policy_map, to_policy_feet, status_pub, command_pub, description, tf_pub));
    node.close().await;
    Ok(())
}
