//! Draws the figures of a run directory: `cargo run --release --example plot_run -- DIR...`.

fn main() -> anyhow::Result<()> {
    let dirs: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(!dirs.is_empty(), "usage: plot_run DIR...");
    for dir in dirs {
        for path in granular::plot::plot_run_dir(std::path::Path::new(&dir))? {
            println!("{}", path.display());
        }
    }
    Ok(())
}
