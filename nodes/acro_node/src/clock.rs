//! Wall time or simulated time from `/clock` (`use_sim_time`).

use acro_msgs::builtin_interfaces::Time;
use tokio::sync::watch;

/// The time base of a node. Cloning shares the same source.
#[derive(Debug, Clone)]
pub enum Clock {
    Wall,
    /// Fed by the node's `/clock` subscription; zero until the first message.
    Sim(watch::Receiver<Time>),
}

impl Clock {
    pub fn now(&self) -> Time {
        match self {
            Clock::Wall => wall_now(),
            Clock::Sim(rx) => *rx.borrow(),
        }
    }

    pub fn is_sim(&self) -> bool {
        matches!(self, Clock::Sim(_))
    }

    /// Waits until sim time reaches `deadline`. Returns false if the clock
    /// source went away. Only meaningful for [`Clock::Sim`]; wall clocks
    /// return at once (use [`crate::Rate`] for wall-time loops).
    pub async fn wait_until(&mut self, deadline: Time) -> bool {
        match self {
            Clock::Wall => true,
            Clock::Sim(rx) => rx.wait_for(|now| *now >= deadline).await.is_ok(),
        }
    }
}

pub fn wall_now() -> Time {
    let since_epoch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time::from_nanos(since_epoch.as_nanos() as i64)
}
