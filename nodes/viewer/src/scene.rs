//! The 3D scene `acro view` adds beside the relayed topics, as Foxglove
//! `SceneUpdate`s: the terrain's primitives, the course goals, the
//! elevation map as points and the foot contacts. Pure functions from our
//! types to Foxglove's; the relay decides when to send them.

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::PoseArray;
use acro_robot::Foot;
use acro_terrain::grid_map::ElevationGrid;
use acro_terrain::{Shape, Terrain};
use foxglove::messages::{Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3};

/// The fixed frame the sim's `/tf` tree hangs from.
pub const FIXED_FRAME: &str = "odom";

pub const TERRAIN: &str = "terrain";
pub const GOALS: &str = "goals";
pub const ELEVATION: &str = "elevation_map";
pub const HEIGHT_SCAN: &str = "height_scan";
pub const FOOT_PREFIX: &str = "contact/";

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn vector(v: [f64; 3]) -> Option<Vector3> {
    Some(Vector3 { x: v[0], y: v[1], z: v[2] })
}

fn pose(position: [f64; 3], rpy: [f64; 3]) -> Option<Pose> {
    let q = nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Some(Pose { position: vector(position), orientation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }) })
}

fn timestamp(stamp: &Time) -> Option<Timestamp> {
    Timestamp::new(stamp.sec.max(0) as u32, stamp.nanosec.min(999_999_999)).into()
}

fn entity(id: &str, frame: &str, stamp: Option<Timestamp>) -> SceneEntity {
    SceneEntity { id: id.into(), frame_id: frame.into(), timestamp: stamp, ..Default::default() }
}

/// The terrain as the physics sees it: one cube per box, one cylinder per
/// pole, and the ground plane under all of it.
pub fn terrain(terrain: &Terrain) -> SceneEntity {
    let mut scene = entity(TERRAIN, FIXED_FRAME, None);
    let (mut low, mut high) = ([-2.0f64, -2.0], [2.0f64, 2.0]);
    for shape in &terrain.shapes {
        let (center, reach) = match *shape {
            Shape::Box { center, half_extents, rpy } => {
                scene.cubes.push(CubePrimitive { pose: pose(center, rpy), size: vector(half_extents.map(|h| 2.0 * h)), color: color(0.62, 0.58, 0.52, 1.0) });
                (center, shape.plan_reach())
            }
            Shape::Cylinder { center, radius, half_height } => {
                scene.cylinders.push(CylinderPrimitive {
                    pose: pose(center, [0.0; 3]),
                    size: vector([2.0 * radius, 2.0 * radius, 2.0 * half_height]),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: color(0.85, 0.45, 0.15, 1.0),
                });
                (center, shape.plan_reach())
            }
        };
        for axis in 0..2 {
            low[axis] = low[axis].min(center[axis] - reach);
            high[axis] = high[axis].max(center[axis] + reach);
        }
    }
    // The ground: a thin slab whose top is z = 0, a metre beyond the shapes.
    let (size, middle) = ([high[0] - low[0] + 2.0, high[1] - low[1] + 2.0], [(high[0] + low[0]) / 2.0, (high[1] + low[1]) / 2.0]);
    scene.cubes.push(CubePrimitive { pose: pose([middle[0], middle[1], -0.005], [0.0; 3]), size: vector([size[0], size[1], 0.01]), color: color(0.35, 0.38, 0.35, 1.0) });
    scene
}

/// The course goals: a marker and its number over each.
pub fn goals(message: &PoseArray) -> SceneEntity {
    let frame = if message.header.frame_id.is_empty() { FIXED_FRAME } else { &message.header.frame_id };
    let mut scene = entity(GOALS, frame, timestamp(&message.header.stamp));
    for (i, goal) in message.poses.iter().enumerate() {
        let p = [goal.position.x, goal.position.y, goal.position.z];
        scene.spheres.push(SpherePrimitive { pose: pose(p, [0.0; 3]), size: vector([0.25; 3]), color: color(0.1, 0.8, 0.2, 0.8) });
        scene.texts.push(TextPrimitive {
            pose: pose([p[0], p[1], p[2] + 0.4], [0.0; 3]),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: color(1.0, 1.0, 1.0, 1.0),
            text: format!("goal {i}"),
        });
    }
    scene
}

/// At most this many points of an elevation map (a robot's map can have
/// 40 000 cells; the sim's has 3 969): larger maps are drawn every k-th cell.
pub const MAX_MAP_POINTS: usize = 4096;

/// The elevation map the policy reads: one point per known cell (every
/// k-th cell beyond [`MAX_MAP_POINTS`]), at its height, coloured from low
/// (blue) to high (red).
pub fn elevation_map(grid: &ElevationGrid, frame: &str, stamp: &Time) -> SceneEntity {
    let mut scene = entity(ELEVATION, frame, timestamp(stamp));
    let stride = ((grid.rows * grid.cols) as f64 / MAX_MAP_POINTS as f64).sqrt().ceil().max(1.0) as usize;
    let known = || (0..grid.rows).step_by(stride).flat_map(move |r| (0..grid.cols).step_by(stride).map(move |c| (r, c))).filter(|&(r, c)| grid.at(r, c).is_finite());
    let (low, high) = known().map(|(r, c)| f64::from(grid.at(r, c))).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), z| (l.min(z), h.max(z)));
    let span = (high - low).max(0.05);
    let diameter = (grid.resolution * 0.5).clamp(0.01, 0.05);
    for (row, col) in known() {
        let z = f64::from(grid.at(row, col));
        let [x, y] = grid.cell_position(row, col);
        let t = (z - low) / span;
        scene.spheres.push(SpherePrimitive { pose: pose([x, y, z], [0.0; 3]), size: vector([diameter; 3]), color: color(t, 0.2, 1.0 - t, 1.0) });
    }
    scene
}

/// The policy's height scan: its 1054 points around the base (the same
/// layout and bilinear read of the map as the observation), yellow, at the
/// height the policy sees; a point off the map is not drawn.
pub fn height_scan(grid: &ElevationGrid, base: [f64; 3], yaw: f64, frame: &str, stamp: &Time) -> SceneEntity {
    let mut scene = entity(HEIGHT_SCAN, frame, timestamp(stamp));
    let points = acro_terrain::scan::scan_points_world(base, yaw);
    let heights = acro_terrain::scan::scan(&acro_obs::GridHeightsRef(grid), base, yaw);
    // `scan` gives the terrain's height relative to the base, as the observation takes it.
    for ([x, y], relative) in points.into_iter().zip(heights) {
        let Some(z) = relative.map(|r| base[2] + r) else { continue };
        scene.spheres.push(SpherePrimitive { pose: pose([x, y, z], [0.0; 3]), size: vector([0.025; 3]), color: color(1.0, 0.85, 0.1, 1.0) });
    }
    scene
}

/// One entity per foot, locked to its shank's `/tf` frame at the foot
/// sphere: green and full size in contact, small and grey in the air.
pub fn foot_contacts(message: &FootContacts, feet: &[Foot]) -> Vec<SceneEntity> {
    feet.iter()
        .filter_map(|foot| {
            let k = message.names.iter().position(|n| *n == foot.name)?;
            let touching = message.in_contact.get(k).copied().unwrap_or(false);
            let mut scene = entity(&format!("{FOOT_PREFIX}{}", foot.name), &foot.link, timestamp(&message.header.stamp));
            scene.frame_locked = true;
            let (diameter, shade) = if touching { (2.4 * foot.radius, color(0.1, 0.9, 0.1, 0.9)) } else { (1.2 * foot.radius, color(0.6, 0.6, 0.6, 0.5)) };
            scene.spheres.push(SpherePrimitive { pose: pose(foot.center, [0.0; 3]), size: vector([diameter; 3]), color: shade });
            Some(scene)
        })
        .collect()
}

pub fn update(entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate { deletions: Vec::new(), entities }
}

#[cfg(test)]
mod tests {
    use super::*;
    use acro_msgs::geometry_msgs::Point;
    use acro_msgs::std_msgs::Header;

    #[test]
    fn the_terrain_has_a_primitive_per_shape_and_a_ground_under_them() {
        let course = acro_terrain::lanes::build_lane(acro_terrain::lanes::Category::parse("weave_poles").expect("a category"), 10, 1).terrain;
        let poles = course.shapes.iter().filter(|s| matches!(s, Shape::Cylinder { .. })).count();
        let boxes = course.shapes.len() - poles;
        assert!(poles > 0);
        let scene = terrain(&course);
        assert_eq!((scene.cylinders.len(), scene.cubes.len()), (poles, boxes + 1));
        let ground = scene.cubes.last().expect("the ground");
        let top = ground.pose.unwrap().position.unwrap().z + ground.size.unwrap().z / 2.0;
        assert!(top.abs() < 1e-12, "the ground's top is z = 0: {top}");
        let (middle, size) = (ground.pose.unwrap().position.unwrap(), ground.size.unwrap());
        for shape in &course.shapes {
            let Shape::Cylinder { center, .. } = shape else { continue };
            assert!((center[0] - middle.x).abs() < size.x / 2.0 && (center[1] - middle.y).abs() < size.y / 2.0, "pole at {center:?} off the ground");
        }
    }

    #[test]
    fn a_tilted_box_keeps_its_rotation() {
        let tilted = Terrain { shapes: vec![Shape::Box { center: [1.0, 2.0, 0.3], half_extents: [0.5, 0.25, 0.1], rpy: [0.0, 0.3, 0.0] }] };
        let cube = terrain(&tilted).cubes[0];
        let q = cube.pose.unwrap().orientation.unwrap();
        // A pitch of 0.3 about y: (0, sin 0.15, 0, cos 0.15).
        assert!((q.y - 0.15f64.sin()).abs() < 1e-12 && q.x.abs() < 1e-12 && (q.w - 0.15f64.cos()).abs() < 1e-12, "{q:?}");
        assert_eq!(cube.size.unwrap(), Vector3 { x: 1.0, y: 0.5, z: 0.2 });
    }

    #[test]
    fn goals_and_contacts_follow_their_messages() {
        let mut goals_msg = PoseArray { header: Header { frame_id: "odom".into(), ..Default::default() }, ..Default::default() };
        goals_msg.poses.push(acro_msgs::geometry_msgs::Pose { position: Point { x: 3.0, y: -1.0, z: 0.0 }, ..Default::default() });
        let scene = goals(&goals_msg);
        assert_eq!(scene.spheres.len(), 1);
        assert_eq!(scene.texts[0].text, "goal 0");
        assert_eq!(scene.spheres[0].pose.unwrap().position.unwrap().x, 3.0);

        let feet = acro_robot::RobotModel::anymal_c().feet();
        let contacts = FootContacts { names: vec!["RF_FOOT".into(), "LF_FOOT".into()], in_contact: vec![true, false], ..Default::default() };
        let scenes = foot_contacts(&contacts, &feet);
        assert_eq!(scenes.len(), 2, "only the feet the message names");
        let lf = scenes.iter().find(|s| s.id == "contact/LF_FOOT").unwrap();
        let rf = scenes.iter().find(|s| s.id == "contact/RF_FOOT").unwrap();
        assert_eq!((lf.frame_id.as_str(), lf.frame_locked), ("LF_SHANK", true));
        assert!(rf.spheres[0].size.unwrap().x > lf.spheres[0].size.unwrap().x, "the foot in contact is drawn larger");
        assert_eq!(rf.spheres[0].pose.unwrap().position.unwrap().x, feet[1].center[0]);
    }

    #[test]
    fn the_elevation_map_has_a_point_per_known_cell_at_its_height() {
        let terrain = Terrain { shapes: vec![Shape::Box { center: [0.5, 0.0, 0.1], half_extents: [0.25, 2.0, 0.1], rpy: [0.0; 3] }] };
        let grid = ElevationGrid::sample(&terrain, [0.0, 0.0], 2.0, 0.1);
        let scene = elevation_map(&grid, "odom", &Time::default());
        assert_eq!(scene.spheres.len(), grid.rows * grid.cols);
        let highest = scene.spheres.iter().map(|s| s.pose.unwrap().position.unwrap().z).fold(f64::MIN, f64::max);
        assert!((highest - 0.2).abs() < 1e-6, "{highest}");
        // A robot-sized map is thinned to the cap.
        let big = ElevationGrid::sample(&terrain, [0.0, 0.0], 8.0, 0.04);
        assert_eq!(big.rows * big.cols, 40_000);
        let points = elevation_map(&big, "odom", &Time::default()).spheres.len();
        assert!((1000..=MAX_MAP_POINTS).contains(&points), "{points} points");
    }

    #[test]
    fn the_height_scan_has_the_policys_points_around_the_base_at_their_heights() {
        let terrain = Terrain { shapes: vec![Shape::Box { center: [0.5, 0.0, 0.1], half_extents: [0.25, 2.0, 0.1], rpy: [0.0; 3] }] };
        let grid = ElevationGrid::sample(&terrain, [0.0, 0.0], 3.0, 0.04);
        let scan = height_scan(&grid, [0.0, 0.0, 0.55], 0.0, "odom", &Time::default());
        assert_eq!(scan.spheres.len(), acro_terrain::scan::SCAN_POINTS, "every point lies on a 3 m map around the base");
        let z = |s: &SpherePrimitive| s.pose.unwrap().position.unwrap();
        let forward = acro_terrain::scan::SCAN_LENGTH - acro_terrain::scan::SCAN_BACK;
        assert!(
            scan.spheres.iter().all(|s| (-acro_terrain::scan::SCAN_BACK - 1e-9..=forward + 1e-9).contains(&z(s).x) && z(s).y.abs() <= acro_terrain::scan::SCAN_WIDTH / 2.0 + 1e-9),
            "the scan lies around the base"
        );
        let on_box = scan.spheres.iter().filter(|s| (z(s).x - 0.5).abs() < 0.2).map(|s| z(s).z).fold(f64::MAX, f64::min);
        assert!((on_box - 0.2).abs() < 1e-3, "points over the box read its top: {on_box}");
    }
}
