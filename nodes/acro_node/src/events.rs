//! One merged event stream for a node's loop, as dora gives a node: every
//! input, timer and the shutdown signal arrive as one value of the node's
//! own event enum, so the loop is `while let e = events.next().await {
//! step(state, e) }` and the step is a plain function that unit tests drive
//! without DDS.
//!
//! The merge is biased: when several sources have something waiting, the
//! one added first goes first. Nodes add the inputs a message is paired
//! with (joint states, contacts) before the one that triggers work on them
//! (odometry), so a trigger finds its partners of the same step already in.
//! No maintained combinator merges N streams in a fixed priority order
//! (`futures::select_all` and `tokio_stream::StreamMap` rotate), hence the
//! few lines below.

use crate::node::Sub;
use acro_msgs::RosMessage;
use futures::stream::{LocalBoxStream, Stream, StreamExt};
use ros2_client::MessageInfo;
use std::fmt::Display;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

/// Where an event came from, so that the step's verdict on it is counted on
/// that input's statistics (what `/policy/status` and friends show).
pub trait Source {
    /// Counts a message the node could not use and says why.
    fn refuse(&self, reason: &dyn Display);
    /// The topic as configured.
    fn topic(&self) -> &str;
}

impl<M: RosMessage> Source for Sub<M> {
    fn refuse(&self, reason: &dyn Display) {
        Sub::refuse(self, reason)
    }
    fn topic(&self) -> &str {
        Sub::topic(self)
    }
}

/// The input an event came from (none for timers and the shutdown): a
/// refusal is counted there. Copied out before the event is moved.
#[derive(Clone, Copy, Default)]
pub struct Origin<'a>(Option<&'a dyn Source>);

impl Origin<'_> {
    /// Counts a refused message on its input (no-op for timers and signals).
    pub fn refuse(&self, reason: &dyn Display) {
        if let Some(source) = self.0 {
            source.refuse(reason);
        }
    }

    /// The input's topic, if the event came from one.
    pub fn topic(&self) -> Option<&str> {
        self.0.map(|s| s.topic())
    }
}

/// One event and the input it came from.
pub struct Delivered<'a, E> {
    pub event: E,
    pub from: Origin<'a>,
}

type Entry<'a, E> = (LocalBoxStream<'a, E>, Origin<'a>);

/// The merged stream: built once with [`Events::input`], [`Events::every`],
/// [`Events::when_idle`] and [`Events::on_shutdown`], then read with
/// [`Events::next`] (waits) or [`Events::try_next`] (what is waiting now).
pub struct Events<'a, E> {
    sources: Vec<Entry<'a, E>>,
    idle: Option<Idle<'a, E>>,
}

/// A silence timer: it fires once `period` has passed without an event,
/// and every `period` while the silence lasts.
struct Idle<'a, E> {
    period: Duration,
    sleep: Pin<Box<tokio::time::Sleep>>,
    event: Box<dyn FnMut() -> E + 'a>,
}

impl<E> Idle<'_, E> {
    fn rearm(&mut self) {
        self.sleep.as_mut().reset(tokio::time::Instant::now() + self.period);
    }
}

impl<E> Default for Events<'_, E> {
    fn default() -> Self {
        Events { sources: Vec::new(), idle: None }
    }
}

impl<'a, E: 'a> Events<'a, E> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Every well-formed message of `sub`, as the event `to_event` makes of
    /// it (None skips the message: a duplicate, say).
    pub fn input<M: RosMessage + 'a>(mut self, sub: &'a Sub<M>, mut to_event: impl FnMut(M, MessageInfo) -> Option<E> + 'a) -> Self {
        let stream = sub.stream().filter_map(move |(message, info)| futures::future::ready(to_event(message, info)));
        self.sources.push((stream.boxed_local(), Origin(Some(sub as &dyn Source))));
        self
    }

    /// An event every `period` of wall time, the first one a period from
    /// now; ticks missed while the loop was busy are not made up.
    pub fn every(mut self, period: Duration, mut event: impl FnMut() -> E + 'a) -> Self {
        let mut interval = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let stream = futures::stream::unfold(interval, |mut interval| async move {
            interval.tick().await;
            Some(((), interval))
        })
        .map(move |()| event());
        self.sources.push((stream.boxed_local(), Origin::default()));
        self
    }

    /// An event after `period` in which no other event came, and again every
    /// `period` while nothing comes (a lock-step sim re-announcing itself to
    /// late joiners while nobody drives it). Any other event re-arms it; it
    /// comes after every source, whatever the order they were added in.
    pub fn when_idle(mut self, period: Duration, event: impl FnMut() -> E + 'a) -> Self {
        let sleep = Box::pin(tokio::time::sleep(period));
        self.idle = Some(Idle { period, sleep, event: Box::new(event) });
        self
    }

    /// `event` once, when SIGINT or SIGTERM arrives.
    pub fn on_shutdown(mut self, event: E) -> Self {
        let stream = futures::stream::once(async move {
            crate::shutdown_signal().await;
            event
        });
        self.sources.push((stream.boxed_local(), Origin::default()));
        self
    }

    /// The next event (pending forever once every source has ended).
    pub async fn next(&mut self) -> Delivered<'a, E> {
        match StreamExt::next(self).await {
            Some(delivered) => delivered,
            None => std::future::pending().await,
        }
    }

    /// An event that is ready now, without waiting.
    pub fn try_next(&mut self) -> Option<Delivered<'a, E>> {
        futures::FutureExt::now_or_never(StreamExt::next(self)).flatten()
    }
}

impl<'a, E> Stream for Events<'a, E> {
    type Item = Delivered<'a, E>;

    fn poll_next(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let this = self.get_mut();
        let mut index = 0;
        while index < this.sources.len() {
            let (stream, source) = &mut this.sources[index];
            match stream.as_mut().poll_next(cx) {
                Poll::Ready(Some(event)) => {
                    if let Some(idle) = &mut this.idle {
                        idle.rearm();
                    }
                    return Poll::Ready(Some(Delivered { event, from: *source }));
                }
                Poll::Ready(None) => {
                    // Ended (the shutdown event after it fired): keep the order of the rest.
                    drop(this.sources.remove(index));
                }
                Poll::Pending => index += 1,
            }
        }
        if let Some(idle) = &mut this.idle {
            if idle.sleep.as_mut().poll(cx).is_ready() {
                idle.rearm();
                return Poll::Ready(Some(Delivered { event: (idle.event)(), from: Origin::default() }));
            }
            return Poll::Pending;
        }
        if this.sources.is_empty() { Poll::Ready(None) } else { Poll::Pending }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq)]
    enum Ev {
        Tick(u32),
        Stop,
        Idle,
    }

    #[tokio::test(start_paused = true)]
    async fn the_idle_event_comes_after_a_silence_and_every_period_of_it() {
        let start = tokio::time::Instant::now();
        let mut ticks = 0;
        // Ticks every 300 ms for the first 900 ms, then silence.
        let mut events = Events::new()
            .every(Duration::from_millis(300), move || {
                ticks += 1;
                Ev::Tick(ticks)
            })
            .when_idle(Duration::from_millis(500), || Ev::Idle);
        for expected in 1..=3 {
            assert_eq!(events.next().await.event, Ev::Tick(expected), "a 300 ms input keeps a 500 ms silence timer quiet");
        }
        events.sources.clear();
        let delivered = events.next().await;
        assert_eq!(delivered.event, Ev::Idle);
        assert!(delivered.from.topic().is_none());
        assert_eq!(start.elapsed(), Duration::from_millis(1400), "500 ms after the last tick");
        assert_eq!(events.next().await.event, Ev::Idle);
        assert_eq!(start.elapsed(), Duration::from_millis(1900), "and every 500 ms while silent");
    }

    #[tokio::test(start_paused = true)]
    async fn timers_arrive_in_period_order_and_first_added_wins_a_tie() {
        let mut ticks = [0u32; 2];
        let (first, second) = ticks.split_at_mut(1);
        let mut events = Events::new()
            .every(Duration::from_millis(100), move || {
                first[0] += 1;
                Ev::Tick(first[0])
            })
            .every(Duration::from_millis(100), move || {
                second[0] += 1;
                Ev::Tick(100 + second[0])
            });
        assert!(events.try_next().is_none(), "nothing is due before the first period");
        // Both are due at 100 ms: the first added comes first, then the other.
        assert_eq!(events.next().await.event, Ev::Tick(1));
        assert_eq!(events.next().await.event, Ev::Tick(101));
        assert_eq!(events.next().await.event, Ev::Tick(2));
        let delivered = events.next().await;
        assert!(delivered.from.topic().is_none(), "a timer has no input to count on");
        assert_eq!(delivered.event, Ev::Tick(102));
    }

    #[tokio::test(start_paused = true)]
    async fn an_ended_source_leaves_the_others_running() {
        let mut events = Events::new().every(Duration::from_millis(10), || Ev::Tick(0));
        events.sources.insert(0, (futures::stream::iter([Ev::Stop]).boxed_local(), Origin::default()));
        assert_eq!(events.try_next().map(|d| d.event), Some(Ev::Stop));
        assert_eq!(events.next().await.event, Ev::Tick(0));
        assert_eq!(events.sources.len(), 1);
    }
}
