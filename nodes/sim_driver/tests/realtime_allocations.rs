//! Realtime mode's tick: after the world's buffers have grown, the stepping
//! thread's whole tick (targets in, one physics step, its frame with the
//! IMU, contacts and the elevation map out, a reset swapped in) makes no
//! Rust heap allocation or free. A counting global allocator is armed on
//! this thread around the ticks only; between them the test plays the DDS
//! side (resolving targets, building a reset) and the publisher (taking
//! frames, giving them back), as the node's other threads do.

use acro_msgs::sensor_msgs::JointState;
use acro_node::alloc_count::{CountingAllocator, allocations};
use sim_driver::SimDriverConfig;
use sim_driver::driver::realtime::{Command, Stepper, StepperPorts};
use sim_driver::driver::{Rebuilt, World};
use sim_driver::targets::resolve_targets;

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Trotting in place: diagonal legs lift together (hip and knee flex, in
/// each leg's own direction), so that feet leave the ground and touch it again.
fn gait(step: usize) -> JointState {
    let t = step as f64 * acro_robot::PHYSICS_DT;
    let mut position = acro_robot::DEFAULT_JOINT_POSITIONS;
    for leg in 0..4 {
        // Legs LF, RF, LH, RH: LF and RH together.
        let phase = if leg == 0 || leg == 3 { 0.0 } else { std::f64::consts::PI };
        let lift = (2.0 * std::f64::consts::PI * 2.0 * t + phase).sin().max(0.0);
        let front = if leg < 2 { 1.0 } else { -1.0 };
        position[leg * 3 + 1] += front * 0.3 * lift;
        position[leg * 3 + 2] -= front * 0.6 * lift;
    }
    JointState { name: acro_robot::JOINT_NAMES.map(String::from).to_vec(), position: position.to_vec(), ..Default::default() }
}

/// What the publisher's side saw.
#[derive(Debug, Default)]
struct Seen {
    frames: usize,
    maps: usize,
    /// Frames with a foot in the air.
    swing: usize,
}

/// Ticks `steps` times, counting the allocations of the ticks alone; the
/// publisher's side runs between ticks.
fn run(stepper: &mut Stepper, ports: &StepperPorts, world: &mut World, from: usize, steps: usize) -> (u64, Seen) {
    let (mut counted, mut seen) = (0, Seen::default());
    for step in from..from + steps {
        if step.is_multiple_of(acro_robot::DECIMATION as usize) {
            let (resolved, _) = resolve_targets(&gait(step));
            ports.commands.try_send(Command::Targets(resolved)).unwrap();
        }
        counted += allocations(|| stepper.tick(world));
        while let Ok(frame) = ports.frames.try_recv() {
            seen.frames += 1;
            seen.maps += usize::from(frame.elevation_map().is_some_and(|m| m.data.iter().any(|h| h.is_finite())));
            seen.swing += usize::from(frame.state().foot_contact.contains(&false));
            ports.spare_frames.try_send(frame).unwrap();
        }
        while let Ok(old) = ports.retired.try_recv() {
            drop(old);
        }
    }
    (counted, seen)
}

#[test]
fn a_realtime_tick_allocates_nothing_walking_resetting_and_mapping() {
    let config = SimDriverConfig::default();
    let mut world = World::new(&config, 3).unwrap();
    let (mut stepper, ports) = Stepper::new(&world, config.divisors().unwrap());
    // Warm-up: rapier keeps a pair's contact buffers, so they grow when a
    // pair first touches; in 2000 steps the gait has touched all of its pairs.
    let (_, seen) = run(&mut stepper, &ports, &mut world, 0, 2000);
    assert_eq!(seen.frames, 2000, "one frame per step");
    let (counted, seen) = run(&mut stepper, &ports, &mut world, 2000, 2000);
    assert_eq!(seen.frames, 2000);
    assert_eq!(seen.maps as u64, 2000 / config.divisors().unwrap().elevation_map, "one map at each of its steps (20 Hz)");
    assert!(seen.swing > 200, "feet leave the ground and touch it again: {seen:?}");
    assert_eq!(counted, 0, "allocations and frees in 2000 ticks of stepping in place");
    let state = world.sim.state();
    assert!(state.base_position[2] > 0.3 && state.body_contacts.is_empty(), "the robot stays up: {state:?}");

    // A reset built on the DDS side: swapped in, the old world freed on the
    // publisher's side. The new world's first steps grow its rapier buffers,
    // as any fresh world's do; then the ticks are back to none.
    let rebuilt = Rebuilt::new(world.config(), &world.model, 4).unwrap();
    ports.commands.try_send(Command::Reset(Box::new(rebuilt))).unwrap();
    stepper.tick(&mut world);
    assert_eq!((world.seed, world.steps), (4, 1), "the reset world took the tick");
    assert!(ports.retired.try_recv().is_ok(), "the old world went to the publisher's side to be freed");
    let frames: Vec<_> = ports.frames.try_iter().collect();
    assert_eq!(frames.len(), 2, "the reset's full frame and the step's");
    assert!(frames[0].elevation_map().is_some(), "a reset publishes every stream");
    for frame in frames {
        ports.spare_frames.try_send(frame).unwrap();
    }
    run(&mut stepper, &ports, &mut world, 0, 2000);
    let (counted, seen) = run(&mut stepper, &ports, &mut world, 2000, 1000);
    assert!(seen.swing > 100, "{seen:?}");
    assert_eq!(counted, 0, "allocations and frees in 1000 ticks after the reset's warm-up");

    // The counter itself sees allocations on this thread: one Vec proves it.
    assert!(allocations(|| drop(std::hint::black_box(vec![0u8; 16]))) > 0, "the counting allocator counts nothing");
}

/// The contact-name list: a robot lying on its knees has several body
/// contacts in every frame, and filling a frame still allocates nothing
/// (the names are shared, the list's capacity is the robot's shape count).
#[test]
fn a_frame_with_body_contacts_allocates_nothing() {
    let config = SimDriverConfig::default();
    let mut world = World::new(&config, 5).unwrap();
    // Knees fully bent: the robot sinks onto its four knees.
    let mut kneel = acro_robot::DEFAULT_JOINT_POSITIONS;
    for leg in 0..4 {
        kneel[leg * 3 + 2] *= 3.0;
    }
    let message = JointState { name: acro_robot::JOINT_NAMES.map(String::from).to_vec(), position: kneel.to_vec(), ..Default::default() };
    for _ in 0..600 {
        world.set_targets_from(&message);
        world.step();
    }
    let divisors = config.divisors().unwrap();
    let mut frame = sim_driver::driver::Frame::for_world(&world);
    let counted = allocations(|| {
        for _ in 0..100 {
            world.frame_into(&divisors, true, &mut frame);
        }
    });
    assert!(frame.state().body_contacts.len() >= 4, "the robot kneels: {:?}", frame.state().body_contacts);
    assert!(frame.elevation_map().is_some());
    assert_eq!(counted, 0, "allocations and frees in 100 full frames with {:?} touching", frame.state().body_contacts);
}
