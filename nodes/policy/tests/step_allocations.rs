//! The real-time tick path: after the first step, `periodic_step` makes no
//! Rust heap allocation or free, inference included (a counting global
//! allocator, armed on this thread around the steps). ONNX Runtime's own C++
//! allocations go through its allocator, not Rust's, and are not counted here.

use acro_model::{ActorWeights, ModelInfo};
use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_node::alloc_count::{CountingAllocator, allocations};
use policy_node::node::{Arrival, PolicyCore, SensorSet, StepReport, periodic_step};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn sensors() -> SensorSet {
    let now = acro_node::clock::wall_now();
    let mut sensors = SensorSet::new(0.6);
    let names = acro_robot::JOINT_NAMES.map(String::from).to_vec();
    let joints = JointState { header: Header::new(now, ""), name: names, position: acro_robot::DEFAULT_JOINT_POSITIONS.to_vec(), velocity: vec![0.0; 12], effort: vec![0.0; 12] };
    let mut imu = Imu { header: Header::new(now, "base"), ..Default::default() };
    imu.orientation.w = 1.0;
    let mut odometry = Odometry { header: Header::new(now, "odom"), ..Default::default() };
    odometry.pose.pose.position.z = 0.55;
    let feet =
        FootContacts { header: Header::new(now, "base"), names: acro_robot::FOOT_NAMES.map(String::from).to_vec(), in_contact: vec![true; 4], normal_force: vec![120.0; 4], body_contacts: vec![] };
    let grid = acro_terrain::grid_map::ElevationGrid::sample(&acro_terrain::Terrain::flat(), [0.0, 0.0], 2.5, 0.04);
    let map = acro_robot_io::grid_to_message(&grid, now, "odom");
    for arrival in [Arrival::JointStates(joints), Arrival::Imu(imu), Arrival::Odometry(odometry), Arrival::FootContacts(feet), Arrival::ElevationMap(map)] {
        sensors.apply(now, arrival).unwrap();
    }
    sensors
}

#[test]
fn a_periodic_step_allocates_nothing() {
    let dir = std::env::temp_dir().join("acro_step_allocations");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("random.onnx");
    acro_model::writer::save(&ActorWeights::random(5), &ModelInfo::standard(), &model).unwrap();
    let mut core = PolicyCore::new(acro_policy::PolicyRuntime::load(&model, &ModelInfo::standard()).unwrap());
    let sensors = sensors();
    let mut report = StepReport { inactive_reason: String::with_capacity(256), ..Default::default() };
    let now = acro_node::clock::wall_now();
    periodic_step(&mut core, &sensors, now, 1.0, &mut report);
    assert!(report.targets.is_some(), "{}", report.inactive_reason);
    let steps = allocations(|| {
        for _ in 0..100 {
            periodic_step(&mut core, &sensors, now, 1.0, &mut report);
        }
    });
    assert!(report.targets.is_some());
    // The counter itself sees allocations on this thread: one Vec proves it.
    let one = allocations(|| drop(std::hint::black_box(vec![0u8; 16])));
    assert!(one > 0, "the counting allocator counts nothing");
    let observation = vec![0.0f32; core.runtime().info.layout.size];
    let inference = allocations(|| {
        core.step.actor.infer(&observation).unwrap();
    });
    assert_eq!(inference, 0, "one inference alone allocates");
    assert_eq!(steps, 0, "100 periodic steps allocated or freed {steps} times");
}
