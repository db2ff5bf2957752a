//! [`PolicyStep`]: observation → actions → targets, with the step's own
//! state (the observation's history and buffer, the progress along the
//! goals, the counters).

use crate::{RuntimeError, targets};
use acro_model::ModelInfo;
use acro_obs::{GoalTracker, ObservationBuilder, RobotInput};
use acro_terrain::scan::HeightSource;
use std::time::{Duration, Instant};

/// What turns an observation into actions: the network behind the step.
pub trait Actor {
    /// The model's metadata (layout, action scale, joint limits).
    fn info(&self) -> &ModelInfo;
    /// Actions for one observation, clipped to ± the model's `action_clip`
    /// as in training; non-finite actions are an error, never actions.
    fn act(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError>;
}

/// A borrowed actor: `acro eval` keeps one loaded model across its runs,
/// each run a fresh step (history, goals) over it.
impl<A: Actor + ?Sized> Actor for &mut A {
    fn info(&self) -> &ModelInfo {
        (**self).info()
    }
    fn act(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError> {
        (**self).act(obs)
    }
}

/// The act step and its state. After the first step a step allocates
/// nothing of its own (ONNX Runtime allocates its output).
pub struct PolicyStep<A: Actor> {
    /// The actor it runs.
    pub actor: A,
    builder: ObservationBuilder,
    goals: GoalTracker,
    observation: Vec<f32>,
    /// Steps that gave targets.
    pub steps: u64,
    /// Inferences whose actions were not finite (no targets from them).
    pub nonfinite_actions: u64,
    /// How long the last inference took.
    pub last_inference: Duration,
}

impl<A: Actor> PolicyStep<A> {
    /// A step for `actor`, with the observation layout from its metadata.
    pub fn new(actor: A) -> PolicyStep<A> {
        let layout = actor.info().layout.clone();
        let observation = vec![0.0; layout.size];
        PolicyStep { actor, builder: ObservationBuilder::new(layout), goals: GoalTracker::default(), observation, steps: 0, nonfinite_actions: 0, last_inference: Duration::ZERO }
    }

    /// A new course's goals: the progress along them starts again.
    pub fn set_goals(&mut self, goals: Vec<[f64; 3]>) {
        self.goals = GoalTracker::new(goals);
    }

    /// A new episode on the same goals: the history, the previous action and
    /// the progress along the goals start again, as in a fresh step. What
    /// the node calls when the sim restarts (`acro eval` starts each run
    /// with a fresh step), so that a run does not begin with the history of
    /// the one before.
    pub fn restart(&mut self) {
        self.builder.reset();
        self.goals.restart();
    }

    /// One control step: the observation of `robot` over the ground `heights`
    /// knows, the actor's actions, and the joint targets they give.
    pub fn act<H: HeightSource + ?Sized>(&mut self, robot: &RobotInput, heights: &H) -> Result<[f64; 12], RuntimeError> {
        self.goals.update(robot.base_position);
        self.builder.build_into(robot, &self.goals, heights, &mut self.observation);
        let started = Instant::now();
        let actions = match self.actor.act(&self.observation) {
            Err(e @ RuntimeError::NonFinite { .. }) => {
                self.nonfinite_actions += 1;
                return Err(e);
            }
            other => other?,
        };
        self.last_inference = started.elapsed();
        self.builder.set_previous_action(actions);
        self.steps += 1;
        Ok(targets(self.actor.info(), &actions))
    }

    /// The observation the last step fed the actor.
    pub fn observation(&self) -> &[f32] {
        &self.observation
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use acro_robot::DEFAULT_JOINT_POSITIONS;
    use acro_terrain::Terrain;

    /// An actor that answers a fixed action and keeps what it was fed.
    struct Fixed {
        info: ModelInfo,
        action: f64,
        fed: Vec<Vec<f32>>,
    }

    impl Actor for Fixed {
        fn info(&self) -> &ModelInfo {
            &self.info
        }
        fn act(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError> {
            self.fed.push(obs.to_vec());
            if self.action.is_finite() {
                let clip = self.info.action_clip;
                Ok([self.action.clamp(-clip, clip); 12])
            } else {
                Err(crate::non_finite(&[self.action; 12]).unwrap())
            }
        }
    }

    fn standing() -> RobotInput {
        RobotInput {
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            base_position: [0.0, 0.0, 0.55],
            joint_positions: DEFAULT_JOINT_POSITIONS,
            foot_contacts: [true; 4],
            velocity_command: 0.6,
            ..Default::default()
        }
    }

    #[test]
    fn a_step_feeds_the_actor_the_observation_and_gives_gated_targets() {
        let info = ModelInfo::standard();
        let mut step = PolicyStep::new(Fixed { info: info.clone(), action: 0.0, fed: vec![] });
        let flat = Terrain { shapes: vec![] };
        let targets = step.act(&standing(), &flat).unwrap();
        assert_eq!(targets, DEFAULT_JOINT_POSITIONS, "action 0 is the default pose");
        assert_eq!(step.actor.fed.len(), 1);
        assert_eq!(step.actor.fed[0], step.observation());
        assert_eq!(step.observation().len(), info.layout.size);
        assert_eq!(step.steps, 1);
    }

    #[test]
    fn the_previous_action_input_is_the_clipped_action_of_the_last_step() {
        let info = ModelInfo::standard();
        let block = info.layout.block("previous_action").unwrap().clone();
        let mut step = PolicyStep::new(Fixed { info: info.clone(), action: 50.0, fed: vec![] });
        let flat = Terrain { shapes: vec![] };
        let first = step.act(&standing(), &flat).unwrap();
        step.act(&standing(), &flat).unwrap();
        let previous = &step.actor.fed[1][block.offset..block.offset + block.size];
        assert!(previous.iter().all(|&a| (a as f64 - info.action_clip * block.scale).abs() < 1e-5), "{previous:?}");
        // Targets stay inside the model's joint limits whatever the action.
        for (i, t) in first.iter().enumerate() {
            assert!(*t >= info.joint_limits[i][0] && *t <= info.joint_limits[i][1], "joint {i}: {t}");
        }
    }

    #[test]
    fn a_restarted_step_feeds_what_a_fresh_step_feeds() {
        let info = ModelInfo::standard();
        let flat = Terrain { shapes: vec![] };
        let mut goals = vec![[1.0, 0.0, 0.0], [2.0, 1.0, 0.0]];
        let mut walked = PolicyStep::new(Fixed { info: info.clone(), action: 0.7, fed: vec![] });
        walked.set_goals(goals.clone());
        let mut moved = standing();
        moved.base_position = [1.1, 0.1, 0.6];
        moved.joint_positions[2] += 0.3;
        for _ in 0..5 {
            walked.act(&moved, &flat).unwrap();
        }
        assert_eq!(walked.goals.next_index(), 1, "the first goal was reached");
        walked.restart();
        walked.act(&standing(), &flat).unwrap();
        let mut fresh = PolicyStep::new(Fixed { info: info.clone(), action: 0.7, fed: vec![] });
        fresh.set_goals(std::mem::take(&mut goals));
        fresh.act(&standing(), &flat).unwrap();
        assert_eq!(walked.observation(), fresh.observation(), "history, previous action and heading to the first goal as new");
        assert_eq!(walked.steps, 6, "the counters go on");
    }

    #[test]
    fn non_finite_actions_give_no_targets_and_are_counted() {
        let mut step = PolicyStep::new(Fixed { info: ModelInfo::standard(), action: f64::NAN, fed: vec![] });
        let err = step.act(&standing(), &Terrain { shapes: vec![] }).unwrap_err();
        assert!(matches!(err, RuntimeError::NonFinite { count: 12, .. }), "{err}");
        assert_eq!((step.steps, step.nonfinite_actions), (0, 1));
    }
}
