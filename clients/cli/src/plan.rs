//! `rumbo plan`: ask the planner for the shortest collision-free path, print it, and
//! optionally draw it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, ValueEnum};
use rumbo_figures::{FigureOptions, Workspace};
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use serde_json::json;

use crate::connect;
use crate::map_file::{GridArgs, MapFile, Shape, Xy, parse_footprint, parse_point, xys};
use crate::output::outln;

/// The default planner address.
pub(crate) const DEFAULT_PLANNER: &str = "127.0.0.1:50051";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Algorithm {
    /// The exact interval search on a navigation mesh (the server's default): the same
    /// lengths without building the visibility graph.
    Mesh,
    /// Dijkstra's algorithm (thesis algorithm 1) on the visibility graph.
    Dijkstra,
    /// A* with the Euclidean heuristic (thesis algorithm 2) on the visibility graph; the
    /// same lengths as Dijkstra, fewer expansions.
    AStar,
}

impl Algorithm {
    fn to_proto(self) -> pb::Algorithm {
        match self {
            Algorithm::Mesh => pb::Algorithm::Mesh,
            Algorithm::Dijkstra => pb::Algorithm::Dijkstra,
            Algorithm::AStar => pb::Algorithm::AStar,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Algorithm::Mesh => "mesh",
            Algorithm::Dijkstra => "dijkstra",
            Algorithm::AStar => "a-star",
        }
    }
}

/// The search that ran, as the server reports it (a map without a mesh is searched by A*).
fn ran(stats: &pb::PlanStats) -> Algorithm {
    match stats.algorithm() {
        pb::Algorithm::Dijkstra => Algorithm::Dijkstra,
        pb::Algorithm::AStar => Algorithm::AStar,
        pb::Algorithm::Mesh | pb::Algorithm::Unspecified => Algorithm::Mesh,
    }
}

const PLAN_EXAMPLES: &str = "\
Examples:
  # the thesis's map (start and goal from the file), a point robot:
  rumbo plan --map scenarios/maps/thesis.json

  # the AmigoBot's planning square (half-side 0.18 m) plus 2 cm, drawn to a file:
  rumbo plan --map scenarios/maps/thesis.json --footprint square:0.18 --margin 0.02 --svg plan.svg

  # your own start and goal, as one JSON document:
  rumbo plan --map scenarios/maps/thesis.json --from -1.5,-1.5 --to 1.5,1.5 --json

  # a map already stored in the planner (see `rumbo maps put`):
  rumbo plan --map-id lab --from 0.5,0.5 --to 3,2

  # a ROS map_server map (YAML + PGM), unknown cells free, simplified within 5 cm:
  rumbo plan --map scenarios/maps/ros/depot.yaml --from 2,2 --to 28,13 --unknown free --simplify 0.05

Exit status: 0 when a path was found, 1 when there is none or on an error, 2 for a bad
command line. Start a planner first with `rumbo up`.";

#[derive(Debug, Args)]
#[command(after_help = PLAN_EXAMPLES)]
pub(crate) struct PlanArgs {
    /// Map file: the benchmark JSON format ({"bounds":[xmin,ymin,xmax,ymax],
    /// "obstacles":[[[x,y],...],...], "start":[x,y], "goal":[x,y]}, see scenarios/maps/),
    /// the rumbo map format ({"id":..., "bounds":[[x,y],...], "obstacles":[{"id":...,
    /// "points":[[x,y],...]}]}, as `rumbo maps get --json` prints it), or a ROS map_server
    /// occupancy grid (NAME.yaml beside its PGM/PNG image; imported here, see the options
    /// below).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "map_id",
        conflicts_with = "map_id"
    )]
    map: Option<PathBuf>,
    /// Plan on a map stored in the planner instead of a file.
    #[arg(long, value_name = "ID")]
    map_id: Option<String>,
    /// Start X,Y (m). Default: the file's "start".
    #[arg(long, value_name = "X,Y", value_parser = parse_point, allow_hyphen_values = true)]
    from: Option<Xy>,
    /// Goal X,Y (m). Default: the file's "goal".
    #[arg(long, value_name = "X,Y", value_parser = parse_point, allow_hyphen_values = true)]
    to: Option<Xy>,
    /// The robot's shape, which grows the obstacles (thesis 2.7): radius:R (a disc),
    /// square:H (a square of half-side H; the AmigoBot's is 0.18) or polygon:x1,y1;x2,y2;...
    /// (convex, robot frame: x forward, y left). Default: a point robot.
    #[arg(long, value_name = "SHAPE", value_parser = parse_footprint)]
    footprint: Option<Shape>,
    /// Extra safety distance around the footprint (m).
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    margin: f64,
    /// Search algorithm.
    #[arg(long, value_enum, default_value_t = Algorithm::Mesh)]
    algorithm: Algorithm,
    /// Also draw the workspace, grown obstacles, visibility graph and path to this SVG file
    /// (thesis figures 4.8-4.9).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Print one JSON document instead of text.
    #[arg(long)]
    json: bool,
    /// Address of the planner.
    #[arg(long, value_name = "ADDR", default_value = DEFAULT_PLANNER, env = "RUMBO_PLANNER")]
    planner: String,
    /// How long to try to reach the planner (s).
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    #[command(flatten)]
    grid: GridArgs,
}

pub(crate) async fn run(args: PlanArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.margin.is_finite() && args.margin >= 0.0,
        "--margin {}: must be a finite number >= 0",
        args.margin
    );
    let file = args
        .map
        .as_deref()
        .map(|p| MapFile::load(p, &args.grid))
        .transpose()?;
    let start = args
        .from
        .or(file.as_ref().and_then(|f| f.start))
        .context("no start: pass --from X,Y (the map file has no \"start\")")?;
    let goal = args
        .to
        .or(file.as_ref().and_then(|f| f.goal))
        .context("no goal: pass --to X,Y (the map file has no \"goal\")")?;

    let channel = connect::channel("planner", "--planner", &args.planner, args.timeout).await?;
    let mut client = PlannerServiceClient::new(channel);

    let (map_source, map_name) = match (&file, &args.map_id) {
        (Some(file), _) => (
            pb::plan_request::MapSource::Map(file.to_proto(file.id.as_deref().unwrap_or("inline"))),
            args.map
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        ),
        (None, Some(id)) => (pb::plan_request::MapSource::MapId(id.clone()), id.clone()),
        (None, None) => unreachable!("clap requires --map or --map-id"),
    };
    let footprint = match (&args.footprint, args.margin) {
        (Some(shape), margin) => Some(shape.to_proto(margin)),
        (None, m) if m > 0.0 => Some(Shape::Radius(0.0).to_proto(m)),
        (None, _) => None,
    };
    let request = pb::PlanRequest {
        map_source: Some(map_source),
        start: Some(common::Vec2 {
            x: start.0,
            y: start.1,
        }),
        goal: Some(common::Vec2 {
            x: goal.0,
            y: goal.1,
        }),
        footprint,
        algorithm: args.algorithm.to_proto() as i32,
        include_graph: args.svg.is_some(),
        omit_inflated_obstacles: false,
        known_map_version: 0,
    };
    let response = client
        .plan(request)
        .await
        .map_err(|s| connect::status("planner", s))?
        .into_inner();
    let found = response.outcome == pb::PlanOutcome::Found as i32;

    if let Some(svg_path) = &args.svg {
        let map = match &file {
            Some(file) => file.clone(),
            None => {
                let id = args.map_id.clone().unwrap_or_default();
                let reply = client
                    .get_map(pb::GetMapRequest { map_id: id })
                    .await
                    .map_err(|s| connect::status("planner", s))?
                    .into_inner();
                MapFile::from_proto(&reply.map.unwrap_or_default())
            }
        };
        let workspace = workspace(&map, &response, start, goal);
        let title = format!(
            "{map_name}: {}",
            if found {
                format!(
                    "path of {:.3} m",
                    response.path.as_ref().map_or(0.0, |p| p.length)
                )
            } else {
                "no path".to_owned()
            }
        );
        let svg = rumbo_figures::workspace_svg(&workspace, &FigureOptions::titled(title))?;
        rumbo_figures::save(svg_path, &svg)?;
    }

    if args.json {
        outln!("{:#}", document(&args, &map_name, start, goal, &response))?;
    } else {
        print_text(&args, &map_name, start, goal, &response)?;
    }
    Ok(if found {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The figure's data: the map, the planner's grown obstacles and graph, the path.
fn workspace(map: &MapFile, response: &pb::PlanResponse, start: Xy, goal: Xy) -> Workspace {
    let graph_edges = response
        .graph
        .as_ref()
        .map(|g| {
            g.edges
                .iter()
                .filter_map(|e| {
                    let a = g.nodes.get(e.from_node as usize)?;
                    let b = g.nodes.get(e.to_node as usize)?;
                    Some(((a.x, a.y), (b.x, b.y)))
                })
                .collect()
        })
        .unwrap_or_default();
    Workspace {
        bounds: map.bounds.clone(),
        obstacles: map.obstacles.iter().map(|(_, o)| o.clone()).collect(),
        grown: response
            .inflated_obstacles
            .iter()
            .flat_map(|o| o.parts.iter().map(xys))
            .collect(),
        graph_edges,
        path: response
            .path
            .as_ref()
            .map(|p| p.waypoints.iter().map(|w| (w.x, w.y)).collect())
            .unwrap_or_default(),
        start: Some(start),
        goal: Some(goal),
        ..Default::default()
    }
}

fn outcome_name(outcome: i32) -> &'static str {
    match pb::PlanOutcome::try_from(outcome) {
        Ok(pb::PlanOutcome::Found) => "FOUND",
        Ok(pb::PlanOutcome::NoPath) => "NO_PATH",
        _ => "UNSPECIFIED",
    }
}

fn document(
    args: &PlanArgs,
    map_name: &str,
    start: Xy,
    goal: Xy,
    r: &pb::PlanResponse,
) -> serde_json::Value {
    let stats = r.stats.unwrap_or_default();
    let path = r.path.clone().unwrap_or_default();
    json!({
        "map": map_name,
        "map_version": r.map_version,
        "start": [start.0, start.1],
        "goal": [goal.0, goal.1],
        "algorithm": args.algorithm.name(),
        "footprint": args.footprint.as_ref().map(Shape::to_json),
        "margin": args.margin,
        "outcome": outcome_name(r.outcome),
        "reason": r.reason,
        "path": {
            "waypoints": path.waypoints.iter().map(|w| json!([w.x, w.y])).collect::<Vec<_>>(),
            "length": path.length,
        },
        "inflated_obstacles": r.inflated_obstacles.iter().map(|o| json!({
            "obstacle_id": o.obstacle_id,
            "parts": o.parts.iter().map(|p| xys(p).iter().map(|&(x, y)| json!([x, y])).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "stats": {
            "algorithm": ran(&stats).name(),
            "nodes": stats.nodes,
            "edges": stats.edges,
            "mesh_vertices": stats.mesh_vertices,
            "mesh_triangles": stats.mesh_triangles,
            "expanded": stats.expanded,
            "build_time": stats.build_time,
            "grow_time": stats.grow_time,
            "mesh_time": stats.mesh_time,
            "graph_time": stats.graph_time,
            "search_time": stats.search_time,
            "memory_bytes": stats.memory_bytes,
            "cache_hit": stats.cache_hit,
        },
        "svg": args.svg.as_ref().map(|p| p.display().to_string()),
    })
}

fn print_text(
    args: &PlanArgs,
    map_name: &str,
    start: Xy,
    goal: Xy,
    r: &pb::PlanResponse,
) -> anyhow::Result<()> {
    let stats = r.stats.unwrap_or_default();
    outln!(
        "map {map_name}, from ({}, {}) to ({}, {}), {}",
        start.0,
        start.1,
        goal.0,
        goal.1,
        args.algorithm.name()
    )?;
    if r.outcome == pb::PlanOutcome::Found as i32 {
        let path = r.path.clone().unwrap_or_default();
        outln!(
            "path: {:.6} m through {} waypoints",
            path.length,
            path.waypoints.len()
        )?;
        let last = path.waypoints.len().saturating_sub(1);
        for (i, w) in path.waypoints.iter().enumerate() {
            let note = match i {
                0 => "start",
                i if i == last => "goal",
                _ => "",
            };
            outln!("  {i:>3}  ({:>10.6}, {:>10.6})  {note}", w.x, w.y)?;
        }
    } else {
        outln!("no path: {}", r.reason)?;
    }
    let ms = |s: f64| format!("{:.3} ms", s * 1e3);
    let structure = match ran(&stats) {
        Algorithm::Mesh => format!(
            "mesh: {} vertices, {} triangles",
            stats.mesh_vertices, stats.mesh_triangles
        ),
        _ => format!("graph: {} nodes, {} edges", stats.nodes, stats.edges),
    };
    outln!(
        "{structure}; {} expanded by {}; build {}{} (grow {}, mesh {}, graph {}), search {}",
        stats.expanded,
        ran(&stats).name(),
        ms(stats.build_time),
        if stats.cache_hit { " (cached)" } else { "" },
        ms(stats.grow_time),
        ms(stats.mesh_time),
        ms(stats.graph_time),
        ms(stats.search_time)
    )?;
    if let Some(svg) = &args.svg {
        outln!("figure: {}", svg.display())?;
    }
    Ok(())
}
