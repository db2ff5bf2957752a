//! What the robot reads of itself: the true state through its joint
//! encoders, its IMU and its state estimator, as a profile says.

use crate::RealismProfile;
use acro_obs::{RobotInput, roll_pitch_yaw};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// How the estimated frame (odom) sits on the true one at this moment: a
/// world point `w` is seen at `estimated + Rz(yaw_offset) (w − truth)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseEstimate {
    /// The true base position \[m\].
    pub truth: [f64; 3],
    /// The estimator's base position \[m\].
    pub estimated: [f64; 3],
    /// The estimator's yaw less the true yaw \[rad\].
    pub yaw_offset: f64,
}

impl PoseEstimate {
    /// Where the estimator puts the world point `w`.
    pub fn to_estimated(&self, w: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.yaw_offset.sin_cos();
        let d = [w[0] - self.truth[0], w[1] - self.truth[1], w[2] - self.truth[2]];
        [self.estimated[0] + c * d[0] - s * d[1], self.estimated[1] + s * d[0] + c * d[1], self.estimated[2] + d[2]]
    }
}

/// The exact terrain as the estimator places it: the map a robot with
/// perfect depth sensing would hold in its odometry frame, drift and all,
/// used where the profile drifts but maps exactly.
pub struct InEstimatedFrame<'a, S: ?Sized> {
    /// The true terrain.
    pub terrain: &'a S,
    /// The estimate at this moment.
    pub pose: PoseEstimate,
}

impl<S: acro_terrain::scan::HeightSource + ?Sized> acro_terrain::scan::HeightSource for InEstimatedFrame<'_, S> {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        let p = &self.pose;
        if p.estimated == p.truth && p.yaw_offset == 0.0 {
            // No drift: the terrain itself, so that an ideal run keeps its bits.
            return self.terrain.height(x, y);
        }
        let (s, c) = p.yaw_offset.sin_cos();
        let d = [x - p.estimated[0], y - p.estimated[1]];
        let w = [p.truth[0] + c * d[0] + s * d[1], p.truth[1] - s * d[0] + c * d[1]];
        self.terrain.height(w[0], w[1]).map(|h| h + p.estimated[2] - p.truth[2])
    }
}

/// Per-run draws of the estimator's drift: it grows with the distance
/// travelled, so a run of 20 m at 2 % ends about 0.4 m off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Drift {
    /// Share of each displacement added along it (a scale error).
    along: f64,
    /// Share added across it.
    across: f64,
    /// Height error per metre.
    up: f64,
    /// Yaw error per metre \[rad/m\].
    yaw: f64,
}

/// One robot's sensing under a profile; deterministic for a seed.
#[derive(Debug, Clone)]
pub struct Perception {
    profile: RealismProfile,
    rng: ChaCha8Rng,
    gyro_bias: [f64; 3],
    tilt_bias: [f64; 2],
    drift: Drift,
    /// Localised: the error in x, y \[m\] and yaw \[rad\].
    localisation_error: [f64; 3],
    pose: PoseEstimate,
    started: bool,
}

fn normal(std: f64) -> Normal<f64> {
    Normal::new(0.0, std.max(0.0)).expect("a finite, non-negative deviation (the profile was checked)")
}

impl Perception {
    /// Sensing under `profile` for a run seeded `seed`.
    pub fn new(profile: &RealismProfile, seed: u64) -> Perception {
        let mut p = Perception {
            profile: profile.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            gyro_bias: [0.0; 3],
            tilt_bias: [0.0; 2],
            drift: Drift::default(),
            localisation_error: [0.0; 3],
            pose: PoseEstimate::default(),
            started: false,
        };
        p.reset(seed);
        p
    }

    /// A new run: new biases and drifts, the estimate back on the truth.
    pub fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5e45);
        self.gyro_bias = [0.0; 3];
        self.tilt_bias = [0.0; 2];
        self.drift = Drift::default();
        if let Some(imu) = self.profile.imu {
            let (g, t) = (normal(imu.gyro_bias_std), normal(imu.tilt_bias_std));
            self.gyro_bias = std::array::from_fn(|_| g.sample(&mut self.rng));
            self.tilt_bias = std::array::from_fn(|_| t.sample(&mut self.rng));
        }
        if let Some(o) = self.profile.odometry {
            let (p, h, y) = (normal(o.position_drift), normal(o.height_drift), normal(o.yaw_drift));
            self.drift = Drift { along: p.sample(&mut self.rng), across: p.sample(&mut self.rng), up: h.sample(&mut self.rng), yaw: y.sample(&mut self.rng) };
            // Localised: the error starts at its stationary spread.
            let (lp, ly) = (normal(o.localisation_position_std), normal(o.localisation_yaw_std));
            self.localisation_error = [lp.sample(&mut self.rng), lp.sample(&mut self.rng), ly.sample(&mut self.rng)];
        }
        self.started = false;
    }

    /// The estimator's pose against the truth, as of the last [`Perception::sense`].
    pub fn pose(&self) -> PoseEstimate {
        self.pose
    }

    /// What the robot reads at this control step, from the truth.
    pub fn sense(&mut self, truth: &RobotInput) -> RobotInput {
        self.track(truth.base_position);
        let mut seen = truth.clone();
        let [roll, pitch, yaw] = roll_pitch_yaw(truth.base_orientation);
        let (mut roll, mut pitch) = (roll, pitch);
        if let Some(imu) = self.profile.imu {
            let (t, g) = (normal(imu.tilt_std), normal(imu.gyro_std));
            roll += self.tilt_bias[0] + t.sample(&mut self.rng);
            pitch += self.tilt_bias[1] + t.sample(&mut self.rng);
            for (w, bias) in seen.base_angular_velocity.iter_mut().zip(self.gyro_bias) {
                *w += bias + g.sample(&mut self.rng);
            }
        }
        if let Some(o) = self.profile.odometry {
            let v = normal(o.linear_velocity_std);
            for value in seen.base_linear_velocity.iter_mut() {
                *value += v.sample(&mut self.rng);
            }
        }
        if let Some(j) = self.profile.joint_encoders {
            let (q, dq) = (normal(j.position_std), normal(j.velocity_std));
            for value in seen.joint_positions.iter_mut() {
                *value += q.sample(&mut self.rng);
            }
            for value in seen.joint_velocities.iter_mut() {
                *value += dq.sample(&mut self.rng);
            }
        }
        if self.profile.imu.is_some() || self.profile.odometry.is_some() {
            seen.base_orientation = quaternion_from_rpy(roll, pitch, yaw + self.pose.yaw_offset);
        }
        seen.base_position = self.pose.estimated;
        seen
    }

    /// Moves the estimate by the true displacement since the last call, with
    /// this run's drift.
    fn track(&mut self, truth: [f64; 3]) {
        // Without odometry the estimate is the truth, to the last bit.
        let Some(o) = self.profile.odometry.filter(|_| self.started) else {
            self.pose = PoseEstimate { truth, estimated: truth, yaw_offset: 0.0 };
            if self.profile.odometry.is_some_and(|o| o.estimator == crate::Estimator::Localised) {
                let e = self.localisation_error;
                self.pose = PoseEstimate { truth, estimated: [truth[0] + e[0], truth[1] + e[1], truth[2]], yaw_offset: e[2] };
            }
            self.started = true;
            return;
        };
        let d = [truth[0] - self.pose.truth[0], truth[1] - self.pose.truth[1], truth[2] - self.pose.truth[2]];
        let distance = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if o.estimator == crate::Estimator::Localised {
            // An Ornstein-Uhlenbeck error in distance: it keeps its
            // deviation and decorrelates over localisation_length.
            let keep = (-distance / o.localisation_length).exp();
            let fresh = (1.0 - keep * keep).sqrt();
            let (p, y) = (normal(o.localisation_position_std * fresh), normal(o.localisation_yaw_std * fresh));
            let error = &mut self.localisation_error;
            for e in error.iter_mut().take(2) {
                *e = *e * keep + p.sample(&mut self.rng);
            }
            error[2] = error[2] * keep + y.sample(&mut self.rng);
            self.pose = PoseEstimate { truth, estimated: [truth[0] + error[0], truth[1] + error[1], truth[2]], yaw_offset: error[2] };
            return;
        }
        let Drift { along, across, up, yaw } = self.drift;
        // The displacement as the estimator measures it, then turned by the
        // yaw it believes.
        let measured = [d[0] * (1.0 + along) - d[1] * across, d[1] * (1.0 + along) + d[0] * across, d[2] + up * distance];
        let (s, c) = self.pose.yaw_offset.sin_cos();
        let e = &mut self.pose.estimated;
        e[0] += c * measured[0] - s * measured[1];
        e[1] += s * measured[0] + c * measured[1];
        e[2] += measured[2];
        self.pose.yaw_offset += yaw * distance;
        self.pose.truth = truth;
    }
}

/// (x, y, z, w) of roll, pitch, yaw (URDF convention: yaw · pitch · roll),
/// the inverse of `acro_obs::roll_pitch_yaw`.
pub fn quaternion_from_rpy(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]
}
