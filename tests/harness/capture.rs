//! Every packet on the loopback interface of the test's network namespace, through a raw
//! `AF_PACKET` socket (what tcpdump uses; root in the namespace has CAP_NET_RAW), counted by the
//! byte strings it contains, so a test can look for bytes that must not travel in clear.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// A capture running on `lo` until [`LoopbackCapture::stop`].
pub struct LoopbackCapture {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Counts>,
}

/// What a capture saw.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Counts {
    /// Packets captured.
    pub packets: usize,
    /// Per needle (in the order given): the packets that contain it.
    pub containing: Vec<usize>,
}

impl LoopbackCapture {
    /// Starts capturing, counting the packets that contain each of `needles`; panics (naming
    /// the reason) if the raw socket cannot be opened.
    pub fn start(needles: Vec<Vec<u8>>) -> LoopbackCapture {
        super::assert_private_netns();
        let proto = (libc::ETH_P_ALL as u16).to_be();
        // SAFETY: plain socket(2); the descriptor is checked and owned by the thread below.
        let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW, i32::from(proto)) };
        assert!(
            fd >= 0,
            "raw packet socket: {} (needs root in the test's namespace)",
            std::io::Error::last_os_error()
        );
        // SAFETY: a NUL-terminated interface name.
        let ifindex = unsafe { libc::if_nametoindex(c"lo".as_ptr()) };
        assert!(ifindex > 0, "no interface lo");
        // SAFETY: zeroed sockaddr_ll is valid; the fields set are the ones bind(2) reads.
        let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = proto;
        sll.sll_ifindex = ifindex as i32;
        // SAFETY: sll outlives the call; the length is its size.
        let rc = unsafe {
            libc::bind(
                fd,
                (&sll as *const libc::sockaddr_ll).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        assert_eq!(rc, 0, "bind to lo: {}", std::io::Error::last_os_error());
        let tv = libc::timeval {
            tv_sec: 0,
            tv_usec: 100_000,
        };
        // SAFETY: tv outlives the call; the length is its size.
        unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                (&tv as *const libc::timeval).cast(),
                std::mem::size_of::<libc::timeval>() as u32,
            )
        };
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut counts = Counts {
                packets: 0,
                containing: vec![0; needles.len()],
            };
            let mut buf = vec![0u8; 65_536];
            while !s.load(Ordering::Relaxed) {
                // SAFETY: buf is valid for its length.
                let n = unsafe { libc::recv(fd, buf.as_mut_ptr().cast(), buf.len(), 0) };
                if n > 0 {
                    let p = &buf[..n as usize];
                    counts.packets += 1;
                    for (c, needle) in counts.containing.iter_mut().zip(&needles) {
                        *c += usize::from(contains(p, needle));
                    }
                }
            }
            // SAFETY: fd is ours and closed once.
            unsafe { libc::close(fd) };
            counts
        });
        LoopbackCapture { stop, thread }
    }

    /// Stops and returns the counts.
    pub fn stop(self) -> Counts {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("capture thread")
    }
}

/// Whether `packet` contains `needle`.
pub fn contains(packet: &[u8], needle: &[u8]) -> bool {
    !needle.is_empty() && packet.windows(needle.len()).any(|w| w == needle)
}
