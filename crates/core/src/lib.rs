//! Sinew's core: the musculoskeletal `Model`, its functions and transforms, and file formats
//! (OpenSim `.osim` models, `.mot`/`.sto` storage files, the project's own JSON model format).

pub mod atomic_write;
pub mod bvh;
pub mod coordinate_table;
pub mod default_model;
pub mod error;
pub mod external_loads;
pub mod function;
pub mod kinematics;
pub mod model;
pub mod osim;
pub mod signal;
pub mod spline;
pub mod storage;
pub mod transform;

pub use error::{ModelError, ModelResult};
pub use model::Model;
