//! Sinew's core: the musculoskeletal `Model`, its functions and transforms, and file formats
//! (OpenSim `.osim` models, `.mot`/`.sto` storage files, the project's own JSON model format,
//! BVH and glTF 2.0 motions), and imported skeletons mapped and fitted onto the model.

pub mod atomic_write;
pub mod bvh;
pub mod coordinate_table;
pub mod default_model;
pub mod dense_cholesky;
pub mod error;
pub mod external_loads;
pub mod function;
pub mod gltf_export;
pub mod gltf_import;
pub mod ik;
pub mod kinematics;
pub mod model;
pub mod osim;
pub mod pose_fit;
pub mod signal;
pub mod skeleton_animation;
pub mod skeleton_map;
pub mod spline;
pub mod storage;
pub mod text_file;
pub mod transform;
pub mod vtp;

pub use error::{ModelError, ModelResult};
pub use model::Model;
