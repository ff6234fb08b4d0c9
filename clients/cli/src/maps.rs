//! `rumbo maps`: store, list, read and delete the planner's maps.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use serde_json::json;
use tonic::transport::Channel;

use crate::connect;
use crate::map_file::{GridArgs, MapFile, is_yaml};
use crate::output::outln;
use crate::plan::DEFAULT_PLANNER;

const MAPS_EXAMPLES: &str = "\
Examples:
  rumbo maps put scenarios/maps/thesis.json              # stored as \"thesis\" (the file's name)
  rumbo maps put scenarios/maps/thesis.json --id lab     # stored as \"lab\"
  rumbo maps list
  rumbo maps get lab                                     # a summary
  rumbo maps get lab --json > lab.json                   # the rumbo map format; `put` reads it back
  rumbo maps delete lab
  rumbo plan --map-id lab --from 1.2,0 --to=-1,0         # plan on the stored map
  rumbo maps put scenarios/maps/ros/depot.yaml --id depot   # a ROS map_server map, imported here
  rumbo maps export depot --out depot-back.yaml --resolution 0.05   # and back: YAML + PGM
  rumbo maps convert scenarios/maps/ros/depot.yaml --out depot.json # no planner needed";

#[derive(Debug, Args)]
#[command(after_help = MAPS_EXAMPLES)]
pub(crate) struct MapsArgs {
    #[command(subcommand)]
    command: MapsCommand,
    /// Address of the planner.
    #[arg(long, global = true, value_name = "ADDR", default_value = DEFAULT_PLANNER, env = "RUMBO_PLANNER")]
    planner: String,
    /// How long to try to reach the planner (s).
    #[arg(long, global = true, default_value_t = 2.0)]
    timeout: f64,
}

#[derive(Debug, Subcommand)]
enum MapsCommand {
    /// Store a map file (benchmark or rumbo JSON, or a ROS map_server .yaml imported here)
    /// in the planner, replacing any map with the same id.
    Put {
        /// The map file (see `rumbo plan --help` for the formats).
        file: PathBuf,
        /// The id to store it under (1-128 of [A-Za-z0-9._-]). Default: the file's "id",
        /// else the file name without extension.
        #[arg(long)]
        id: Option<String>,
        #[command(flatten)]
        grid: GridArgs,
    },
    /// Write a stored map as a ROS map_server map (NAME.yaml and NAME.pgm beside it), for
    /// Nav2 and the simulator's worlds: a cell is occupied iff it meets an obstacle or
    /// is not entirely inside the bounds.
    Export {
        /// The map's id.
        id: String,
        /// The YAML file to write (the PGM goes beside it, same name).
        #[arg(long, value_name = "FILE.yaml")]
        out: PathBuf,
        /// Side of a cell (m).
        #[arg(long, value_name = "M", default_value_t = 0.05)]
        resolution: f64,
        /// Refuse grids of more cells than this.
        #[arg(long, value_name = "CELLS", default_value_t = rumbo_gridmap::DEFAULT_MAX_CELLS)]
        max_cells: usize,
    },
    /// Convert a map file without a planner: to the rumbo map format (OUT.json) or to a
    /// ROS map_server map (OUT.yaml and OUT.pgm, as `maps export` writes it).
    Convert {
        /// The map file (benchmark or rumbo JSON, or a map_server .yaml).
        file: PathBuf,
        /// The file to write: .json or .yaml.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Side of a cell (m) when writing a map_server map.
        #[arg(long, value_name = "M", default_value_t = 0.05)]
        resolution: f64,
        /// Refuse grids of more cells than this (writing a map_server map).
        #[arg(long = "max-out-cells", value_name = "CELLS", default_value_t = rumbo_gridmap::DEFAULT_MAX_CELLS)]
        max_out_cells: usize,
        #[command(flatten)]
        grid: GridArgs,
    },
    /// List the stored maps: id, version, obstacles, vertices.
    List {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Show a stored map.
    Get {
        /// The map's id.
        id: String,
        /// Print the map in the rumbo map format (JSON), which `maps put` reads back.
        #[arg(long)]
        json: bool,
    },
    /// Delete a stored map.
    Delete {
        /// The map's id.
        id: String,
    },
}

pub(crate) async fn run(args: MapsArgs) -> anyhow::Result<ExitCode> {
    // Read the file before connecting, so that a bad file is reported as such.
    let put = match &args.command {
        MapsCommand::Convert {
            file,
            out,
            resolution,
            max_out_cells,
            grid,
        } => {
            let map = MapFile::load(file, grid)?;
            return convert(&map, out, *resolution, *max_out_cells);
        }
        MapsCommand::Put { file, id, grid } => {
            let map = MapFile::load(file, grid)?;
            let id = match (id, &map.id) {
                (Some(id), _) => id.clone(),
                (None, Some(id)) => id.clone(),
                (None, None) => file
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .map(str::to_owned)
                    .context("the file name gives no id: pass --id ID")?,
            };
            Some((map, id))
        }
        _ => None,
    };
    let channel = connect::channel("planner", "--planner", &args.planner, args.timeout).await?;
    let mut client = PlannerServiceClient::new(channel);
    match args.command {
        MapsCommand::Put { .. } => {
            let (map, id) = put.expect("read above");
            let info = client
                .put_map(pb::PutMapRequest {
                    map: Some(map.to_proto(&id)),
                })
                .await
                .map_err(|s| connect::status("planner", s))?
                .into_inner()
                .info
                .unwrap_or_default();
            outln!(
                "stored map {}: version {}, {} obstacles, {} vertices",
                info.id,
                info.version,
                info.obstacle_count,
                info.vertex_count
            )?;
        }
        MapsCommand::Export {
            id,
            out,
            resolution,
            max_cells,
        } => {
            let reply = client
                .get_map(pb::GetMapRequest { map_id: id })
                .await
                .map_err(|s| connect::status("planner", s))?
                .into_inner();
            let map = MapFile::from_proto(&reply.map.unwrap_or_default());
            let ((w, h), image) = map.write_grid(&out, resolution, max_cells)?;
            outln!(
                "wrote {} and {}: {w} × {h} cells at {resolution} m",
                out.display(),
                image.display()
            )?;
        }
        MapsCommand::Convert { .. } => unreachable!("converted above"),
        MapsCommand::List { json } => list(&mut client, json).await?,
        MapsCommand::Get { id, json } => get(&mut client, id, json).await?,
        MapsCommand::Delete { id } => {
            client
                .delete_map(pb::DeleteMapRequest { map_id: id.clone() })
                .await
                .map_err(|s| connect::status("planner", s))?;
            outln!("deleted map {id}")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `maps convert`: writes `map` to `out` by its extension.
fn convert(
    map: &MapFile,
    out: &std::path::Path,
    resolution: f64,
    max_cells: usize,
) -> anyhow::Result<ExitCode> {
    if is_yaml(out) {
        let ((w, h), image) = map.write_grid(out, resolution, max_cells)?;
        outln!(
            "wrote {} and {}: {w} × {h} cells at {resolution} m",
            out.display(),
            image.display()
        )?;
    } else {
        anyhow::ensure!(
            out.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("json")),
            "--out {}: write NAME.json (the rumbo map format) or NAME.yaml (map_server)",
            out.display()
        );
        let text = format!("{:#}\n", map.to_json());
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
        outln!(
            "wrote {}: {} obstacles, {} vertices",
            out.display(),
            map.obstacles.len(),
            map.obstacles.iter().map(|(_, p)| p.len()).sum::<usize>()
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

async fn list(client: &mut PlannerServiceClient<Channel>, as_json: bool) -> anyhow::Result<()> {
    let maps = client
        .list_maps(pb::ListMapsRequest {})
        .await
        .map_err(|s| connect::status("planner", s))?
        .into_inner()
        .maps;
    if as_json {
        let list: Vec<_> = maps.iter().map(info_json).collect();
        outln!("{:#}", json!({ "maps": list }))?;
        return Ok(());
    }
    if maps.is_empty() {
        outln!("no maps stored (add one with `rumbo maps put FILE`)")?;
        return Ok(());
    }
    outln!(
        "{:<32} {:>8} {:>10} {:>9}",
        "ID",
        "VERSION",
        "OBSTACLES",
        "VERTICES"
    )?;
    for m in &maps {
        outln!(
            "{:<32} {:>8} {:>10} {:>9}",
            m.id,
            m.version,
            m.obstacle_count,
            m.vertex_count
        )?;
    }
    Ok(())
}

async fn get(
    client: &mut PlannerServiceClient<Channel>,
    id: String,
    as_json: bool,
) -> anyhow::Result<()> {
    let reply = client
        .get_map(pb::GetMapRequest { map_id: id })
        .await
        .map_err(|s| connect::status("planner", s))?
        .into_inner();
    let map = MapFile::from_proto(&reply.map.unwrap_or_default());
    let info = reply.info.unwrap_or_default();
    if as_json {
        outln!("{:#}", map.to_json())?;
        return Ok(());
    }
    outln!(
        "map {}: version {}, {} obstacles, {} vertices",
        info.id,
        info.version,
        info.obstacle_count,
        info.vertex_count
    )?;
    outln!("bounds: {}", outline(&map.bounds))?;
    for (oid, points) in &map.obstacles {
        outln!("  {oid}: {}", outline(points))?;
    }
    Ok(())
}

fn info_json(m: &pb::MapInfo) -> serde_json::Value {
    json!({
        "id": m.id,
        "version": m.version,
        "obstacle_count": m.obstacle_count,
        "vertex_count": m.vertex_count,
    })
}

fn outline(points: &[(f64, f64)]) -> String {
    points
        .iter()
        .map(|(x, y)| format!("({x}, {y})"))
        .collect::<Vec<_>>()
        .join(" ")
}
