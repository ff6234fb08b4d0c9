//! `rumbo-bench mesh` (issue #21): the planner's default search (the navigation mesh) over
//! gRPC against Polyanya in process, on the same polygons, for a point robot and a disc.
//!
//! Per map and footprint, a planner process of its own (so that its peak memory is the
//! map's): the first plan with the map sent inline (a new map id each sample, so a new
//! content digest and no cache), a repeated identical inline plan (the content cache), a
//! repeated plan on the map stored by id; Polyanya's triangulation + mesh + bake + first
//! path and its repeated path; one RPC round trip (a health check). Every mesh length is
//! checked against the visibility graph's A* in process where the graph is small enough, and
//! a point robot's against Polyanya's to f32 precision. docs/benchmarks.md, "The mesh
//! against Polyanya".

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail, ensure};
use prost::Message;
use rumbo_geometry::rooms::{Rng, RoomSpec, room, square_grid};
use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, FreeSpace, PlanOutcome, WorkspaceMap};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use serde::Serialize;

use crate::maps::BenchMap;
use crate::polyanya_peer::{self, F32_LENGTH_TOL};
use crate::report::secs;
use crate::rumbo::{self, PlannerProcess, pb_map_named, timed_plan};
use crate::stats::{Summary, rel_diff};

/// `rumbo-bench mesh` arguments.
#[derive(Debug, Clone, clap::Args, Serialize)]
pub(crate) struct MeshArgs {
    /// Maps: a file name in --maps without `.json` (`random_1000`), `grid:N` (an N × N
    /// lattice of 0.4 m squares, 4N² vertices), `floor:N:SEED` (N × N cells of boxes of
    /// random size and offset, every other row shifted half a cell) or `room:K:SEED` (a
    /// room of K random convex obstacles and a wall with a doorway).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "random_200,random_1000,grid:60,grid:90,floor:60:1,floor:90:2,room:300:3"
    )]
    only: Vec<String>,
    /// Folder of the map files.
    #[arg(long, default_value_os_t = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps"))]
    maps: PathBuf,
    /// Disc radii (m) of the footprints; 0 is a point robot.
    #[arg(long, value_delimiter = ',', default_value = "0,0.18")]
    radii: Vec<f64>,
    /// The planner binary (default: rumbo-planner beside this binary).
    #[arg(long)]
    planner_bin: Option<PathBuf>,
    /// Most first plans per map and footprint (at least 3).
    #[arg(long, default_value_t = 11)]
    first_max: usize,
    /// Stop taking first plans once this many seconds are spent (after 3).
    #[arg(long, default_value_t = 5.0)]
    first_budget: f64,
    /// Timed repeated plans per mode.
    #[arg(long, default_value_t = 100)]
    repeats: usize,
    /// Check lengths against the visibility graph where it has at most this many grown
    /// vertices (its build is O(n²)).
    #[arg(long, default_value_t = 6000)]
    graph_check_max: usize,
    /// Write every raw number to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One map and footprint's numbers.
#[derive(Debug, Serialize)]
struct Row {
    map: String,
    vertices: usize,
    radius: f64,
    first_grpc_s: Summary,
    grow_s: Summary,
    mesh_s: Summary,
    repeated_inline_s: Summary,
    repeated_inline_path_only_s: Summary,
    /// The client's share of a repeated inline plan: encoding the request and decoding
    /// the answer (s).
    client_codec_s: f64,
    request_bytes: usize,
    response_bytes: usize,
    repeated_stored_s: Summary,
    polyanya_first_s: Summary,
    polyanya_repeated_s: Summary,
    rtt_s: f64,
    length: f64,
    polyanya_length: f64,
    graph_length: Option<f64>,
    mesh_vertices: u32,
    mesh_triangles: u32,
    expanded: u32,
    /// The planner's peak resident memory after its first plan on the map (a fresh
    /// process: one inline plan, its space cached).
    first_plan_peak_rss_bytes: Option<u64>,
    /// Its peak after the whole run (several spaces of the map in the inline cache, the
    /// stored map's, the encoded answers).
    peak_rss_bytes: Option<u64>,
}

/// Runs the benchmark and prints its table.
pub(crate) async fn run(args: MeshArgs) -> Result<()> {
    let bin = match &args.planner_bin {
        Some(b) => b.clone(),
        None => std::env::current_exe()?.with_file_name("rumbo-planner"),
    };
    let mut rows = Vec::new();
    for spec in &args.only {
        let map = load(spec, &args.maps)?;
        for &radius in &args.radii {
            let row = measure(&map, radius, &bin, &args)
                .await
                .with_context(|| format!("{} with a disc of {radius} m", map.name))?;
            eprintln!("{}", row_line(&row));
            eprintln!(
                "  repeated inline, path only {}; the client's encoding and decoding {} ({} + {} bytes)",
                secs(row.repeated_inline_path_only_s.median),
                secs(row.client_codec_s),
                row.request_bytes,
                row.response_bytes
            );
            rows.push(row);
        }
    }
    println!("{}", table(&rows));
    println!(
        "{} cores; load average {}",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("raw numbers: {}", path.display());
    }
    Ok(())
}

fn mb(bytes: u64) -> String {
    format!("{:.0} MB", bytes as f64 / 1e6)
}

async fn measure(map: &BenchMap, radius: f64, bin: &Path, args: &MeshArgs) -> Result<Row> {
    let footprint = (radius > 0.0).then_some(common::Footprint {
        shape: Some(common::footprint::Shape::Radius(radius)),
        margin: 0.0,
    });
    let request = |source| pb::PlanRequest {
        map_source: Some(source),
        start: Some(map.proto_start()),
        goal: Some(map.proto_goal()),
        footprint: footprint.clone(),
        ..Default::default()
    };
    let proto = map.proto();
    let first_plan_peak_rss_bytes = {
        let process = PlannerProcess::start(bin, "", "").await?;
        let mut client = rumbo::connect(&process.address).await?;
        let source = pb::plan_request::MapSource::Map(proto.clone());
        timed_plan(&mut client, request(source), &map.name).await?;
        let peak = process.peak_rss_bytes();
        process.stop().await;
        peak
    };
    let process = PlannerProcess::start(bin, "", "").await?;
    let mut client = rumbo::connect(&process.address).await?;
    // Untimed: the connection's and the server's first-call costs (its allocator's first
    // growth among them), with the map under an id of its own, as Polyanya's samples all
    // run in one warm process.
    let warm = pb::plan_request::MapSource::Map(pb_map_named(&proto, "warm-up".into()));
    timed_plan(&mut client, request(warm), &map.name).await?;
    let started = Instant::now();
    let mut first = Vec::new();
    while first.len() < 3
        || (first.len() < args.first_max
            && started.elapsed() < Duration::from_secs_f64(args.first_budget))
    {
        let unseen = pb_map_named(&proto, format!("{}-{}", map.name, first.len()));
        let reply = timed_plan(
            &mut client,
            request(pb::plan_request::MapSource::Map(unseen)),
            &map.name,
        )
        .await?;
        ensure!(!reply.stats.cache_hit, "a new inline map hit the cache");
        ensure!(
            reply.stats.algorithm() == pb::Algorithm::Mesh,
            "the default search was {:?}",
            reply.stats.algorithm()
        );
        first.push(reply);
    }
    let inline = || request(pb::plan_request::MapSource::Map(proto.clone()));
    timed_plan(&mut client, inline(), &map.name).await?;
    let mut repeated_inline = Vec::new();
    for _ in 0..args.repeats {
        let reply = timed_plan(&mut client, inline(), &map.name).await?;
        ensure!(
            reply.stats.cache_hit,
            "a repeated inline plan missed the cache"
        );
        repeated_inline.push(reply.seconds);
    }
    let mut repeated_inline_path_only = Vec::new();
    for _ in 0..args.repeats {
        let mut r = inline();
        r.omit_inflated_obstacles = true;
        repeated_inline_path_only.push(timed_plan(&mut client, r, &map.name).await?.seconds);
    }
    let response = client.plan(inline()).await?.into_inner();
    let (request_bytes, response_bytes) = (inline().encoded_len(), response.encoded_len());
    let codec = Instant::now();
    for _ in 0..20 {
        std::hint::black_box(inline().encode_to_vec());
        let bytes = response.encode_to_vec();
        std::hint::black_box(pb::PlanResponse::decode(bytes.as_slice())?);
    }
    // Encoding the answer again stands in for the server's send; only decoding counts.
    let encode_back = Instant::now();
    for _ in 0..20 {
        std::hint::black_box(response.encode_to_vec());
    }
    let client_codec_s =
        (codec.elapsed().as_secs_f64() - encode_back.elapsed().as_secs_f64()) / 20.0;
    client
        .put_map(pb::PutMapRequest {
            map: Some(proto.clone()),
        })
        .await
        .context("PutMap")?;
    let stored = || {
        let mut r = request(pb::plan_request::MapSource::MapId(map.name.clone()));
        r.omit_inflated_obstacles = true;
        r
    };
    timed_plan(&mut client, stored(), &map.name).await?;
    let mut repeated_stored = Vec::new();
    for _ in 0..args.repeats {
        repeated_stored.push(timed_plan(&mut client, stored(), &map.name).await?.seconds);
    }
    let rtt_s = rumbo::round_trip(&process.address).await?.median;
    let peak_rss_bytes = process.peak_rss_bytes();
    process.stop().await;

    let length = first[0].length;
    ensure!(
        first.iter().all(|r| r.length == length),
        "first plans disagree on the length"
    );
    let graph_length = graph_length(map, radius, args.graph_check_max)?;
    if let Some(g) = graph_length {
        ensure!(
            rel_diff(length, g) <= 1e-9,
            "mesh length {length} but the visibility graph's {g}"
        );
    }
    let poly = polyanya_peer::run(
        map,
        radius,
        args.first_max,
        Duration::from_secs_f64(args.first_budget),
        args.repeats,
    )?;
    if radius == 0.0 {
        ensure!(
            rel_diff(length, poly.length) <= F32_LENGTH_TOL,
            "mesh length {length} but Polyanya's {}",
            poly.length
        );
    }
    let seconds = |f: fn(&rumbo::Reply) -> f64| Summary::of(first.iter().map(f).collect());
    Ok(Row {
        map: map.name.clone(),
        vertices: map.vertices(),
        radius,
        first_grpc_s: seconds(|r| r.seconds),
        grow_s: seconds(|r| r.stats.grow_time),
        mesh_s: seconds(|r| r.stats.mesh_time),
        repeated_inline_s: Summary::of(repeated_inline),
        repeated_inline_path_only_s: Summary::of(repeated_inline_path_only),
        client_codec_s,
        request_bytes,
        response_bytes,
        repeated_stored_s: Summary::of(repeated_stored),
        polyanya_first_s: poly.first_plan_s,
        polyanya_repeated_s: poly.repeated_plan_s,
        rtt_s,
        length,
        polyanya_length: poly.length,
        graph_length,
        mesh_vertices: first[0].stats.mesh_vertices,
        mesh_triangles: first[0].stats.mesh_triangles,
        expanded: first[0].stats.expanded,
        first_plan_peak_rss_bytes,
        peak_rss_bytes,
    })
}

/// The visibility graph's A* length in process, if the grown map is small enough.
fn graph_length(map: &BenchMap, radius: f64, max_vertices: usize) -> Result<Option<f64>> {
    let footprint = if radius > 0.0 {
        Footprint::disc(radius)
    } else {
        Footprint::point()
    };
    let workspace = map.workspace()?;
    let free = FreeSpace::build(&workspace, &footprint)?;
    if free.stats().grown_vertices > max_vertices {
        return Ok(None);
    }
    let cs = ConfigSpace::from_free_space(&free, 2, &rumbo_geometry::Cancel::never())?;
    match cs.plan(map.start(), map.goal(), Algorithm::AStar)? {
        PlanOutcome::Found { length, .. } => Ok(Some(length)),
        PlanOutcome::NoPath { reason } => bail!("the graph found no path: {reason}"),
    }
}

/// A map named on the command line (see [`MeshArgs::only`]).
fn load(spec: &str, dir: &Path) -> Result<BenchMap> {
    let parts: Vec<&str> = spec.split(':').collect();
    // A map id has no ':'.
    let name = spec.replace(':', "-");
    let number = |k: usize| -> Result<u64> {
        parts
            .get(k)
            .with_context(|| format!("{spec}: missing a number"))?
            .parse()
            .with_context(|| format!("{spec}: not a number"))
    };
    Ok(match parts[0] {
        "grid" => {
            let n = number(1)? as usize;
            let mut m = bench_map(&name, &square_grid(n, n));
            m.start = [1.0, 1.0];
            m.goal = [n as f64 - 1.0, n as f64 - 2.0];
            m
        }
        "floor" => {
            let (n, seed) = (number(1)? as usize, number(2)?);
            endpoints(bench_map(&name, &offset_floor(n, seed)), seed)?
        }
        "room" => {
            let (k, seed) = (number(1)? as usize, number(2)?);
            let side = (k as f64).sqrt() * 1.6 + 4.0;
            let spec_room = RoomSpec {
                width: side,
                depth: side,
                obstacles: k,
                doorway: (0.8, 1.2),
            };
            endpoints(bench_map(&name, &room(&mut Rng(seed), &spec_room)), seed)?
        }
        name => BenchMap::load(&dir.join(format!("{name}.json")))?,
    })
}

/// A floor of `n × n` one-metre cells, each holding a box of random size (0.3–0.6 m) at a
/// random offset inside it, every other row shifted by half a cell: 4n² vertices, no two
/// corners on a common lattice.
fn offset_floor(n: usize, seed: u64) -> WorkspaceMap {
    let mut rng = Rng(seed);
    let mut obstacles = Vec::with_capacity(n * n);
    for j in 0..n {
        let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
        for i in 0..n {
            let (w, h) = (rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6));
            let x = i as f64 + shift + rng.uniform(0.1, 0.9 - w).max(0.1);
            let y = j as f64 + rng.uniform(0.1, 0.9 - h).max(0.1);
            let x1 = (x + w).min(n as f64 + 0.4);
            if let Ok(r) = rumbo_geometry::Polygon::rectangle(x, y, x1, y + h) {
                obstacles.push((format!("b{j}-{i}"), r));
            }
        }
    }
    WorkspaceMap {
        bounds: rumbo_geometry::Polygon::rectangle(0.0, 0.0, n as f64 + 0.5, n as f64)
            .expect("a valid rectangle"),
        obstacles,
    }
}

fn bench_map(name: &str, map: &WorkspaceMap) -> BenchMap {
    let (lo, hi) = map.bounds.aabb();
    BenchMap {
        name: name.to_owned(),
        path: PathBuf::new(),
        bounds: [lo.x, lo.y, hi.x, hi.y],
        obstacles: map
            .obstacles
            .iter()
            .map(|(_, p)| p.vertices().iter().map(|v| [v.x, v.y]).collect())
            .collect(),
        start: [lo.x, lo.y],
        goal: [hi.x, hi.y],
    }
}

/// Start and goal near opposite corners, each free with 5 cm to spare for the largest disc
/// measured (0.18 m), drawn with `seed`.
fn endpoints(mut map: BenchMap, seed: u64) -> Result<BenchMap> {
    let free = FreeSpace::build(&map.workspace()?, &Footprint::disc(0.18))?;
    let [x0, y0, x1, y1] = map.bounds;
    let mut rng = Rng(seed ^ 0x5eed);
    let mut near = |cx: f64, cy: f64| -> Result<[f64; 2]> {
        for _ in 0..10_000 {
            let p = Point2::new(
                cx + rng.uniform(-0.1, 0.1) * (x1 - x0),
                cy + rng.uniform(-0.1, 0.1) * (y1 - y0),
            );
            if free.is_free(p) && free.signed_distance(p) > 0.05 {
                return Ok([p.x, p.y]);
            }
        }
        bail!("{}: no free point near ({cx}, {cy})", map.name)
    };
    map.start = near(x0 + 0.12 * (x1 - x0), y0 + 0.12 * (y1 - y0))?;
    map.goal = near(x1 - 0.12 * (x1 - x0), y1 - 0.12 * (y1 - y0))?;
    Ok(map)
}

/// The markdown table.
fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| map | vertices | robot | first plan, gRPC (grow + mesh) | polyanya first | ratio | \
         repeated inline | repeated stored | polyanya repeated + RTT | length | peak memory: \
         first plan, run |\n\
         |---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        out.push_str(&row_line(r));
        out.push('\n');
    }
    out
}

/// One map and footprint's row of the table.
fn row_line(r: &Row) -> String {
    let robot = if r.radius > 0.0 {
        format!("disc {} m", r.radius)
    } else {
        "point".into()
    };
    let length = match r.graph_length {
        Some(_) => format!("{:.6} (= graph)", r.length),
        None => format!("{:.6}", r.length),
    };
    let memory = format!(
        "{}, {}",
        r.first_plan_peak_rss_bytes.map_or("-".into(), mb),
        r.peak_rss_bytes.map_or("-".into(), mb)
    );
    format!(
        "| {} | {} | {robot} | {} ({} + {}) | {} | {:.2} | {} | {} | {} | {length} (polyanya {:.6}) | {memory} |",
        r.map,
        r.vertices,
        secs(r.first_grpc_s.median),
        secs(r.grow_s.median),
        secs(r.mesh_s.median),
        secs(r.polyanya_first_s.median),
        r.first_grpc_s.median / r.polyanya_first_s.median,
        secs(r.repeated_inline_s.median),
        secs(r.repeated_stored_s.median),
        secs(r.polyanya_repeated_s.median + r.rtt_s),
        r.polyanya_length,
    )
}
