//! Reading the points and point data of a VTK XML UnstructuredGrid (`.vtu`) file: the files
//! mefsim writes ([`super::vtu`]) and those of VTK, ParaView and meshio, so that a map from
//! another code or an earlier run can be observed data.
//!
//! Supported: `format="ascii"`, inline `format="binary"` (base64) and `format="appended"`
//! with `encoding="base64"` or `"raw"`; `header_type` UInt32 or UInt64; uncompressed or
//! `vtkZLibDataCompressor`; little-endian; Float32/64, (U)Int8/16/32/64 arrays, converted
//! to `f64`. One `<Piece>` (a multi-piece file is refused with the reason).
//!
//! Layout of an encoded array (VTK's): uncompressed, a header word with the byte count, then
//! the bytes (in base64 either one stream or header and data encoded separately); compressed,
//! the header words (block count, block size, size of a partial last block, the compressed
//! size of each block), encoded on their own, then the zlib blocks.

use base64::Engine as _;
use std::io::Read as _;
use std::path::Path;

/// Errors of reading a VTU file.
#[derive(Debug, thiserror::Error)]
pub enum VtuReadError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a VTU file mefsim can read, or is damaged.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// A point-data array.
#[derive(Debug, Clone, PartialEq)]
pub struct PointArray {
    /// Its `Name`.
    pub name: String,
    /// Components per point.
    pub components: usize,
    /// `components` values per point, point after point.
    pub values: Vec<f64>,
}

/// The points, point data, cells and cell data of a VTU file.
#[derive(Debug, Clone, PartialEq)]
pub struct VtuPointData {
    /// Point coordinates (x, y, z).
    pub points: Vec<[f64; 3]>,
    /// The point-data arrays in file order.
    pub arrays: Vec<PointArray>,
    /// The cells (empty where the file has none).
    pub cells: VtuCells,
    /// The cell-data arrays in file order.
    pub cell_arrays: Vec<PointArray>,
}

/// The `<Cells>` of a VTU file, as VTK stores them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VtuCells {
    /// The point indices of every cell, cell after cell.
    pub connectivity: Vec<usize>,
    /// The end of each cell's indices in `connectivity`.
    pub offsets: Vec<usize>,
    /// The VTK cell type of each cell (5: triangle, 22: quadratic triangle).
    pub types: Vec<u8>,
}

impl VtuPointData {
    /// The array called `name`.
    pub fn array(&self, name: &str) -> Option<&PointArray> {
        self.arrays.iter().find(|a| a.name == name)
    }
}

/// File-wide encoding settings of the `<VTKFile>` element.
struct Encoding<'a> {
    header_bytes: usize,
    compressed: bool,
    /// Bytes after the `_` marker of `<AppendedData>`, and whether they are base64.
    appended: Option<(&'a [u8], bool)>,
}

/// Reads the points and every point-data array of `path`.
///
/// # Errors
/// [`VtuReadError`] naming the file and what is unsupported or damaged.
pub fn read_point_data(path: &Path) -> Result<VtuPointData, VtuReadError> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| VtuReadError::Io {
        path: shown.clone(),
        source,
    })?;
    parse(&bytes).map_err(|message| VtuReadError::Format {
        path: shown,
        message,
    })
}

/// Parses the bytes of a VTU file.
fn parse(bytes: &[u8]) -> Result<VtuPointData, String> {
    let xml_end = find(bytes, b"<AppendedData").unwrap_or(bytes.len());
    let xml = std::str::from_utf8(&bytes[..xml_end]).map_err(|_| "not UTF-8 XML".to_string())?;
    let file_tag = tag(xml, "VTKFile").ok_or("no <VTKFile> element: not a VTK XML file")?;
    let attr = |k: &str| attribute(file_tag, k);
    if attr("type").as_deref() != Some("UnstructuredGrid") {
        return Err(format!(
            "VTKFile type {:?}: only UnstructuredGrid (.vtu) is read",
            attr("type").unwrap_or_default()
        ));
    }
    if attr("byte_order").is_some_and(|b| b != "LittleEndian") {
        return Err("big-endian data is not supported".into());
    }
    let header_bytes = match attr("header_type").as_deref() {
        None | Some("UInt32") => 4,
        Some("UInt64") => 8,
        Some(other) => return Err(format!("header_type {other} is not supported")),
    };
    let compressed = match attr("compressor").as_deref() {
        None | Some("") => false,
        Some("vtkZLibDataCompressor") => true,
        Some(other) => return Err(format!("compressor {other} is not supported (only zlib)")),
    };
    let appended = appended_block(bytes, xml_end)?;
    let enc = Encoding {
        header_bytes,
        compressed,
        appended,
    };
    if xml.matches("<Piece").count() != 1 {
        return Err("only a single <Piece> is read".into());
    }
    let piece = tag(xml, "Piece").ok_or("no <Piece>")?;
    let n: usize = attribute(piece, "NumberOfPoints")
        .and_then(|v| v.parse().ok())
        .ok_or("<Piece> without a NumberOfPoints")?;
    let points_xml = section(xml, "Points").ok_or("no <Points>")?;
    let coords = data_arrays(points_xml, &enc)?
        .into_iter()
        .next()
        .ok_or("<Points> without a DataArray")?;
    if coords.components != 3 || Some(coords.values.len()) != n.checked_mul(3) {
        return Err(format!(
            "<Points> holds {} values of {} components, expected {n} points of 3",
            coords.values.len(),
            coords.components
        ));
    }
    let points = coords
        .values
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let arrays = match section(xml, "PointData") {
        Some(s) => data_arrays(s, &enc)?,
        None => Vec::new(),
    };
    for a in &arrays {
        if Some(a.values.len()) != a.components.checked_mul(n) {
            return Err(format!(
                "point array `{}` holds {} values, expected {} ({n} points of {})",
                a.name,
                a.values.len(),
                a.components.saturating_mul(n),
                a.components
            ));
        }
    }
    let cells = match section(xml, "Cells") {
        Some(c) => read_cells(c, &enc, n)?,
        None => VtuCells::default(),
    };
    let cell_arrays = match section(xml, "CellData") {
        Some(s) => data_arrays(s, &enc)?,
        None => Vec::new(),
    };
    let n_cells = cells.types.len();
    for a in &cell_arrays {
        if Some(a.values.len()) != a.components.checked_mul(n_cells) {
            return Err(format!(
                "cell array `{}` holds {} values, expected {} ({n_cells} cells of {})",
                a.name,
                a.values.len(),
                a.components.saturating_mul(n_cells),
                a.components
            ));
        }
    }
    Ok(VtuPointData {
        points,
        arrays,
        cells,
        cell_arrays,
    })
}

/// The connectivity, offsets and types of `<Cells>`, checked against each other and against
/// the `n` points.
fn read_cells(xml: &str, enc: &Encoding, n: usize) -> Result<VtuCells, String> {
    let arrays = data_arrays(xml, enc)?;
    let get = |name: &str| {
        arrays
            .iter()
            .find(|a| a.name == name)
            .ok_or_else(|| format!("<Cells> without its `{name}` array"))
    };
    let index = |v: f64, what: &str| {
        (v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53))
            .then_some(v as usize)
            .ok_or_else(|| format!("<Cells> {what}: {v} is not an index"))
    };
    let connectivity = get("connectivity")?
        .values
        .iter()
        .map(|&v| {
            index(v, "connectivity").and_then(|i| match i < n {
                true => Ok(i),
                false => Err(format!("<Cells> connectivity: point {i} of {n}")),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let offsets = get("offsets")?
        .values
        .iter()
        .map(|&v| index(v, "offsets"))
        .collect::<Result<Vec<_>, _>>()?;
    let types = get("types")?
        .values
        .iter()
        .map(|&v| u8::try_from(index(v, "types")?).map_err(|_| format!("<Cells> type {v}")))
        .collect::<Result<Vec<_>, _>>()?;
    let ascending = offsets.windows(2).all(|w| w[0] <= w[1]);
    if types.len() != offsets.len()
        || !ascending
        || offsets.last().copied().unwrap_or(0) != connectivity.len()
    {
        return Err(format!(
            "<Cells>: {} types, {} offsets (ending at {:?}) and {} connectivity entries do not fit",
            types.len(),
            offsets.len(),
            offsets.last(),
            connectivity.len()
        ));
    }
    Ok(VtuCells {
        connectivity,
        offsets,
        types,
    })
}

/// The bytes after the `_` of `<AppendedData encoding=…>` and whether they are base64.
fn appended_block(bytes: &[u8], start: usize) -> Result<Option<(&[u8], bool)>, String> {
    if start >= bytes.len() {
        return Ok(None);
    }
    let open_end = find(&bytes[start..], b">").ok_or("unterminated <AppendedData>")? + start;
    let open = std::str::from_utf8(&bytes[start..open_end]).map_err(|_| "bad <AppendedData>")?;
    let base64 = match attribute(open, "encoding").as_deref() {
        Some("base64") => true,
        Some("raw") => false,
        other => return Err(format!("AppendedData encoding {other:?} is not supported")),
    };
    let marker = find(&bytes[open_end..], b"_").ok_or("<AppendedData> without the `_` marker")?;
    Ok(Some((&bytes[open_end + marker + 1..], base64)))
}

/// Every `<DataArray>` of an XML section, decoded.
fn data_arrays(xml: &str, enc: &Encoding) -> Result<Vec<PointArray>, String> {
    let mut out = Vec::new();
    let mut rest = xml;
    while let Some(at) = rest.find("<DataArray") {
        rest = &rest[at..];
        let end = rest.find('>').ok_or("unterminated <DataArray>")?;
        let open = &rest[..end];
        let self_closing = open.ends_with('/');
        let body_start = end + 1;
        let (body, next) = if self_closing {
            ("", body_start)
        } else {
            let close = rest[body_start..]
                .find("</DataArray>")
                .ok_or("<DataArray> not closed")?
                + body_start;
            // The values end where a child element begins (VTK writes <InformationKey>
            // elements after them).
            let content = &rest[body_start..close];
            let values = content.find('<').map_or(content, |k| &content[..k]);
            (values, close + "</DataArray>".len())
        };
        out.push(decode_array(open, body, enc)?);
        rest = &rest[next..];
    }
    Ok(out)
}

/// One array from its opening tag and inline body.
fn decode_array(open: &str, body: &str, enc: &Encoding) -> Result<PointArray, String> {
    let name = attribute(open, "Name").unwrap_or_default();
    let ty = attribute(open, "type").ok_or_else(|| format!("array `{name}` without a type"))?;
    let components = attribute(open, "NumberOfComponents")
        .map_or(Ok(1), |c| c.parse::<usize>())
        .map_err(|_| format!("array `{name}`: bad NumberOfComponents"))?;
    let format = attribute(open, "format").unwrap_or_else(|| "ascii".into());
    let values = match format.as_str() {
        // A Float32 array holds float32 values: its text is read as the nearest one.
        "ascii" => body
            .split_ascii_whitespace()
            .map(|t| {
                if ty == "Float32" {
                    t.parse::<f32>().map(f64::from)
                } else {
                    t.parse::<f64>()
                }
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| format!("array `{name}`: a value is not a number"))?,
        "binary" => {
            let text: Vec<u8> = body.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
            let raw = decode_base64_array(&text, enc)?;
            numbers(&raw, &ty).map_err(|m| format!("array `{name}`: {m}"))?
        }
        "appended" => {
            let (block, base64) = enc.appended.ok_or_else(|| {
                format!("array `{name}` is appended, but there is no <AppendedData>")
            })?;
            let offset: usize = attribute(open, "offset")
                .and_then(|o| o.parse().ok())
                .ok_or_else(|| format!("array `{name}`: appended without an offset"))?;
            let from = block
                .get(offset..)
                .ok_or_else(|| format!("array `{name}`: offset {offset} beyond the data"))?;
            let raw = if base64 {
                decode_base64_array(from, enc)?
            } else {
                decode_raw_array(from, enc)?
            };
            numbers(&raw, &ty).map_err(|m| format!("array `{name}`: {m}"))?
        }
        other => return Err(format!("array `{name}`: format {other:?} is not supported")),
    };
    Ok(PointArray {
        name,
        components,
        values,
    })
}

/// A little-endian header word of `width` bytes.
fn word(b: &[u8], width: usize) -> Option<usize> {
    let w = b.get(..width)?;
    let mut v = 0u64;
    for (k, &x) in w.iter().enumerate() {
        v |= u64::from(x) << (8 * k);
    }
    usize::try_from(v).ok()
}

fn b64(text: &[u8]) -> Result<Vec<u8>, String> {
    base64::engine::general_purpose::STANDARD
        .decode(text)
        .map_err(|e| format!("bad base64 data ({e})"))
}

/// The number of base64 characters that encode `bytes` bytes.
fn base64_chars(bytes: usize) -> Result<usize, String> {
    bytes
        .div_ceil(3)
        .checked_mul(4)
        .ok_or_else(|| "absurd array size in a header".into())
}

/// `b[from..from + len]`, or an error naming what is truncated.
fn slice<'a>(b: &'a [u8], from: usize, len: usize, what: &str) -> Result<&'a [u8], String> {
    from.checked_add(len)
        .and_then(|end| b.get(from..end))
        .ok_or_else(|| format!("truncated {what}"))
}

/// The data bytes of a base64-encoded array at the start of `text` (which may run on into
/// the next array of an appended block: only the characters the headers call for are read).
/// An uncompressed array is one stream (header and data together, as mefsim and meshio
/// write it) or two (VTK: a padded header, then the data); a compressed one is always two.
fn decode_base64_array(text: &[u8], enc: &Encoding) -> Result<Vec<u8>, String> {
    let h = enc.header_bytes;
    let take = |from: usize, bytes: usize, what: &str| {
        base64_chars(bytes).and_then(|n| slice(text, from, n, what).and_then(b64))
    };
    let header_chars = base64_chars(h)?;
    if !enc.compressed {
        let head = take(0, h, "array header")?;
        let n = word(&head, h).ok_or("truncated array header")?;
        // A padded header (h = 4 or 8 bytes is never a multiple of 3) ends its own stream.
        let separate = text.get(header_chars - 1) == Some(&b'=');
        let data = if separate {
            take(header_chars, n, "array data")?
        } else {
            let total = h.checked_add(n).ok_or("absurd array size in a header")?;
            take(0, total, "array data")?
                .get(h..)
                .unwrap_or_default()
                .to_vec()
        };
        return Ok(slice(&data, 0, n, "array data")?.to_vec());
    }
    let first = take(0, 3 * h, "compression header")?;
    let blocks = word(&first, h).ok_or("truncated compression header")?;
    // Each block takes at least one header word: more blocks than characters is damage.
    if blocks > text.len() {
        return Err(format!(
            "absurd block count {blocks} in a compression header"
        ));
    }
    let header_len = (3 + blocks) * h;
    let header = take(0, header_len, "compression header")?;
    let mut compressed = 0usize;
    for k in 0..blocks {
        let size = word(slice(&header, (3 + k) * h, h, "compression header")?, h)
            .ok_or("truncated compression header")?;
        compressed = compressed
            .checked_add(size)
            .ok_or("absurd compressed size in a header")?;
    }
    let data = take(base64_chars(header_len)?, compressed, "compressed data")?;
    inflate_blocks(&header, &data, h)
}

/// The data bytes of a raw appended array.
fn decode_raw_array(from: &[u8], enc: &Encoding) -> Result<Vec<u8>, String> {
    let h = enc.header_bytes;
    if !enc.compressed {
        let n = word(from, h).ok_or("truncated array header")?;
        return Ok(slice(from, h, n, "array data")?.to_vec());
    }
    let blocks = word(from, h).ok_or("truncated compression header")?;
    if blocks > from.len() {
        return Err(format!(
            "absurd block count {blocks} in a compression header"
        ));
    }
    let header_len = (3 + blocks) * h;
    let header = slice(from, 0, header_len, "compression header")?;
    inflate_blocks(header, &from[header_len..], h)
}

/// Inflates the zlib blocks listed in a compression header; a block that inflates to more
/// than its header says is refused without inflating the rest of it.
fn inflate_blocks(header: &[u8], data: &[u8], h: usize) -> Result<Vec<u8>, String> {
    let w = |k: usize| {
        slice(header, k * h, h, "compression header")
            .and_then(|b| word(b, h).ok_or_else(|| "truncated compression header".into()))
    };
    let (blocks, block_size, last) = (w(0)?, w(1)?, w(2)?);
    let mut out = Vec::new();
    let mut at = 0usize;
    for k in 0..blocks {
        let size = w(3 + k)?;
        let chunk = slice(data, at, size, "compressed data")?;
        let expected = if k + 1 == blocks && last > 0 {
            last
        } else {
            block_size
        };
        let before = out.len();
        let limit = u64::try_from(expected)
            .unwrap_or(u64::MAX)
            .saturating_add(1);
        flate2::read::ZlibDecoder::new(chunk)
            .take(limit)
            .read_to_end(&mut out)
            .map_err(|e| format!("bad zlib block {k} ({e})"))?;
        if out.len() - before != expected {
            return Err(format!(
                "zlib block {k} inflates to {} bytes, its header says {expected}",
                out.len() - before
            ));
        }
        at += size;
    }
    Ok(out)
}

/// Little-endian numbers of VTK type `ty`, as `f64`.
fn numbers(raw: &[u8], ty: &str) -> Result<Vec<f64>, String> {
    macro_rules! read {
        ($t:ty) => {{
            let n = std::mem::size_of::<$t>();
            if raw.len() % n != 0 {
                return Err(format!("{} bytes are not whole {ty} values", raw.len()));
            }
            raw.chunks_exact(n)
                .map(|c| <$t>::from_le_bytes(c.try_into().unwrap_or_default()) as f64)
                .collect()
        }};
    }
    Ok(match ty {
        "Float64" => read!(f64),
        "Float32" => read!(f32),
        "Int8" => read!(i8),
        "UInt8" => read!(u8),
        "Int16" => read!(i16),
        "UInt16" => read!(u16),
        "Int32" => read!(i32),
        "UInt32" => read!(u32),
        "Int64" => read!(i64),
        "UInt64" => read!(u64),
        other => return Err(format!("type {other} is not supported")),
    })
}

/// Position of `needle` in `hay`.
fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The opening tag `<name …>` (without the brackets' content beyond it).
fn tag<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let start = xml.find(&format!("<{name}"))?;
    let end = xml[start..].find('>')? + start;
    Some(&xml[start..end])
}

/// The content between `<name…>` and `</name>`.
fn section<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let start = xml.find(&format!("<{name}"))?;
    let body = xml[start..].find('>')? + start + 1;
    let end = xml[body..].find(&format!("</{name}>"))? + body;
    Some(&xml[body..end])
}

/// The value of attribute `key` in an opening tag (XML entities of names unescaped).
fn attribute(open: &str, key: &str) -> Option<String> {
    let pattern = format!(" {key}=\"");
    let start = open.find(&pattern)? + pattern.len();
    let len = open[start..].find('"')?;
    Some(
        open[start..start + len]
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::vtu::{write_vtu, Field as Written, VtuCompression};

    /// What mefsim writes (appended base64, uncompressed and zlib) reads back exactly: points,
    /// point data, the triangles and the cell data.
    #[test]
    fn mefsim_files_read_back_exactly() {
        let tmp = tempfile::tempdir().unwrap();
        let points = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let triangles = vec![[0, 1, 2], [1, 3, 2]];
        let t = vec![0.5, -1.0, f64::NAN, 1e-300];
        let u = vec![[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]];
        for compression in [VtuCompression::None, VtuCompression::Zlib] {
            let path = tmp.path().join(format!("{compression:?}.vtu"));
            let arrays = [Written::scalar("t", &t), Written::vector2("u", &u)];
            let p = [2.5, -0.125];
            let cell_arrays = [Written::scalar("p", &p)];
            write_vtu(
                &path,
                &points,
                &triangles,
                &arrays,
                &cell_arrays,
                compression,
            )
            .unwrap();
            let read = read_point_data(&path).unwrap();
            assert_eq!(read.cells.connectivity, [0, 1, 2, 1, 3, 2]);
            assert_eq!(read.cells.offsets, [3, 6]);
            assert_eq!(read.cells.types, [5, 5]);
            assert_eq!(read.cell_arrays[0].name, "p");
            assert_eq!(read.cell_arrays[0].values, p);
            assert_eq!(read.points[3], [1.0, 1.0, 0.0]);
            let tt = &read.array("t").unwrap().values;
            assert_eq!(tt[0], 0.5);
            assert_eq!(tt[1], -1.0);
            assert!(tt[2].is_nan());
            assert_eq!(tt[3], 1e-300);
            let uu = read.array("u").unwrap();
            assert_eq!(uu.components, 3);
            assert_eq!(uu.values[3..6], [3.0, 4.0, 0.0]);
        }
    }

    /// ASCII and inline binary (one base64 stream, UInt32 headers) as VTK and meshio write
    /// them, and clear refusals of what is not read.
    #[test]
    fn ascii_and_inline_binary_and_refusals() {
        let ascii = br#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
<UnstructuredGrid><Piece NumberOfPoints="2" NumberOfCells="0">
<PointData><DataArray type="Float32" Name="activation_time" format="ascii">1.5 2.5</DataArray></PointData>
<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 1 0 0</DataArray></Points>
</Piece></UnstructuredGrid></VTKFile>"#;
        let d = parse(ascii).unwrap();
        assert_eq!(d.array("activation_time").unwrap().values, [1.5, 2.5]);
        let enc = |v: &[u8]| base64::engine::general_purpose::STANDARD.encode(v);
        let mut block = (16u32).to_le_bytes().to_vec();
        block.extend(1.5f64.to_le_bytes());
        block.extend(2.5f64.to_le_bytes());
        let text = String::from_utf8_lossy(ascii)
            .replace(
                "format=\"ascii\">1.5 2.5",
                &format!("format=\"binary\">{}", enc(&block)),
            )
            .replace("Float32", "Float64");
        let d = parse(text.as_bytes()).unwrap();
        assert_eq!(d.array("activation_time").unwrap().values, [1.5, 2.5]);
        let big = String::from_utf8_lossy(ascii).replace("LittleEndian", "BigEndian");
        assert!(parse(big.as_bytes()).unwrap_err().contains("big-endian"));
        let poly = String::from_utf8_lossy(ascii)
            .replace("type=\"UnstructuredGrid\"", "type=\"PolyData\"");
        assert!(parse(poly.as_bytes())
            .unwrap_err()
            .contains("only UnstructuredGrid"));
        assert!(parse(b"not xml").unwrap_err().contains("no <VTKFile>"));
        let short = String::from_utf8_lossy(ascii).replace(">1.5 2.5<", ">1.5<");
        assert!(parse(short.as_bytes())
            .unwrap_err()
            .contains("holds 1 values, expected 2"));
    }

    /// Damaged or hostile files are refused with a message, never a panic or a huge
    /// allocation: a DataArray without its closing `>`, header words that overflow, a block
    /// count larger than the file, a block that inflates beyond its header's size.
    #[test]
    fn hostile_headers_are_refused() {
        let file = |points: &str, compressed: bool, header64: bool| {
            format!(
                "<VTKFile type=\"UnstructuredGrid\" byte_order=\"LittleEndian\"{}{}>\n\
                 <UnstructuredGrid><Piece NumberOfPoints=\"1\" NumberOfCells=\"0\">\n\
                 <Points>{points}</Points></Piece></UnstructuredGrid></VTKFile>",
                if header64 {
                    " header_type=\"UInt64\""
                } else {
                    ""
                },
                if compressed {
                    " compressor=\"vtkZLibDataCompressor\""
                } else {
                    ""
                },
            )
        };
        let enc = |v: &[u8]| base64::engine::general_purpose::STANDARD.encode(v);
        let binary = |payload: &[u8]| {
            format!(
                "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"binary\">{}</DataArray>",
                enc(payload)
            )
        };
        let mut wrapping = (u64::MAX - 7).to_le_bytes().to_vec();
        wrapping.extend([0u8; 16]);
        let mut many_blocks = (u64::MAX / 3).to_le_bytes().to_vec();
        many_blocks.extend([0u8; 16]);
        let mut bomb_header = Vec::new();
        let bomb = {
            use std::io::Write as _;
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
            z.write_all(&[0u8; 1 << 20]).unwrap();
            z.finish().unwrap()
        };
        for w in [1u32, 24, 0, bomb.len() as u32] {
            bomb_header.extend(w.to_le_bytes());
        }
        let cases = [
            (file("<DataArray type=\"Float64\" </DataArray>", false, false), "not closed"),
            (file(&binary(&wrapping), false, true), "absurd array size"),
            (file(&binary(&many_blocks), true, true), "absurd block count"),
            (
                file(
                    &format!(
                        "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"binary\">{}{}</DataArray>",
                        enc(&bomb_header),
                        enc(&bomb)
                    ),
                    true,
                    false,
                ),
                "inflates to 25 bytes, its header says 24",
            ),
        ];
        for (text, expected) in cases {
            let e = parse(text.as_bytes()).unwrap_err();
            assert!(e.contains(expected), "{expected}: {e}");
        }
    }
}
