//! Helpers of the tests that run scenes and read what they write.

use std::collections::HashSet;
use std::path::Path;

use granular::run::RunOptions;

/// Run options without a progress bar.
pub fn quiet() -> RunOptions {
    RunOptions {
        quiet: true,
        ..Default::default()
    }
}

/// Run `scene` into `dir` until every task reaches step `step`; returns how many tasks left a
/// checkpoint (panics if the run was not interrupted).
pub fn run_until_step(scene: &granular::scene::Scene, dir: &Path, step: u64) -> usize {
    use granular::run::{Control, run_scene, task_list};
    let stop = Control::default();
    stop.stop_at_step
        .store(step, std::sync::atomic::Ordering::Relaxed);
    assert!(
        run_scene(scene, dir, &quiet(), std::sync::Arc::new(stop))
            .unwrap()
            .is_none(),
        "should be interrupted"
    );
    task_list(scene)
        .iter()
        .filter(|t| {
            dir.join("tasks")
                .join(t.dir_name())
                .join("checkpoint.ckpt")
                .exists()
        })
        .count()
}

/// Decodes a PNG: (width, height, distinct colours, pixels unlike the top-left one).
pub fn png_stats(path: &Path) -> (u32, u32, usize, usize) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(px).collect();
    let background = pixels[0];
    let differ = pixels.iter().filter(|p| **p != background).count();
    let colours: HashSet<&[u8]> = pixels.iter().copied().collect();
    (info.width, info.height, colours.len(), differ)
}
