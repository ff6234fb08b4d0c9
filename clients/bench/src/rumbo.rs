//! rumbo's side of the planner benchmark: in-process (`rumbo-geometry`) and over gRPC
//! (`rumbo-planner`, started here or given by address).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use prost::Message;
use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome};
use rumbo_kit::client::{ConnectOptions, wait_serving};
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use serde::Serialize;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tonic::transport::Channel;

use crate::maps::BenchMap;
use crate::stats::Summary;

/// How many samples to take.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sampling {
    /// First plans (fresh build each): at least 3, at most `first_max`, and no more once
    /// `first_budget` has been spent.
    pub first_max: usize,
    pub first_budget: Duration,
    /// Repeated plans: `warmup` untimed, then `repeats` timed.
    pub warmup: usize,
    pub repeats: usize,
}

const FIRST_MIN: usize = 3;

/// Runs `f` at least [`FIRST_MIN`] times, at most `max` times, stopping once `budget` is spent.
fn sample_first<F: FnMut() -> Result<f64>>(
    max: usize,
    budget: Duration,
    mut f: F,
) -> Result<Vec<f64>> {
    let started = Instant::now();
    let mut out = Vec::new();
    while out.len() < FIRST_MIN || (out.len() < max && started.elapsed() < budget) {
        out.push(f()?);
    }
    Ok(out)
}

/// In-process numbers of one map.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct InProcess {
    /// Threads `ConfigSpace::build` uses (all available cores).
    pub threads: usize,
    pub nodes: usize,
    pub edges: usize,
    /// `ConfigSpace::build` alone (s).
    pub build_s: Summary,
    /// Validating the polygons + `ConfigSpace::build` + one A* plan (s).
    pub first_plan_s: Summary,
    /// A* plan on the built configuration space (s).
    pub repeated_plan_s: Summary,
    pub length: f64,
    pub waypoints: usize,
    pub expanded: usize,
}

fn found(outcome: PlanOutcome, map: &str) -> Result<(f64, usize, usize)> {
    match outcome {
        PlanOutcome::Found {
            waypoints,
            length,
            expanded,
        } => Ok((length, waypoints.len(), expanded)),
        PlanOutcome::NoPath { reason } => bail!("{map}: rumbo found no path: {reason}"),
    }
}

/// Measures `map` in this process.
pub(crate) fn in_process(map: &BenchMap, sampling: &Sampling) -> Result<InProcess> {
    let footprint = Footprint::point();
    let (start, goal) = (map.start(), map.goal());
    let mut builds = Vec::new();
    let first = sample_first(sampling.first_max, sampling.first_budget, || {
        let t0 = Instant::now();
        let workspace = map.workspace()?;
        let t1 = Instant::now();
        let space = ConfigSpace::build(&workspace, &footprint)
            .with_context(|| format!("{}: build", map.name))?;
        let t2 = Instant::now();
        let outcome = space
            .plan(start, goal, Algorithm::AStar)
            .with_context(|| format!("{}: plan", map.name))?;
        let t3 = Instant::now();
        std::hint::black_box(outcome);
        builds.push((t2 - t1).as_secs_f64());
        Ok((t3 - t0).as_secs_f64())
    })?;
    let space = ConfigSpace::build(&map.workspace()?, &footprint)?;
    let stats = space.stats();
    let plan = || {
        space
            .plan(start, goal, Algorithm::AStar)
            .with_context(|| format!("{}: plan", map.name))
    };
    let (length, waypoints, expanded) = found(plan()?, &map.name)?;
    for _ in 0..sampling.warmup {
        std::hint::black_box(plan()?);
    }
    let mut repeated = Vec::with_capacity(sampling.repeats);
    for _ in 0..sampling.repeats {
        let t0 = Instant::now();
        let outcome = plan()?;
        repeated.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(outcome);
    }
    Ok(InProcess {
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        nodes: stats.nodes,
        edges: stats.edges,
        build_s: Summary::of(builds),
        first_plan_s: Summary::of(first),
        repeated_plan_s: Summary::of(repeated),
        length,
        waypoints,
        expanded,
    })
}

/// Numbers of one map over gRPC. Times are measured by the client, from the call to the
/// decoded reply (encoding, loopback transport and decoding included).
#[derive(Debug, Clone, Serialize)]
pub(crate) struct OverGrpc {
    pub nodes: u32,
    pub edges: u32,
    /// Plan with the inline map the planner has not seen (validate, build, search): each
    /// sample sends it under another id, so that its content, and so its cache key, is new
    /// (s).
    pub first_plan_s: Summary,
    /// Plan with the same inline map again: a cache hit by content (s).
    pub repeated_inline_plan_s: Summary,
    /// The server's own `stats.build_time` and `stats.search_time` of those plans (s).
    pub first_server_build_s: Summary,
    pub first_server_search_s: Summary,
    /// Plan on the stored map id, after PutMap and warm-up (s).
    pub repeated_plan_s: Summary,
    /// The same with `omit_inflated_obstacles` (the path only) (s).
    pub repeated_path_only_s: Summary,
    /// The server's `stats.search_time` of those plans (s).
    pub repeated_server_search_s: Summary,
    /// Whether every timed repeated plan was a cache hit.
    pub repeated_all_cache_hits: bool,
    /// PutMap of the map (s).
    pub put_map_s: f64,
    /// Encoded size of a repeated plan's PlanResponse (bytes; the grown obstacles are most of it).
    pub response_bytes: usize,
    /// prost encode + decode of that PlanResponse in this process (s): the part of a
    /// round trip that is message size, not planning.
    pub response_codec_s: Summary,
    pub length: f64,
    pub length_stored: f64,
    pub waypoints: usize,
}

/// A planner process started by the benchmark; killed (by its own handle) on drop.
pub(crate) struct PlannerProcess {
    child: Child,
    pub address: String,
    pub stderr_path: PathBuf,
    _dir: tempfile::TempDir,
}

impl PlannerProcess {
    /// Starts `binary --listen 127.0.0.1:0 --config <tmp>` with `[planner] data_dir` in a
    /// fresh temporary folder, `server_toml` as the `[server]` table and `tables` after
    /// the `[planner]` table (e.g. `[planner.store]`), and reads the address from its
    /// `listening on ADDR` line.
    pub(crate) async fn start(
        binary: &Path,
        server_toml: &str,
        tables: &str,
    ) -> Result<PlannerProcess> {
        let dir = tempfile::tempdir().context("temporary folder for the planner")?;
        let data = dir.path().join("maps");
        let config = dir.path().join("planner.toml");
        let data_str = data.to_str().context("temporary folder is not UTF-8")?;
        std::fs::write(
            &config,
            format!(
                "[server]\n{server_toml}\n[auth]\nmode = \"off\"\n[planner]\ndata_dir = {}\n{tables}",
                toml_string(data_str)
            ),
        )?;
        let stderr_path = dir.path().join("planner.stderr");
        let stderr = std::fs::File::create(&stderr_path)?;
        let mut child = Command::new(binary)
            .arg("--listen")
            .arg("127.0.0.1:0")
            .arg("--config")
            .arg(&config)
            .arg("--log-level")
            .arg("warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .kill_on_drop(true)
            .spawn()
            .with_context(|| {
                format!(
                    "starting {} (build it with `cargo build --release -p rumbo-planner`)",
                    binary.display()
                )
            })?;
        let stdout = child.stdout.take().context("planner stdout")?;
        let mut lines = BufReader::new(stdout).lines();
        let address = tokio::time::timeout(Duration::from_secs(30), async {
            while let Some(line) = lines.next_line().await? {
                if let Some(addr) = line.strip_prefix("listening on ") {
                    return Ok::<_, std::io::Error>(Some(addr.trim().to_owned()));
                }
            }
            Ok(None)
        })
        .await
        .context("the planner did not print `listening on ADDR` within 30 s")??;
        let Some(address) = address else {
            let log = std::fs::read_to_string(&stderr_path).unwrap_or_default();
            bail!("the planner exited before listening:\n{log}");
        };
        // Keep draining stdout so the planner never blocks on a full pipe.
        tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
        Ok(PlannerProcess {
            child,
            address,
            stderr_path,
            _dir: dir,
        })
    }

    /// The planner's peak resident memory so far (bytes; `VmHWM` of /proc), if readable.
    pub(crate) fn peak_rss_bytes(&self) -> Option<u64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()?)).ok()?;
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    }

    /// Stops the planner (SIGKILL to our own child) and waits for it.
    pub(crate) async fn stop(mut self) {
        let _ = self.child.kill().await;
    }
}

fn toml_string(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises") // a JSON string is a valid TOML basic string
}

/// One RPC round trip to the planner at `address`: 200 health checks from one client, after
/// 20 untimed (s).
pub(crate) async fn round_trip(address: &str) -> Result<Summary> {
    let mut health = tonic_health::pb::health_client::HealthClient::new(serving(address).await?);
    let mut samples = Vec::with_capacity(200);
    for k in 0..220 {
        let t0 = Instant::now();
        health
            .check(tonic_health::pb::HealthCheckRequest::default())
            .await
            .context("health check")?;
        if k >= 20 {
            samples.push(t0.elapsed().as_secs_f64());
        }
    }
    Ok(Summary::of(samples))
}

/// A channel to the planner at `address` once it reports SERVING (30 s at most).
async fn serving(address: &str) -> Result<Channel> {
    let options = ConnectOptions {
        deadline: Duration::from_secs(30),
        ..ConnectOptions::default()
    };
    wait_serving(address, "", &options)
        .await
        .context("connecting to the planner")
}

/// Connects to the planner at `address` once it reports SERVING.
pub(crate) async fn connect(address: &str) -> Result<PlannerServiceClient<Channel>> {
    Ok(PlannerServiceClient::new(serving(address).await?)
        .max_decoding_message_size(64 * 1024 * 1024)
        .max_encoding_message_size(64 * 1024 * 1024))
}

/// The A* Plan request of `map` from its start to its goal.
pub(crate) fn request(map: &BenchMap, source: pb::plan_request::MapSource) -> pb::PlanRequest {
    pb::PlanRequest {
        map_source: Some(source),
        start: Some(map.proto_start()),
        goal: Some(map.proto_goal()),
        footprint: None,
        algorithm: pb::Algorithm::AStar as i32,
        include_graph: false,
        omit_inflated_obstacles: false,
        known_map_version: 0,
    }
}

/// One timed `Plan` answer (FOUND).
pub(crate) struct Reply {
    pub seconds: f64,
    pub length: f64,
    pub waypoints: usize,
    pub stats: pb::PlanStats,
}

/// Sends `req` and times it to the answer; anything but FOUND is an error naming `map`.
pub(crate) async fn timed_plan(
    client: &mut PlannerServiceClient<Channel>,
    req: pb::PlanRequest,
    map: &str,
) -> Result<Reply> {
    let t0 = Instant::now();
    let reply = client
        .plan(req)
        .await
        .with_context(|| format!("{map}: Plan"))?
        .into_inner();
    let seconds = t0.elapsed().as_secs_f64();
    if reply.outcome != pb::PlanOutcome::Found as i32 {
        bail!("{map}: Plan outcome {} ({})", reply.outcome, reply.reason);
    }
    let path = reply.path.context("Plan: FOUND without a path")?;
    Ok(Reply {
        seconds,
        length: path.length,
        waypoints: path.waypoints.len(),
        stats: reply.stats.context("Plan: no stats")?,
    })
}

/// `map` under another id (the same geometry, another content digest).
pub(crate) fn pb_map_named(
    map: &rumbo_proto::common::v1::Map,
    id: String,
) -> rumbo_proto::common::v1::Map {
    rumbo_proto::common::v1::Map { id, ..map.clone() }
}

/// Measures `map` over gRPC.
pub(crate) async fn over_grpc(
    client: &mut PlannerServiceClient<Channel>,
    map: &BenchMap,
    sampling: &Sampling,
) -> Result<OverGrpc> {
    let proto = map.proto();
    // One untimed inline plan first (connection and server first-call costs).
    timed_plan(
        client,
        request(map, pb::plan_request::MapSource::Map(proto.clone())),
        &map.name,
    )
    .await?;
    let started = Instant::now();
    let mut first = Vec::new();
    while first.len() < FIRST_MIN
        || (first.len() < sampling.first_max && started.elapsed() < sampling.first_budget)
    {
        let unseen = pb::plan_request::MapSource::Map(pb_map_named(
            &proto,
            format!("{}-first-{}", map.name, first.len()),
        ));
        first.push(timed_plan(client, request(map, unseen), &map.name).await?);
    }
    // Seen once more (the first plans above may have pushed it out of the inline LRU).
    let again = request(map, pb::plan_request::MapSource::Map(proto.clone()));
    timed_plan(client, again, &map.name).await?;
    let mut repeated_inline = Vec::with_capacity(sampling.repeats);
    for _ in 0..sampling.repeats {
        let again = request(map, pb::plan_request::MapSource::Map(proto.clone()));
        repeated_inline.push(timed_plan(client, again, &map.name).await?);
    }
    if let Some(miss) = repeated_inline.iter().find(|r| !r.stats.cache_hit) {
        bail!(
            "{}: a repeated inline plan missed the cache ({:?})",
            map.name,
            miss.stats
        );
    }
    if let Some(hit) = first.iter().find(|r| r.stats.cache_hit) {
        bail!(
            "{}: an inline-map plan reported a cache hit ({:?})",
            map.name,
            hit.stats
        );
    }
    let t0 = Instant::now();
    client
        .put_map(pb::PutMapRequest {
            map: Some(proto.clone()),
        })
        .await
        .with_context(|| format!("{}: PutMap", map.name))?;
    let put_map_s = t0.elapsed().as_secs_f64();
    let stored = || request(map, pb::plan_request::MapSource::MapId(map.name.clone()));
    let mut length_stored = f64::NAN;
    for _ in 0..sampling.warmup.max(1) {
        length_stored = timed_plan(client, stored(), &map.name).await?.length;
    }
    let mut repeated = Vec::with_capacity(sampling.repeats);
    for _ in 0..sampling.repeats {
        repeated.push(timed_plan(client, stored(), &map.name).await?);
    }
    // The same, asking for the path only (no grown obstacles in the reply).
    let path_only = || pb::PlanRequest {
        omit_inflated_obstacles: true,
        ..stored()
    };
    let mut repeated_path_only = Vec::with_capacity(sampling.repeats);
    for _ in 0..sampling.repeats {
        repeated_path_only.push(timed_plan(client, path_only(), &map.name).await?);
    }
    let response = client
        .plan(stored())
        .await
        .with_context(|| format!("{}: Plan", map.name))?
        .into_inner();
    let response_bytes = response.encoded_len();
    let mut codec = Vec::new();
    for _ in 0..50 {
        let t0 = Instant::now();
        let bytes = response.encode_to_vec();
        let back = pb::PlanResponse::decode(bytes.as_slice()).context("decoding a PlanResponse")?;
        codec.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(back);
    }
    let summary = |rs: &[Reply], f: fn(&Reply) -> f64| Summary::of(rs.iter().map(f).collect());
    Ok(OverGrpc {
        nodes: first[0].stats.nodes,
        edges: first[0].stats.edges,
        first_plan_s: summary(&first, |r| r.seconds),
        repeated_inline_plan_s: summary(&repeated_inline, |r| r.seconds),
        first_server_build_s: summary(&first, |r| r.stats.build_time),
        first_server_search_s: summary(&first, |r| r.stats.search_time),
        repeated_plan_s: summary(&repeated, |r| r.seconds),
        repeated_path_only_s: summary(&repeated_path_only, |r| r.seconds),
        repeated_server_search_s: summary(&repeated, |r| r.stats.search_time),
        repeated_all_cache_hits: repeated.iter().all(|r| r.stats.cache_hit),
        put_map_s,
        response_bytes,
        response_codec_s: Summary::of(codec),
        length: first[0].length,
        length_stored,
        waypoints: first[0].waypoints,
    })
}
