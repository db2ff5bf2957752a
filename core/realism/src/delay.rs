//! The time between a set of targets and its effect: a set given at
//! physics step t acts from step t + d on; until then the sets before it do.

use std::collections::VecDeque;

/// A delay line of joint-target sets, counted in physics steps.
#[derive(Debug, Clone)]
pub struct DelayLine {
    steps: u64,
    pending: VecDeque<(u64, [f64; 12])>,
    current: [f64; 12],
}

impl DelayLine {
    /// A line of `steps` physics steps that holds `initial` until the first
    /// set arrives.
    pub fn new(steps: usize, initial: [f64; 12]) -> DelayLine {
        DelayLine { steps: steps as u64, pending: VecDeque::new(), current: initial }
    }

    /// Its delay in physics steps.
    pub fn steps(&self) -> usize {
        self.steps as usize
    }

    /// Forget every pending set and hold `targets` (a reset).
    pub fn reset(&mut self, targets: [f64; 12]) {
        self.pending.clear();
        self.current = targets;
    }

    /// `targets` computed at physics step `now`.
    pub fn push(&mut self, now: u64, targets: [f64; 12]) {
        if self.steps == 0 {
            self.current = targets;
            self.pending.clear();
        } else {
            self.pending.push_back((now + self.steps, targets));
        }
    }

    /// The targets that act during physics step `now`.
    pub fn at(&mut self, now: u64) -> [f64; 12] {
        while let Some(&(due, targets)) = self.pending.front() {
            if due > now {
                break;
            }
            self.current = targets;
            self.pending.pop_front();
        }
        self.current
    }
}
