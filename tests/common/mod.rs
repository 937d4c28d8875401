//! Helpers shared by integration tests.

use granular::stages::gpu;

/// Whether a GPU adapter is available; without one, prints why and returns false, or fails if
/// `GRANULAR_REQUIRE_GPU=1` (CI, with lavapipe).
pub fn gpu_available() -> bool {
    match gpu::GpuStages::new(gpu::GpuOptions::default()) {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var("GRANULAR_REQUIRE_GPU").as_deref() != Ok("1"),
                "GRANULAR_REQUIRE_GPU=1 but no GPU: {e:#}"
            );
            eprintln!("skipping GPU test: {e:#}");
            false
        }
    }
}
