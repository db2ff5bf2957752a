//! Two network namespaces joined by an impaired Ethernet link: the robot's
//! computer and the operator's laptop, for the test's processes alone.
//!
//! Why not `tc netem`: the kernels these tests run on (Firecracker VMs)
//! have no netem qdisc, no ingress qdisc and no tc actions ("Specified
//! qdisc kind is unknown"), and no iptables. So the link is two TAP
//! devices, one in each namespace, and this process copies Ethernet
//! frames between them, losing, delaying (with jitter, so reordering),
//! duplicating or holding them as netem would. Multicast crosses it like
//! any frame, so DDS discovery needs no settings, as between two machines.

use std::collections::BinaryHeap;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the link does to each frame, both ways (netem's knobs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Impairment {
    /// Share of frames dropped, 0-1.
    pub loss: f64,
    /// Delay of every frame, and uniform jitter on it (frames overtake each other).
    pub delay: Duration,
    pub jitter: Duration,
    /// Share of frames sent twice.
    pub duplicate: f64,
    /// Nothing crosses (a pulled cable).
    pub partitioned: bool,
}

/// Frames that crossed, were dropped and were duplicated, both ways together.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinkCounts {
    pub crossed: u64,
    pub dropped: u64,
    pub duplicated: u64,
}

pub struct Link {
    pub namespaces: [String; 2],
    pub impairment: Arc<Mutex<Impairment>>,
    pub counts: Arc<Mutex<LinkCounts>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    relay: Option<std::thread::JoinHandle<()>>,
}

fn ip(args: &[&str]) {
    let out = std::process::Command::new("ip").args(args).output().expect("ip (iproute2)");
    assert!(out.status.success(), "ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
}

/// A TAP device named `name` in this namespace, its frames without the packet-info header.
fn tap(name: &str) -> OwnedFd {
    const TUNSETIFF: libc::c_ulong = 0x4004_54ca;
    const IFF_TAP: libc::c_short = 0x0002;
    const IFF_NO_PI: libc::c_short = 0x1000;
    #[repr(C)]
    struct IfReq {
        name: [u8; 16],
        flags: libc::c_short,
        _pad: [u8; 22],
    }
    let path = c"/dev/net/tun";
    // SAFETY: a plain open; the descriptor is owned below.
    let fd = unsafe { libc::open(path.as_ptr(), libc::O_RDWR | libc::O_NONBLOCK) };
    assert!(fd >= 0, "/dev/net/tun: {}", std::io::Error::last_os_error());
    // SAFETY: fd is a fresh descriptor we own.
    let fd = unsafe { OwnedFd::from_raw_fd(fd) };
    let mut request = IfReq { name: [0; 16], flags: IFF_TAP | IFF_NO_PI, _pad: [0; 22] };
    request.name[..name.len()].copy_from_slice(name.as_bytes());
    // SAFETY: TUNSETIFF reads an ifreq, which IfReq lays out (name, flags, padding to 40 bytes).
    let rc = unsafe { libc::ioctl(fd.as_raw_fd(), TUNSETIFF, &mut request) };
    assert!(rc == 0, "TUNSETIFF {name}: {}", std::io::Error::last_os_error());
    fd
}

impl Link {
    /// Namespaces `<tag>_robot` and `<tag>_operator`, 10.<net>.0.1 and .2, each
    /// with loopback and a multicast route on its end of the link.
    pub fn new(tag: &str, net: u8) -> Link {
        let namespaces = [format!("{tag}_robot"), format!("{tag}_operator")];
        let mut fds = Vec::new();
        for (k, ns) in namespaces.iter().enumerate() {
            let _ = std::process::Command::new("ip").args(["netns", "del", ns]).output();
            ip(&["netns", "add", ns]);
            let dev = format!("{tag}{k}");
            fds.push(tap(&dev));
            ip(&["link", "set", &dev, "netns", ns]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
            ip(&["-n", ns, "addr", "add", &format!("10.{net}.0.{}/24", k + 1), "dev", &dev]);
            ip(&["-n", ns, "link", "set", &dev, "up"]);
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", &dev]);
        }
        let impairment = Arc::new(Mutex::new(Impairment::default()));
        let counts = Arc::new(Mutex::new(LinkCounts::default()));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let relay = {
            let (impairment, counts, stop) = (impairment.clone(), counts.clone(), stop.clone());
            let fds: [OwnedFd; 2] = fds.try_into().unwrap();
            std::thread::spawn(move || relay(fds, &impairment, &counts, &stop))
        };
        Link { namespaces, impairment, counts, stop, relay: Some(relay) }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(relay) = self.relay.take() {
            let _ = relay.join();
        }
        for ns in &self.namespaces {
            let _ = std::process::Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// A frame on its way: when it is due, which side it goes to.
struct InFlight {
    due: Instant,
    order: u64,
    to: usize,
    frame: Vec<u8>,
}
impl PartialEq for InFlight {
    fn eq(&self, other: &Self) -> bool {
        (self.due, self.order) == (other.due, other.order)
    }
}
impl Eq for InFlight {}
impl PartialOrd for InFlight {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for InFlight {
    // The heap pops the earliest due first.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (other.due, other.order).cmp(&(self.due, self.order))
    }
}

fn relay(fds: [OwnedFd; 2], impairment: &Mutex<Impairment>, counts: &Mutex<LinkCounts>, stop: &std::sync::atomic::AtomicBool) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(54);
    let mut queue = BinaryHeap::new();
    let mut order = 0u64;
    let mut buffer = vec![0u8; 65536];
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let mut polls = [libc::pollfd { fd: fds[0].as_raw_fd(), events: libc::POLLIN, revents: 0 }, libc::pollfd { fd: fds[1].as_raw_fd(), events: libc::POLLIN, revents: 0 }];
        let wait = queue.peek().map(|f: &InFlight| f.due.saturating_duration_since(Instant::now()).as_millis().min(5) as i32).unwrap_or(5);
        // SAFETY: two valid pollfds.
        unsafe { libc::poll(polls.as_mut_ptr(), 2, wait) };
        let now = Instant::now();
        let link = *impairment.lock().unwrap();
        for from in 0..2 {
            loop {
                // SAFETY: reads at most buffer.len() bytes into buffer.
                let n = unsafe { libc::read(fds[from].as_raw_fd(), buffer.as_mut_ptr().cast(), buffer.len()) };
                if n <= 0 {
                    break;
                }
                let mut c = counts.lock().unwrap();
                if link.partitioned || rng.random::<f64>() < link.loss {
                    c.dropped += 1;
                    continue;
                }
                let copies = if rng.random::<f64>() < link.duplicate { 2 } else { 1 };
                c.duplicated += copies - 1;
                for _ in 0..copies {
                    let jitter = link.jitter.mul_f64(rng.random::<f64>());
                    order += 1;
                    queue.push(InFlight { due: now + link.delay + jitter, order, to: 1 - from, frame: buffer[..n as usize].to_vec() });
                }
            }
        }
        while queue.peek().is_some_and(|f| f.due <= now) {
            let f = queue.pop().unwrap();
            if impairment.lock().unwrap().partitioned {
                counts.lock().unwrap().dropped += 1;
                continue;
            }
            // SAFETY: writes the frame's bytes.
            unsafe { libc::write(fds[f.to].as_raw_fd(), f.frame.as_ptr().cast(), f.frame.len()) };
            counts.lock().unwrap().crossed += 1;
        }
    }
}

/// Runs `body` on a thread of its own inside namespace `ns`: every thread
/// it starts (DDS's included) lives there too.
pub fn in_namespace<T: Send + 'static>(ns: &str, body: impl FnOnce() -> T + Send + 'static) -> T {
    let path = format!("/var/run/netns/{ns}");
    std::thread::spawn(move || {
        let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        // SAFETY: setns on this thread only, with a namespace file descriptor.
        let rc = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
        assert!(rc == 0, "setns {path}: {}", std::io::Error::last_os_error());
        body()
    })
    .join()
    .unwrap()
}
