//! The vectorised environment on the real physics: resets, observations
//! from the shared builder, rewards, terminations, curriculum moves.

use acro_obs::{GoalTracker, OBS_SIZE, ObservationBuilder};
use acro_training::env::{EnvConfig, NoiseConfig};
use acro_training::{CurriculumConfig, LevelChange, VecEnv};

fn quiet(agents: usize, categories: &[&str]) -> EnvConfig {
    EnvConfig {
        agents,
        worlds: 2,
        noise: NoiseConfig { level: 0.0, ..Default::default() },
        curriculum: CurriculumConfig { categories: categories.iter().map(|s| s.to_string()).collect(), max_initial_level: 0, ..Default::default() },
        ..Default::default()
    }
}

#[test]
fn zero_actions_stand_on_flat_ground_with_finite_observations_and_positive_rewards() {
    let mut env = VecEnv::new(quiet(4, &["flat"])).unwrap();
    let first = env.observe();
    assert_eq!(first.len(), 4 * OBS_SIZE);
    assert!(first.iter().all(|v| v.is_finite()));
    let zeros = vec![0f32; 4 * 12];
    let mut total = 0.0;
    for _ in 0..100 {
        let r = env.step(&zeros);
        assert!(r.dones.iter().all(|d| !d), "standing robots do not fall: {:?}", r.episodes);
        assert!(r.observations.iter().all(|v| v.is_finite()));
        total += r.rewards.iter().sum::<f32>();
    }
    // Standing still earns the yaw term and little else; the clipped total is not negative.
    assert!(total >= 0.0);
}

#[test]
fn the_observation_is_the_policy_nodes_builder_on_the_same_inputs() {
    // One agent: rebuild its observation by hand from the same quantities
    // and the same acro_obs builder; the two must agree exactly.
    let mut env = VecEnv::new(quiet(1, &["flat"])).unwrap();
    let obs = env.observe();
    let mut builder = ObservationBuilder::new(env.layout().clone());
    let lane = acro_terrain::lanes::build_lane(acro_terrain::lanes::Category::Flat, 0, env.config().seed);
    let spawn = [lane.start[0], lane.start[1], lane.start[2] + acro_robot::SPAWN_HEIGHT];
    let sim = acro_physics::Simulation::new(&acro_robot::RobotModel::anymal_c(), &lane.terrain, Default::default(), spawn, 0.0, acro_robot::DEFAULT_JOINT_POSITIONS).unwrap();
    let s = sim.state();
    let mut goals = GoalTracker::new(lane.goals.clone());
    goals.update(s.base_position);
    let command = env.layout().block("velocity_command").unwrap();
    let input = s.robot_input(obs[command.offset] as f64 / command.scale);
    let expected = builder.build(&input, &goals, &lane.terrain);
    let differences = obs.iter().zip(&expected).filter(|(a, b)| (*a - *b).abs() > 1e-4).count();
    assert_eq!(differences, 0, "env and builder disagree on {differences} values");
}

#[test]
fn hard_pushes_and_wild_actions_end_episodes_by_falling_and_the_curriculum_demotes() {
    let mut config = quiet(4, &["steps"]);
    config.curriculum.max_initial_level = 5;
    config.max_roll = 0.3;
    config.max_pitch = 0.3;
    config.domain.push_interval = 0.5;
    config.domain.max_push_velocity = 3.0;
    let mut env = VecEnv::new(config).unwrap();
    let before: f64 = env.mean_levels().iter().map(|(_, l)| l).sum();
    let mut falls = Vec::new();
    for t in 0..400 {
        let actions: Vec<f32> = (0..48).map(|i| if (i + t) % 2 == 0 { 1.2 } else { -1.2 }).collect();
        let r = env.step(&actions);
        for (k, done) in r.dones.iter().enumerate() {
            if *done {
                assert!(!r.timeouts[k], "a fall is not a timeout");
            }
        }
        falls.extend(r.episodes);
    }
    assert!(!falls.is_empty(), "3 m/s pushes and thrashing legs tip the robot over");
    assert!(falls.iter().all(|e| e.length < 20.0 && !e.timeout));
    let after: f64 = env.mean_levels().iter().map(|(_, l)| l).sum();
    assert!(after < before, "short falls demote: {before} -> {after}");
}

#[test]
fn episodes_time_out_at_the_configured_length() {
    let mut config = quiet(2, &["flat"]);
    config.episode_length = 1.0;
    let mut env = VecEnv::new(config).unwrap();
    let zeros = vec![0f32; 24];
    let mut ended = Vec::new();
    for _ in 0..60 {
        ended.extend(env.step(&zeros).episodes);
    }
    assert_eq!(ended.len(), 2, "each agent times out once in 1.2 s: {ended:?}");
    assert!(ended.iter().all(|e| e.timeout && (e.length - 1.0).abs() < 0.021));
}

#[test]
fn random_first_episodes_end_at_spread_times_and_leave_the_level_alone() {
    // Standing still on steps at level 5: a full episode covers no distance and demotes.
    let first_episodes = |random: bool| {
        let mut config = quiet(8, &["steps"]);
        config.episode_length = 1.0;
        config.random_first_episodes = random;
        let mut env = VecEnv::new(config).unwrap();
        env.set_levels(&[5; 8], None).unwrap();
        let zeros = vec![0f32; 8 * 12];
        let mut ended = Vec::new();
        for _ in 0..110 {
            ended.extend(env.step(&zeros).episodes);
        }
        ended
    };
    // Without: every first episode is a full one, and it demotes (the control).
    let plain = first_episodes(false);
    assert!(plain.iter().all(|e| (e.length - 1.0).abs() < 0.021 && e.change == LevelChange::Demoted), "{plain:?}");
    let random = first_episodes(true);
    for agent in 0..8 {
        let mine: Vec<_> = random.iter().filter(|e| e.agent == agent).collect();
        assert!(mine.len() >= 2, "agent {agent}: a shortened episode, then a full one: {mine:?}");
        assert!(mine[0].length <= 1.0 + 1e-9 && mine[0].change == LevelChange::Stayed, "{:?}", mine[0]);
        assert!((mine[1].length - 1.0).abs() < 0.021 && mine[1].change == LevelChange::Demoted, "{:?}", mine[1]);
    }
    let mut lengths: Vec<u64> = random.iter().filter(|e| e.length < 1.0).map(|e| (e.length * 50.0).round() as u64).collect();
    lengths.sort();
    lengths.dedup();
    assert!(lengths.len() >= 4, "first episodes end at spread times, in control steps: {lengths:?}");
}

#[test]
fn a_checkpoints_levels_follow_their_categories_into_a_reweighted_mix() {
    use acro_terrain::lanes::Category;
    // A checkpoint of an even mix: steps agents at 12, boxes at 7, flat at 2.
    let even = quiet(12, &["flat", "steps", "boxes"]);
    let mut before = VecEnv::new(even.clone()).unwrap();
    let level_of = |c: Category| match c {
        Category::Flat => 2,
        Category::Steps => 12,
        _ => 7,
    };
    let levels: Vec<u32> = before.categories().into_iter().map(level_of).collect();
    before.set_levels(&levels, None).unwrap();
    assert_eq!(before.levels(), levels, "an unchanged mix restores every agent's own level");
    // The same checkpoint resumed with steps weighted 4 to 1: the steps agents
    // it adds take the steps levels, not whatever the agent index held before.
    let mut weighted = even.clone();
    weighted.curriculum.weights = [("steps".to_string(), 4.0)].into();
    for saved in [None, Some(before.categories())] {
        let mut after = VecEnv::new(weighted.clone()).unwrap();
        let categories = after.categories();
        assert_eq!(categories.iter().filter(|c| **c == Category::Steps).count(), 8);
        after.set_levels(&levels, saved.as_deref()).unwrap();
        for (category, level) in categories.iter().zip(after.levels()) {
            assert_eq!(level, level_of(*category), "{category:?} ({saved:?})");
        }
        // The mean levels (the log's columns) keep the config's order, whichever category the first agent got.
        assert_eq!(categories[0], Category::Steps);
        assert_eq!(after.mean_levels(), vec![(Category::Flat, 2.0), (Category::Steps, 12.0), (Category::Boxes, 7.0)]);
    }
}

#[test]
fn masked_blocks_are_zero() {
    let mut config = quiet(1, &["flat"]);
    config.mask = vec!["heights".into(), "history".into()];
    let mut env = VecEnv::new(config).unwrap();
    let obs = env.step(&[0.3f32; 12]).observations;
    for name in ["heights", "history"] {
        let b = env.layout().block(name).unwrap().clone();
        assert!(obs[b.offset..b.offset + b.size].iter().all(|v| *v == 0.0), "{name}");
    }
    let j = env.layout().block("joint_pos").unwrap().clone();
    assert!(obs[j.offset..j.offset + j.size].iter().any(|v| *v != 0.0));
    let err = VecEnv::new(EnvConfig { mask: vec!["eyes".into()], ..quiet(1, &["flat"]) }).err().unwrap();
    let err = err.to_string();
    assert!(err.contains("env.mask") && err.contains("'eyes'"), "{err}");
}

#[test]
fn a_masked_proprioception_block_is_zero_in_the_history_too() {
    let mut config = quiet(1, &["flat"]);
    config.mask = vec!["joint_pos".into()];
    let mut env = VecEnv::new(config).unwrap();
    assert_eq!(env.layout().masked, ["joint_pos"], "the layout the model is exported with carries the mask");
    let mut obs = Vec::new();
    for _ in 0..12 {
        obs = env.step(&[0.3f32; 12]).observations;
    }
    let j = env.layout().block("joint_pos").unwrap().clone();
    let history = env.layout().block("history").unwrap().clone();
    assert!(obs[j.offset..j.offset + j.size].iter().all(|v| *v == 0.0));
    for k in 0..acro_obs::HISTORY_LENGTH {
        let slot = history.offset + k * acro_obs::PROPRIO_SIZE + j.offset;
        assert!(obs[slot..slot + j.size].iter().all(|v| *v == 0.0), "history slot {k}");
        let v = env.layout().block("joint_vel").unwrap().offset;
        let slot = history.offset + k * acro_obs::PROPRIO_SIZE + v;
        assert!(obs[slot..slot + 12].iter().any(|x| *x != 0.0), "joint velocities stay in history slot {k}");
    }
}

#[test]
fn an_agent_on_a_lane_away_from_the_grid_origin_sees_its_own_lanes_obstacles() {
    // Steps level 19 lies at a non-zero grid offset; at the lane's start the
    // scan (1.3 m ahead) reaches its first 0.8 m platform at x = 2.0 m.
    use acro_terrain::lanes::Category;
    let mut env = VecEnv::new(quiet(2, &["flat", "steps"])).unwrap();
    env.fix_lanes(&[(Category::Flat, 0), (Category::Steps, 19)]);
    let obs = env.observe();
    let heights = env.layout().block("heights").unwrap().clone();
    let block = |agent: usize| obs[agent * OBS_SIZE + heights.offset..agent * OBS_SIZE + heights.offset + heights.size].to_vec();
    let (flat, steps) = (block(0), block(1));
    let raised = steps.iter().zip(&flat).filter(|(s, f)| (*s - *f).abs() > 1.0).count();
    // The scan's forward rows past x = 2.0 m, every lateral point of them.
    assert!(raised >= acro_terrain::scan::SCAN_LATERAL_POINTS, "{raised} scan points see the platform");
    assert!(flat.iter().all(|h| (h - flat[0]).abs() < 1e-3), "flat ground reads flat");
}

#[test]
fn step_tables_reach_the_lanes_the_agents_train_on_and_bad_widths_are_refused() {
    use acro_terrain::lanes::Category;
    let first_platform_side = |widths: Option<[f64; 2]>| {
        let mut config = quiet(1, &["steps"]);
        config.lanes.step_table_widths = widths;
        let env = VecEnv::new(config).unwrap();
        // Level 13: 0.555 m, the course's table height. The first platform
        // stands at x 2.0-3.5 m; 0.9 m beside the lane's line is off a 1.2 m table.
        let lane = env.lane(Category::Steps, 13);
        (lane.terrain.height_at(2.75, 0.0), lane.terrain.height_at(2.75, 0.9))
    };
    assert_eq!(first_platform_side(None), (0.555, 0.555), "a platform across the lane");
    let (top, beside) = first_platform_side(Some([1.2, 1.2]));
    assert!((top - 0.555).abs() < 1e-9 && beside == 0.0, "a 1.2 m table: {top} {beside}");
    let mut config = quiet(1, &["steps"]);
    config.lanes.step_table_widths = Some([2.0, 1.2]);
    let refused = VecEnv::new(config).err().expect("refused").to_string();
    assert!(refused.contains("env.lanes.step_table_widths"), "{refused}");
    // The exit offsets reach the lanes too: the goal after the first table (x 5 m) is off the line.
    let mut config = quiet(1, &["steps"]);
    config.lanes.step_table_widths = Some([1.2, 1.2]);
    config.lanes.step_table_exit_offsets = Some([0.8, 0.8]);
    let env = VecEnv::new(config).unwrap();
    let goal = env.lane(Category::Steps, 13).goals[1];
    assert!(goal[0] == 5.0 && (goal[1].abs() - 0.8).abs() < 1e-9, "{goal:?}");
    for (widths, offsets, reason) in [(None, [0.6, 1.2], "no tables"), (Some([1.0, 1.6]), [1.2, 0.6], "near end first"), (Some([1.0, 1.6]), [0.6, 1.9], "0 to 1.7")] {
        let mut config = quiet(1, &["steps"]);
        config.lanes.step_table_widths = widths;
        config.lanes.step_table_exit_offsets = Some(offsets);
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains("env.lanes.step_table_exit_offsets") && refused.contains(reason), "{refused}");
    }
}

#[test]
fn weave_pole_spacings_reach_the_lanes_the_agents_train_on_and_bad_ranges_are_refused() {
    use acro_terrain::Shape;
    use acro_terrain::lanes::Category;
    let pole_xs = |spacings: Option<[f64; 2]>| -> Vec<f64> {
        let mut config = quiet(1, &["weave_poles"]);
        config.lanes.weave_pole_spacings = spacings;
        let env = VecEnv::new(config).unwrap();
        env.lane(Category::WeavePoles, 13).terrain.shapes.iter().filter_map(|s| if let Shape::Cylinder { center, .. } = s { Some(center[0]) } else { None }).collect()
    };
    let gaps = |xs: &[f64]| -> Vec<f64> { xs.windows(2).map(|w| ((w[1] - w[0]) * 1e6).round() / 1e6).collect() };
    assert!(gaps(&pole_xs(None)).iter().all(|g| *g == 1.5), "1.5 m by default");
    assert!(gaps(&pole_xs(Some([1.0, 1.0]))).iter().all(|g| *g == 1.0), "the course's 1.0 m");
    for (spacings, reason) in [([1.5, 1.0], "near end first"), ([0.3, 1.0], "0.5 to 3.0"), ([1.0, 4.0], "0.5 to 3.0")] {
        let mut config = quiet(1, &["weave_poles"]);
        config.lanes.weave_pole_spacings = Some(spacings);
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains("env.lanes.weave_pole_spacings") && refused.contains(reason), "{refused}");
    }
}

#[test]
fn step_start_distances_reach_the_lanes_the_agents_train_on_and_bad_ranges_are_refused() {
    use acro_terrain::lanes::Category;
    let start = |distances: Option<[f64; 2]>| -> f64 {
        let mut config = quiet(1, &["steps"]);
        config.lanes.step_start_distances = distances;
        VecEnv::new(config).unwrap().lane(Category::Steps, 12).start[0]
    };
    assert_eq!(start(None), 0.7, "1.3 m before the first platform by default");
    assert!((start(Some([0.7, 0.7])) - 1.3).abs() < 1e-12, "the course's 0.7 m");
    for (distances, reason) in [([1.3, 0.6], "near end first"), ([0.3, 1.0], "0.5 to 1.6"), ([0.6, 1.9], "0.5 to 1.6")] {
        let mut config = quiet(1, &["steps"]);
        config.lanes.step_start_distances = Some(distances);
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains("env.lanes.step_start_distances") && refused.contains(reason), "{refused}");
    }
}

#[test]
fn weave_goal_offsets_reach_the_lanes_the_agents_train_on_and_bad_ranges_are_refused() {
    use acro_terrain::Shape;
    use acro_terrain::lanes::Category;
    let first_offset = |offsets: Option<[f64; 2]>| -> f64 {
        let mut config = quiet(1, &["weave_poles"]);
        config.lanes.weave_goal_offsets = offsets;
        let env = VecEnv::new(config).unwrap();
        let lane = env.lane(Category::WeavePoles, 13);
        let Some(Shape::Cylinder { center, .. }) = lane.terrain.shapes.first() else { panic!("{:?}", lane.terrain.shapes) };
        ((lane.goals[0][1] - center[1]) * center[1].signum() * 1e6).round() / 1e6
    };
    assert_eq!(first_offset(None), 0.45, "0.45 m by default");
    assert_eq!(first_offset(Some([0.77, 0.77])), 0.77, "the course's 0.77 m");
    for (offsets, reason) in [([0.8, 0.5], "near end first"), ([0.2, 0.8], "0.35 to 1.03"), ([0.5, 1.2], "0.35 to 1.03")] {
        let mut config = quiet(1, &["weave_poles"]);
        config.lanes.weave_goal_offsets = Some(offsets);
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains("env.lanes.weave_goal_offsets") && refused.contains(reason), "{refused}");
    }
}

#[test]
fn narrow_ramps_reach_the_lanes_the_agents_train_on_and_bad_ranges_are_refused() {
    use acro_terrain::lanes::Category;
    let first_ramp = |widths: Option<[f64; 2]>, offsets: Option<[f64; 2]>| {
        let mut config = quiet(1, &["slopes"]);
        config.lanes.slope_ramp_widths = widths;
        config.lanes.slope_entry_offsets = offsets;
        let env = VecEnv::new(config).unwrap();
        // Level 19: 29 degrees, a 0.6 m top from x 3.08 m; 0.9 m beside the line is off a 1.2 m ramp.
        let lane = env.lane(Category::Slopes, 19);
        (lane.terrain.height_at(3.5, 0.0), lane.terrain.height_at(3.5, 0.9), lane.goals[0])
    };
    let (top, beside, goal) = first_ramp(None, None);
    assert!((top - 0.6).abs() < 1e-9 && (beside - 0.6).abs() < 1e-9 && goal[1] == 0.0, "a ramp across the lane, goals on the line");
    let (top, beside, _) = first_ramp(Some([1.2, 1.2]), None);
    assert!((top - 0.6).abs() < 1e-9 && beside == 0.0, "a 1.2 m ramp: {top} {beside}");
    let (_, _, goal) = first_ramp(Some([1.2, 1.2]), Some([1.0, 1.0]));
    assert!((goal[0] - 1.4).abs() < 1e-9 && (goal[1].abs() - 1.0).abs() < 1e-9, "the goal before the ramp is off the line: {goal:?}");
    for (widths, offsets, key, reason) in [
        (Some([1.6, 1.0]), None, "slope_ramp_widths", "narrow end first"),
        (Some([0.2, 1.0]), None, "slope_ramp_widths", "0.5 m to"),
        (None, Some([0.6, 1.3]), "slope_entry_offsets", "set slope_ramp_widths"),
        (Some([1.0, 1.6]), Some([0.6, 1.9]), "slope_entry_offsets", "0 to 1.7"),
    ] {
        let mut config = quiet(1, &["slopes"]);
        config.lanes.slope_ramp_widths = widths;
        config.lanes.slope_entry_offsets = offsets;
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains(&format!("env.lanes.{key}")) && refused.contains(reason), "{refused}");
    }
}

#[test]
fn broad_jump_boards_reach_the_lanes_the_agents_train_on_and_bad_heights_are_refused() {
    use acro_terrain::lanes::Category;
    let starts = |heights: Option<[f64; 2]>| -> Vec<f64> {
        let mut config = quiet(1, &["gaps"]);
        config.lanes.gap_broad_jump_heights = heights;
        let env = VecEnv::new(config).unwrap();
        (0..20).map(|level| env.lane(Category::Gaps, level).start[2]).collect()
    };
    assert!(starts(None).iter().all(|z| *z == 0.5), "every lane the walkway");
    let with_boards = starts(Some([0.3, 0.3]));
    assert!(with_boards.contains(&0.0) && with_boards.contains(&0.5), "broad jumps from the ground beside walkways: {with_boards:?}");
    for heights in [[0.4, 0.2], [0.05, 0.3], [0.3, 0.6]] {
        let mut config = quiet(1, &["gaps"]);
        config.lanes.gap_broad_jump_heights = Some(heights);
        let refused = VecEnv::new(config).err().expect("refused").to_string();
        assert!(refused.contains("env.lanes.gap_broad_jump_heights") && refused.contains("0.1 to 0.5"), "{refused}");
    }
}

#[test]
fn an_episodes_progress_is_counted_as_the_promotion_rule_counts_it() {
    // Weave-pole lanes zigzag: along the goals an episode's progress is its
    // distance along x times the lane's path stretch (> 1); along x, the distance.
    let ratios = |progress: acro_training::Progress| {
        let mut config = quiet(4, &["weave_poles"]);
        config.episode_length = 1.0;
        config.curriculum.progress = progress;
        let mut env = VecEnv::new(config).unwrap();
        env.set_levels(&[10; 4], None).unwrap();
        // A crouch and a shove forward: the base moves, so the distance is not 0.
        let actions: Vec<f32> = (0..4 * 12).map(|j| if j % 3 == 1 { -1.0 } else { 0.3 }).collect();
        let mut ratios = Vec::new();
        for _ in 0..60 {
            ratios.extend(env.step(&actions).episodes.iter().filter(|e| e.distance.abs() > 1e-3).map(|e| e.progress / e.distance));
        }
        assert!(!ratios.is_empty(), "no episode moved");
        ratios
    };
    use acro_training::Progress;
    assert!(ratios(Progress::AlongX).iter().all(|r| (r - 1.0).abs() < 1e-12));
    let along_goals = ratios(Progress::AlongGoals);
    assert!(along_goals.iter().all(|r| *r > 1.01), "{along_goals:?}");
}

#[test]
fn a_realism_profile_reaches_the_agents_observations_and_their_targets_lag() {
    // High steps lanes: the ray-cast map has edges to shadow.
    let mut ideal = quiet(4, &["steps"]);
    ideal.curriculum.max_initial_level = 19;
    let full = EnvConfig { realism: acro_realism::RealismProfile::full(), ..ideal.clone() };
    let run = |config: &EnvConfig| {
        let mut env = VecEnv::new(config.clone()).unwrap();
        let actions: Vec<f32> = (0..4 * 12).map(|i| ((i * 7 % 13) as f32 - 6.0) / 6.0).collect();
        (0..60).map(|_| env.step(&actions).observations).collect::<Vec<_>>()
    };
    let (a, b, again) = (run(&ideal), run(&full), run(&full));
    assert!(b.iter().flatten().all(|v| v.is_finite()), "noise, drift, the map's holes and the delay keep every value finite");
    assert_eq!(b, again, "the same seed draws the same noise");
    assert_ne!(a[0], b[0], "the profile changes what the agents see");
    // The ray-cast map leaves unknown scan points (read as 0) that the exact terrain never has.
    let heights = acro_obs::Layout::standard().block("heights").unwrap().range();
    let zeros = |obs: &Vec<Vec<f32>>| obs.iter().flat_map(|o| o.chunks(OBS_SIZE)).map(|row| row[heights.clone()].iter().filter(|v| **v == 0.0).count()).sum::<usize>();
    assert!(zeros(&b) > zeros(&a), "unknown heights: {} with the profile, {} without", zeros(&b), zeros(&a));
    let bad = EnvConfig { realism: acro_realism::RealismProfile { delay: Some(acro_realism::Delay { targets_ms: -1.0 }), ..Default::default() }, ..ideal };
    assert!(VecEnv::new(bad).err().unwrap().to_string().contains("env.realism"));
}

/// The threads only deal the worlds out: 8 worlds stepped by 1, 3 or 8
/// threads give the same observations, rewards and episodes bit for bit,
/// and every step's parts are timed.
#[test]
fn threads_step_their_share_of_the_worlds_and_the_result_does_not_depend_on_how_many() {
    let run = |threads: usize| {
        // Short episodes: every agent ends one (and is reset) on the way.
        let mut env = VecEnv::new(EnvConfig { worlds: 8, threads, episode_length: 1.0, ..quiet(16, &["flat", "steps"]) }).unwrap();
        assert_eq!((env.worlds(), env.threads()), (8, threads));
        let mut trace = Vec::new();
        for step in 0..70 {
            // Wild actions, so that some robots fall and reset on the way.
            let actions: Vec<f32> = (0..16 * 12).map(|i| (((i * 7 + step * 13) % 17) as f32 / 8.0 - 1.0) * 3.0).collect();
            let r = env.step(&actions);
            assert!(r.times.physics > 0.0 && r.times.observation > 0.0, "{:?}", r.times);
            trace.push((r.observations, r.rewards, r.dones, r.episodes.iter().map(|e| (e.agent, e.length.to_bits())).collect::<Vec<_>>()));
        }
        trace
    };
    let one = run(1);
    assert!(one.iter().any(|(_, _, dones, _)| dones.iter().any(|d| *d)), "some episodes end in the trace");
    assert!(one == run(3), "3 threads");
    assert!(one == run(8), "8 threads");
}
