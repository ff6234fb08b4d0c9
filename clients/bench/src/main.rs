//! `rumbo-bench`: benchmarks of rumbo. `rumbo-bench planner` is the planner benchmark of
//! issue #3: for every map of `scenarios/maps/` it measures rumbo's first plan (build +
//! search) and repeated plan, in-process and over gRPC, and the Python peers
//! (extremitypathfinder 2.7.2 and pyvisgraph 0.2.1) in the same run, and prints a markdown
//! table. See `scripts/bench-planner.sh`. `rumbo-bench load` is the load benchmark of
//! issue #9: N concurrent Plan clients on a stored map for a bounded time. `rumbo-bench
//! missions` runs Navigate missions in generated rooms (issue #18).

mod load;
mod maps;
mod mesh;
mod missions;
mod peers;
mod polyanya_peer;
mod report;
mod rumbo;
mod stats;
mod store;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

rumbo_kit::global_allocator!();
use serde::Serialize;

use crate::peers::{LIBS, PeerResult, PeerRunner, published, published_length};
use crate::report::MapResult;
use crate::rumbo::{PlannerProcess, Sampling};

const CRATE_DIR: &str = env!("CARGO_MANIFEST_DIR");

#[derive(Debug, Parser)]
#[command(
    name = "rumbo-bench",
    about = "Benchmarks of rumbo against peer libraries."
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// The planner benchmark (issue #3): rumbo in-process and over gRPC vs the Python peers.
    Planner(PlannerArgs),
    /// Concurrent Plan clients on a stored map (issue #9): throughput, latency
    /// percentiles and errors by code, per number of clients.
    Load(LoadArgs),
    /// Navigate missions in generated rooms (issue #18): arrivals, collisions, deviations,
    /// the largest commands and the time to goal.
    Missions(missions::MissionsArgs),
    /// The planner's default search (the navigation mesh) over gRPC against Polyanya in
    /// process (issue #21): first and repeated plans, lengths, peak memory.
    Mesh(mesh::MeshArgs),
    /// Planner replicas sharing one etcd map store (issue #20): how soon every replica
    /// sees a change, Plan-by-id latency against the file store, PutMap time.
    Store(store::StoreArgs),
}

#[derive(Debug, Clone, clap::Args)]
struct LoadArgs {
    /// Folder of map JSON files.
    #[arg(long, default_value_os_t = Path::new(CRATE_DIR).join("../../scenarios/maps"))]
    maps: PathBuf,
    /// The map to plan on (stored first with PutMap).
    #[arg(long, default_value = "random_200")]
    map: String,
    /// Numbers of concurrent clients, one level each (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,8,64,128")]
    clients: Vec<usize>,
    /// Seconds per level.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// At most this many requests per client and level.
    #[arg(long, default_value_t = 1_000_000)]
    max_requests: usize,
    /// What each reply carries.
    #[arg(long, value_enum, default_value = "full")]
    reply: load::Reply,
    /// Address of a running planner; by default one is started from --planner-bin.
    #[arg(long, value_name = "ADDR")]
    planner: Option<String>,
    /// The planner binary to start (default: rumbo-planner beside this binary).
    #[arg(long)]
    planner_bin: Option<PathBuf>,
    /// `server.max_concurrent_requests` of the planner started here: more concurrent
    /// requests are answered RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = 64)]
    max_concurrent: usize,
    /// Write every raw number to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Which maps the Python peers are measured on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
enum Peers {
    /// No peers (rumbo only; the published peer numbers are still shown).
    None,
    /// Maps with at most 2000 vertices (all but random_1000).
    Small,
    /// Every map (random_1000 needs --peer-cap of about 500 s to finish).
    All,
}

const SMALL_VERTICES: usize = 2000;

#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(args_override_self = true)]
struct PlannerArgs {
    /// Folder of map JSON files.
    #[arg(long, default_value_os_t = Path::new(CRATE_DIR).join("../../scenarios/maps"))]
    maps: PathBuf,
    /// Only these maps (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Address of a running planner; by default one is started from --planner-bin.
    #[arg(long, value_name = "ADDR")]
    planner: Option<String>,
    /// The planner binary to start (default: rumbo-planner beside this binary).
    #[arg(long)]
    planner_bin: Option<PathBuf>,
    /// Which maps the peers run on.
    #[arg(long, value_enum, default_value_t = Peers::All)]
    peers: Peers,
    /// Skip Polyanya (measured in process on every map otherwise).
    #[arg(long)]
    no_polyanya: bool,
    /// Seconds one peer build + query may take; past it the peer is recorded as "> cap".
    #[arg(long, default_value_t = 60.0)]
    peer_cap: f64,
    /// Most samples per peer (more than one only while a sample takes under 10 s).
    #[arg(long, default_value_t = 3)]
    peer_samples: usize,
    /// Python interpreter with pyvisgraph 0.2.1 and extremitypathfinder 2.7.2
    /// (`bash scripts/oracle-venv.sh` prints it).
    #[arg(long, default_value_os_t = Path::new(CRATE_DIR).join("../../target/oracle-venv/bin/python"))]
    python: PathBuf,
    /// The peer worker script.
    #[arg(long, default_value_os_t = Path::new(CRATE_DIR).join("peers/peer_plan.py"))]
    peer_script: PathBuf,
    /// Most first plans (fresh builds) per map and mode; at least 3 are always taken.
    #[arg(long, default_value_t = 21)]
    first_max: usize,
    /// Stop taking first plans of a map once this many seconds are spent (after 3).
    #[arg(long, default_value_t = 3.0)]
    first_budget: f64,
    /// Untimed repeated plans before the timed ones.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// Timed repeated plans per map and mode.
    #[arg(long, default_value_t = 200)]
    repeats: usize,
    /// Write every raw number to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Serialize)]
struct Document<'a> {
    args: &'a PlannerArgs,
    cores: usize,
    loadavg_start: String,
    loadavg_end: String,
    planner_address: String,
    maps: &'a [MapResult],
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

/// The planner at `address`, or one started from `bin` (default: rumbo-planner beside
/// this binary) with `server_toml` as its `[server]` table.
async fn planner_at(
    address: Option<&str>,
    bin: Option<&Path>,
    server_toml: &str,
) -> Result<(Option<PlannerProcess>, String)> {
    if let Some(address) = address {
        return Ok((None, address.to_owned()));
    }
    let bin = match bin {
        Some(b) => b.to_owned(),
        None => std::env::current_exe()?.with_file_name("rumbo-planner"),
    };
    let p = PlannerProcess::start(&bin, server_toml, "").await?;
    eprintln!(
        "started {} at {} (log: {})",
        bin.display(),
        p.address,
        p.stderr_path.display()
    );
    let address = p.address.clone();
    Ok((Some(p), address))
}

async fn planner(args: PlannerArgs) -> Result<()> {
    let maps = maps::discover(&args.maps, &args.only)?;
    let sampling = Sampling {
        first_max: args.first_max,
        first_budget: Duration::from_secs_f64(args.first_budget),
        warmup: args.warmup,
        repeats: args.repeats.max(1),
    };
    let runner = PeerRunner {
        python: args.python.clone(),
        script: args.peer_script.clone(),
        warmup_map: args.maps.join("thesis.json"),
        cap: args.peer_cap,
        samples: args.peer_samples.max(1),
    };
    if args.peers != Peers::None {
        anyhow::ensure!(
            runner.python.exists(),
            "no Python at {} (run `bash scripts/oracle-venv.sh`, or pass --python, or --peers none)",
            runner.python.display()
        );
        anyhow::ensure!(
            runner.warmup_map.exists(),
            "the peers' warm-up map {} is missing",
            runner.warmup_map.display()
        );
    }
    let loadavg_start = loadavg();
    let (process, address) =
        planner_at(args.planner.as_deref(), args.planner_bin.as_deref(), "").await?;
    let mut client = rumbo::connect(&address).await?;
    let mut results = Vec::new();
    for map in &maps {
        eprintln!(
            "{}: {} obstacles, {} vertices",
            map.name,
            map.obstacles.len(),
            map.vertices()
        );
        let in_process = rumbo::in_process(map, &sampling)?;
        eprintln!(
            "  in-process: first plan {}, repeated {}",
            report::secs(in_process.first_plan_s.median),
            report::secs(in_process.repeated_plan_s.median)
        );
        let grpc = rumbo::over_grpc(&mut client, map, &sampling).await?;
        eprintln!(
            "  gRPC: first plan {}, repeated {} / p99 {}",
            report::secs(grpc.first_plan_s.median),
            report::secs(grpc.repeated_plan_s.median),
            report::secs(grpc.repeated_plan_s.p99)
        );
        let polyanya = if args.no_polyanya {
            None
        } else {
            let p = polyanya_peer::run(
                map,
                0.0,
                args.first_max,
                Duration::from_secs_f64(args.first_budget),
                args.repeats.max(1),
            )?;
            eprintln!(
                "  polyanya: first path {}, repeated {}, length {:.6}",
                report::secs(p.first_plan_s.median),
                report::secs(p.repeated_plan_s.median),
                p.length
            );
            anyhow::ensure!(
                stats::rel_diff(grpc.length, p.length) <= polyanya_peer::F32_LENGTH_TOL,
                "{}: polyanya's length {} differs from rumbo's {}",
                map.name,
                p.length,
                grpc.length
            );
            Some(p)
        };
        let run_peers = match args.peers {
            Peers::None => false,
            Peers::Small => map.vertices() <= SMALL_VERTICES,
            Peers::All => true,
        };
        let mut peer_results = Vec::new();
        for lib in LIBS {
            let r = if run_peers {
                runner
                    .run(lib, map)
                    .await
                    .with_context(|| format!("{}: running {lib}", map.name))?
            } else {
                PeerResult::skipped(lib, "--peers")
            };
            eprintln!(
                "  {lib}: {} {} (wall {})",
                r.status,
                r.total_s.map_or("-".into(), report::secs),
                r.wall_s.map_or("-".into(), report::secs)
            );
            peer_results.push(r);
        }
        results.push(MapResult {
            map: map.name.clone(),
            obstacles: map.obstacles.len(),
            vertices: map.vertices(),
            in_process,
            grpc,
            peers: peer_results,
            published: LIBS
                .iter()
                .filter_map(|&l| Some((l.to_owned(), published(l, &map.name)?)))
                .collect(),
            published_length: published_length(&map.name),
            polyanya,
        });
    }
    let rtt_s = rumbo::round_trip(&address).await?.median;
    if let Some(p) = process {
        p.stop().await;
    }
    let loadavg_end = loadavg();
    println!("{}", report::table(&results));
    println!("{}", report::polyanya_table(&results, rtt_s));
    println!("{}", report::details(&results));
    println!("{}", report::targets(&results));
    println!(
        "{} cores; load average at start {loadavg_start}, at end {loadavg_end} (other builds share the machine).",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    if let Some(path) = &args.json {
        let doc = Document {
            args: &args,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            loadavg_start,
            loadavg_end,
            planner_address: address,
            maps: &results,
        };
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("raw numbers: {}", path.display());
    }
    Ok(())
}

async fn load(args: LoadArgs) -> Result<()> {
    anyhow::ensure!(
        args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0,
        "--seconds {}: must be in (0, 3600]",
        args.seconds
    );
    anyhow::ensure!(
        !args.clients.is_empty() && args.clients.iter().all(|&n| (1..=4096).contains(&n)),
        "--clients {:?}: each must be from 1 to 4096",
        args.clients
    );
    let map = maps::discover(&args.maps, std::slice::from_ref(&args.map))?
        .into_iter()
        .next()
        .with_context(|| format!("no map {:?} in {}", args.map, args.maps.display()))?;
    let (process, address) = planner_at(
        args.planner.as_deref(),
        args.planner_bin.as_deref(),
        &format!("max_concurrent_requests = {}", args.max_concurrent),
    )
    .await?;
    let limit = process.is_some().then_some(args.max_concurrent);
    let mut client = rumbo::connect(&address).await?;
    let length = load::prepare(&mut client, &map).await?;
    let loadavg_start = loadavg();
    let mut results = Vec::new();
    for &clients in &args.clients {
        let level = load::Level {
            clients,
            duration: Duration::from_secs_f64(args.seconds),
            max_requests_per_client: args.max_requests,
            reply: args.reply,
        };
        let r = load::run(&address, &map, length, level).await?;
        eprintln!(
            "  {clients} clients: {} plans in {:.1} s, {} shed, {} other errors",
            r.ok,
            r.seconds,
            r.shed(),
            r.unexpected_errors()
        );
        results.push(r);
    }
    if let Some(p) = process {
        p.stop().await;
    }
    println!("{}", load::table(&map, limit, &results));
    println!(
        "{} cores; load average at start {loadavg_start}, at end {}; reply: {}.",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        loadavg(),
        args.reply.describe()
    );
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&results)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("raw numbers: {}", path.display());
    }
    let unexpected: usize = results
        .iter()
        .map(|r| r.unexpected_errors() + r.wrong)
        .sum();
    anyhow::ensure!(
        unexpected == 0,
        "{unexpected} requests failed with an error other than RESOURCE_EXHAUSTED or gave a wrong path"
    );
    Ok(())
}

#[tokio::main(flavor = "current_thread")]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Planner(args) => planner(args).await,
        Cmd::Load(args) => load(args).await,
        Cmd::Missions(args) => missions::run(args).await,
        Cmd::Store(args) => store::run(args).await,
        Cmd::Mesh(args) => mesh::run(args).await,
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("rumbo-bench: {err:#}");
            ExitCode::FAILURE
        }
    }
}
