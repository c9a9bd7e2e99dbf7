//! Reader of VTK PolyData XML files (`.vtp`), the format of OpenSim's bone meshes, into
//! triangle meshes.
//!
//! Read: the `Points` of every `Piece` (`Float32` or `Float64`, 3 components), its `Polys`
//! (`connectivity` and `offsets`; polygons of more than 3 vertices are split into a fan from
//! their first vertex) and, when present, the `PointData` array named `Normals` (else each
//! vertex gets the area-weighted mean of its triangles' normals). Data arrays may be
//! `format="ascii"` or `format="binary"` (base64 of a byte-count header and the raw values, in
//! the file's `byte_order`, with the `header_type` `UInt32` or `UInt64`) when the file is not
//! compressed. `Verts` and `Lines` are not surfaces and are skipped.
//!
//! Rejected, with `FILE:LINE: message` naming the element or attribute: XML that is not well
//! formed, a root that is not a `PolyData` `VTKFile`, a missing `Points`, a number that does not
//! parse or is not finite (the line is the number's own), a point count that differs from
//! `NumberOfPoints`, a connectivity index out of range, offsets that do not increase or do not
//! end at the connectivity's length, compressed or appended binary data, triangle strips.
//! Nothing panics on any input.

use std::path::Path;

use base64::Engine;
use glam::DVec3;
use roxmltree::{Document, Node};

use crate::error::{ModelError, ModelResult};

/// A triangle mesh as read from a `.vtp` file, in the file's own frame and units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<DVec3>,
    /// Triangles as indices into `positions`, counter-clockwise as the file lists them.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// The lower and upper corners of the positions' bounding box (`None` when empty).
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))),
        )
    }
}

/// Reads a `.vtp` file; errors name it by its path as given.
pub fn load_vtp(path: &Path) -> ModelResult<TriangleMesh> {
    let (text, source) = crate::text_file::read_text(path, "a .vtp file")?;
    parse_vtp(&text, &source)
}

/// Parses the text of a `.vtp` file; `source` names it in errors.
pub fn parse_vtp(text: &str, source: &str) -> ModelResult<TriangleMesh> {
    let doc = Document::parse(text).map_err(|e| {
        ModelError::at(
            source,
            Some(e.pos().row as usize),
            format!("XML is not well formed: {e}"),
        )
    })?;
    Reader { doc: &doc, source }.read()
}

/// The numeric types a `DataArray` may declare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
}

impl Scalar {
    fn from_name(name: &str) -> Option<Scalar> {
        Some(match name {
            "Int8" | "Char" => Scalar::Int8,
            "UInt8" | "UnsignedChar" => Scalar::UInt8,
            "Int16" | "Short" => Scalar::Int16,
            "UInt16" | "UnsignedShort" => Scalar::UInt16,
            "Int32" | "Int" => Scalar::Int32,
            "UInt32" | "UnsignedInt" => Scalar::UInt32,
            "Int64" | "Long" | "LongLong" | "IdType" => Scalar::Int64,
            "UInt64" | "UnsignedLong" | "UnsignedLongLong" => Scalar::UInt64,
            "Float32" | "Float" => Scalar::Float32,
            "Float64" | "Double" => Scalar::Float64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::Int8 | Scalar::UInt8 => 1,
            Scalar::Int16 | Scalar::UInt16 => 2,
            Scalar::Int32 | Scalar::UInt32 | Scalar::Float32 => 4,
            Scalar::Int64 | Scalar::UInt64 | Scalar::Float64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::Float32 | Scalar::Float64)
    }

    /// One value from its bytes in the file's order (`bytes.len() == self.size()`).
    fn decode(self, bytes: &[u8], big_endian: bool) -> f64 {
        let mut b = [0u8; 8];
        let n = self.size();
        b[..n].copy_from_slice(&bytes[..n]);
        if big_endian {
            b[..n].reverse();
        }
        let half = |i: usize| [b[i], b[i + 1]];
        let word = || [b[0], b[1], b[2], b[3]];
        match self {
            Scalar::Int8 => b[0] as i8 as f64,
            Scalar::UInt8 => b[0] as f64,
            Scalar::Int16 => i16::from_le_bytes(half(0)) as f64,
            Scalar::UInt16 => u16::from_le_bytes(half(0)) as f64,
            Scalar::Int32 => i32::from_le_bytes(word()) as f64,
            Scalar::UInt32 => u32::from_le_bytes(word()) as f64,
            Scalar::Int64 => i64::from_le_bytes(b) as f64,
            Scalar::UInt64 => u64::from_le_bytes(b) as f64,
            Scalar::Float32 => f32::from_le_bytes(word()) as f64,
            Scalar::Float64 => f64::from_le_bytes(b),
        }
    }
}

/// A data array's values with the line each came from (binary values: the element's line).
struct Values {
    values: Vec<f64>,
    lines: Vec<usize>,
}

struct Reader<'a, 'input> {
    doc: &'a Document<'input>,
    source: &'a str,
}

fn elements<'a, 'input>(node: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(|n| n.is_element())
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    elements(node).find(|n| n.tag_name().name() == name)
}

/// How a `DataArray` is named in messages: `DataArray 'connectivity'`, or its parent's name.
fn array_label(array: Node) -> String {
    match array.attribute("Name") {
        Some(name) => format!("DataArray '{name}'"),
        None => format!(
            "DataArray in <{}>",
            array.parent_element().map_or("?", |p| p.tag_name().name())
        ),
    }
}

impl<'a, 'input> Reader<'a, 'input> {
    fn line_at(&self, pos: usize) -> usize {
        self.doc.text_pos_at(pos).row as usize
    }

    fn line(&self, node: Node) -> usize {
        self.line_at(node.range().start)
    }

    fn err(&self, node: Node, message: impl Into<String>) -> ModelError {
        ModelError::at(self.source, Some(self.line(node)), message)
    }

    fn read(&self) -> ModelResult<TriangleMesh> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "VTKFile" {
            return Err(self.err(
                root,
                format!("root element <{}> is not <VTKFile>", root.tag_name().name()),
            ));
        }
        match root.attribute("type") {
            Some("PolyData") => {}
            other => {
                return Err(self.err(
                    root,
                    format!("VTKFile type '{}' is not 'PolyData'", other.unwrap_or("(missing)")),
                ));
            }
        }
        let big_endian = match root.attribute("byte_order") {
            None | Some("LittleEndian") => false,
            Some("BigEndian") => true,
            Some(other) => {
                return Err(self.err(
                    root,
                    format!("VTKFile byte_order '{other}' is neither LittleEndian nor BigEndian"),
                ));
            }
        };
        let header = match root.attribute("header_type") {
            None | Some("UInt32") => Scalar::UInt32,
            Some("UInt64") => Scalar::UInt64,
            Some(other) => {
                return Err(self.err(
                    root,
                    format!("VTKFile header_type '{other}' is neither UInt32 nor UInt64"),
                ));
            }
        };
        let format = Format {
            big_endian,
            header,
            compressor: root.attribute("compressor"),
        };
        let poly = child(root, "PolyData").ok_or_else(|| self.err(root, "VTKFile has no <PolyData>"))?;
        let mut mesh = TriangleMesh::default();
        let mut pieces = 0;
        for piece in elements(poly).filter(|n| n.tag_name().name() == "Piece") {
            self.read_piece(piece, &format, &mut mesh)?;
            pieces += 1;
        }
        if pieces == 0 {
            return Err(self.err(poly, "PolyData has no <Piece>"));
        }
        Ok(mesh)
    }

    fn read_piece(&self, piece: Node<'a, 'input>, format: &Format, mesh: &mut TriangleMesh) -> ModelResult<()> {
        let count = |name: &str| -> ModelResult<usize> {
            match piece.attribute(name) {
                None => Ok(0),
                Some(v) => v
                    .trim()
                    .parse::<usize>()
                    .map_err(|_| self.err(piece, format!("Piece attribute {name}='{v}' is not a count"))),
            }
        };
        let n_points = count("NumberOfPoints")?;
        let n_polys = count("NumberOfPolys")?;
        let points = child(piece, "Points").ok_or_else(|| self.err(piece, "Piece has no <Points>"))?;
        let array = child(points, "DataArray").ok_or_else(|| self.err(points, "<Points> has no DataArray"))?;
        let positions = self.vectors(array, format, n_points, "points")?;
        if let Some(strips) = child(piece, "Strips")
            && child(strips, "DataArray").is_some()
            && count("NumberOfStrips")? > 0
        {
            return Err(self.err(strips, "<Strips>: triangle strips are not supported (only Polys)"));
        }
        let base = mesh.positions.len();
        let mut triangles = Vec::new();
        if let Some(polys) = child(piece, "Polys") {
            triangles = self.polygons(polys, format, n_points, n_polys)?;
        } else if n_polys > 0 {
            return Err(self.err(piece, format!("Piece has NumberOfPolys={n_polys} but no <Polys>")));
        }
        let normal_array = child(piece, "PointData").and_then(|pd| {
            let name = pd.attribute("Normals").unwrap_or("Normals");
            elements(pd).find(|a| a.tag_name().name() == "DataArray" && a.attribute("Name") == Some(name))
        });
        let normals = match normal_array {
            Some(a) => self
                .vectors(a, format, n_points, "normals")?
                .into_iter()
                .map(|n| n.normalize_or_zero())
                .collect(),
            None => area_weighted_normals(&positions, &triangles),
        };
        let offset = |i: u32| -> ModelResult<u32> {
            u32::try_from(base + i as usize).map_err(|_| self.err(piece, "too many points in the file"))
        };
        for t in triangles {
            mesh.triangles.push([offset(t[0])?, offset(t[1])?, offset(t[2])?]);
        }
        mesh.positions.extend(positions);
        mesh.normals.extend(normals);
        Ok(())
    }

    /// A 3-component array of `expected` tuples.
    fn vectors(
        &self,
        array: Node<'a, 'input>,
        format: &Format,
        expected: usize,
        what: &str,
    ) -> ModelResult<Vec<DVec3>> {
        let label = array_label(array);
        let components = array.attribute("NumberOfComponents").unwrap_or("1").trim();
        if components != "3" {
            return Err(self.err(
                array,
                format!("{label}: NumberOfComponents='{components}', the {what} need 3"),
            ));
        }
        let scalar = self.scalar(array)?;
        if !scalar.is_float() {
            return Err(self.err(array, format!("{label}: the {what} need type Float32 or Float64")));
        }
        let values = self.values(array, format, scalar)?.values;
        if values.len() != 3 * expected {
            return Err(self.err(
                array,
                format!(
                    "{label}: {} values for {expected} {what} (NumberOfPoints), expected {}",
                    values.len(),
                    3 * expected
                ),
            ));
        }
        Ok(values.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect())
    }

    /// The triangles of `<Polys>`: polygons fanned from their first vertex.
    fn polygons(
        &self,
        polys: Node<'a, 'input>,
        format: &Format,
        n_points: usize,
        n_polys: usize,
    ) -> ModelResult<Vec<[u32; 3]>> {
        let named = |name: &str| {
            elements(polys)
                .find(|a| a.tag_name().name() == "DataArray" && a.attribute("Name") == Some(name))
                .ok_or_else(|| self.err(polys, format!("<Polys> has no DataArray '{name}'")))
        };
        let connectivity_node = named("connectivity")?;
        let offsets_node = named("offsets")?;
        let connectivity = self.indices(connectivity_node, format)?;
        let offsets = self.indices(offsets_node, format)?;
        let mut indices = Vec::with_capacity(connectivity.values.len());
        for (k, &v) in connectivity.values.iter().enumerate() {
            if v < 0.0 || v >= n_points as f64 {
                return Err(ModelError::at(
                    self.source,
                    Some(connectivity.lines[k]),
                    format!("DataArray 'connectivity': index {v} out of range ({n_points} points)"),
                ));
            }
            indices.push(v as u32);
        }
        // A leading 0 (the layout of newer VTK writers) starts the first polygon.
        let mut ends: &[f64] = &offsets.values;
        let mut lines: &[usize] = &offsets.lines;
        if ends.first() == Some(&0.0) {
            ends = &ends[1..];
            lines = &lines[1..];
        }
        if ends.len() != n_polys {
            return Err(self.err(
                offsets_node,
                format!(
                    "DataArray 'offsets': {} polygons, the Piece's NumberOfPolys is {n_polys}",
                    ends.len()
                ),
            ));
        }
        let mut triangles = Vec::with_capacity(indices.len());
        let mut start = 0usize;
        for (k, &end) in ends.iter().enumerate() {
            if end <= start as f64 || end > indices.len() as f64 {
                let why = if end <= start as f64 {
                    format!("offset {end} does not increase (previous {start})")
                } else {
                    format!("offset {end} is past the connectivity's {} indices", indices.len())
                };
                return Err(ModelError::at(
                    self.source,
                    Some(lines[k]),
                    format!("DataArray 'offsets': {why}"),
                ));
            }
            let end = end as usize;
            let polygon = &indices[start..end];
            for i in 1..polygon.len().saturating_sub(1) {
                triangles.push([polygon[0], polygon[i], polygon[i + 1]]);
            }
            start = end;
        }
        if start != indices.len() {
            return Err(self.err(
                offsets_node,
                format!(
                    "DataArray 'offsets': the last offset is {start}, the connectivity has {} indices",
                    indices.len()
                ),
            ));
        }
        Ok(triangles)
    }

    /// An integer array's values.
    fn indices(&self, array: Node<'a, 'input>, format: &Format) -> ModelResult<Values> {
        let scalar = self.scalar(array)?;
        if scalar.is_float() {
            return Err(self.err(array, format!("{}: type must be an integer type", array_label(array))));
        }
        let values = self.values(array, format, scalar)?;
        if let Some(k) = values.values.iter().position(|v| v.fract() != 0.0) {
            return Err(ModelError::at(
                self.source,
                Some(values.lines[k]),
                format!("{}: '{}' is not an integer", array_label(array), values.values[k]),
            ));
        }
        Ok(values)
    }

    fn scalar(&self, array: Node<'a, 'input>) -> ModelResult<Scalar> {
        let name = array.attribute("type").unwrap_or("");
        Scalar::from_name(name).ok_or_else(|| self.err(array, format!("{}: unknown type '{name}'", array_label(array))))
    }

    fn values(&self, array: Node<'a, 'input>, format: &Format, scalar: Scalar) -> ModelResult<Values> {
        match array.attribute("format").unwrap_or("ascii") {
            "ascii" => self.ascii_values(array),
            "binary" => self.binary_values(array, format, scalar),
            "appended" => Err(self.err(
                array,
                format!(
                    "{}: format 'appended' is not supported (ascii or binary only)",
                    array_label(array)
                ),
            )),
            other => Err(self.err(array, format!("{}: unknown format '{other}'", array_label(array)))),
        }
    }

    fn ascii_values(&self, array: Node<'a, 'input>) -> ModelResult<Values> {
        let mut out = Values {
            values: Vec::new(),
            lines: Vec::new(),
        };
        for text in array.children().filter(|n| n.is_text()) {
            let body = text.text().unwrap_or("");
            let mut line = self.line_at(text.range().start);
            let mut rest = body;
            while !rest.is_empty() {
                let skipped = rest.len() - rest.trim_start().len();
                line += rest[..skipped].matches('\n').count();
                rest = &rest[skipped..];
                let len = rest.find(|c: char| c.is_ascii_whitespace()).unwrap_or(rest.len());
                if len == 0 {
                    break;
                }
                let token = &rest[..len];
                rest = &rest[len..];
                let v: f64 = token.parse().map_err(|_| {
                    ModelError::at(
                        self.source,
                        Some(line),
                        format!("{}: '{token}' is not a number", array_label(array)),
                    )
                })?;
                if !v.is_finite() {
                    return Err(ModelError::at(
                        self.source,
                        Some(line),
                        format!("{}: '{token}' is not finite", array_label(array)),
                    ));
                }
                out.values.push(v);
                out.lines.push(line);
            }
        }
        Ok(out)
    }

    fn binary_values(&self, array: Node<'a, 'input>, format: &Format, scalar: Scalar) -> ModelResult<Values> {
        let label = array_label(array);
        if let Some(c) = format.compressor {
            return Err(self.err(
                array,
                format!("{label}: compressed binary data ({c}) is not supported (ascii or uncompressed binary only)"),
            ));
        }
        let text: String = array
            .children()
            .filter(|n| n.is_text())
            .filter_map(|n| n.text())
            .flat_map(|t| t.chars().filter(|c| !c.is_ascii_whitespace()))
            .collect();
        let engine = base64::engine::general_purpose::STANDARD;
        let header_size = format.header.size();
        // Header and data in one base64 stream, or each encoded on its own.
        let header_chars = header_size.div_ceil(3) * 4;
        let split = || -> Option<Vec<u8>> {
            let head = engine.decode(text.get(..header_chars)?).ok()?;
            let mut body = engine.decode(text.get(header_chars..)?).ok()?;
            let mut all = head;
            all.append(&mut body);
            Some(all)
        };
        let declared = |bytes: &[u8]| -> Option<usize> {
            let head = bytes.get(..header_size)?;
            usize::try_from(format.header.decode(head, format.big_endian) as u64).ok()
        };
        let bytes = engine
            .decode(text.as_bytes())
            .ok()
            .filter(|b| declared(b).is_some_and(|n| b.len() == header_size + n))
            .or_else(|| split().filter(|b| declared(b).is_some_and(|n| b.len() == header_size + n)))
            .ok_or_else(|| {
                self.err(
                    array,
                    format!(
                        "{label}: binary data is not base64 of a {header_size}-byte length header and that many bytes"
                    ),
                )
            })?;
        let data = &bytes[header_size..];
        let size = scalar.size();
        if data.len() % size != 0 {
            return Err(self.err(
                array,
                format!(
                    "{label}: {} bytes is not a whole number of {size}-byte values",
                    data.len()
                ),
            ));
        }
        let line = self.line(array);
        let mut out = Values {
            values: Vec::with_capacity(data.len() / size),
            lines: Vec::with_capacity(data.len() / size),
        };
        for chunk in data.chunks_exact(size) {
            let v = scalar.decode(chunk, format.big_endian);
            if !v.is_finite() {
                return Err(self.err(array, format!("{label}: a value is not finite")));
            }
            out.values.push(v);
            out.lines.push(line);
        }
        Ok(out)
    }
}

/// The file-wide layout of binary data.
struct Format<'a> {
    big_endian: bool,
    header: Scalar,
    compressor: Option<&'a str>,
}

/// Unit vertex normals: at each vertex the sum of its triangles' area-weighted normals.
pub fn area_weighted_normals(positions: &[DVec3], triangles: &[[u32; 3]]) -> Vec<DVec3> {
    let mut normals = vec![DVec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions.get(i as usize).copied().unwrap_or(DVec3::ZERO));
        // Twice the area times the unit normal.
        let n = (b - a).cross(c - a);
        for &i in t {
            if let Some(slot) = normals.get_mut(i as usize) {
                *slot += n;
            }
        }
    }
    normals.iter().map(|n| n.normalize_or_zero()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square split as one quad and a triangle over it, with the given arrays' bodies.
    fn file(points: &str, connectivity: &str, offsets: &str, polys: usize) -> String {
        format!(
            r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="5" NumberOfPolys="{polys}">
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">
{points}
        </DataArray>
      </Points>
      <Polys>
        <DataArray type="Int32" Name="connectivity" format="ascii">
{connectivity}
        </DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">
{offsets}
        </DataArray>
      </Polys>
    </Piece>
  </PolyData>
</VTKFile>
"#
        )
    }

    const POINTS: &str = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1";

    #[test]
    fn a_quad_and_a_triangle() {
        let mesh = parse_vtp(&file(POINTS, "0 1 2 3\n0 1 4", "4 7", 2), "square.vtp").expect("parses");
        assert_eq!(mesh.positions.len(), 5);
        assert_eq!(mesh.positions[4], DVec3::new(0.5, 0.5, 1.0));
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
        // No normals in the file: the quad's vertices 2 and 3 see only +z.
        assert!((mesh.normals[2] - DVec3::Z).length() < 1e-12);
        assert!((mesh.normals[3] - DVec3::Z).length() < 1e-12);
        // Vertex 4 is only on the triangle (0, 1, 4), whose normal is −y·… normalized.
        let expected = (DVec3::X).cross(DVec3::new(0.5, 0.5, 1.0)).normalize();
        assert!((mesh.normals[4] - expected).length() < 1e-12);
        assert_eq!(mesh.bounds(), Some((DVec3::ZERO, DVec3::ONE)));
    }

    #[test]
    fn normals_from_point_data_and_a_leading_zero_offset() {
        let text = file(POINTS, "0 1 2", "0 3", 1).replace(
            "      <Polys>",
            "      <PointData Normals=\"N\">\n        <DataArray type=\"Float64\" Name=\"N\" \
             NumberOfComponents=\"3\" format=\"ascii\">0 0 2 0 0 1 0 0 1 0 0 1 1 0 0</DataArray>\n      \
             </PointData>\n      <Polys>",
        );
        let mesh = parse_vtp(&text, "n.vtp").expect("parses");
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(mesh.normals[0], DVec3::Z);
        assert_eq!(mesh.normals[4], DVec3::X);
    }

    #[test]
    fn binary_points_decode() {
        let values: [f32; 15] = [0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0., 0.5, 0.5, 1.];
        let mut bytes = (60u32).to_le_bytes().to_vec();
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let engine = base64::engine::general_purpose::STANDARD;
        let one = engine.encode(&bytes);
        let two = format!("{}{}", engine.encode(&bytes[..4]), engine.encode(&bytes[4..]));
        for encoded in [one, two] {
            let text = file(&encoded, "0 1 2", "3", 1).replace(
                "NumberOfComponents=\"3\" format=\"ascii\"",
                "NumberOfComponents=\"3\" format=\"binary\"",
            );
            let mesh = parse_vtp(&text, "b.vtp").expect("binary parses");
            assert_eq!(mesh.positions[4], DVec3::new(0.5, 0.5, 1.0));
        }
        let compressed = file(&engine.encode(&bytes), "0 1 2", "3", 1)
            .replace(
                "NumberOfComponents=\"3\" format=\"ascii\"",
                "NumberOfComponents=\"3\" format=\"binary\"",
            )
            .replace("byte_order=", "compressor=\"vtkZLibDataCompressor\" byte_order=");
        let e = parse_vtp(&compressed, "z.vtp").unwrap_err().to_string();
        assert!(
            e.starts_with("z.vtp:6: DataArray in <Points>: compressed binary data"),
            "{e}"
        );
    }

    fn error(text: &str) -> String {
        parse_vtp(text, "bad.vtp").unwrap_err().to_string()
    }

    #[test]
    fn malformed_files_name_the_line_and_the_array() {
        // A truncated number on the points' third line (file line 9).
        let e = error(&file("0 0 0\n1 0 0.\n1 1 -\n0 1 0\n0.5 0.5 1", "0 1 2", "3", 1));
        assert_eq!(e, "bad.vtp:9: DataArray in <Points>: '-' is not a number");
        let e = error(&file(POINTS, "0 1 2\n0 1 9", "3 6", 2));
        assert_eq!(
            e,
            "bad.vtp:17: DataArray 'connectivity': index 9 out of range (5 points)"
        );
        let e = error(&file(POINTS, "0 1 2 0 1 4", "3 3", 2));
        assert_eq!(
            e,
            "bad.vtp:19: DataArray 'offsets': offset 3 does not increase (previous 3)"
        );
        let e = error(&file(POINTS, "0 1 2 0 1 4", "3 5", 2));
        assert!(
            e.starts_with("bad.vtp:18: DataArray 'offsets': the last offset is 5"),
            "{e}"
        );
        let e = error(&file(POINTS, "0 1 2", "3 4", 2));
        assert_eq!(
            e,
            "bad.vtp:19: DataArray 'offsets': offset 4 is past the connectivity's 3 indices"
        );
        let e = error(&file("0 0 0 1 0 0", "0 1 2", "3", 1));
        assert!(
            e.starts_with("bad.vtp:6: DataArray in <Points>: 6 values for 5 points"),
            "{e}"
        );
        let no_points = file(POINTS, "0 1 2", "3", 1);
        let start = no_points.find("<Points>").unwrap();
        let end = no_points.find("</Points>").unwrap() + "</Points>".len();
        let e = error(&format!("{}{}", &no_points[..start], &no_points[end..]));
        assert_eq!(e, "bad.vtp:4: Piece has no <Points>");
        let e = error("<VTKFile type=\"UnstructuredGrid\"><PolyData/></VTKFile>");
        assert_eq!(e, "bad.vtp:1: VTKFile type 'UnstructuredGrid' is not 'PolyData'");
        assert!(error("<VTKFile type=\"PolyData\"><PolyData>").starts_with("bad.vtp:1: XML is not well formed"));
        let e = error(&file(POINTS, "0 1 2", "3", 1).replace("0.5 0.5 1", "0.5 0.5 inf"));
        assert_eq!(e, "bad.vtp:11: DataArray in <Points>: 'inf' is not finite");
    }

    #[test]
    fn the_shipped_right_femur() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/geometry/femur_r.vtp");
        let mesh = load_vtp(&path).expect("femur_r.vtp parses");
        assert_eq!(mesh.positions.len(), 456);
        assert_eq!(mesh.triangles.len(), 908);
        let (lo, hi) = mesh.bounds().expect("points");
        // From the hip (femoral head at the origin) down to the knee, 43 cm below.
        assert!(lo.y < -0.42 && lo.y > -0.44, "{lo}");
        assert!(hi.y > 0.0 && hi.y < 0.05, "{hi}");
        assert!(mesh.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-9));
    }
}
