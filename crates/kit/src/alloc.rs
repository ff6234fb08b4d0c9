//! The global allocator of every rumbo binary: mimalloc. A plan reply, a fleet's batch of
//! states or a load client's decoded reply is thousands of small allocations freed
//! together; glibc's allocator spent up to ~30 % of a service's CPU on them
//! (`malloc_consolidate`, `_int_malloc` in the profiles of `rumbo-bench load` and the fleet
//! benchmark), and mimalloc raised the 64-client full-reply Plan throughput from 3.4k/s to
//! 5.6k/s. Each binary's `main.rs` says `rumbo_kit::global_allocator!();`.

pub use mimalloc::MiMalloc;

/// Makes mimalloc the binary's global allocator.
#[macro_export]
macro_rules! global_allocator {
    () => {
        #[global_allocator]
        static ALLOCATOR: $crate::alloc::MiMalloc = $crate::alloc::MiMalloc;
    };
}
