//! Sinew's muscles: musculotendon path geometry (lengths, speeds, moment arms), the paper's
//! Hill-type musculotendon (curves, equilibrium, force limits f^min/f^max, the inverse from force
//! to activation), PCSA, strength edits and fatigue (Komura et al. 2000, §3, §4, §5.3, §6).

pub mod curves;
pub mod edits;
pub mod fatigue;
pub mod geometry;
pub mod limits;
pub mod musculotendon;
pub mod pcsa;

pub use curves::{CurveSource, MuscleCurves};
pub use edits::MuscleEdits;
pub use fatigue::FatigueModel;
pub use geometry::{GeometryPlan, MuscleGeometry};
pub use limits::{ForceLimits, HillModel};
pub use musculotendon::{FiberState, HillError, Musculotendon, MusculotendonParameters, Status, Velocity};
