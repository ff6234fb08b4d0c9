//! Real-time scheduling of a service's threads (`server.realtime_priority`): every thread of
//! the runtime under `SCHED_FIFO` at a fixed priority, set on the thread that builds the
//! runtime so its workers inherit it. Needs root, `CAP_SYS_NICE` or `RLIMIT_RTPRIO` (systemd
//! `LimitRTPRIO=`, Kubernetes `SYS_NICE`). Why (a 10 Hz loop's lateness, measured) and the
//! kernel's throttling: docs/kit.md, "Real-time scheduling".

use std::io;

/// Lowest and highest `SCHED_FIFO` priority on Linux.
pub const PRIORITIES: std::ops::RangeInclusive<u8> = 1..=99;

/// Runs the calling thread (and the threads it spawns from now on) under `SCHED_FIFO` at
/// `priority`.
pub fn set_current_thread_fifo(priority: u8) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: pthread_self() is the calling thread; `param` is a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(rc))
    }
}

/// The calling thread's scheduling policy (`libc::SCHED_*`) and priority.
pub fn current_thread_policy() -> io::Result<(i32, i32)> {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pthread_self() is the calling thread; both out-pointers are valid.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc == 0 {
        Ok((policy, param.sched_priority))
    } else {
        Err(io::Error::from_raw_os_error(rc))
    }
}

/// Back to the default time-sharing policy (`SCHED_OTHER`).
pub fn set_current_thread_normal() -> io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in set_current_thread_fifo.
    let rc =
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(rc))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where the process may use real-time priorities (root in CI), the policy is set,
    /// read back, inherited by a new thread, and undone; elsewhere the error is EPERM.
    #[test]
    fn fifo_is_set_inherited_and_undone() {
        std::thread::spawn(|| match set_current_thread_fifo(7) {
            Ok(()) => {
                assert_eq!(current_thread_policy().unwrap(), (libc::SCHED_FIFO, 7));
                let child = std::thread::spawn(|| current_thread_policy().unwrap())
                    .join()
                    .unwrap();
                assert_eq!(child, (libc::SCHED_FIFO, 7), "threads inherit the policy");
                set_current_thread_normal().unwrap();
                assert_eq!(current_thread_policy().unwrap(), (libc::SCHED_OTHER, 0));
            }
            Err(e) => assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}"),
        })
        .join()
        .unwrap();
    }

    #[test]
    fn out_of_range_priorities_are_refused() {
        std::thread::spawn(|| {
            let e = set_current_thread_fifo(100).unwrap_err();
            assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "{e}");
        })
        .join()
        .unwrap();
    }
}
