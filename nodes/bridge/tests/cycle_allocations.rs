//! The bridge's real-time cycle makes no heap allocation or free, in steady
//! state or in a transition: arming, the soft start, running, a watchdog
//! fault, an e-stop and a re-arm (a counting global allocator, armed on this
//! thread around the cycles).

use acro_node::alloc_count::{CountingAllocator, allocations};
use acro_safety::{PolicyCommand, SafetyConfig, SafetyLayer, Transition};
use bridge_node::cycle::{BridgeCycle, BridgeInputs, CycleReport};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// The robot standing still at the default pose, its state fresh at `now`.
fn standing(inputs: &mut BridgeInputs, now: f64) {
    inputs.joints = Some((acro_robot::DEFAULT_JOINT_POSITIONS, [0.0; 12], now));
    inputs.attitude = Some((0.0, 0.0, now));
}

#[test]
fn a_cycle_allocates_nothing_through_every_transition() {
    let mut cycle = BridgeCycle::new(SafetyLayer::new(SafetyConfig::default()).unwrap(), 0.0);
    let mut report = CycleReport::default();
    // The log's buffer is the caller's: the node's is a bounded channel.
    let mut log: Vec<Transition> = Vec::with_capacity(16);
    let mut inputs = BridgeInputs::default();
    let period = 0.005;
    standing(&mut inputs, 0.0);
    cycle.step(&inputs, 0.0, &mut report, &mut |t| log.push(t));
    let mut now = 0.0;
    let counted = allocations(|| {
        let mut run = |inputs: &mut BridgeInputs, cycles: usize, command: bool| {
            for _ in 0..cycles {
                now += period;
                standing(inputs, now);
                if command {
                    inputs.command = Some(PolicyCommand { targets: acro_robot::DEFAULT_JOINT_POSITIONS, received: now });
                }
                cycle.step(inputs, now, &mut report, &mut |t| log.push(t));
            }
        };
        inputs.arm_requests += 1;
        inputs.arm = true;
        // Soft start (2 s) to running, then 1 s of commands.
        run(&mut inputs, 600, true);
        // The policy goes quiet: the watchdog faults.
        run(&mut inputs, 20, false);
        inputs.estops += 1;
        run(&mut inputs, 2, false);
        inputs.arm_requests += 1;
        run(&mut inputs, 2, true);
    });
    let path: Vec<String> = log.iter().map(|t| format!("{} -> {}", t.from, t.to)).collect();
    assert_eq!(path, ["DISARMED -> SOFT_START", "SOFT_START -> RUNNING", "RUNNING -> FAULT", "FAULT -> SOFT_START"], "the cycles went through every kind of transition ({log:?})");
    assert!(log[2].reason.starts_with("watchdog"), "{}", log[2].reason);
    assert_eq!(counted, 0, "heap allocations and frees in 624 cycles");
}
