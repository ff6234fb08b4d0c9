//! Real-time scheduling of a service's threads (`server.realtime_priority`).
//!
//! A control loop at 10 Hz on a shared machine is woken late whenever other programs keep
//! the cores busy: under Linux's default time-sharing policy a sleep of 100 ms on this
//! project's 2-core machine, with a compiler running at nice 19 beside it, overslept by
//! 16–26 ms at the 99th percentile, and by 0.22 ms under `SCHED_FIFO`. So, as real-time
//! control loops are deployed (the ROS 2 real-time guide; `cyclictest`), a service can run
//! every thread of its runtime under `SCHED_FIFO` at a fixed priority: the kernel then
//! runs a woken loop before any time-shared program. Linux's real-time throttling
//! (`/proc/sys/kernel/sched_rt_runtime_us`, 95 % by default) keeps the rest of the machine
//! alive should a real-time thread spin.
//!
//! The priority is set on the thread that builds the runtime, before it spawns the
//! workers, which inherit it (`PTHREAD_INHERIT_SCHED`, the Linux default). It needs root,
//! `CAP_SYS_NICE` or an `RLIMIT_RTPRIO` of at least the priority (systemd:
//! `LimitRTPRIO=`; Kubernetes: the `SYS_NICE` capability).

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
