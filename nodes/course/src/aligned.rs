//! Pairs each odometry sample with the joint state and foot contacts of the
//! same sim step. The three streams arrive on their own DDS readers, so the
//! newest of each is not always from the same step; the scorer wants the
//! torques and contacts of the state it scores, as `acro eval` gives them.

use std::collections::VecDeque;

/// Messages of one stream, oldest first, keyed by their stamp in nanoseconds.
#[derive(Debug)]
pub struct Aligned<T> {
    queue: VecDeque<(i64, T)>,
    current: Option<T>,
}

impl<T> Default for Aligned<T> {
    fn default() -> Self {
        Aligned { queue: VecDeque::new(), current: None }
    }
}

impl<T> Aligned<T> {
    pub fn push(&mut self, stamp: i64, message: T) {
        // A stamp that goes back is a sim reset: what came before it belongs
        // to the previous run.
        if self.queue.back().is_some_and(|(last, _)| *last > stamp) {
            self.queue.clear();
            self.current = None;
        }
        self.queue.push_back((stamp, message));
    }

    /// The newest message stamped at or before `stamp` (None before the first).
    pub fn at(&mut self, stamp: i64) -> Option<&T> {
        while self.queue.front().is_some_and(|(s, _)| *s <= stamp) {
            self.current = self.queue.pop_front().map(|(_, m)| m);
        }
        self.current.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gives_the_message_of_the_same_step_even_when_newer_ones_wait() {
        let mut joints = Aligned::default();
        for step in 1..=5 {
            joints.push(step * 5, step);
        }
        assert_eq!(joints.at(0), None);
        assert_eq!(joints.at(10), Some(&2));
        // A lost message: the newest before it stands in.
        assert_eq!(joints.at(12), Some(&2));
        assert_eq!(joints.at(25), Some(&5));
    }

    #[test]
    fn forgets_the_previous_run_at_a_reset() {
        let mut joints = Aligned::default();
        joints.push(3_000, "old");
        joints.push(3_005, "old");
        assert_eq!(joints.at(5), None, "stamps after the new run's first sample are the old run's");
        joints.push(5, "new");
        assert_eq!(joints.at(5), Some(&"new"));
    }
}
