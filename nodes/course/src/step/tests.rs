//! The course node's step without DDS: reset handshake, pairing, the end of
//! a run and each way it can fail.

use super::*;
use acro_terrain::course::CourseFile;

fn course() -> Course {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_configs/courses/barkour_adapted.toml");
    CourseFile::from_file(std::path::Path::new(path)).unwrap().build().unwrap()
}

fn plan() -> RunPlan {
    RunPlan { run: 3, seed: 42, speed: 0.5, timeout_factor: 2.5, input_timeout: 15.0 }
}

/// The robot standing at the start, `nanos` into the run.
fn odometry(course: &Course, nanos: i64) -> CourseInput {
    let mut o = Odometry::default();
    o.header.stamp = Time::from_nanos(nanos);
    o.pose.pose.position = Point { x: course.start[0], y: course.start[1], z: course.start[2] + 0.55 };
    o.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };
    CourseInput::Odometry(o)
}

fn contacts(nanos: i64, bodies: &[&str]) -> CourseInput {
    let mut f = FootContacts::default();
    f.header.stamp = Time::from_nanos(nanos);
    f.body_contacts = bodies.iter().map(|b| b.to_string()).collect();
    CourseInput::FootContacts(f)
}

fn kinds(out: &[CourseOutput]) -> Vec<&'static str> {
    out.iter()
        .map(|o| match o {
            CourseOutput::Reset(_) => "reset",
            CourseOutput::Goals(_) => "goals",
            CourseOutput::CmdVel(_) => "cmd_vel",
            CourseOutput::Event(_) => "event",
            CourseOutput::Score(_) => "score",
        })
        .collect()
}

/// A run whose sim has restarted at `t0`; `out` is emptied.
fn running(t0: Instant, out: &mut Vec<CourseOutput>) -> CourseRun {
    let c = course();
    let mut run = CourseRun::start(c.clone(), plan(), t0, out);
    assert!(run.step(odometry(&c, 0), t0, out).is_none());
    out.clear();
    run
}

#[test]
fn sends_goals_and_speed_then_resets_until_the_sim_restarts() {
    let c = course();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = CourseRun::start(c.clone(), plan(), t0, &mut out);
    // The goals and the speed go out before the reset, so that the policy's first step of the run has them.
    assert_eq!(kinds(&out), ["goals", "cmd_vel", "reset"]);
    let CourseOutput::Goals(goals) = &out[0] else { unreachable!() };
    assert_eq!(goals.poses.len(), c.goals.len());
    assert_eq!(out[1], CourseOutput::CmdVel(Twist { linear: Vector3 { x: 0.5, y: 0.0, z: 0.0 }, angular: Vector3::default() }));
    assert_eq!(out[2], CourseOutput::Reset(StringMsg { data: "42".into() }));
    out.clear();
    // Samples from before the reset (a late clock) do not start the run.
    assert!(run.step(odometry(&c, 7_000_000_000), t0 + Duration::from_millis(300), &mut out).is_none());
    assert!(out.is_empty());
    // The reset is asked again each second until the sim restarts, the speed with it.
    assert!(run.step(CourseInput::Tick, t0 + Duration::from_millis(1000), &mut out).is_none());
    assert_eq!(kinds(&out), ["cmd_vel", "reset"]);
    out.clear();
    assert!(run.step(odometry(&c, 0), t0 + Duration::from_millis(1100), &mut out).is_none());
    assert_eq!(kinds(&out), ["event", "cmd_vel"]);
    let CourseOutput::Event(start) = &out[0] else { unreachable!() };
    assert_eq!((start.kind, start.run_index), (CourseEvent::START, 3));
    assert_eq!(out[1], CourseOutput::CmdVel(Twist { linear: Vector3 { x: 0.5, y: 0.0, z: 0.0 }, angular: Vector3::default() }));
    // The speed is repeated every half second while the run goes on.
    out.clear();
    run.step(CourseInput::Tick, t0 + Duration::from_millis(1400), &mut out);
    assert!(out.is_empty());
    run.step(CourseInput::Tick, t0 + Duration::from_millis(1600), &mut out);
    assert_eq!(kinds(&out), ["cmd_vel"]);
}

#[test]
fn a_sim_that_never_restarts_fails_the_run() {
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = CourseRun::start(course(), plan(), t0, &mut out);
    assert!(run.step(CourseInput::Tick, t0 + Duration::from_secs(14), &mut out).is_none());
    let done = run.step(CourseInput::Tick, t0 + Duration::from_secs(16), &mut out);
    assert_eq!(done.map(|r| r.map(|_| ())), Some(Err(RunFailed::SimDidNotRestart(15.0))));
}

#[test]
fn contacts_of_the_same_step_make_a_trip_and_later_ones_do_not() {
    let c = course();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = running(t0, &mut out);
    // A shank on the ground at 10 ms, paired with the odometry of 10 ms.
    run.step(contacts(10_000_000, &["LF_SHANK"]), t0, &mut out);
    run.step(odometry(&c, 10_000_000), t0, &mut out);
    let trips: Vec<_> = out.iter().filter_map(|o| if let CourseOutput::Event(e) = o { Some(e) } else { None }).filter(|e| e.kind == CourseEvent::TRIP).collect();
    assert_eq!(trips.len(), 1, "{out:?}");
    assert!(trips[0].detail.contains("LF_SHANK"), "{}", trips[0].detail);
    // Contacts stamped after an odometry sample are not applied to it.
    out.clear();
    run.step(contacts(2_000_000_000, &["RH_SHANK"]), t0, &mut out);
    run.step(odometry(&c, 1_000_000_000), t0, &mut out);
    assert!(!out.iter().any(|o| matches!(o, CourseOutput::Event(e) if e.detail.contains("RH_SHANK"))), "{out:?}");
}

/// Steps a robot standing at the start, one sample every `step_ns` of sim
/// time from sample `first`, until the run ends at its time-out; its record.
fn stand_until_timeout(run: &mut CourseRun, course: &Course, first: i64, step_ns: i64, now: Instant, out: &mut Vec<CourseOutput>) -> RunRecord {
    let limit_ns = (plan().timeout_factor * course.length / plan().speed * 1e9) as i64;
    (first..=limit_ns / step_ns + 10).find_map(|k| run.step(odometry(course, k * step_ns), now, out)).expect("the run ends at the time-out").expect("a timed-out run is scored")
}

#[test]
fn a_robot_that_stands_still_times_out_with_a_score() {
    let c = course();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = running(t0, &mut out);
    let limit = 2.5 * c.length / 0.5;
    // 20 ms steps of sim time; wall time barely moves (a fast sim).
    let record = stand_until_timeout(&mut run, &c, 1, 20_000_000, t0, &mut out);
    assert!(!record.metrics.completed);
    assert!((record.metrics.run_time - limit).abs() < 0.05, "{} vs {limit}", record.metrics.run_time);
    assert_eq!((record.run, record.seed), (3, 42));
    assert!(matches!(record.events.last(), Some(Event::Timeout { .. })), "{:?}", record.events.last());
    let CourseOutput::Score(score) = out.last().unwrap() else { panic!("the score comes last: {out:?}") };
    assert_eq!((score.run_index, score.seed, score.completed), (3, 42, false));
    assert!(out.iter().any(|o| matches!(o, CourseOutput::Event(e) if e.kind == CourseEvent::TIMEOUT)));
}

#[test]
fn silence_or_a_shutdown_during_a_run_fails_it() {
    let c = course();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = running(t0, &mut out);
    run.step(odometry(&c, 10_000_000), t0 + Duration::from_secs(1), &mut out);
    assert!(run.step(CourseInput::Tick, t0 + Duration::from_secs(15), &mut out).is_none(), "15 s since the last odometry is not past the limit");
    let done = run.step(CourseInput::Tick, t0 + Duration::from_secs(17), &mut out);
    assert_eq!(done.map(|r| r.map(|_| ())), Some(Err(RunFailed::NoOdometry { run: 3, timeout: 15.0 })));

    let mut run = running(t0, &mut out);
    let done = run.step(CourseInput::Shutdown, t0, &mut out);
    assert_eq!(done.map(|r| r.map(|_| ())), Some(Err(RunFailed::Interrupted(3))));
}

/// The robot at the start, `dx` metres along x, `nanos` into the run.
fn odometry_at(course: &Course, nanos: i64, dx: f64) -> CourseInput {
    let CourseInput::Odometry(mut o) = odometry(course, nanos) else { unreachable!() };
    o.pose.pose.position.x += dx;
    CourseInput::Odometry(o)
}

#[test]
fn a_run_begun_on_the_world_before_the_reset_is_scored_again_from_the_restart() {
    let c = course();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut run = CourseRun::start(c.clone(), plan(), t0, &mut out);
    // A sim and policy already stepping when the reset goes out: their
    // world's first steps look like the restart's and begin the run...
    for k in 1..=60 {
        run.step(odometry_at(&c, k * 5_000_000, 0.002 * k as f64), t0, &mut out);
    }
    out.clear();
    // ...until the reset takes effect: the world is back at the start, at time 0.
    let limit = 2.5 * c.length / 0.5;
    let record = stand_until_timeout(&mut run, &c, 0, 5_000_000, t0, &mut out);
    // Scored on the restarted world alone: it stood still all along. Without
    // the restart the 0.12 m walked before the reset counted, and the
    // restarted world's first 300 ms were dropped as repeats.
    assert_eq!(record.metrics.trajectory_length, 0.0, "{:?}", record.metrics);
    assert!((record.metrics.run_time - limit).abs() < 0.01, "{}", record.metrics.run_time);
    assert_eq!(out.iter().filter(|o| matches!(o, CourseOutput::Event(e) if e.kind == CourseEvent::START)).count(), 0, "one start event a run (sent at the first begin)");
}
