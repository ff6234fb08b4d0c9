//! A local rumbo lab (docs/design.md, "Services and how a mission flows"): the five services
//! started as separate child processes on free loopback ports with generated configuration
//! ([`stack`]), robots spawned in its simulator, and the thesis's experiments E1-E3 run through
//! them ([`experiment`], scenarios from `scenarios/*.toml`).
//!
//! The `rumbo` command line uses it for `rumbo experiment`, and the end-to-end tests use
//! it to run the same scenarios the same way.

pub mod etcd;
pub mod experiment;
pub mod scenario;
pub mod stack;
