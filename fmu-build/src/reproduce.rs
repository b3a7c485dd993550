//! `cargo xtask reproduce`: the paper's experiment (SPEC §5).

pub fn run(_args: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    Err("reproduce is not written yet".into())
}
