//! What a bench hands to `cargo xtask bench`: rows of the summary table and the points of
//! the work-precision diagram, as JSON files in `$HDD_BENCH_OUT` (default `target/bench/`).

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One row of the summary table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    /// The issue's item: 1 controller, 2 plant, 3 loop, 4 accuracy, 5 growth.
    pub item: u8,
    pub case: String,
    /// The measured figure, formatted with its unit.
    pub value: String,
    /// Derived figures and what the number means.
    pub note: String,
}

/// One solver setting of the accuracy comparison.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub solver: String,
    pub setting: String,
    /// Final-state error against the reference, scaled per state (see the accuracy bench).
    pub error: f64,
    pub ns_per_step: f64,
}

/// Where the JSON goes.
pub fn out_dir() -> PathBuf {
    match std::env::var_os("HDD_BENCH_OUT") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench"),
    }
}

/// Writes `value` as `<out_dir>/<name>.json`.
pub fn write<T: Serialize>(name: &str, value: &T) {
    let dir = out_dir();
    std::fs::create_dir_all(&dir).expect("the bench output folder can be made");
    let path = dir.join(format!("{name}.json"));
    let json = serde_json::to_string_pretty(value).expect("plain data serialises");
    std::fs::write(&path, json).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

/// Criterion's median estimate (ns per iteration) of `group/id`, from its `estimates.json`.
pub fn criterion_median_ns(criterion_dir: &Path, group: &str, id: &str) -> f64 {
    let path = criterion_dir
        .join(group)
        .join(id)
        .join("new/estimates.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("criterion writes JSON");
    json["median"]["point_estimate"]
        .as_f64()
        .unwrap_or_else(|| panic!("{}: no median", path.display()))
}

/// Criterion's fastest sample (ns per iteration) of `group/id`, from its `sample.json`: with the
/// median, it shows how far this machine's timing spreads over one bench.
pub fn criterion_fastest_ns(criterion_dir: &Path, group: &str, id: &str) -> f64 {
    let path = criterion_dir.join(group).join(id).join("new/sample.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("criterion writes JSON");
    let column = |name: &str| -> Vec<f64> {
        json[name]
            .as_array()
            .unwrap_or_else(|| panic!("{}: no {name}", path.display()))
            .iter()
            .map(|v| v.as_f64().expect("numbers"))
            .collect()
    };
    column("times")
        .iter()
        .zip(column("iters"))
        .map(|(time, iters)| time / iters)
        .fold(f64::INFINITY, f64::min)
}

/// A duration in ns shown with a unit that keeps 3–4 significant figures.
pub fn duration(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.2} µs", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.1} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fastest_sample_is_per_iteration() {
        let dir = std::env::temp_dir().join(format!("fastest-{}", std::process::id()));
        let samples = dir.join("g/id/new");
        std::fs::create_dir_all(&samples).unwrap();
        // Per iteration: 50, 30 and 40 ns; the largest total is not the slowest sample.
        std::fs::write(
            samples.join("sample.json"),
            r#"{"sampling_mode":"Flat","iters":[2.0,10.0,4.0],"times":[100.0,300.0,160.0]}"#,
        )
        .unwrap();
        assert_eq!(criterion_fastest_ns(&dir, "g", "id"), 30.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn durations_pick_their_unit() {
        assert_eq!(duration(474.2), "474 ns");
        assert_eq!(duration(12_345.0), "12.35 µs");
        assert_eq!(duration(93.2e6), "93.2 ms");
        assert_eq!(duration(1.5e9), "1.50 s");
    }
}
