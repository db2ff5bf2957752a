//! Videos of a run: the robot on its course from a chase camera, drawn by
//! MuJoCo's offscreen renderer from the same description the engines use,
//! written as a GIF (the `gif` crate), a PNG still of its middle frame and,
//! where ffmpeg is installed, an MP4. The poses come from `acro eval --render` or from a bag's
//! `/odometry` and `/joint_states` (`acro render`).

use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::JointState;
use acro_physics::mujoco::render::{Renderer, RobotPose};
use acro_robot::{DEFAULT_JOINT_POSITIONS, JOINT_NAMES, RobotModel};
use acro_terrain::Terrain;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Frames per second of the videos (every other 50 Hz control period).
pub const FPS: u32 = 25;
/// Frame size: small enough for a README's GIF.
pub const WIDTH: usize = 480;
pub const HEIGHT: usize = 320;

/// Poses at the video's rate, from poses at `rate` Hz.
pub fn resample(poses: &[RobotPose], rate: f64) -> Vec<RobotPose> {
    let step = (rate / FPS as f64).max(1.0);
    let count = (poses.len() as f64 / step).ceil() as usize;
    (0..count).map(|k| poses[((k as f64 * step) as usize).min(poses.len() - 1)]).collect()
}

/// Renders `poses` (at FPS) on `terrain` into `<stem>.gif`, `<stem>.png`
/// (the middle frame) and, with ffmpeg on the PATH, `<stem>.mp4`; returns
/// the files written.
pub fn render(terrain: &Terrain, poses: &[RobotPose], stem: &Path) -> Result<Vec<PathBuf>> {
    anyhow::ensure!(!poses.is_empty(), "no poses to render");
    let mut renderer = Renderer::new(&RobotModel::anymal_c(), terrain, WIDTH, HEIGHT).context("the renderer")?;
    let progress = crate::report::progress_bar(poses.len() as u32, "render");
    let mut frames = Vec::with_capacity(poses.len());
    for pose in poses {
        frames.push(renderer.frame(pose));
        progress.inc(1);
    }
    progress.finish_and_clear();
    let gif = stem.with_extension("gif");
    write_gif(&gif, &frames).with_context(|| format!("cannot write {}", gif.display()))?;
    let png = stem.with_extension("png");
    write_png(&png, &frames[frames.len() / 2]).with_context(|| format!("cannot write {}", png.display()))?;
    let mut written = vec![gif, png];
    let mp4 = stem.with_extension("mp4");
    match write_mp4(&mp4, &frames) {
        Ok(true) => written.push(mp4),
        Ok(false) => tracing::info!("no ffmpeg on the PATH: the GIF only (apt install ffmpeg for an MP4)"),
        Err(e) => tracing::warn!("no MP4: {e:#}"),
    }
    Ok(written)
}

fn write_png(path: &Path, pixels: &[u8]) -> Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = png::Encoder::new(file, WIDTH as u32, HEIGHT as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.write_header()?.write_image_data(pixels)?;
    Ok(())
}

fn write_gif(path: &Path, frames: &[Vec<u8>]) -> Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = gif::Encoder::new(file, WIDTH as u16, HEIGHT as u16, &[])?;
    encoder.set_repeat(gif::Repeat::Infinite)?;
    for pixels in frames {
        // Speed 20 of 30: a palette per frame in a few ms at this size.
        let mut frame = gif::Frame::from_rgb_speed(WIDTH as u16, HEIGHT as u16, pixels, 20);
        frame.delay = (100 / FPS) as u16;
        encoder.write_frame(&frame)?;
    }
    Ok(())
}

/// The frames through ffmpeg (raw RGB on its stdin, H.264 out); false
/// where ffmpeg is not installed.
fn write_mp4(path: &Path, frames: &[Vec<u8>]) -> Result<bool> {
    let size = format!("{WIDTH}x{HEIGHT}");
    let fps = FPS.to_string();
    let spawned = std::process::Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &size, "-r", &fps, "-i", "-", "-pix_fmt", "yuv420p", "-movflags", "+faststart"])
        .arg(path)
        .stdin(std::process::Stdio::piped())
        .spawn();
    let mut child = match spawned {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(e.into()),
    };
    {
        let mut stdin = child.stdin.take().context("ffmpeg's stdin")?;
        for pixels in frames {
            stdin.write_all(pixels)?;
        }
    }
    let status = child.wait()?;
    anyhow::ensure!(status.success(), "ffmpeg exited with {status}");
    Ok(true)
}

/// The robot's poses in a bag: each `/odometry` with the newest
/// `/joint_states` before it (joints by name), at the odometry's rate.
/// Returns the poses and that rate \[Hz\].
pub fn poses_from_messages<'a>(messages: impl Iterator<Item = (&'a str, &'a [u8])>) -> Result<(Vec<RobotPose>, f64)> {
    let mut joints = DEFAULT_JOINT_POSITIONS;
    let mut poses = Vec::new();
    let mut stamps = Vec::new();
    let (mut malformed, mut seen_joints) = (0, false);
    for (topic, data) in messages {
        match topic {
            "/joint_states" => match acro_msgs::decode::<JointState>(data) {
                Ok(message) => {
                    for (name, position) in message.name.iter().zip(&message.position) {
                        if let Some(j) = JOINT_NAMES.iter().position(|n| n == name)
                            && position.is_finite()
                        {
                            joints[j] = *position;
                            seen_joints = true;
                        }
                    }
                }
                Err(_) => malformed += 1,
            },
            "/odometry" => match acro_msgs::decode::<Odometry>(data) {
                Ok(o) => {
                    let (p, q) = (&o.pose.pose.position, &o.pose.pose.orientation);
                    let pose = RobotPose { base_position: [p.x, p.y, p.z], base_orientation: [q.x, q.y, q.z, q.w], joint_positions: joints };
                    if pose.base_position.iter().chain(&pose.base_orientation).all(|v| v.is_finite()) {
                        poses.push(pose);
                        stamps.push(o.header.stamp.to_nanos() as f64 * 1e-9);
                    } else {
                        malformed += 1;
                    }
                }
                Err(_) => malformed += 1,
            },
            _ => {}
        }
    }
    anyhow::ensure!(!poses.is_empty(), "the bag has no /odometry to render");
    anyhow::ensure!(seen_joints, "the bag has no /joint_states with our joints");
    if malformed > 0 {
        tracing::warn!("{malformed} malformed /odometry or /joint_states messages skipped");
    }
    let span = stamps.last().unwrap() - stamps.first().unwrap();
    let rate = if span > 0.0 { (stamps.len() - 1) as f64 / span } else { FPS as f64 };
    Ok((poses, rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_keeps_every_other_period_at_50_hz_and_every_pose_below_25() {
        let pose = |x: f64| RobotPose { base_position: [x, 0.0, 0.5], base_orientation: [0.0, 0.0, 0.0, 1.0], joint_positions: DEFAULT_JOINT_POSITIONS };
        let poses: Vec<RobotPose> = (0..10).map(|k| pose(k as f64)).collect();
        let xs = |v: Vec<RobotPose>| v.iter().map(|p| p.base_position[0]).collect::<Vec<_>>();
        assert_eq!(xs(resample(&poses, 50.0)), [0.0, 2.0, 4.0, 6.0, 8.0]);
        assert_eq!(xs(resample(&poses, 200.0)), [0.0, 8.0]);
        assert_eq!(xs(resample(&poses, 10.0)).len(), 10);
    }

    #[test]
    fn a_bag_without_odometry_or_joints_is_refused_with_the_reason() {
        let none: Vec<(&str, &[u8])> = vec![("/imu", &[1, 2, 3])];
        assert!(poses_from_messages(none.into_iter()).unwrap_err().to_string().contains("no /odometry"));
    }
}
