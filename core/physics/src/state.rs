/// Everything the simulation knows about the robot after a step.
/// Quaternions are (x, y, z, w); "base frame" quantities are expressed in
/// the base link's frame, as legged_gym's `base_lin_vel` / `base_ang_vel`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotState {
    /// Simulated time since the last reset \[s\].
    pub time: f64,
    /// Base position in the world \[m\].
    pub base_position: [f64; 3],
    /// Base orientation, quaternion (x, y, z, w).
    pub base_orientation: [f64; 4],
    /// Base velocity in the world frame \[m/s\].
    pub base_linear_velocity_world: [f64; 3],
    /// Base angular velocity in the world frame \[rad/s\].
    pub base_angular_velocity_world: [f64; 3],
    /// Base velocity in the base frame \[m/s\].
    pub base_linear_velocity: [f64; 3],
    /// Base angular velocity in the base frame \[rad/s\].
    pub base_angular_velocity: [f64; 3],
    /// Base linear acceleration in the world frame (finite difference over the step).
    pub base_linear_acceleration_world: [f64; 3],
    /// In `acro_robot::JOINT_NAMES` order.
    pub joint_positions: [f64; 12],
    /// Joint velocities \[rad/s\].
    pub joint_velocities: [f64; 12],
    /// The PD torques applied during the last step.
    pub joint_torques: [f64; 12],
    /// In `acro_robot::FOOT_NAMES` order.
    pub foot_contact: [bool; 4],
    /// Normal contact force per foot \[N\].
    pub foot_normal_force: [f64; 4],
    /// The terrain's force on each foot [N, world frame] (stumbling: large horizontal part).
    pub foot_force: [[f64; 3]; 4],
    /// Where each foot touches the terrain [m, world frame]: the point on
    /// the foot's surface (the mean over its contact points, weighted by
    /// their normal impulse); None in the air.
    pub foot_contact_point: [Option<[f64; 3]>; 4],
    /// Names of non-foot collision shapes touching the terrain (trips,
    /// collision reward). Shared names: refilling the list in place
    /// ([`crate::PhysicsEngine::robot_state_into`]) then allocates nothing.
    pub body_contacts: Vec<std::sync::Arc<str>>,
}

impl RobotState {
    /// Roll, pitch, yaw of the base (URDF convention).
    pub fn roll_pitch_yaw(&self) -> [f64; 3] {
        acro_obs::roll_pitch_yaw(self.base_orientation)
    }

    /// What the observation builder takes from this state (the trainer's
    /// environments and `acro eval` feed the policy this way).
    pub fn robot_input(&self, velocity_command: f64) -> acro_obs::RobotInput {
        acro_obs::RobotInput {
            base_orientation: self.base_orientation,
            base_position: self.base_position,
            base_linear_velocity: self.base_linear_velocity,
            base_angular_velocity: self.base_angular_velocity,
            joint_positions: self.joint_positions,
            joint_velocities: self.joint_velocities,
            foot_contacts: self.foot_contact,
            velocity_command,
        }
    }

    /// The base-frame velocities from the world-frame ones (every engine
    /// fills the world frame, then this).
    pub fn set_base_frame_velocities(&mut self) {
        self.base_linear_velocity = self.world_to_base(self.base_linear_velocity_world);
        self.base_angular_velocity = self.world_to_base(self.base_angular_velocity_world);
    }

    /// Rotates a world vector into the base frame.
    pub fn world_to_base(&self, v: [f64; 3]) -> [f64; 3] {
        let [x, y, z, w] = self.base_orientation;
        rotate([-x, -y, -z, w], v)
    }
}

/// q · v · q⁻¹ for a unit quaternion (x, y, z, w).
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [v[0] + w * t[0] + ut[0], v[1] + w * t[1] + ut[1], v[2] + w * t[2] + ut[2]]
}
