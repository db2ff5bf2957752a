//! A periodic loop on absolute deadlines: tick k is due at start + k·period,
//! however long the work between ticks took, so the loop never drifts
//! (the compute-then-sleep drift of ros2_control #644/#647).

use crate::clock::Clock;
use acro_msgs::builtin_interfaces::Time;
use std::time::Duration;

/// One wake-up of a [`Rate`].
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    /// Index of the deadline this tick serves.
    pub index: u64,
    /// How late the loop woke after its deadline.
    pub lateness: Duration,
    /// Deadlines skipped because the loop overran them.
    pub skipped: u64,
}

pub struct Rate {
    clock: Clock,
    period: Duration,
    index: u64,
    wall_start: tokio::time::Instant,
    sim_start: Option<Time>,
    skipped_total: u64,
}

impl Rate {
    /// The first tick is due one period from now.
    pub fn new(clock: Clock, period: Duration) -> Rate {
        assert!(!period.is_zero(), "a Rate needs a non-zero period");
        Rate { clock, period, index: 0, wall_start: tokio::time::Instant::now(), sim_start: None, skipped_total: 0 }
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    pub fn skipped_total(&self) -> u64 {
        self.skipped_total
    }

    /// Sleeps until the next deadline. A loop that overran one or more whole
    /// periods skips those deadlines (counted) instead of bursting to catch up.
    pub async fn tick(&mut self) -> Tick {
        self.index += 1;
        match &mut self.clock {
            Clock::Wall => {
                let mut deadline = self.wall_start + self.period * self.index as u32;
                let now = tokio::time::Instant::now();
                let mut skipped = 0;
                if now > deadline + self.period {
                    let behind = (now - deadline).as_nanos() / self.period.as_nanos();
                    skipped = behind as u64;
                    self.index += skipped;
                    deadline = self.wall_start + self.period * self.index as u32;
                }
                tokio::time::sleep_until(deadline).await;
                self.skipped_total += skipped;
                Tick { index: self.index, lateness: tokio::time::Instant::now().saturating_duration_since(deadline), skipped }
            }
            Clock::Sim(_) => {
                if self.sim_start.is_none() {
                    // Sim time is zero until the first /clock arrives; start from there.
                    self.clock.wait_until(Time { sec: 0, nanosec: 1 }).await;
                    self.sim_start = Some(self.clock.now());
                }
                let start = self.sim_start.expect("set above");
                let period_ns = self.period.as_nanos() as i64;
                let mut deadline = Time::from_nanos(start.to_nanos() + period_ns * self.index as i64);
                let now = self.clock.now();
                let mut skipped = 0;
                if now.to_nanos() > deadline.to_nanos() + period_ns {
                    skipped = ((now.to_nanos() - deadline.to_nanos()) / period_ns) as u64;
                    self.index += skipped;
                    deadline = Time::from_nanos(start.to_nanos() + period_ns * self.index as i64);
                }
                self.clock.wait_until(deadline).await;
                self.skipped_total += skipped;
                let late = (self.clock.now().to_nanos() - deadline.to_nanos()).max(0) as u64;
                Tick { index: self.index, lateness: Duration::from_nanos(late), skipped }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(start_paused = true)]
    async fn wall_rate_keeps_absolute_deadlines_despite_work() {
        let start = tokio::time::Instant::now();
        let mut rate = Rate::new(Clock::Wall, Duration::from_millis(20));
        for k in 1..=10u32 {
            rate.tick().await;
            // Deadline k is start + 20k ms, whatever the 7 ms of work in between.
            assert_eq!(tokio::time::Instant::now() - start, Duration::from_millis(20) * k);
            tokio::time::advance(Duration::from_millis(7)).await;
        }
    }

    #[tokio::test(start_paused = true)]
    async fn wall_rate_skips_overrun_deadlines() {
        let mut rate = Rate::new(Clock::Wall, Duration::from_millis(20));
        rate.tick().await;
        tokio::time::advance(Duration::from_millis(65)).await;
        // At 85 ms the deadlines at 40 and 60 ms are gone; the one at 80 ms is
        // served (5 ms late) instead of three ticks in a burst.
        let tick = rate.tick().await;
        assert_eq!(tick.skipped, 2);
        assert_eq!(tick.index, 4);
        assert_eq!(tick.lateness, Duration::from_millis(5));
    }

    #[tokio::test]
    async fn sim_rate_follows_the_clock() {
        let (tx, rx) = tokio::sync::watch::channel(Time::from_nanos(1_000_000_000));
        let mut rate = Rate::new(Clock::Sim(rx), Duration::from_millis(20));
        let feeder = tokio::spawn(async move {
            for step in 1..=40i64 {
                tokio::time::sleep(Duration::from_millis(1)).await;
                tx.send(Time::from_nanos(1_000_000_000 + step * 5_000_000)).unwrap();
            }
            tx
        });
        for k in 1..=2 {
            let tick = rate.tick().await;
            assert_eq!(tick.index, k);
        }
        let tx = feeder.await.unwrap();
        assert!(tx.borrow().to_nanos() >= 1_040_000_000);
    }
}
