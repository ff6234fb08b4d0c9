//! `rumbo-bench store` (issue #20): planner replicas sharing one real etcd (started here,
//! `etcd` on the PATH or `$RUMBO_ETCD`) against one planner on the file store:
//!
//! - **visibility**: a PutMap through replica k mod N, then the time until every replica's
//!   GetMap reports the new version (each polled every 0.5 ms), measured from the PutMap's
//!   start; p50 / p99 / max over `--changes` changes;
//! - **plan by id**: the same cached Plan by map id on an etcd replica and on the file
//!   store (a cache hit never touches the store);
//! - **PutMap** of a `--vertices`-vertex map (squares), etcd and files.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use tonic::transport::Channel;

use crate::rumbo::{PlannerProcess, connect};
use crate::stats::Summary;

#[derive(Debug, Clone, clap::Args)]
pub(crate) struct StoreArgs {
    /// Planner replicas on the etcd store.
    #[arg(long, default_value_t = 3)]
    replicas: usize,
    /// Map changes timed for visibility.
    #[arg(long, default_value_t = 100)]
    changes: usize,
    /// Plans by id timed on each store.
    #[arg(long, default_value_t = 500)]
    plans: usize,
    /// PutMaps of the large map timed on each store.
    #[arg(long, default_value_t = 20)]
    puts: usize,
    /// Vertices of the large map (a multiple of 4: squares).
    #[arg(long, default_value_t = 5000)]
    vertices: usize,
    /// The planner binary to start (default: rumbo-planner beside this binary).
    #[arg(long)]
    planner_bin: Option<std::path::PathBuf>,
}

fn v(x: f64, y: f64) -> common::Vec2 {
    common::Vec2 { x, y }
}

/// `squares` unit-pitch squares in rows of `columns`, with an id.
fn squares(id: &str, squares: usize, shift: f64) -> common::Map {
    let columns = (squares as f64).sqrt().ceil() as usize;
    let side = columns as f64 + 2.0;
    let obstacles = (0..squares)
        .map(|k| {
            let (x, y) = (
                (k % columns) as f64 + 1.2 + shift,
                (k / columns) as f64 + 1.2,
            );
            common::Obstacle {
                id: format!("s{k}"),
                polygon: Some(common::Polygon {
                    points: vec![v(x, y), v(x + 0.5, y), v(x + 0.5, y + 0.5), v(x, y + 0.5)],
                }),
            }
        })
        .collect();
    common::Map {
        id: id.into(),
        bounds: Some(common::Polygon {
            points: vec![v(0.0, 0.0), v(side, 0.0), v(side, side), v(0.0, side)],
        }),
        obstacles,
    }
}

async fn put(planner: &mut PlannerServiceClient<Channel>, map: common::Map) -> Result<u64> {
    Ok(planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .context("PutMap")?
        .into_inner()
        .info
        .context("PutMap without info")?
        .version)
}

async fn wait_version(
    planner: &mut PlannerServiceClient<Channel>,
    id: &str,
    want: u64,
) -> Result<()> {
    let give_up = Instant::now() + Duration::from_secs(10);
    loop {
        let got = planner
            .get_map(pb::GetMapRequest { map_id: id.into() })
            .await
            .ok()
            .and_then(|r| r.into_inner().info)
            .map(|i| i.version);
        if got.is_some_and(|v| v >= want) {
            return Ok(());
        }
        anyhow::ensure!(
            Instant::now() < give_up,
            "map {id} version {want} not seen within 10 s"
        );
        tokio::time::sleep(Duration::from_micros(500)).await;
    }
}

fn plan_request() -> pb::PlanRequest {
    pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::MapId("floor".into())),
        start: Some(v(0.5, 0.5)),
        goal: Some(v(7.0, 7.0)),
        ..Default::default()
    }
}

async fn time_plans(planner: &mut PlannerServiceClient<Channel>, n: usize) -> Result<Summary> {
    planner.plan(plan_request()).await.context("first plan")?;
    let mut samples = Vec::with_capacity(n);
    for _ in 0..n {
        let started = Instant::now();
        planner.plan(plan_request()).await.context("Plan")?;
        samples.push(started.elapsed().as_secs_f64());
    }
    Ok(Summary::of(samples))
}

async fn time_puts(
    planner: &mut PlannerServiceClient<Channel>,
    args: &StoreArgs,
) -> Result<Summary> {
    let mut samples = Vec::with_capacity(args.puts);
    for k in 0..args.puts {
        let map = squares("large", args.vertices / 4, 0.01 * (k % 2) as f64);
        let started = Instant::now();
        put(planner, map).await?;
        samples.push(started.elapsed().as_secs_f64());
    }
    Ok(Summary::of(samples))
}

fn ms(s: &Summary) -> String {
    format!(
        "p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms (n = {})",
        s.median * 1e3,
        s.p99 * 1e3,
        s.max * 1e3,
        s.n
    )
}

pub(crate) async fn run(args: StoreArgs) -> Result<()> {
    let bin = match &args.planner_bin {
        Some(b) => b.clone(),
        None => std::env::current_exe()?.with_file_name("rumbo-planner"),
    };
    let etcd = rumbo_lab::etcd::Etcd::start().await?;
    let store = format!(
        "[planner.store]\nkind = \"etcd\"\nendpoints = [\"{}\"]\nprefix = \"/bench/maps/\"\n",
        etcd.endpoint()
    );
    let mut processes = Vec::new();
    let mut replicas = Vec::new();
    for _ in 0..args.replicas.max(1) {
        let p = PlannerProcess::start(&bin, "", &store).await?;
        replicas.push(connect(&p.address).await?);
        processes.push(p);
    }
    let files = PlannerProcess::start(&bin, "", "").await?;
    let mut on_files = connect(&files.address).await?;
    eprintln!(
        "etcd at {}, {} replicas on it, one planner on files",
        etcd.endpoint(),
        replicas.len()
    );

    // Visibility of a change on every replica.
    let mut samples = Vec::with_capacity(args.changes);
    for k in 0..args.changes {
        let map = squares("room", 4, 0.01 * (k % 2) as f64);
        let started = Instant::now();
        let n = replicas.len();
        let version = put(&mut replicas[k % n], map).await?;
        let waits = replicas
            .iter()
            .map(|r| {
                let mut r = r.clone();
                async move { wait_version(&mut r, "room", version).await }
            })
            .collect::<Vec<_>>();
        futures::future::try_join_all(waits).await?;
        samples.push(started.elapsed().as_secs_f64());
    }
    let visible = Summary::of(samples);
    println!(
        "change visible on all {} replicas (from the PutMap's start): {}",
        replicas.len(),
        ms(&visible)
    );

    // Plan by id, etcd replica against files.
    let floor = squares("floor", 64, 0.0);
    put(&mut replicas[0], floor.clone()).await?;
    put(&mut on_files, floor).await?;
    let plans_etcd = time_plans(&mut replicas[0], args.plans).await?;
    let plans_files = time_plans(&mut on_files, args.plans).await?;
    println!("Plan by id, etcd replica: {}", ms(&plans_etcd));
    println!("Plan by id, file store:   {}", ms(&plans_files));

    // PutMap of the large map.
    let puts_etcd = time_puts(&mut replicas[0], &args).await?;
    let puts_files = time_puts(&mut on_files, &args).await?;
    println!(
        "PutMap of {} vertices, etcd:  {}",
        args.vertices,
        ms(&puts_etcd)
    );
    println!(
        "PutMap of {} vertices, files: {}",
        args.vertices,
        ms(&puts_files)
    );

    for p in processes {
        p.stop().await;
    }
    files.stop().await;
    Ok(())
}
