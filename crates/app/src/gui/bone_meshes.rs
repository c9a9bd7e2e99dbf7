//! The model's own bone meshes for the viewport: each body's `.vtp` files found, parsed,
//! scaled and placed in the body frame (`sinew_core::model::BodyMesh`), thinned by vertex
//! clustering and packed into one vertex and index buffer with each vertex's body index, for the
//! renderer to upload once per model and draw with a per-frame table of body poses.
//!
//! A mesh is looked for in `Geometry/` and `geometry/` next to the model file, then among the
//! meshes built into the program by file name. A body whose mesh is not found or does not parse
//! keeps its capsules, and [`BoneMeshes::note`] says which in one line for the status bar.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use sinew_core::Model;
use sinew_core::vtp::{TriangleMesh, area_weighted_normals, load_vtp, parse_vtp};

use super::embedded_geometry::{embedded_mesh, embedded_mesh_names};
use super::mesh_decimation::cluster_vertices;

/// Bodies beyond this many (the renderer's table of poses) keep their capsules.
pub const MAX_MESH_BODIES: usize = 256;
/// The grid cell of the vertex clustering (m): gait2392's 19 meshes go from 37 463 triangles to
/// 15 110 (about 30 500 with 4 mm cells, 19 000 with 8 mm, 12 000 with 12 mm), the spine
/// 10 738 → about 4 300, the skull 6 617 → about 2 000, the femur 908 → about 660; the long bones keep their outline, vertebrae, ribs and
/// toes are simplified but recognisable at the viewport's usual zoom.
pub const CLUSTER_CELL: f64 = 0.010;

/// One vertex: position and unit normal in its body's frame (m), and the body's index.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BoneVertex {
    /// Position in the body frame.
    pub position: [f32; 3],
    /// Unit normal in the body frame.
    pub normal: [f32; 3],
    /// The body whose pose moves it.
    pub body: u32,
}

/// The meshes of one model, ready to upload.
#[derive(Debug, Default)]
pub struct BoneMeshes {
    /// Identifies this set (the renderer uploads a set once).
    pub id: u64,
    /// Every mesh's vertices.
    pub vertices: Vec<BoneVertex>,
    /// Triangles, three indices each, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    /// Per body: whether it is drawn by its meshes (and not by bone capsules).
    pub meshed: Vec<bool>,
    /// Triangles in the source files, before clustering.
    pub source_triangles: usize,
    /// One line for the status bar about meshes not found or not read (None: all drawn).
    pub note: Option<String>,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// A mesh read, or why not (one line).
type MeshResult = Result<Arc<TriangleMesh>, String>;

/// The built-in meshes, parsed once per process.
fn embedded_parsed(file: &str) -> Option<MeshResult> {
    static PARSED: OnceLock<Vec<(&'static str, MeshResult)>> = OnceLock::new();
    let all = PARSED.get_or_init(|| {
        embedded_mesh_names()
            .filter_map(|name| {
                let text = embedded_mesh(name)?;
                Some((name, parse_vtp(text, name).map(Arc::new).map_err(|e| e.to_string())))
            })
            .collect()
    });
    all.iter().find(|(name, _)| *name == file).map(|(_, r)| r.clone())
}

/// The mesh `file` names: next to the model (`Geometry/`, `geometry/`), else built in.
fn find_mesh(file: &str, model_dir: Option<&Path>) -> MeshResult {
    let name = Path::new(file).file_name().and_then(|n| n.to_str()).unwrap_or(file);
    if let Some(dir) = model_dir {
        for sub in ["Geometry", "geometry"] {
            let path = dir.join(sub).join(name);
            if path.is_file() {
                return load_vtp(&path).map(Arc::new).map_err(|e| e.to_string());
            }
        }
    }
    embedded_parsed(name).unwrap_or_else(|| Err(format!("{name} not found")))
}

/// `+1` when the closed mesh's triangles face outward (positive signed volume), else `-1`.
fn orientation(positions: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    let volume: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    if volume < 0.0 { -1.0 } else { 1.0 }
}

impl BoneMeshes {
    /// The meshes of `model`, `model_dir` being the model file's folder (None: the built-in
    /// model, or no file).
    pub fn load(model: &Model, model_dir: Option<&Path>) -> BoneMeshes {
        let mut out = BoneMeshes {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            meshed: vec![false; model.bodies.len()],
            ..BoneMeshes::default()
        };
        let mut problems = Vec::new();
        for (b, body) in model.bodies.iter().enumerate().take(MAX_MESH_BODIES) {
            let mut parts = Vec::new();
            for mesh in &body.meshes {
                match find_mesh(&mesh.file, model_dir) {
                    Ok(m) => parts.push((mesh, m)),
                    Err(e) => problems.push(e),
                }
            }
            if parts.len() != body.meshes.len() || parts.is_empty() {
                // Part of a body drawn is misleading: all of it, or its capsules.
                continue;
            }
            out.meshed[b] = true;
            for (placement, mesh) in parts {
                out.source_triangles += mesh.triangles.len();
                let placed: Vec<DVec3> = mesh.positions.iter().map(|p| placement.place(*p)).collect();
                let (positions, mut triangles) = cluster_vertices(&placed, &mesh.triangles, CLUSTER_CELL);
                // A mirroring scale, or a file wound inside out: face outward.
                if orientation(&positions, &triangles) < 0.0 {
                    for t in &mut triangles {
                        t.swap(1, 2);
                    }
                }
                let normals = area_weighted_normals(&positions, &triangles);
                let base = out.vertices.len() as u32;
                out.vertices
                    .extend(positions.iter().zip(&normals).map(|(p, n)| BoneVertex {
                        position: p.as_vec3().to_array(),
                        normal: n.as_vec3().to_array(),
                        body: b as u32,
                    }));
                out.indices.extend(triangles.iter().flat_map(|t| t.map(|i| base + i)));
            }
        }
        if !problems.is_empty() {
            let shown: Vec<&str> = problems.iter().take(3).map(String::as_str).collect();
            let more = problems.len().saturating_sub(shown.len());
            out.note = Some(format!(
                "Some bones are drawn as capsules: {}{}.",
                shown.join("; "),
                if more > 0 {
                    format!(" and {more} more")
                } else {
                    String::new()
                }
            ));
        }
        out
    }

    /// Triangles drawn.
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_model_draws_its_legs_pelvis_trunk_and_skull_from_meshes() {
        let model = sinew_core::default_model::default_model();
        let meshes = BoneMeshes::load(&model, None);
        assert_eq!(meshes.note, None);
        let meshed: Vec<&str> = model
            .bodies
            .iter()
            .zip(&meshes.meshed)
            .filter(|(_, m)| **m)
            .map(|(b, _)| b.name.as_str())
            .collect();
        assert_eq!(
            meshed,
            [
                "pelvis", "femur_r", "tibia_r", "foot_r", "femur_l", "tibia_l", "foot_l", "chest", "head"
            ]
        );
        assert_eq!(meshes.source_triangles, 37_463);
        assert!(
            (12_000..16_000).contains(&meshes.triangles()),
            "{} triangles after clustering",
            meshes.triangles()
        );
        assert!(meshes.indices.iter().all(|&i| (i as usize) < meshes.vertices.len()));
        // The right femur's vertices span the thigh, 40 cm or so down its frame's −y.
        let femur = model.body_index("femur_r").unwrap() as u32;
        let ys: Vec<f32> = meshes
            .vertices
            .iter()
            .filter(|v| v.body == femur)
            .map(|v| v.position[1])
            .collect();
        let (lo, hi) = ys.iter().fold((f32::MAX, f32::MIN), |(l, h), y| (l.min(*y), h.max(*y)));
        assert!(lo < -0.40 && hi > 0.0, "{lo} {hi}");
    }

    #[test]
    fn a_missing_or_broken_mesh_leaves_its_body_to_capsules_with_one_note() {
        let mut model = sinew_core::default_model::default_model();
        let femur = model.body_index("femur_r").unwrap();
        model.bodies[femur].meshes[0].file = "nowhere.vtp".into();
        let dir = std::env::temp_dir().join(format!("sinew-bone-meshes-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("Geometry")).unwrap();
        std::fs::write(
            dir.join("Geometry/tibia_r.vtp"),
            "<VTKFile type=\"PolyData\"><PolyData>",
        )
        .unwrap();
        let meshes = BoneMeshes::load(&model, Some(&dir));
        std::fs::remove_dir_all(&dir).ok();
        assert!(!meshes.meshed[femur]);
        assert!(!meshes.meshed[model.body_index("tibia_r").unwrap()]);
        assert!(meshes.meshed[model.body_index("femur_l").unwrap()]);
        let note = meshes.note.expect("a note");
        assert!(!note.contains('\n'));
        assert!(note.contains("nowhere.vtp not found"), "{note}");
        assert!(note.contains("tibia_r.vtp:1: XML is not well formed"), "{note}");
    }

    #[test]
    fn shipped_meshes_face_outward() {
        for name in embedded_mesh_names() {
            let mesh = embedded_parsed(name).unwrap().unwrap();
            assert_eq!(orientation(&mesh.positions, &mesh.triangles), 1.0, "{name}");
        }
    }
}
