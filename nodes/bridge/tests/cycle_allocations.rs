//! The bridge's real-time cycle makes no heap allocation or free, in steady
//! state or in a transition: arming, the soft start, running, a watchdog
//! fault, an e-stop and a re-arm (a counting global allocator, armed on this
//! thread around the cycles).

use acro_safety::{PolicyCommand, SafetyConfig, SafetyLayer, Transition};
use bridge_node::cycle::{BridgeCycle, BridgeInputs, CycleReport};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if ARMED.try_with(|a| a.get()).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: forwards to the system allocator; the counters are thread-local cells.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Rust heap allocations and frees that `f` makes on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(|c| c.get())
}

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
