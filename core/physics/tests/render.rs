//! MuJoCo's offscreen renderer on the robot: its pixels are where the
//! camera projects its base, and frames differ as it moves.
#![cfg(feature = "mujoco")]

use acro_physics::mujoco::render::{Renderer, RobotPose};
use acro_physics::{Engine, RobotStart, SimConfig, build_engine};
use acro_robot::{DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::lanes::{Category, build_lane};

/// Is the pixel the robot's red?
fn robot_red(p: &[u8]) -> bool {
    p[0] > 80 && 2 * p[0] as u32 > 3 * p[1] as u32 && 2 * p[0] as u32 > 3 * p[2] as u32
}

#[test]
fn the_robot_is_drawn_where_its_base_projects_and_frames_follow_its_motion() {
    let lane = build_lane(Category::Steps, 4, 1);
    let (width, height) = (320, 240);
    let mut renderer = Renderer::new(&RobotModel::anymal_c(), &lane.terrain, width, height).unwrap_or_else(|e| panic!("{e} (run ./scripts/setup.sh)"));
    // A standing pose from the rapier engine (the renderer takes any
    // engine's states), carried forward 0.4 m a frame with a knee swinging.
    let start = RobotStart { base_position: [lane.start[0], lane.start[1], lane.start[2] + 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
    let mut sim = build_engine(Engine::Rapier, &RobotModel::anymal_c(), &lane.terrain, SimConfig::default(), &[start]).unwrap();
    for _ in 0..200 {
        sim.step();
    }
    let standing = sim.state();
    let mut frames = Vec::new();
    for k in 0..3 {
        let mut state = standing.clone();
        state.base_position[0] += 0.4 * k as f64;
        state.joint_positions[2] -= 0.3 * k as f64;
        let pixels = renderer.frame(&RobotPose::from(&state));
        assert_eq!(pixels.len(), 3 * width * height);
        if let Ok(dir) = std::env::var("ACRO_RENDER_TEST_OUT") {
            write_png(&std::path::Path::new(&dir).join(format!("render_test_{k}.png")), &pixels, width, height);
        }
        let [u, v] = renderer.project(state.base_position).expect("the base is in front of the camera");
        assert!((0.0..width as f64).contains(&u) && (0.0..height as f64).contains(&v), "frame {k}: base at ({u:.0}, {v:.0})");
        // The robot's red fills the neighbourhood of its projected base.
        let (u, v) = (u as usize, v as usize);
        let mut red = 0;
        let mut total = 0;
        for y in v.saturating_sub(6)..(v + 6).min(height) {
            for x in u.saturating_sub(6)..(u + 6).min(width) {
                total += 1;
                red += usize::from(robot_red(&pixels[3 * (y * width + x)..]));
            }
        }
        assert!(red * 3 > total, "frame {k}: {red} of {total} pixels around the projected base are the robot's");
        // And the robot is not everywhere: the corners are terrain or sky.
        for (x, y) in [(2, 2), (width - 3, 2), (2, height - 3), (width - 3, height - 3)] {
            assert!(!robot_red(&pixels[3 * (y * width + x)..]), "frame {k}: corner ({x}, {y}) is red");
        }
        frames.push((pixels, state.base_position));
    }
    assert!(frames[2].1[0] - frames[0].1[0] > 0.1, "the robot moved: {:?} -> {:?}", frames[0].1, frames[2].1);
    for pair in frames.windows(2) {
        let changed = pair[0].0.chunks(3).zip(pair[1].0.chunks(3)).filter(|(a, b)| a != b).count();
        assert!(changed > 100, "consecutive frames differ in only {changed} pixels");
    }
}

/// Where ACRO_RENDER_TEST_OUT is set, the frames go there to be looked at.
fn write_png(path: &std::path::Path, pixels: &[u8], width: usize, height: usize) {
    let file = std::fs::File::create(path).unwrap();
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.write_header().unwrap().write_image_data(pixels).unwrap();
}
