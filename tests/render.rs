//! `acro render` and `acro eval --render` end to end: the GIF of a recorded
//! run and of an evaluation's run 0 decode to the expected frames, which
//! change as the robot moves, with a PNG still beside them.

mod support;

use std::path::Path;
use std::process::Command;
use std::time::Duration;
use support::*;

/// (frame count, width, height, how many frames differ from the first).
fn decode_gif(path: &Path) -> (usize, u16, u16, usize) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap();
    let (width, height) = (decoder.width(), decoder.height());
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height), (width, height), "full frames");
        frames.push(frame.buffer.to_vec());
    }
    let differing = frames.iter().filter(|f| **f != frames[0]).count();
    (frames.len(), width, height, differing)
}

#[test]
fn acro_render_films_a_recorded_run_from_its_odometry_and_joint_states() {
    let dir = scratch_dir("render_bag");
    let stem = dir.join("bag");
    let mut render = Command::new(acro());
    render.current_dir(repo_root()).args(["render", "--bag", "bags/barkour_lockstep.mcap", "-o", stem.to_str().unwrap()]);
    let stdout = run_ok("acro render", render, Duration::from_secs(180));
    // 15 s of 200 Hz odometry at 25 frames/s.
    assert!(stdout.contains("376 frames of 3001 poses at 200 Hz"), "{stdout}");
    let (frames, width, height, differing) = decode_gif(&stem.with_extension("gif"));
    assert_eq!((frames, width, height), (376, 480, 320));
    // The bag's robot walks (the shipped model on the course): most frames move.
    assert!(differing * 2 > frames, "only {differing} of {frames} frames differ from the first");
    assert!(std::fs::metadata(stem.with_extension("png")).unwrap().len() > 1000);
}

#[test]
fn acro_eval_render_films_run_0_of_the_shipped_model() {
    let dir = scratch_dir("render_eval");
    let mut eval = Command::new(acro());
    eval.current_dir(repo_root()).args(["eval", "--model", "policy_models/cpu_small/policy.onnx", "--runs", "1", "--speed", "0.6", "--render", "--output-dir", dir.to_str().unwrap()]);
    let stdout = run_ok("acro eval --render", eval, Duration::from_secs(180));
    assert!(stdout.contains("run_0.gif"), "{stdout}");
    let (frames, width, height, differing) = decode_gif(&dir.join("run_0.gif"));
    // The run lasts until its fall: at least a second of video, every frame whole.
    assert!(frames >= 25 && (width, height) == (480, 320), "{frames} frames of {width}x{height}");
    assert!(differing * 2 > frames, "only {differing} of {frames} frames differ from the first");
}
