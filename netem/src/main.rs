//! `link_impair`: the NFQUEUE handler of `launch.sh --impair "delay D J reorder P"`.
//!
//! An iptables rule (`-j NFQUEUE --queue-num Q`, added by `launch_scripts/hosts.sh` only once
//! this process says `ready`) hands every arriving packet to this process; it holds each one
//! for its drawn delay ([`formation_netem::Impairment`]) and then accepts it. Verdicts may be
//! given in any order, so a packet drawn a shorter delay overtakes earlier ones: that is the
//! reordering. The process ends with its parent (the node of the host it impairs, or
//! launch.sh), so no handler outlives its namespace's run.

use clap::Parser;
use formation_netem::{DelayLine, Impairment};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(about = "Delays (with jitter) and reorders the packets of an iptables NFQUEUE queue")]
struct Args {
    /// The NFQUEUE queue number to bind.
    #[arg(long, default_value_t = 0)]
    queue: u16,
    /// Mean delay of each packet, in microseconds.
    #[arg(long, default_value_t = 0)]
    delay_us: u64,
    /// Each delay is drawn uniformly in [delay - jitter, delay + jitter], in microseconds.
    #[arg(long, default_value_t = 0)]
    jitter_us: u64,
    /// Probability that a packet goes at once, overtaking the delayed ones.
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    /// Seed of the delay draws (they change timing only, never what a lockstep run computes).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The kernel's queue for held packets (its default, 1024, is about 50 ms of a busy run's
/// traffic; past it the kernel drops, which would be loss nobody asked for).
const QUEUE_MAX_LEN: u32 = 65_536;

fn main() -> ExitCode {
    let args = Args::parse();
    let impairment = match Impairment::new(
        Duration::from_micros(args.delay_us),
        Duration::from_micros(args.jitter_us),
        args.reorder,
    ) {
        Ok(impairment) => impairment,
        Err(err) => {
            eprintln!("link_impair: error: {err}");
            return ExitCode::from(2);
        }
    };
    end_with_parent();
    match run(&args, impairment) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("link_impair: error: queue {}: {err}", args.queue);
            ExitCode::FAILURE
        }
    }
}

/// SIGTERM when the parent ends (prctl PR_SET_PDEATHSIG), and an exit if it already has.
fn end_with_parent() {
    let parent = std::os::unix::process::parent_id();
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number and touches no memory.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
    if std::os::unix::process::parent_id() != parent {
        std::process::exit(0);
    }
}

fn run(args: &Args, impairment: Impairment) -> std::io::Result<()> {
    let mut queue = nfq::Queue::open()?;
    queue.bind(args.queue)?;
    queue.set_queue_max_len(args.queue, QUEUE_MAX_LEN)?;
    // Only the verdict matters, not the payload.
    queue.set_copy_range(args.queue, 0)?;
    queue.set_nonblocking(true);
    let fd = netfilter_socket()?;
    say_ready(args.queue);

    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut line = DelayLine::default();
    loop {
        wait_readable(fd, line.next_due())?;
        let now = Instant::now();
        loop {
            match queue.recv() {
                Ok(message) => line.push(now + impairment.draw(&mut rng), message),
                Err(err) if err.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(err) => return Err(err),
            }
        }
        let now = Instant::now();
        while let Some(mut message) = line.pop_due(now) {
            message.set_verdict(nfq::Verdict::Accept);
            queue.verdict(message)?;
        }
    }
}

/// The queue's socket, to wait on: the one NETLINK_NETFILTER socket of this process (nfq
/// 0.2.5, the latest release, keeps its descriptor private; its main branch has since added a
/// conversion to OwnedFd).
fn netfilter_socket() -> std::io::Result<i32> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc/self/fd")? {
        let Some(fd) = entry?
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<i32>().ok())
        else {
            continue;
        };
        if socket_option(fd, libc::SO_DOMAIN) == Some(libc::AF_NETLINK)
            && socket_option(fd, libc::SO_PROTOCOL) == Some(libc::NETLINK_NETFILTER)
        {
            found.push(fd);
        }
    }
    match found[..] {
        [fd] => Ok(fd),
        _ => Err(std::io::Error::other(format!(
            "expected one netfilter socket, found {}",
            found.len()
        ))),
    }
}

/// An integer socket option of `fd`, or None when `fd` is no socket.
fn socket_option(fd: i32, option: libc::c_int) -> Option<libc::c_int> {
    let mut value: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: value and len point to a c_int and its size.
    let rc = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            option,
            (&mut value as *mut libc::c_int).cast(),
            &mut len,
        )
    };
    (rc == 0).then_some(value)
}

/// One line on stdout once the queue is bound: the iptables rule may go in now.
fn say_ready(queue: u16) {
    let mut out = std::io::stdout().lock();
    // A reader that has gone is no error of ours.
    let _ = writeln!(out, "ready queue {queue}").and_then(|()| out.flush());
}

/// Blocks until the queue's socket is readable or `until` passes (ppoll: nanosecond timeout,
/// where poll's milliseconds would round a 2 ms delay to 3; EINTR is a wake-up like any).
fn wait_readable(fd: i32, until: Option<Instant>) -> std::io::Result<()> {
    let mut poll = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let timeout = until.map(|until| {
        let left = until.saturating_duration_since(Instant::now());
        libc::timespec {
            tv_sec: left.as_secs() as libc::time_t,
            tv_nsec: left.subsec_nanos() as libc::c_long,
        }
    });
    let timeout_ptr = timeout
        .as_ref()
        .map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: one valid pollfd, a valid or null timespec, no signal mask.
    let rc = unsafe { libc::ppoll(&mut poll, 1, timeout_ptr, std::ptr::null()) };
    if rc < 0 {
        let err = std::io::Error::last_os_error();
        if err.kind() != std::io::ErrorKind::Interrupted {
            return Err(err);
        }
    }
    Ok(())
}
