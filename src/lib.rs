//! Sinew: physiologically feasible human motion after Komura, Shinagawa & Kunii (2000).
//!
//! This facade re-exports the workspace crates so that applications and the end-to-end
//! tests in `tests/` can reach the whole library through one name.

pub use sinew_core as core;
pub use sinew_dynamics as dynamics;
pub use sinew_muscle as muscle;
