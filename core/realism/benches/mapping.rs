//! What the realism profile costs a control step: the ray-cast elevation
//! map (a scan, and the robot-centred square read from it) against the
//! exact map the ideal sim samples, in the same process; and the sensing.
//!   cargo bench -p acro_realism --bench mapping

use acro_obs::RobotInput;
use acro_realism::{ElevationMap, ElevationMapper, Perception, PoseEstimate, RealismProfile};
use acro_terrain::HeightIndex;
use acro_terrain::grid_map::{ElevationGrid, ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION};
use std::time::Instant;

fn stats(mut times: Vec<f64>) -> (f64, f64) {
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[(times.len() * 99 / 100).min(times.len() - 1)])
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let course = acro_terrain::course::CourseFile::from_file(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_configs/courses/barkour_adapted.toml"))).unwrap().build().unwrap();
    let index = HeightIndex::new(&course.terrain);
    // Along the course's line, where its obstacles are.
    let poses: Vec<PoseEstimate> = (0..200)
        .map(|k| {
            let p = [k as f64 * 0.09, 0.0, 0.55];
            PoseEstimate { truth: p, estimated: p, yaw_offset: 0.0 }
        })
        .collect();
    let mut exact = Vec::new();
    let mut grid = ElevationGrid::sample(&index, [0.0, 0.0], ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION);
    for pose in &poses {
        let t = Instant::now();
        grid.resample(&index, [pose.truth[0], pose.truth[1]], ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION);
        exact.push(t.elapsed().as_secs_f64());
    }
    let mut mapper = ElevationMapper::new(&ElevationMap::default(), ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION, 1);
    let (mut scans, mut reads) = (Vec::new(), Vec::new());
    for (k, pose) in poses.iter().enumerate() {
        // Calls a second apart scan each time (the period is 0.1 s) ...
        let t = Instant::now();
        mapper.update(&index, k as f64, 0.0, pose);
        scans.push(t.elapsed().as_secs_f64());
        // ... and one 10 ms later only reads the square.
        let t = Instant::now();
        mapper.update(&index, k as f64 + 0.01, 0.0, pose);
        reads.push(t.elapsed().as_secs_f64());
    }
    let mut perception = Perception::new(&RealismProfile::full(), 1);
    let truth = RobotInput { base_orientation: [0.0, 0.0, 0.0, 1.0], base_position: [0.0, 0.0, 0.55], ..Default::default() };
    let mut sensing = Vec::new();
    for _ in 0..2000 {
        let t = Instant::now();
        std::hint::black_box(perception.sense(&truth));
        sensing.push(t.elapsed().as_secs_f64());
    }
    println!("realism profile costs, adapted Barkour course (median, p99)");
    for (name, times) in
        [("exact 3 m map (ideal: the baseline)", exact), ("ray-cast scan and square, 2 sensors", scans), ("ray-cast map's square between scans", reads), ("sensing (encoders, IMU, odometry)", sensing)]
    {
        let (median, p99) = stats(times);
        println!("  {name:<38} median {:>8.1} µs, p99 {:>8.1} µs", median * 1e6, p99 * 1e6);
    }
}
