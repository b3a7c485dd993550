//! `lab work-precision`: the bench's work-precision diagram, drawn from the points the
//! accuracy bench wrote (`cargo xtask bench` runs it after the benches).

use crate::plots::work_precision;
use fmu_bench::results::Point;
use std::error::Error;
use std::path::PathBuf;

/// `lab work-precision`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Draws the work-precision diagram (error against cost per solver) from the bench's work_precision.json"
)]
pub struct WorkPrecisionArgs {
    /// The points: work_precision.json as the accuracy bench writes it
    #[arg(value_name = "POINTS.json")]
    points: PathBuf,
    /// The figure to write
    #[arg(value_name = "FIGURE.png")]
    figure: PathBuf,
}

pub fn run(args: WorkPrecisionArgs) -> Result<(), Box<dyn Error>> {
    let text = std::fs::read_to_string(&args.points)
        .map_err(|e| format!("{}: {e}", args.points.display()))?;
    let points: Vec<Point> =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", args.points.display()))?;
    work_precision(&args.figure, &points)?;
    println!("wrote {}", args.figure.display());
    Ok(())
}
