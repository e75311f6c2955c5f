//! The serial link against a fake autopilot on a pseudo-terminal (Linux): an idle port must not
//! spin a core (mavlink-core 0.16 opened it with a zero read timeout), and a full tty buffer (an
//! autopilot that stopped reading) must drop messages, not reopen the port in a loop. One test
//! in its own binary: it measures the process's CPU time.
#![cfg(target_os = "linux")]

use std::ffi::CStr;
use std::time::{Duration, Instant};

use touchdown::link::connection::{landing_target_message, MavlinkLink};
use touchdown::link::LandingTargetFields;

/// A pseudo-terminal: the master's file descriptor and the slave's path.
fn pty() -> (libc::c_int, String) {
    // SAFETY: plain libc calls on a descriptor this function owns; the name buffer is large
    // enough and NUL-terminated by ptsname_r on success.
    unsafe {
        let master = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        assert!(master >= 0, "posix_openpt");
        assert_eq!(libc::grantpt(master), 0);
        assert_eq!(libc::unlockpt(master), 0);
        let mut name = [0 as libc::c_char; 128];
        assert_eq!(libc::ptsname_r(master, name.as_mut_ptr(), name.len()), 0);
        let path = CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned();
        (master, path)
    }
}

/// User plus system CPU time of this process, seconds.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    // The fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')').expect("comm") + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    // SAFETY: sysconf has no preconditions.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

fn target(i: u64) -> mavlink::development::MavMessage {
    let fields = LandingTargetFields {
        frame_local_ned: false,
        position: nalgebra::Vector3::new(0.1, 0.2, 5.0),
        distance: 5.0,
        angle_x: 0.02,
        angle_y: 0.04,
        size_x: 0.1,
        size_y: 0.1,
        q: [1.0, 0.0, 0.0, 0.0],
    };
    landing_target_message(&fields, i)
}

#[test]
fn an_idle_port_does_not_spin_and_a_full_buffer_drops_messages_without_reopening() {
    let (master, slave) = pty();
    let link = MavlinkLink::open(
        &format!("serial:{slave}:57600"),
        1,
        191,
        Instant::now(),
        Duration::from_secs(1),
        None,
    )
    .expect("the pty opens");
    // Idle: nothing arrives for 2.5 s.
    let before = cpu_seconds();
    std::thread::sleep(Duration::from_millis(2500));
    let used = cpu_seconds() - before;
    assert!(used < 0.5, "{used:.2} s of CPU in 2.5 s idle");
    // The autopilot stops reading: the tty's buffers fill with targets sent at 1 kHz.
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut i = 0;
    while Instant::now() < deadline {
        link.queue(Instant::now(), [Some(target(i)), None, None]);
        i += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    link.flush(Duration::from_secs(2));
    let full = link.stats();
    assert_eq!(full.reconnects, 0, "{full:?}");
    assert!(full.send_errors > 0, "the buffer never filled: {full:?}");
    assert!(link.is_up(), "{full:?}");
    // It reads again: the sends go through on the same port.
    let drain = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        let until = Instant::now() + Duration::from_secs(3);
        while Instant::now() < until {
            // SAFETY: reading into a local buffer from the descriptor this test owns.
            let n = unsafe { libc::read(master, buf.as_mut_ptr().cast(), buf.len()) };
            if n <= 0 {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        master
    });
    std::thread::sleep(Duration::from_millis(500));
    for j in 0..20 {
        link.queue(Instant::now(), [Some(target(i + j)), None, None]);
        std::thread::sleep(Duration::from_millis(20));
    }
    link.flush(Duration::from_secs(2));
    let after = link.stats();
    assert!(
        after.targets_sent >= full.targets_sent + 15,
        "{full:?} then {after:?}"
    );
    assert_eq!(after.reconnects, 0, "{after:?}");
    let master = drain.join().expect("drain");
    // SAFETY: closing the descriptor this test opened.
    unsafe { libc::close(master) };
}
