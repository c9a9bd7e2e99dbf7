//! OpenSim `ExternalLoads` files (the `.xml` that names ground reactions and their data file):
//! which body each force acts on, the frames its force, point and torque are expressed in, and the
//! data columns that carry them, with the values at any time by linear interpolation of the data.
//!
//! ```xml
//! <OpenSimDocument Version="20302">
//!   <ExternalLoads name="Ex2">
//!     <objects>
//!       <ExternalForce name="ExternalForce_1">
//!         <applied_to_body> calcn_r </applied_to_body>
//!         <force_expressed_in_body> ground </force_expressed_in_body>
//!         <point_expressed_in_body> ground </point_expressed_in_body>
//!         <force_identifier> ground_force_v </force_identifier>   <!-- ground_force_vx/vy/vz -->
//!         <point_identifier> ground_force_p </point_identifier>
//!         <torque_identifier> ground_torque_ </torque_identifier>
//!       </ExternalForce>
//!     </objects>
//!     <datafile> subject01_walk1_grf.mot </datafile>              <!-- relative to the .xml -->
//!   </ExternalLoads>
//! </OpenSimDocument>
//! ```
//!
//! What is read, and how it differs from OpenSim:
//! - `applied_to_body`, `force_expressed_in_body`, `point_expressed_in_body` (OpenSim 4's
//!   `socket_…` spellings and component paths such as `/bodyset/calcn_r` are accepted too; the
//!   last path component names the body). Empty frame names mean ground, as in OpenSim.
//! - `force_identifier`, `point_identifier`, `torque_identifier`: column-name prefixes. The
//!   columns are `<id>x`, `<id>y`, `<id>z` when all three exist; otherwise, as OpenSim does, the
//!   labels that start with the prefix, which must be exactly three (taken in file order). An
//!   empty identifier means no such data: no force, no torque, or — for the point — the origin of
//!   the body the force is applied to (OpenSim's rule).
//! - The torque is expressed in the force's frame (OpenSim's rule).
//! - `isDisabled` true or `appliesForce` false: the force is skipped.
//! - `data_source_name` is recorded but not used: the `<datafile>` of the `ExternalLoads` supplies
//!   every force, as it overrides the individual data sources in OpenSim.
//! - `external_loads_model_kinematics_file` and `lowpass_cutoff_frequency_for_load_kinematics`
//!   are recorded (see [`ExternalLoads::model_kinematics_file`]) but not used: poses for loads
//!   expressed in bodies come from the caller (see [`ExternalLoads::loads_at`]), who has the
//!   motion being analysed.
//! - Values between data rows are interpolated linearly; OpenSim fits interpolating cubic splines
//!   (`GCVSpline`, degree 3) to the data instead, which differs slightly between rows and not at
//!   all at the rows. Outside the data's time range the first or last row holds (see
//!   [`ExternalLoads::time_range`] to warn about it).
//!
//! Errors name the `.xml` (or data file), the line and, for data, the column: an unknown body, a
//! missing or ambiguous column, an unreadable data file, malformed XML, or a value that is not a
//! finite number in a column a force uses.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use roxmltree::{Document, Node};

use crate::error::{ModelError, ModelResult};
use crate::model::Model;
use crate::storage::Storage;

/// The frame a vector or point is expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadFrame {
    /// The ground (inertial) frame.
    Ground,
    /// The frame of a model body (index into `Model::bodies`).
    Body(usize),
}

/// One `ExternalForce` of the file, resolved against a model and the data columns.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalLoadSpec {
    /// The force's `name` attribute.
    pub name: String,
    /// The body it acts on (index into `Model::bodies`).
    pub body: usize,
    /// The frame the force and torque columns are expressed in.
    pub force_frame: LoadFrame,
    /// The frame the point columns are expressed in.
    pub point_frame: LoadFrame,
    /// Data columns (indices into the data table's labels) of the force's x, y, z, if any.
    pub force_columns: Option<[usize; 3]>,
    /// Data columns of the point of application, if any (else the body's origin).
    pub point_columns: Option<[usize; 3]>,
    /// Data columns of the free torque, if any.
    pub torque_columns: Option<[usize; 3]>,
    /// `data_source_name` as written (unused).
    pub data_source_name: String,
    /// The line of the `<ExternalForce>` element in the `.xml`.
    pub line: usize,
}

/// A load at one instant, every vector in ground: `force` applied at `point`, plus a free
/// `torque`, acting on `body`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedLoad {
    /// The body it acts on (index into `Model::bodies`).
    pub body: usize,
    /// Point of application in ground (m).
    pub point: DVec3,
    /// Force in ground (N).
    pub force: DVec3,
    /// Free torque in ground (N·m).
    pub torque: DVec3,
}

/// A body's pose in ground: `p_ground = rotation · p_body + origin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Rotation from the body frame to ground.
    pub rotation: DMat3,
    /// The body frame's origin in ground.
    pub origin: DVec3,
}

/// An `ExternalLoads` file with its data.
#[derive(Clone, Debug)]
pub struct ExternalLoads {
    /// The `name` attribute of `<ExternalLoads>`.
    pub name: String,
    /// The enabled forces, in file order.
    pub forces: Vec<ExternalLoadSpec>,
    /// The data table (time and columns), as read.
    pub data: Storage,
    /// Where the data came from (resolved path).
    pub data_file: PathBuf,
    /// `external_loads_model_kinematics_file`, if the file gives one (recorded, not used).
    pub model_kinematics_file: Option<String>,
    /// `lowpass_cutoff_frequency_for_load_kinematics`, if given (recorded, not used).
    pub lowpass_cutoff_for_load_kinematics: Option<f64>,
    /// The `.xml` the loads were read from.
    pub source: String,
}

fn elements<'a, 'input>(node: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(|n| n.is_element())
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    elements(node).find(|n| n.tag_name().name() == name)
}

fn node_text<'a>(node: Node<'a, '_>) -> &'a str {
    node.text().unwrap_or("").trim()
}

/// The body a frame property names: the last component of a path like `/bodyset/calcn_r`.
fn last_component(path: &str) -> &str {
    path.trim().rsplit('/').next().unwrap_or("").trim()
}

struct Reader<'a, 'input> {
    doc: &'a Document<'input>,
    source: &'a str,
    model: &'a Model,
}

impl<'a, 'input> Reader<'a, 'input> {
    fn line(&self, node: Node) -> usize {
        self.doc.text_pos_at(node.range().start).row as usize
    }

    fn err(&self, node: Node, message: impl Into<String>) -> ModelError {
        ModelError::at(self.source, Some(self.line(node)), message)
    }

    /// The first of the given child elements present, with its text.
    fn property(&self, node: Node<'a, 'input>, names: &[&str]) -> Option<(Node<'a, 'input>, &'a str)> {
        names.iter().find_map(|n| child(node, n)).map(|c| (c, node_text(c)))
    }

    fn boolean(&self, node: Node<'a, 'input>) -> ModelResult<bool> {
        match node_text(node).to_ascii_lowercase().as_str() {
            "true" | "1" => Ok(true),
            "false" | "0" => Ok(false),
            other => Err(self.err(
                node,
                format!("<{}>: '{other}' is not true or false", node.tag_name().name()),
            )),
        }
    }

    /// A frame property: ground when empty or `ground`, else a model body.
    fn frame(&self, node: Option<(Node<'a, 'input>, &'a str)>, force: &str, what: &str) -> ModelResult<LoadFrame> {
        let Some((node, value)) = node else {
            return Ok(LoadFrame::Ground);
        };
        let name = last_component(value);
        if name.is_empty() || name == "ground" {
            return Ok(LoadFrame::Ground);
        }
        self.body(node, name, force, what).map(LoadFrame::Body)
    }

    fn body(&self, node: Node<'a, 'input>, name: &str, force: &str, what: &str) -> ModelResult<usize> {
        self.model.body_index(name).ok_or_else(|| {
            let known: Vec<&str> = self.model.bodies.iter().take(8).map(|b| b.name.as_str()).collect();
            let more = if self.model.bodies.len() > known.len() {
                ", ..."
            } else {
                ""
            };
            self.err(
                node,
                format!(
                    "external force '{force}': {what} '{name}' is not a body of model '{}' (its bodies: {}{more})",
                    self.model.name,
                    known.join(", ")
                ),
            )
        })
    }

    /// Resolves a column identifier to three data columns.
    fn columns(
        &self,
        node: Option<(Node<'a, 'input>, &'a str)>,
        data: &Storage,
        data_file: &str,
        force: &str,
    ) -> ModelResult<Option<[usize; 3]>> {
        let Some((node, id)) = node else {
            return Ok(None);
        };
        if id.is_empty() || id.eq_ignore_ascii_case("unassigned") {
            return Ok(None);
        }
        let tag = node.tag_name().name();
        let exact: Vec<Option<usize>> = ["x", "y", "z"]
            .iter()
            .map(|axis| data.column_index(&format!("{id}{axis}")))
            .collect();
        if let [Some(x), Some(y), Some(z)] = exact[..] {
            return Ok(Some([x, y, z]));
        }
        let prefixed: Vec<usize> = (0..data.labels.len())
            .filter(|&c| data.labels[c].starts_with(id))
            .collect();
        if let [x, y, z] = prefixed[..] {
            return Ok(Some([x, y, z]));
        }
        let found = if prefixed.is_empty() {
            "none".to_string()
        } else {
            prefixed
                .iter()
                .map(|&c| format!("'{}'", data.labels[c]))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Err(self.err(
            node,
            format!(
                "external force '{force}': <{tag}> '{id}' needs columns '{id}x', '{id}y', '{id}z' (or exactly 3 columns starting with '{id}') in {data_file}; found {found}"
            ),
        ))
    }
}

impl ExternalLoads {
    /// Reads an `ExternalLoads` `.xml` and the data file its `<datafile>` names (relative to the
    /// `.xml`'s directory), resolving bodies against `model`.
    ///
    /// # Errors
    ///
    /// See the module documentation; every error names the file and line.
    pub fn load(path: &Path, model: &Model) -> ModelResult<ExternalLoads> {
        let (text, source) = crate::text_file::read_text(path, "an ExternalLoads .xml")?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Self::parse(&text, &source, model, |name| {
            let file = dir.join(name);
            let (table, _) = Storage::read_with_warnings(&file).map_err(|e| e.to_string())?;
            Ok((table, file))
        })
    }

    /// Parses the text of an `ExternalLoads` `.xml`; `source` names it in errors. `read_data`
    /// turns the `<datafile>` text into the table and the path it was read from (its error
    /// message is reported at the `<datafile>` line).
    ///
    /// # Errors
    ///
    /// See the module documentation.
    pub fn parse(
        text: &str,
        source: &str,
        model: &Model,
        read_data: impl FnOnce(&str) -> Result<(Storage, PathBuf), String>,
    ) -> ModelResult<ExternalLoads> {
        let options = roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        };
        let doc = Document::parse_with_options(text, options).map_err(|e| {
            ModelError::at(
                source,
                Some(e.pos().row as usize),
                format!("XML is not well formed: {e}"),
            )
        })?;
        let reader = Reader {
            doc: &doc,
            source,
            model,
        };
        let root = doc.root_element();
        let loads = if root.tag_name().name() == "ExternalLoads" {
            root
        } else {
            child(root, "ExternalLoads").ok_or_else(|| {
                reader.err(
                    root,
                    format!(
                        "no <ExternalLoads> element under <{}>: this is not an OpenSim external loads file",
                        root.tag_name().name()
                    ),
                )
            })?
        };
        let name = loads.attribute("name").unwrap_or("").to_string();
        let datafile = child(loads, "datafile").ok_or_else(|| {
            reader.err(
                loads,
                "<ExternalLoads> has no <datafile>: the file naming the force, point and torque columns",
            )
        })?;
        let data_name = node_text(datafile);
        if data_name.is_empty() {
            return Err(reader.err(datafile, "<datafile> is empty"));
        }
        let (data, data_file) =
            read_data(data_name).map_err(|e| reader.err(datafile, format!("<datafile> '{data_name}': {e}")))?;
        let data_label = data_file.display().to_string();
        for (row, pair) in data.time.windows(2).enumerate() {
            if pair[1] <= pair[0] {
                return Err(ModelError::at(
                    &data_label,
                    data.source_line_of_row(row + 1),
                    format!(
                        "time {} does not increase (previous row has {}): loads cannot be interpolated",
                        pair[1], pair[0]
                    ),
                ));
            }
        }
        if data.n_rows() == 0 {
            return Err(ModelError::at(&data_label, None, "the load data has no rows"));
        }

        let mut forces = Vec::new();
        let objects = child(loads, "objects");
        for f in objects.into_iter().flat_map(elements) {
            if f.tag_name().name() != "ExternalForce" {
                continue;
            }
            let fname = f.attribute("name").unwrap_or("").to_string();
            if let Some(d) = child(f, "isDisabled")
                && reader.boolean(d)?
            {
                continue;
            }
            if let Some(d) = child(f, "appliesForce")
                && !reader.boolean(d)?
            {
                continue;
            }
            let (body_node, body_value) = reader
                .property(f, &["applied_to_body", "socket_applied_to_body"])
                .ok_or_else(|| reader.err(f, format!("external force '{fname}' has no <applied_to_body>")))?;
            let body_name = last_component(body_value);
            if body_name.is_empty() || body_name == "ground" {
                return Err(reader.err(
                    body_node,
                    format!(
                        "external force '{fname}': applied_to_body must name a body of the model, not '{body_value}'"
                    ),
                ));
            }
            let body = reader.body(body_node, body_name, &fname, "applied_to_body")?;
            let force_frame = reader.frame(
                reader.property(f, &["force_expressed_in_body", "socket_force_expressed_in_body"]),
                &fname,
                "force_expressed_in_body",
            )?;
            let point_frame = reader.frame(
                reader.property(f, &["point_expressed_in_body", "socket_point_expressed_in_body"]),
                &fname,
                "point_expressed_in_body",
            )?;
            let force_columns =
                reader.columns(reader.property(f, &["force_identifier"]), &data, &data_label, &fname)?;
            let point_columns =
                reader.columns(reader.property(f, &["point_identifier"]), &data, &data_label, &fname)?;
            let torque_columns =
                reader.columns(reader.property(f, &["torque_identifier"]), &data, &data_label, &fname)?;
            for cols in [force_columns, point_columns, torque_columns].iter().flatten() {
                for &c in cols {
                    if let Some(row) = data.column(c).iter().position(|v| !v.is_finite()) {
                        return Err(ModelError::at(
                            &data_label,
                            data.source_line_of_row(row),
                            format!(
                                "column '{}' (used by external force '{fname}'): {} is not a finite number",
                                data.labels[c],
                                data.value(row, c)
                            ),
                        ));
                    }
                }
            }
            forces.push(ExternalLoadSpec {
                name: fname,
                body,
                force_frame,
                point_frame,
                force_columns,
                point_columns,
                torque_columns,
                data_source_name: reader
                    .property(f, &["data_source_name"])
                    .map(|(_, v)| v.to_string())
                    .unwrap_or_default(),
                line: reader.line(f),
            });
        }
        let model_kinematics_file = child(loads, "external_loads_model_kinematics_file")
            .map(|n| node_text(n).to_string())
            .filter(|s| !s.is_empty());
        let lowpass_cutoff_for_load_kinematics = match child(loads, "lowpass_cutoff_frequency_for_load_kinematics") {
            Some(n) => Some(node_text(n).parse::<f64>().map_err(|_| {
                reader.err(
                    n,
                    format!(
                        "<lowpass_cutoff_frequency_for_load_kinematics>: '{}' is not a number",
                        node_text(n)
                    ),
                )
            })?),
            None => None,
        };
        Ok(ExternalLoads {
            name,
            forces,
            data,
            data_file,
            model_kinematics_file,
            lowpass_cutoff_for_load_kinematics,
            source: source.to_string(),
        })
    }

    /// The first and last time of the data.
    pub fn time_range(&self) -> (f64, f64) {
        let t = &self.data.time;
        (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(0.0))
    }

    /// Whether any force needs body poses (a force, torque or point expressed in a body, or a
    /// point defaulting to the body's origin).
    pub fn needs_poses(&self) -> bool {
        self.forces.iter().any(|f| {
            f.force_frame != LoadFrame::Ground || f.point_frame != LoadFrame::Ground || f.point_columns.is_none()
        })
    }

    /// Row `k` and weight `w` so that a column's value at `t` is `(1−w)·v[k] + w·v[k+1]`
    /// (`w = 0` at and outside the ends).
    fn bracket(&self, t: f64) -> (usize, f64) {
        let time = &self.data.time;
        let n = time.len();
        if n < 2 || t.is_nan() || t <= time[0] {
            return (0, 0.0);
        }
        if t >= time[n - 1] {
            return (n - 1, 0.0);
        }
        // time[k] <= t < time[k + 1]
        let k = time.partition_point(|&x| x <= t) - 1;
        (k, (t - time[k]) / (time[k + 1] - time[k]))
    }

    fn vector(&self, cols: Option<[usize; 3]>, k: usize, w: f64) -> Option<DVec3> {
        let cols = cols?;
        let value = |c: usize| {
            let a = self.data.value(k, c);
            if w == 0.0 {
                a
            } else {
                a + w * (self.data.value(k + 1, c) - a)
            }
        };
        Some(DVec3::new(value(cols[0]), value(cols[1]), value(cols[2])))
    }

    /// The loads at time `t`, all in ground, appended to `out` (which is cleared first). `pose`
    /// gives a body's pose in ground for the current configuration; it is called only for bodies
    /// whose frames a force uses (see [`ExternalLoads::needs_poses`]).
    pub fn loads_at_into(&self, t: f64, mut pose: impl FnMut(usize) -> BodyPose, out: &mut Vec<AppliedLoad>) {
        out.clear();
        let (k, w) = self.bracket(t);
        for f in &self.forces {
            let raw_force = self.vector(f.force_columns, k, w).unwrap_or(DVec3::ZERO);
            let raw_torque = self.vector(f.torque_columns, k, w).unwrap_or(DVec3::ZERO);
            let (force, torque) = match f.force_frame {
                LoadFrame::Ground => (raw_force, raw_torque),
                LoadFrame::Body(b) => {
                    let r = pose(b).rotation;
                    (r * raw_force, r * raw_torque)
                }
            };
            let point = match (self.vector(f.point_columns, k, w), f.point_frame) {
                (Some(p), LoadFrame::Ground) => p,
                (Some(p), LoadFrame::Body(b)) => {
                    let x = pose(b);
                    x.rotation * p + x.origin
                }
                (None, _) => pose(f.body).origin,
            };
            out.push(AppliedLoad {
                body: f.body,
                point,
                force,
                torque,
            });
        }
    }

    /// The loads at time `t`, all in ground; see [`ExternalLoads::loads_at_into`].
    pub fn loads_at(&self, t: f64, pose: impl FnMut(usize) -> BodyPose) -> Vec<AppliedLoad> {
        let mut out = Vec::with_capacity(self.forces.len());
        self.loads_at_into(t, pose, &mut out);
        out
    }
}
