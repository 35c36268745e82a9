//! ParaView output: VTK XML UnstructuredGrid (`.vtu`) files and ParaView
//! collection (`.pvd`) time-series indices.
//!
//! A `.vtu` file holds one snapshot of a triangle mesh (points `(x, y, 0)`,
//! VTK triangle cells of type 5) with point and cell data. The heavy arrays
//! are stored in an `<AppendedData encoding="base64">` block with
//! `header_type="UInt64"`, little endian: `Float64` for coordinates and
//! fields, `Int64` for connectivity and offsets, `UInt8` for cell types; each
//! array (its byte count, then its values) is one base64 block, and its
//! `offset` counts characters from the `_` marker.
//!
//! Why base64 rather than raw bytes: VTK and ParaView read both, but meshio
//! (5.3.5, the Python ecosystem's converter) rewrites raw appended data to
//! base64 and relabels each array's `offset` by searching for the old value,
//! which goes wrong whenever a new (character) offset equals a later array's
//! old (byte) offset: it then reads another array's data, depending on the
//! node count (5 of 11 meshes between 224 and 1870 nodes failed). Appended
//! base64 it reads as written. The price is a third more bytes per file.
//!
//! With [`VtuCompression::Zlib`] the file declares `compressor="vtkZLibDataCompressor"`
//! and each array is cut into blocks of 32 KiB (the last one partial), each compressed
//! with zlib. An array is then its compression header — UInt64 words: the number of
//! blocks, the block size, the size of a partial last block (0 when it is full), and the
//! compressed size of each block — as one base64 block, followed by the compressed blocks
//! as another (VTK's own layout for encoded appended data, which meshio also reads).
//!
//! Both kinds of file are written atomically: the content goes to a
//! temporary file in the destination directory, which is flushed, synced and
//! then renamed over the destination, so readers (and a killed run) only ever
//! see a complete file.

use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// VTK cell type code of a linear triangle.
const VTK_TRIANGLE: u8 = 5;
/// VTK cell type code of a quadratic (six-node) triangle.
const VTK_QUADRATIC_TRIANGLE: u8 = 22;

/// The cells of a .vtu file.
#[derive(Debug, Clone, Copy)]
pub enum Cells<'a> {
    /// Linear triangles (VTK type 5).
    Triangles(&'a [[usize; 3]]),
    /// Quadratic triangles (VTK type 22): the three vertices, then the midpoints of the
    /// edges (0, 1), (1, 2) and (2, 0), the order of `fem::p2`.
    QuadraticTriangles(&'a [[usize; 6]]),
}

impl<'a> Cells<'a> {
    /// Number of cells.
    pub fn len(&self) -> usize {
        match self {
            Cells::Triangles(t) => t.len(),
            Cells::QuadraticTriangles(t) => t.len(),
        }
    }

    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn nodes_per_cell(&self) -> usize {
        match self {
            Cells::Triangles(_) => 3,
            Cells::QuadraticTriangles(_) => 6,
        }
    }

    fn vtk_type(&self) -> u8 {
        match self {
            Cells::Triangles(_) => VTK_TRIANGLE,
            Cells::QuadraticTriangles(_) => VTK_QUADRATIC_TRIANGLE,
        }
    }

    fn connectivity(self) -> &'a [usize] {
        match self {
            Cells::Triangles(t) => t.as_flattened(),
            Cells::QuadraticTriangles(t) => t.as_flattened(),
        }
    }
}

/// Uncompressed bytes per zlib block (VTK's default).
const ZLIB_BLOCK: usize = 32 * 1024;

/// How the arrays of a .vtu file are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VtuCompression {
    /// Raw little-endian values, base64 encoded.
    #[default]
    None,
    /// zlib-compressed blocks of 32 KiB, base64 encoded.
    Zlib,
}

/// The values of one field, one entry per point or per cell.
#[derive(Debug, Clone, Copy)]
pub enum FieldData<'a> {
    /// One scalar per entry.
    Scalar(&'a [f64]),
    /// A 2D vector per entry, written as 3 components with `z = 0`.
    Vector2(&'a [[f64; 2]]),
    /// A row-major 2x2 tensor `[xx, xy, yx, yy]` per entry, written as a
    /// 9-component VTK tensor whose z row and column are zero except the
    /// out-of-plane entry `zz`, the same for every entry.
    Tensor2 {
        /// The in-plane components.
        values: &'a [[f64; 4]],
        /// The out-of-plane diagonal entry (1 for a deformation gradient of
        /// a 2D body, 0 for a tensor the 2D model has no out-of-plane part of).
        zz: f64,
    },
}

impl FieldData<'_> {
    /// Number of entries (tuples), not of scalar components.
    pub fn len(&self) -> usize {
        match self {
            FieldData::Scalar(v) => v.len(),
            FieldData::Vector2(v) => v.len(),
            FieldData::Tensor2 { values, .. } => values.len(),
        }
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of components per entry in the file.
    fn components(&self) -> usize {
        match self {
            FieldData::Scalar(_) => 1,
            FieldData::Vector2(_) => 3,
            FieldData::Tensor2 { .. } => 9,
        }
    }
}

/// A named field attached to the points or the cells of a mesh.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// Array name shown in ParaView.
    pub name: &'a str,
    /// The values.
    pub data: FieldData<'a>,
}

impl<'a> Field<'a> {
    /// A scalar field.
    pub fn scalar(name: &'a str, values: &'a [f64]) -> Self {
        Self {
            name,
            data: FieldData::Scalar(values),
        }
    }

    /// A 2D vector field (written with z = 0).
    pub fn vector2(name: &'a str, values: &'a [[f64; 2]]) -> Self {
        Self {
            name,
            data: FieldData::Vector2(values),
        }
    }

    /// A 2×2 tensor field `[xx, xy, yx, yy]`, written as a 9-component VTK
    /// tensor with `zz = 0`: for a tensor the 2D model has no out-of-plane
    /// component of (stresses, diffusion tensors).
    pub fn tensor2(name: &'a str, values: &'a [[f64; 4]]) -> Self {
        Self::tensor2_with_zz(name, values, 0.0)
    }

    /// A 2×2 tensor field written as a 9-component VTK tensor with the
    /// out-of-plane entry `zz` (1 for the deformation gradient of a 2D body,
    /// so that the 3×3 determinant is J).
    pub fn tensor2_with_zz(name: &'a str, values: &'a [[f64; 4]], zz: f64) -> Self {
        Self {
            name,
            data: FieldData::Tensor2 { values, zz },
        }
    }
}

/// Errors of `.vtu` / `.pvd` writing.
#[derive(Debug, thiserror::Error)]
pub enum VtuError {
    /// The file (or its temporary sibling) could not be written or renamed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The destination path.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A field does not have one value per point (or per cell).
    #[error("field {name} has {got} values, expected {expected}")]
    Length {
        /// The field name.
        name: String,
        /// Number of values given.
        got: usize,
        /// Number of points (point data) or triangles (cell data).
        expected: usize,
    },
}

/// Writes one .vtu file: points (x, y, 0), triangle cells (VTK type 5),
/// point data and cell data, stored as `compression` says.
///
/// Every point field must have `points.len()` entries and every cell field
/// `triangles.len()` entries, otherwise [`VtuError::Length`] is returned and
/// nothing is written. Triangle indices are written as given (they are not
/// checked against the number of points). The file is written atomically.
///
/// # Errors
/// [`VtuError::Length`] for a field of the wrong length, [`VtuError::Io`] if
/// the file cannot be written.
pub fn write_vtu(
    path: &Path,
    points: &[[f64; 2]],
    triangles: &[[usize; 3]],
    point_data: &[Field],
    cell_data: &[Field],
    compression: VtuCompression,
) -> Result<(), VtuError> {
    write_vtu_cells(
        path,
        points,
        Cells::Triangles(triangles),
        point_data,
        cell_data,
        compression,
    )
}

/// As [`write_vtu`], for linear or quadratic triangles.
///
/// # Errors
/// As [`write_vtu`].
pub fn write_vtu_cells(
    path: &Path,
    points: &[[f64; 2]],
    cells: Cells,
    point_data: &[Field],
    cell_data: &[Field],
    compression: VtuCompression,
) -> Result<(), VtuError> {
    check_lengths(point_data, points.len())?;
    check_lengths(cell_data, cells.len())?;
    let blocks = collect_blocks(points, cells, point_data, cell_data);
    let io_err = |source| VtuError::Io {
        path: path.display().to_string(),
        source,
    };
    let compressed = match compression {
        VtuCompression::None => None,
        VtuCompression::Zlib => Some(
            blocks
                .iter()
                .map(|b| compress(&b.data))
                .collect::<std::io::Result<Vec<_>>>()
                .map_err(io_err)?,
        ),
    };
    let sizes: Vec<usize> = match &compressed {
        None => blocks
            .iter()
            .map(|b| 4 * (8 + b.data.byte_len()).div_ceil(3))
            .collect(),
        Some(c) => c.iter().map(ZlibArray::encoded_len).collect(),
    };
    let header = vtu_header(points.len(), cells.len(), &blocks, &sizes, compression);
    write_atomically(path, |w| {
        w.write_all(header.as_bytes())?;
        w.write_all(b"_")?;
        match &compressed {
            None => {
                for block in &blocks {
                    let mut raw = Vec::with_capacity(8 + block.data.byte_len());
                    write_block(&mut raw, &block.data)?;
                    w.write_all(&encode_base64(&raw))?;
                }
            }
            Some(arrays) => {
                for a in arrays {
                    let words: Vec<u8> = a.header().flat_map(u64::to_le_bytes).collect();
                    w.write_all(&encode_base64(&words))?;
                    w.write_all(&encode_base64(&a.data))?;
                }
            }
        }
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
    })
}

/// Bytes per piece of [`encode_base64`]: whole 3-byte groups, so that the pieces' encodings
/// join into the encoding of the whole.
const BASE64_PIECE: usize = 3 << 16;

/// `raw` as one base64 block (standard alphabet, padded at its end), encoded in parallel
/// pieces of [`BASE64_PIECE`] bytes: the same characters as one sequential encoding.
fn encode_base64(raw: &[u8]) -> Vec<u8> {
    use base64::Engine;
    let mut out = vec![0u8; 4 * raw.len().div_ceil(3)];
    out.par_chunks_mut(4 * BASE64_PIECE / 3)
        .zip(raw.par_chunks(BASE64_PIECE))
        .for_each(|(text, bytes)| {
            let written = base64::engine::general_purpose::STANDARD
                .encode_slice(bytes, text)
                .expect("the piece's text has its encoded length");
            debug_assert_eq!(written, text.len());
        });
    out
}

/// One array compressed: the uncompressed and compressed size of each block, the blocks.
struct ZlibArray {
    raw_len: usize,
    block_sizes: Vec<u64>,
    data: Vec<u8>,
}

impl ZlibArray {
    /// The compression header's UInt64 words.
    fn header(&self) -> impl Iterator<Item = u64> + '_ {
        let partial = self.raw_len % ZLIB_BLOCK;
        [
            self.block_sizes.len() as u64,
            ZLIB_BLOCK as u64,
            partial as u64,
        ]
        .into_iter()
        .chain(self.block_sizes.iter().copied())
    }

    /// Characters of its two base64 blocks.
    fn encoded_len(&self) -> usize {
        4 * (8 * (3 + self.block_sizes.len())).div_ceil(3) + 4 * self.data.len().div_ceil(3)
    }
}

/// The payload of `data` in zlib blocks of [`ZLIB_BLOCK`] bytes.
fn compress(data: &BlockData) -> std::io::Result<ZlibArray> {
    let mut raw = Vec::with_capacity(data.byte_len());
    write_payload(&mut raw, data)?;
    let compressed: Vec<Vec<u8>> = raw
        .par_chunks(ZLIB_BLOCK)
        .map(|chunk| {
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
            z.write_all(chunk)?;
            z.finish()
        })
        .collect::<std::io::Result<_>>()?;
    Ok(ZlibArray {
        raw_len: raw.len(),
        block_sizes: compressed.iter().map(|c| c.len() as u64).collect(),
        data: compressed.concat(),
    })
}

/// Returns the first field whose length differs from `expected` as an error.
fn check_lengths(fields: &[Field], expected: usize) -> Result<(), VtuError> {
    match fields.iter().find(|f| f.data.len() != expected) {
        Some(f) => Err(VtuError::Length {
            name: f.name.to_string(),
            got: f.data.len(),
            expected,
        }),
        None => Ok(()),
    }
}

/// Where a block of appended data belongs in the XML.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Section {
    PointData,
    CellData,
    Points,
    Cells,
}

/// The source of one appended binary block.
enum BlockData<'a> {
    Field(FieldData<'a>),
    Points(&'a [[f64; 2]]),
    /// All cells' node indices, `per` of them per cell.
    Connectivity(&'a [usize]),
    /// `n` cells of `per` nodes each.
    Offsets {
        n: usize,
        per: usize,
    },
    /// `n` cells of VTK type `code`.
    Types {
        n: usize,
        code: u8,
    },
}

impl BlockData<'_> {
    /// Size of the block payload in bytes (without the UInt64 header).
    fn byte_len(&self) -> usize {
        match self {
            BlockData::Field(d) => 8 * d.components() * d.len(),
            BlockData::Points(p) => 8 * 3 * p.len(),
            BlockData::Connectivity(c) => 8 * c.len(),
            BlockData::Offsets { n, .. } => 8 * n,
            BlockData::Types { n, .. } => *n,
        }
    }
}

/// One `<DataArray>` of the file together with its appended block.
struct Block<'a> {
    section: Section,
    name: &'a str,
    vtk_type: &'static str,
    components: usize,
    data: BlockData<'a>,
}

/// Lists the data arrays in file order.
fn collect_blocks<'a>(
    points: &'a [[f64; 2]],
    cells: Cells<'a>,
    point_data: &[Field<'a>],
    cell_data: &[Field<'a>],
) -> Vec<Block<'a>> {
    let field_block = |section: Section, f: &Field<'a>| Block {
        section,
        name: f.name,
        vtk_type: "Float64",
        components: f.data.components(),
        data: BlockData::Field(f.data),
    };
    let mut blocks: Vec<Block<'a>> = Vec::new();
    blocks.extend(
        point_data
            .iter()
            .map(|f| field_block(Section::PointData, f)),
    );
    blocks.extend(cell_data.iter().map(|f| field_block(Section::CellData, f)));
    blocks.push(Block {
        section: Section::Points,
        name: "Points",
        vtk_type: "Float64",
        components: 3,
        data: BlockData::Points(points),
    });
    let (n, per, code) = (cells.len(), cells.nodes_per_cell(), cells.vtk_type());
    let arrays = [
        (
            "connectivity",
            "Int64",
            BlockData::Connectivity(cells.connectivity()),
        ),
        ("offsets", "Int64", BlockData::Offsets { n, per }),
        ("types", "UInt8", BlockData::Types { n, code }),
    ];
    blocks.extend(arrays.into_iter().map(|(name, vtk_type, data)| Block {
        section: Section::Cells,
        name,
        vtk_type,
        components: 1,
        data,
    }));
    blocks
}

/// The XML part of the file, up to and including `<AppendedData ...>` and
/// the whitespace before the `_` marker.
fn vtu_header(
    n_points: usize,
    n_cells: usize,
    blocks: &[Block],
    encoded_sizes: &[usize],
    compression: VtuCompression,
) -> String {
    let mut offsets = Vec::with_capacity(blocks.len());
    let mut offset = 0usize;
    for size in encoded_sizes {
        offsets.push(offset);
        offset += size;
    }
    let arrays = |section: Section| -> String {
        blocks
            .iter()
            .zip(&offsets)
            .filter(|(b, _)| b.section == section)
            .map(|(b, off)| data_array_xml(b, *off))
            .collect()
    };
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\"",
    );
    if compression == VtuCompression::Zlib {
        s.push_str(" compressor=\"vtkZLibDataCompressor\"");
    }
    s.push_str(">\n");
    s.push_str("  <UnstructuredGrid>\n");
    s.push_str(&format!(
        "    <Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">\n"
    ));
    s.push_str("      <PointData>\n");
    s.push_str(&arrays(Section::PointData));
    s.push_str("      </PointData>\n      <CellData>\n");
    s.push_str(&arrays(Section::CellData));
    s.push_str("      </CellData>\n      <Points>\n");
    s.push_str(&arrays(Section::Points));
    s.push_str("      </Points>\n      <Cells>\n");
    s.push_str(&arrays(Section::Cells));
    s.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n");
    s.push_str("  <AppendedData encoding=\"base64\">\n   ");
    s
}

/// One `<DataArray .../>` element referring to appended data at `offset`.
fn data_array_xml(b: &Block, offset: usize) -> String {
    format!(
        "        <DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" \
         format=\"appended\" offset=\"{}\"/>\n",
        b.vtk_type,
        xml_escape(b.name),
        b.components,
        offset
    )
}

/// Escapes the characters that are special inside XML attribute values.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// Writes one appended block: UInt64 byte count, then the payload.
fn write_block<W: Write>(w: &mut W, data: &BlockData) -> std::io::Result<()> {
    w.write_all(&(data.byte_len() as u64).to_le_bytes())?;
    write_payload(w, data)
}

/// Writes the values of a block, little endian.
fn write_payload<W: Write>(w: &mut W, data: &BlockData) -> std::io::Result<()> {
    match data {
        BlockData::Field(FieldData::Scalar(v)) => write_f64s(w, v.iter().copied()),
        BlockData::Field(FieldData::Vector2(v)) => {
            write_f64s(w, v.iter().flat_map(|&[x, y]| [x, y, 0.0]))
        }
        BlockData::Field(FieldData::Tensor2 { values, zz }) => write_f64s(
            w,
            values
                .iter()
                .flat_map(|&[xx, xy, yx, yy]| [xx, xy, 0.0, yx, yy, 0.0, 0.0, 0.0, *zz]),
        ),
        BlockData::Points(p) => write_f64s(w, p.iter().flat_map(|&[x, y]| [x, y, 0.0])),
        BlockData::Connectivity(c) => write_i64s(w, c.iter().map(|&i| i as i64)),
        BlockData::Offsets { n, per } => write_i64s(w, (1..=*n).map(|i| (per * i) as i64)),
        BlockData::Types { n, code } => {
            let chunk = [*code; 4096];
            let mut left = *n;
            while left > 0 {
                let k = left.min(chunk.len());
                w.write_all(&chunk[..k])?;
                left -= k;
            }
            Ok(())
        }
    }
}

/// Writes `f64`s little endian.
fn write_f64s<W: Write>(w: &mut W, values: impl Iterator<Item = f64>) -> std::io::Result<()> {
    for v in values {
        w.write_all(&v.to_le_bytes())?;
    }
    Ok(())
}

/// Writes `i64`s little endian.
fn write_i64s<W: Write>(w: &mut W, values: impl Iterator<Item = i64>) -> std::io::Result<()> {
    for v in values {
        w.write_all(&v.to_le_bytes())?;
    }
    Ok(())
}

/// Writes `path` atomically ([`super::write_atomically`]).
fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<&mut File>) -> std::io::Result<()>,
) -> Result<(), VtuError> {
    super::write_atomically(path, body).map_err(|source| VtuError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// A .pvd time-series index. The file on disk is valid XML after every call
/// (rewrite to a temporary file in the same directory, fsync, rename over
/// the old one), so a killed run leaves a readable series.
#[derive(Debug, Clone)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdWriter {
    /// A writer for `path` with no entries yet; nothing is written until the
    /// first [`push`](Self::push).
    pub fn new(path: &Path) -> Self {
        Self::with_entries(path, Vec::new())
    }

    /// From existing entries, e.g. for resuming a run later: entries
    /// `(time, file name relative to the pvd's directory)`. Nothing is
    /// written until the next [`push`](Self::push).
    pub fn with_entries(path: &Path, entries: Vec<(f64, String)>) -> Self {
        PvdWriter {
            path: path.to_path_buf(),
            entries,
        }
    }

    /// The entries `(time, relative file name)` in the order they were added.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Rewrites the pvd atomically with the current entries (a resumed run drops the entries
    /// written after its checkpoint).
    ///
    /// # Errors
    /// [`VtuError::Io`] if the pvd cannot be written.
    pub fn rewrite(&self) -> Result<(), VtuError> {
        let xml = pvd_xml(&self.entries);
        write_atomically(&self.path, |w| w.write_all(xml.as_bytes()))
    }

    /// Appends `(time, file)` and rewrites the pvd atomically. The file name
    /// is relative to the pvd's directory. If writing fails the entry is not
    /// kept, so the writer still matches the file on disk.
    ///
    /// # Errors
    /// [`VtuError::Io`] if the pvd cannot be written.
    pub fn push(&mut self, time: f64, vtu_file_name: &str) -> Result<(), VtuError> {
        self.entries.push((time, vtu_file_name.to_string()));
        let xml = pvd_xml(&self.entries);
        let result = write_atomically(&self.path, |w| w.write_all(xml.as_bytes()));
        if result.is_err() {
            self.entries.pop();
        }
        result
    }
}

/// The complete text of a .pvd collection file.
fn pvd_xml(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
         \x20 <Collection>\n",
    );
    for (time, file) in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            format_time(*time),
            xml_escape(file)
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Shortest representation of `t` that parses back to the same `f64`:
/// plain decimal for moderate magnitudes, scientific notation otherwise.
fn format_time(t: f64) -> String {
    let a = t.abs();
    if t == 0.0 || (1e-4..1e15).contains(&a) || !t.is_finite() {
        format!("{t}")
    } else {
        format!("{t:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
        (
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    /// The pieces of the parallel encoding join into the one sequential encoding, at lengths
    /// on and around the piece boundaries (where the padding must appear only at the end).
    #[test]
    fn parallel_base64_is_the_sequential_encoding() {
        use base64::Engine;
        let p = BASE64_PIECE;
        for n in [0, 1, 2, 3, 4, p - 1, p, p + 1, p + 2, 2 * p + 1, 3 * p - 2] {
            let raw: Vec<u8> = (0..n).map(|i| (i * 131 + i / 7) as u8).collect();
            let expected = base64::engine::general_purpose::STANDARD.encode(&raw);
            assert_eq!(encode_base64(&raw), expected.as_bytes(), "length {n}");
        }
    }

    /// Splits a written file into its XML text and the appended base64 text.
    fn split(bytes: &[u8]) -> (String, &[u8]) {
        let marker = b"<AppendedData encoding=\"base64\">";
        let start = bytes
            .windows(marker.len())
            .position(|w| w == marker)
            .expect("appended data element");
        let underscore = start
            + bytes[start..]
                .iter()
                .position(|&b| b == b'_')
                .expect("underscore");
        (
            String::from_utf8(bytes[..underscore].to_vec()).expect("utf8 header"),
            &bytes[underscore + 1..],
        )
    }

    fn offset_of(xml: &str, name: &str) -> usize {
        let key = format!("Name=\"{name}\"");
        let line = xml.lines().find(|l| l.contains(&key)).expect("array");
        let rest = &line[line.find("offset=\"").expect("offset") + 8..];
        rest[..rest.find('"').expect("quote")].parse().expect("int")
    }

    /// Characters of the base64 block that holds `len` value bytes.
    fn block_chars(len: usize) -> usize {
        4 * (8 + len).div_ceil(3)
    }

    /// Decodes the block at character `offset`: its byte count, then its values.
    fn block(text: &[u8], offset: usize) -> Vec<u8> {
        use base64::Engine;
        let engine = base64::engine::general_purpose::STANDARD;
        // The first 12 characters decode to 9 bytes, the first 8 being the count.
        let head = engine
            .decode(&text[offset..offset + 12])
            .expect("base64 header");
        let len = u64::from_le_bytes(head[..8].try_into().unwrap()) as usize;
        let chars = block_chars(len);
        let decoded = engine
            .decode(&text[offset..offset + chars])
            .expect("base64 block");
        assert_eq!(decoded.len(), 8 + len);
        decoded[8..].to_vec()
    }

    fn f64s(b: &[u8]) -> Vec<f64> {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    fn i64s(b: &[u8]) -> Vec<i64> {
        b.chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn writes_header_and_appended_blocks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.vtu");
        let (p, t) = mesh();
        let v = [0.0, 1.0, 2.0, 3.0];
        let u = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]];
        let s = [[1.0, 2.0, 3.0, 4.0]; 4];
        let cv = [10.0, 20.0];
        let cs = [[1.0, 0.5, 0.5, 2.0], [3.0, 0.0, 0.0, 4.0]];
        let pd = [
            Field {
                name: "V",
                data: FieldData::Scalar(&v),
            },
            Field {
                name: "u",
                data: FieldData::Vector2(&u),
            },
            Field {
                name: "sigma<&>",
                data: FieldData::Tensor2 {
                    values: &s,
                    zz: 1.0,
                },
            },
        ];
        let cd = [
            Field {
                name: "area",
                data: FieldData::Scalar(&cv),
            },
            Field {
                name: "S",
                data: FieldData::Tensor2 {
                    values: &cs,
                    zz: 0.0,
                },
            },
        ];
        write_vtu(&path, &p, &t, &pd, &cd, VtuCompression::None).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (xml, raw) = split(&bytes);
        assert!(xml.contains("header_type=\"UInt64\""));
        assert!(xml.contains("byte_order=\"LittleEndian\""));
        assert!(xml.contains("NumberOfPoints=\"4\" NumberOfCells=\"2\""));
        assert!(xml.contains("Name=\"sigma&lt;&amp;&gt;\" NumberOfComponents=\"9\""));
        assert!(xml.contains("Name=\"u\" NumberOfComponents=\"3\""));
        assert!(xml.contains("type=\"UInt8\" Name=\"types\""));
        assert!(bytes.ends_with(b"</AppendedData>\n</VTKFile>\n"));

        assert_eq!(f64s(&block(raw, offset_of(&xml, "V"))), v.to_vec());
        assert_eq!(
            f64s(&block(raw, offset_of(&xml, "u")))[..6],
            [1.0, 2.0, 0.0, 3.0, 4.0, 0.0]
        );
        assert_eq!(
            f64s(&block(raw, offset_of(&xml, "S")))[..9],
            [1.0, 0.5, 0.0, 0.5, 2.0, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(
            f64s(&block(raw, offset_of(&xml, "sigma&lt;&amp;&gt;")))[..9],
            [1.0, 2.0, 0.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0]
        );
        assert_eq!(
            f64s(&block(raw, offset_of(&xml, "Points")))[6..9],
            [1.0, 1.0, 0.0]
        );
        assert_eq!(
            i64s(&block(raw, offset_of(&xml, "connectivity"))),
            vec![0, 1, 2, 0, 2, 3]
        );
        assert_eq!(i64s(&block(raw, offset_of(&xml, "offsets"))), vec![3, 6]);
        assert_eq!(block(raw, offset_of(&xml, "types")), vec![5, 5]);
        // The last block ends exactly where the closing tags begin.
        let end = offset_of(&xml, "types") + block_chars(2);
        assert!(raw[end..].starts_with(b"\n  </AppendedData>"));
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    /// Decodes a compressed array at character `offset`: the header block, then the blocks.
    fn zlib_array(text: &[u8], offset: usize) -> Vec<u8> {
        use base64::Engine;
        use std::io::Read;
        let engine = base64::engine::general_purpose::STANDARD;
        let first = engine.decode(&text[offset..offset + 12]).unwrap();
        let n = u64::from_le_bytes(first[..8].try_into().unwrap()) as usize;
        let head_chars = 4 * (8 * (3 + n)).div_ceil(3);
        let head = engine.decode(&text[offset..offset + head_chars]).unwrap();
        let words: Vec<usize> = head
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()) as usize)
            .collect();
        assert_eq!(words[1], ZLIB_BLOCK);
        let total: usize = words[3..].iter().sum();
        let start = offset + head_chars;
        let data = engine
            .decode(&text[start..start + 4 * total.div_ceil(3)])
            .unwrap();
        let (mut out, mut at) = (Vec::new(), 0);
        for (k, &size) in words[3..].iter().enumerate() {
            let mut block = Vec::new();
            flate2::read::ZlibDecoder::new(&data[at..at + size])
                .read_to_end(&mut block)
                .unwrap();
            let expected = if k + 1 == n && words[2] != 0 {
                words[2]
            } else {
                ZLIB_BLOCK
            };
            assert_eq!(block.len(), expected);
            out.extend(block);
            at += size;
        }
        out
    }

    /// Goal: a zlib-compressed file holds the same array bytes as the uncompressed one, in
    /// VTK's layout (header block, then the compressed blocks, 32 KiB each but the last), and
    /// is smaller for smooth data. 10 000 points make the arrays span several blocks.
    #[test]
    fn zlib_arrays_decompress_to_the_uncompressed_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let n = 10_000;
        let p: Vec<[f64; 2]> = (0..n)
            .map(|i| [(i % 100) as f64, (i / 100) as f64])
            .collect();
        let t: Vec<[usize; 3]> = (0..n - 101)
            .filter(|i| i % 100 != 99)
            .map(|i| [i, i + 1, i + 100])
            .collect();
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 1e-3).sin()).collect();
        let pd = [Field::scalar("V", &v)];
        let plain = dir.path().join("plain.vtu");
        let packed = dir.path().join("zlib.vtu");
        write_vtu(&plain, &p, &t, &pd, &[], VtuCompression::None).unwrap();
        write_vtu(&packed, &p, &t, &pd, &[], VtuCompression::Zlib).unwrap();
        let (a, b) = (
            std::fs::read(&plain).unwrap(),
            std::fs::read(&packed).unwrap(),
        );
        let ((xa, ra), (xb, rb)) = (split(&a), split(&b));
        assert!(xb.contains("compressor=\"vtkZLibDataCompressor\""));
        assert!(!xa.contains("compressor"));
        for name in ["V", "Points", "connectivity", "offsets", "types"] {
            let raw = block(ra, offset_of(&xa, name));
            assert_eq!(zlib_array(rb, offset_of(&xb, name)), raw, "{name}");
        }
        assert!(b.len() * 2 < a.len(), "{} vs {} bytes", b.len(), a.len());
        write_vtu(&packed, &[], &[], &[], &[], VtuCompression::Zlib).unwrap();
        let b = std::fs::read(&packed).unwrap();
        let (xb, rb) = split(&b);
        assert!(zlib_array(rb, offset_of(&xb, "Points")).is_empty());
    }

    #[test]
    fn rejects_wrong_lengths() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.vtu");
        let (p, t) = mesh();
        let short = [1.0, 2.0, 3.0];
        let pd = [Field {
            name: "V",
            data: FieldData::Scalar(&short),
        }];
        let err = write_vtu(&path, &p, &t, &pd, &[], VtuCompression::None).unwrap_err();
        assert!(matches!(
            err,
            VtuError::Length { ref name, got: 3, expected: 4 } if name == "V"
        ));
        let cd = [Field {
            name: "c",
            data: FieldData::Scalar(&short),
        }];
        let err = write_vtu(&path, &p, &t, &[], &cd, VtuCompression::None).unwrap_err();
        assert_eq!(err.to_string(), "field c has 3 values, expected 2");
        assert!(!path.exists());
    }

    #[test]
    fn io_error_names_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing").join("c.vtu");
        let (p, t) = mesh();
        let err = write_vtu(&path, &p, &t, &[], &[], VtuCompression::None).unwrap_err();
        assert!(matches!(err, VtuError::Io { .. }));
        assert!(err.to_string().contains("c.vtu"));
    }

    #[test]
    fn empty_mesh_is_valid() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.vtu");
        write_vtu(&path, &[], &[], &[], &[], VtuCompression::None).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (xml, _) = split(&bytes);
        assert!(xml.contains("NumberOfPoints=\"0\" NumberOfCells=\"0\""));
    }

    #[test]
    fn pvd_is_rewritten_after_every_push() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.pvd");
        let mut pvd = PvdWriter::new(&path);
        pvd.push(0.0, "run_0000.vtu").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("timestep=\"0\" group=\"\" part=\"0\" file=\"run_0000.vtu\""));
        assert!(text.ends_with("</Collection>\n</VTKFile>\n"));
        pvd.push(0.1 + 0.2, "run_0001.vtu").unwrap();
        pvd.push(2.5e-7, "run_0002.vtu").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("timestep=\"0.30000000000000004\""));
        assert!(text.contains("timestep=\"2.5e-7\""));
        assert_eq!(text.matches("<DataSet").count(), 3);
        assert_eq!(pvd.entries().len(), 3);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

        let mut resumed = PvdWriter::with_entries(&path, pvd.entries().to_vec());
        resumed.push(1.0, "run_0003.vtu").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.matches("<DataSet").count(), 4);
    }

    #[test]
    fn failed_push_keeps_entries_consistent() {
        let dir = tempfile::tempdir().unwrap();
        let mut pvd = PvdWriter::new(&dir.path().join("nope").join("x.pvd"));
        assert!(pvd.push(0.0, "a.vtu").is_err());
        assert!(pvd.entries().is_empty());
    }

    #[test]
    fn time_format_round_trips() {
        for t in [0.0, 1.0, 12.5, 0.1, 1e-9, 3.0e20, -4.25e-5, 123456.789] {
            let s = format_time(t);
            assert_eq!(s.parse::<f64>().unwrap(), t, "{s}");
        }
        assert_eq!(format_time(12.5), "12.5");
        assert_eq!(format_time(1e-9), "1e-9");
    }
}
