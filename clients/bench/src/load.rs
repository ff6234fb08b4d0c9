//! `rumbo-bench load`: N concurrent `Plan` clients on a stored map for a bounded time
//! (issue #9), each with its own connection, as N separate programs would be. Prints the
//! throughput, the latency percentiles of the answered plans and every error by code.
//!
//! The planner sheds load above `server.max_concurrent_requests` with RESOURCE_EXHAUSTED;
//! that is the only error a level may show. Any other error is reported and fails the run.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use serde::Serialize;
use tonic::transport::Channel;

use crate::maps::BenchMap;
use crate::stats::Summary;

/// What one level of load is.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Level {
    /// Concurrent clients (one connection each).
    pub clients: usize,
    /// How long the clients keep asking.
    pub duration: Duration,
    /// At most this many requests per client (a bound besides the time).
    pub max_requests_per_client: usize,
    /// What each reply carries.
    pub reply: Reply,
}

/// What a load level's replies carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum Reply {
    /// The path and every grown obstacle, in every reply.
    Full,
    /// The grown obstacles once per client, then the path only while the map's version is
    /// the one the client holds (`known_map_version`), as a client that caches them does.
    Cached,
    /// The path only (`omit_inflated_obstacles`).
    PathOnly,
}

impl Reply {
    /// The words of the report.
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Reply::Full => "full (path and grown obstacles in every reply)",
            Reply::Cached => {
                "cached (grown obstacles in each client's first reply, then known_map_version)"
            }
            Reply::PathOnly => "path only (omit_inflated_obstacles)",
        }
    }
}

/// The outcome of one level.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct LevelResult {
    pub clients: usize,
    pub seconds: f64,
    /// Answered plans (OK, outcome FOUND).
    pub ok: usize,
    /// Latency of the answered plans, from the call to the decoded reply (s).
    pub latency_s: Option<Summary>,
    /// Errors by gRPC code name (RESOURCE_EXHAUSTED is the planner shedding load).
    pub errors: BTreeMap<String, usize>,
    /// One message per error code, for the report.
    pub examples: BTreeMap<String, String>,
    /// A plan that came back OK but not FOUND, with another length, or without the grown
    /// obstacles it should carry (or with those it should leave out): a wrong answer.
    pub wrong: usize,
    /// The machine's own jitter over the level: the p99 lateness (s) of a bare thread
    /// sleeping 10 ms at a time, the control group of the latency numbers.
    pub machine_p99_s: f64,
}

impl LevelResult {
    /// Answered plans per second.
    pub(crate) fn throughput(&self) -> f64 {
        self.ok as f64 / self.seconds
    }

    /// Errors other than load shedding.
    pub(crate) fn unexpected_errors(&self) -> usize {
        self.errors
            .iter()
            .filter(|(code, _)| code.as_str() != "RESOURCE_EXHAUSTED")
            .map(|(_, n)| n)
            .sum()
    }

    pub(crate) fn shed(&self) -> usize {
        self.errors.get("RESOURCE_EXHAUSTED").copied().unwrap_or(0)
    }
}

/// The stored-map request of `map`.
fn request(map: &BenchMap, reply: Reply) -> pb::PlanRequest {
    pb::PlanRequest {
        omit_inflated_obstacles: reply == Reply::PathOnly,
        ..crate::rumbo::request(map, pb::plan_request::MapSource::MapId(map.name.clone()))
    }
}

/// Which version of the grown obstacles a caching client holds (it has decoded them; the
/// benchmark needs only their version).
#[derive(Default)]
struct ObstacleCache {
    /// The map version they belong to (0: none held).
    version: u64,
}

impl ObstacleCache {
    /// Takes in a reply to a request that sent `self.version`; false if the reply breaks the
    /// contract (obstacles left out of a reply that does not match the version held, or
    /// sent again while it does).
    fn take(&mut self, reply: &pb::PlanResponse) -> bool {
        let held = self.version != 0 && reply.map_version == self.version;
        if held {
            return reply.inflated_obstacles.is_empty();
        }
        if reply.inflated_obstacles.is_empty() {
            return false;
        }
        self.version = reply.map_version;
        true
    }
}

/// What one client saw.
#[derive(Default)]
struct ClientTally {
    latencies: Vec<f64>,
    errors: BTreeMap<String, usize>,
    examples: BTreeMap<String, String>,
    wrong: usize,
}

/// Stores `map` in the planner and plans on it once; returns the path length every reply
/// must then have.
pub(crate) async fn prepare(
    client: &mut PlannerServiceClient<Channel>,
    map: &BenchMap,
) -> Result<f64> {
    client
        .put_map(pb::PutMapRequest {
            map: Some(map.proto()),
        })
        .await
        .with_context(|| format!("{}: PutMap", map.name))?;
    let reply = client
        .plan(request(map, Reply::PathOnly))
        .await
        .with_context(|| format!("{}: Plan", map.name))?
        .into_inner();
    if reply.outcome != pb::PlanOutcome::Found as i32 {
        bail!(
            "{}: Plan outcome {} ({})",
            map.name,
            reply.outcome,
            reply.reason
        );
    }
    Ok(reply.path.context("FOUND without a path")?.length)
}

/// Runs one level against the planner at `address`; `length` is the expected path length.
///
/// The clients run on a runtime of their own with one worker thread per core, as separate
/// client programs would use every core: on the caller's single-threaded runtime, one
/// thread decodes every reply of every client, and a reply that waits for that thread
/// counts as planner latency.
pub(crate) async fn run(
    address: &str,
    map: &BenchMap,
    length: f64,
    level: Level,
) -> Result<LevelResult> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(std::thread::available_parallelism().map_or(1, |n| n.get()))
        .thread_name("bench-client")
        .enable_all()
        .build()
        .context("starting the clients' runtime")?;
    let (address, map) = (address.to_owned(), map.clone());
    let probe = SleepProbe::start(Duration::from_millis(10));
    let result = runtime
        .spawn(async move { run_level(&address, &map, length, level).await })
        .await;
    let machine_p99_s = probe.p99();
    // Dropping a runtime may block, which an async context may not.
    runtime.shutdown_background();
    let mut result = result.context("the load level panicked")??;
    result.machine_p99_s = machine_p99_s;
    Ok(result)
}

/// A bare thread sleeping `period` at a time, recording how late it wakes.
struct SleepProbe {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<Vec<f64>>,
}

impl SleepProbe {
    fn start(period: Duration) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut late = Vec::new();
            while !flag.load(std::sync::atomic::Ordering::Relaxed) {
                let t0 = Instant::now();
                std::thread::sleep(period);
                late.push(t0.elapsed().saturating_sub(period).as_secs_f64());
            }
            late
        });
        Self { stop, thread }
    }

    /// Stops the probe: the p99 of its lateness (s).
    fn p99(self) -> f64 {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let late = self.thread.join().unwrap_or_default();
        if late.is_empty() {
            return 0.0;
        }
        Summary::of(late).p99
    }
}

async fn run_level(
    address: &str,
    map: &BenchMap,
    length: f64,
    level: Level,
) -> Result<LevelResult> {
    // Connect every client first, so that the timed part is all planning.
    let mut clients = Vec::with_capacity(level.clients);
    for _ in 0..level.clients {
        let channel = rumbo_kit::client::endpoint(address)?
            .tcp_nodelay(true)
            .connect()
            .await
            .with_context(|| format!("connecting to the planner at {address}"))?;
        clients
            .push(PlannerServiceClient::new(channel).max_decoding_message_size(64 * 1024 * 1024));
    }
    let started = Instant::now();
    let deadline = tokio::time::Instant::now() + level.duration;
    let mut tasks = Vec::with_capacity(level.clients);
    for mut client in clients {
        let mut req = request(map, level.reply);
        tasks.push(tokio::spawn(async move {
            let mut tally = ClientTally::default();
            let mut cache = ObstacleCache::default();
            for _ in 0..level.max_requests_per_client {
                if tokio::time::Instant::now() >= deadline {
                    break;
                }
                if level.reply == Reply::Cached {
                    req.known_map_version = cache.version;
                }
                let t0 = Instant::now();
                match client.plan(req.clone()).await {
                    Ok(reply) => {
                        let seconds = t0.elapsed().as_secs_f64();
                        let reply = reply.into_inner();
                        let found = reply.outcome == pb::PlanOutcome::Found as i32;
                        let carried = match level.reply {
                            Reply::Full => !reply.inflated_obstacles.is_empty(),
                            Reply::Cached => cache.take(&reply),
                            Reply::PathOnly => reply.inflated_obstacles.is_empty(),
                        };
                        let same = reply
                            .path
                            .is_some_and(|p| (p.length - length).abs() <= 1e-9 * length.max(1.0));
                        if found && same && carried {
                            tally.latencies.push(seconds);
                        } else {
                            tally.wrong += 1;
                        }
                    }
                    Err(status) => {
                        let code = rumbo_kit::metrics::code_name(status.code()).to_owned();
                        *tally.errors.entry(code.clone()).or_default() += 1;
                        tally
                            .examples
                            .entry(code)
                            .or_insert_with(|| status.message().to_owned());
                        // A shed request is retried after a short pause, as a client should.
                        tokio::time::sleep(Duration::from_millis(1)).await;
                    }
                }
            }
            tally
        }));
    }
    let mut latencies = Vec::new();
    let mut errors = BTreeMap::new();
    let mut examples = BTreeMap::new();
    let mut wrong = 0;
    for task in tasks {
        let tally = task.await.context("a client task panicked")?;
        latencies.extend(tally.latencies);
        for (code, n) in tally.errors {
            *errors.entry(code).or_default() += n;
        }
        for (code, m) in tally.examples {
            examples.entry(code).or_insert(m);
        }
        wrong += tally.wrong;
    }
    let seconds = started.elapsed().as_secs_f64();
    Ok(LevelResult {
        clients: level.clients,
        seconds,
        ok: latencies.len(),
        latency_s: (!latencies.is_empty()).then(|| Summary::of(latencies)),
        errors,
        examples,
        wrong,
        machine_p99_s: 0.0,
    })
}

fn ms(s: f64) -> String {
    format!("{:.2}", s * 1e3)
}

/// The markdown table of the levels.
pub(crate) fn table(map: &BenchMap, limit: Option<usize>, results: &[LevelResult]) -> String {
    let mut out = format!(
        "Plan load on the stored map {} ({} obstacles), one connection per client{}\n\n",
        map.name,
        map.obstacles.len(),
        limit.map_or(String::new(), |l| format!(
            "; planner server.max_concurrent_requests = {l}"
        ))
    );
    out.push_str("| clients | answered | plans/s | p50 (ms) | p90 (ms) | p99 (ms) | max (ms) | RESOURCE_EXHAUSTED | other errors | wrong answers | machine: p99 lateness of a bare 10 ms sleep (ms) |\n");
    out.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in results {
        let (p50, p90, p99, max) = match &r.latency_s {
            Some(s) => {
                let mut sorted = s.samples.clone();
                sorted.sort_by(f64::total_cmp);
                let rank = ((0.9 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
                (ms(s.median), ms(sorted[rank - 1]), ms(s.p99), ms(s.max))
            }
            None => ("-".into(), "-".into(), "-".into(), "-".into()),
        };
        let other: Vec<String> = r
            .errors
            .iter()
            .filter(|(c, _)| c.as_str() != "RESOURCE_EXHAUSTED")
            .map(|(c, n)| format!("{n} {c} ({})", r.examples.get(c).map_or("", |m| m.as_str())))
            .collect();
        out.push_str(&format!(
            "| {} | {} | {:.0} | {p50} | {p90} | {p99} | {max} | {} | {} | {} | {} |\n",
            r.clients,
            r.ok,
            r.throughput(),
            r.shed(),
            if other.is_empty() {
                "0".to_owned()
            } else {
                other.join("; ")
            },
            r.wrong,
            ms(r.machine_p99_s)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(errors: &[(&str, usize)]) -> LevelResult {
        LevelResult {
            clients: 2,
            seconds: 2.0,
            ok: 10,
            latency_s: Some(Summary::of(vec![0.001, 0.002, 0.003])),
            errors: errors.iter().map(|(c, n)| (c.to_string(), *n)).collect(),
            examples: BTreeMap::new(),
            wrong: 0,
            machine_p99_s: 0.004,
        }
    }

    #[test]
    fn shedding_is_told_apart_from_other_errors() {
        let r = result(&[
            ("RESOURCE_EXHAUSTED", 4),
            ("UNAVAILABLE", 1),
            ("INTERNAL", 2),
        ]);
        assert_eq!(r.shed(), 4);
        assert_eq!(r.unexpected_errors(), 3);
        assert_eq!(r.throughput(), 5.0);
        assert_eq!(result(&[]).unexpected_errors(), 0);
    }
}
