//! Sinew's muscles: musculotendon path geometry (lengths, speeds, moment arms); later the Hill
//! model, force limits and fatigue.

pub mod geometry;

pub use geometry::{GeometryPlan, MuscleGeometry};
