//! Waypoint goals and the oracle heading: yaw error to the next goal and
//! to the one after (SPEC section 5).

/// A goal counts as reached within this distance, or once the base has
/// passed it along the direction from the previous goal.
pub const REACH_DISTANCE: f64 = 0.3;

/// The course's goals and which one is next.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GoalTracker {
    goals: Vec<[f64; 3]>,
    next: usize,
}

impl GoalTracker {
    /// Tracks `goals` from the first.
    pub fn new(goals: Vec<[f64; 3]>) -> GoalTracker {
        GoalTracker { goals, next: 0 }
    }

    /// All the goals.
    pub fn goals(&self) -> &[[f64; 3]] {
        &self.goals
    }

    /// The index of the next goal to reach.
    pub fn next_index(&self) -> usize {
        self.next
    }

    /// Back to the first goal (the robot starts the course again).
    pub fn restart(&mut self) {
        self.next = 0;
    }

    /// Whether every goal was reached.
    pub fn finished(&self) -> bool {
        self.next >= self.goals.len()
    }

    /// Advance past every goal the base has reached.
    pub fn update(&mut self, base: [f64; 3]) {
        while let Some(goal) = self.goals.get(self.next) {
            let (dx, dy) = (goal[0] - base[0], goal[1] - base[1]);
            let reached = dx.hypot(dy) < REACH_DISTANCE;
            let passed = self.next > 0 && {
                let previous = self.goals[self.next - 1];
                let (ux, uy) = (goal[0] - previous[0], goal[1] - previous[1]);
                ux * (base[0] - goal[0]) + uy * (base[1] - goal[1]) > 0.0
            };
            if reached || passed {
                self.next += 1;
            } else {
                break;
            }
        }
    }

    /// Yaw errors (wrapped to ±π) to the next goal and the one after; past
    /// the last goal the last one is repeated; with no goals, zero.
    pub fn heading_errors(&self, base: [f64; 3], yaw: f64) -> [f64; 2] {
        let pick = |k: usize| -> Option<[f64; 3]> { if self.goals.is_empty() { None } else { Some(self.goals[(self.next + k).min(self.goals.len() - 1)]) } };
        let error = |goal: Option<[f64; 3]>| match goal {
            Some(g) => crate::wrap_angle((g[1] - base[1]).atan2(g[0] - base[0]) - yaw),
            None => 0.0,
        };
        [error(pick(0)), error(pick(1))]
    }
}
