//! ParaView output: one XML UnstructuredGrid `.vtu` per output time (written with vtkio, arrays as
//! inline base64 binary, little-endian, UInt64 headers, uncompressed) and a `.pvd` collection that
//! indexes them by time.
//!
//! Every particle is one `Vertex` cell: ParaView refuses a piece without cells. For an empty frame
//! (n = 0) vtkio leaves out `NumberOfPoints`/`NumberOfCells` (it skips zeros), which VTK refuses;
//! [`write_vtu`] then adds `NumberOfPoints="0" NumberOfCells="0"` itself, so an empty frame is a
//! valid file with the same (empty) arrays as the other frames.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, IOBuffer, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// One `f64` point array. `components` is 1 (scalar) or 3 (vector, `data` interleaved xyz, len 3n).
#[derive(Clone, Copy, Debug)]
pub struct PointData<'a> {
    pub name: &'a str,
    pub components: usize,
    pub data: &'a [f64],
}

#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: vtkio: {msg}")]
    Vtk { path: PathBuf, msg: String },
    #[error("{path}: {msg}")]
    Shape { path: PathBuf, msg: String },
    #[error("{path}: malformed .pvd: {msg}")]
    Pvd { path: PathBuf, msg: String },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> VtkError + '_ {
    move |source| VtkError::Io { path: path.to_path_buf(), source }
}

/// `<path>.tmp` in the same directory, so the rename is atomic.
fn tmp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// Writes `fill` into `<path>.tmp`, fsyncs it, renames it over `path` and fsyncs the directory.
fn write_atomic(path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> Result<(), VtkError>) -> Result<(), VtkError> {
    let tmp = tmp_path(path);
    let result = (|| {
        let mut w = BufWriter::with_capacity(1 << 20, File::create(&tmp).map_err(io_err(&tmp))?);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| VtkError::Io { path: tmp.clone(), source: e.into_error() })?;
        f.sync_all().map_err(io_err(&tmp))
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir).and_then(|d| d.sync_all()).map_err(io_err(dir))
}

/// Writes an XML UnstructuredGrid `.vtu` with `n = points_xyz.len() / 3` points, one `Vertex` cell
/// per point, the given `f64` point arrays and `u32` point arrays (`UInt32`, one value per point).
/// Points are 3-D: pass z = 0 for 2-D runs. Written atomically (tmp + fsync + rename).
///
/// n = 0 is allowed and gives a valid empty file (see the module docs). Errors if a length does not
/// match n, a vector array does not have 1 or 3 components, names are empty or repeated, or n does not
/// fit the u32 counts of vtkio.
pub fn write_vtu(
    path: &Path,
    points_xyz: &[f64],
    point_data: &[PointData],
    u32_data: &[(&str, &[u32])],
) -> Result<(), VtkError> {
    let shape = |msg: String| VtkError::Shape { path: path.to_path_buf(), msg };
    if points_xyz.len() % 3 != 0 {
        return Err(shape(format!("points_xyz has {} values, not a multiple of 3", points_xyz.len())));
    }
    let n = points_xyz.len() / 3;
    if u32::try_from(n).is_err() {
        return Err(shape(format!("{n} points exceed the u32 counts of the vtu writer")));
    }
    let mut names: Vec<&str> = Vec::new();
    for pd in point_data {
        if pd.components != 1 && pd.components != 3 {
            return Err(shape(format!("array {:?}: {} components (1 or 3 allowed)", pd.name, pd.components)));
        }
        if pd.data.len() != pd.components * n {
            return Err(shape(format!(
                "array {:?}: {} values, expected {} ({} points x {} components)",
                pd.name,
                pd.data.len(),
                pd.components * n,
                n,
                pd.components
            )));
        }
        names.push(pd.name);
    }
    for &(name, data) in u32_data {
        if data.len() != n {
            return Err(shape(format!("array {name:?}: {} values, expected {n}", data.len())));
        }
        names.push(name);
    }
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(shape("an array has an empty name".into()));
        }
        if names[..i].contains(name) {
            return Err(shape(format!("array name {name:?} is used twice")));
        }
    }

    let mut point = Vec::with_capacity(names.len());
    for pd in point_data {
        let attr = if pd.components == 3 { Attribute::vectors(pd.name) } else { Attribute::scalars(pd.name, 1) };
        point.push(attr.with_data(IOBuffer::F64(pd.data.to_vec())));
    }
    for &(name, data) in u32_data {
        point.push(Attribute::scalars(name, 1).with_data(IOBuffer::U32(data.to_vec())));
    }
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(points_xyz.to_vec()),
        cells: Cells {
            cell_verts: VertexNumbers::XML { connectivity: (0..n as u64).collect(), offsets: (1..=n as u64).collect() },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes { point, cell: Vec::new() },
    };
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(piece),
    };
    let vtk_err = |e: vtkio::Error| VtkError::Vtk { path: path.to_path_buf(), msg: e.to_string() };
    if n > 0 {
        write_atomic(path, |w| vtk.write_xml(w).map_err(vtk_err))
    } else {
        // vtkio skips zero counts; put them back (the file is tiny, patch it as a string).
        let mut buf = Vec::new();
        vtk.write_xml(&mut buf).map_err(vtk_err)?;
        let xml = String::from_utf8(buf).map_err(|e| VtkError::Vtk { path: path.to_path_buf(), msg: e.to_string() })?;
        let patched = patch_empty_piece(&xml).ok_or_else(|| VtkError::Vtk {
            path: path.to_path_buf(),
            msg: "no <Piece> element in vtkio output".into(),
        })?;
        write_atomic(path, |w| w.write_all(patched.as_bytes()).map_err(io_err(path)))
    }
}

/// Adds `NumberOfPoints="0" NumberOfCells="0"` to the `<Piece` element if they are missing. Array
/// names cannot contain a literal `<Piece` (quick-xml escapes `<` in attribute values).
fn patch_empty_piece(xml: &str) -> Option<String> {
    let at = xml.find("<Piece")? + "<Piece".len();
    let tag_end = at + xml[at..].find('>')?;
    let tag = &xml[at..tag_end];
    let mut extra = String::new();
    if !tag.contains("NumberOfPoints") {
        extra.push_str(" NumberOfPoints=\"0\"");
    }
    if !tag.contains("NumberOfCells") {
        extra.push_str(" NumberOfCells=\"0\"");
    }
    Some(format!("{}{}{}", &xml[..at], extra, &xml[at..]))
}

/// A `.pvd` collection: the time series of `.vtu` frames that ParaView opens as one data set.
///
/// The whole file is rewritten atomically after each [`add`](PvdSeries::add), so it is valid at any
/// moment. Entries are kept sorted by time with no duplicates.
#[derive(Debug)]
pub struct PvdSeries {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdSeries {
    /// Opens `dir/<name>.pvd`, reading its entries if it exists (a restarted run appends to the same
    /// series), or starts an empty series (nothing is written until the first `add`).
    pub fn open(dir: &Path, name: &str) -> Result<Self, VtkError> {
        let path = dir.join(format!("{name}.pvd"));
        let entries = match std::fs::read_to_string(&path) {
            Ok(text) => parse_pvd(&text).map_err(|msg| VtkError::Pvd { path: path.clone(), msg })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(VtkError::Io { path, source: e }),
        };
        Ok(PvdSeries { path, entries })
    }

    /// Path of the `.pvd` file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `(time, file)` entries, sorted by time.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Adds the frame `file` (relative to the `.pvd`'s directory) at time `t`, dropping every entry
    /// with time ≥ `t` (a restart that rewound re-creates them), and rewrites the `.pvd`.
    pub fn add(&mut self, t: f64, file: &str) -> Result<(), VtkError> {
        if !t.is_finite() {
            return Err(VtkError::Shape { path: self.path.clone(), msg: format!("frame time {t} is not finite") });
        }
        self.entries.retain(|&(te, _)| te < t);
        self.entries.push((t, file.to_owned()));
        self.save()
    }

    /// Drops the entries with time > `t` (e.g. the restart time) and rewrites the `.pvd` if any went.
    pub fn truncate_after(&mut self, t: f64) -> Result<(), VtkError> {
        let before = self.entries.len();
        self.entries.retain(|&(te, _)| te <= t);
        if self.entries.len() != before { self.save() } else { Ok(()) }
    }

    fn save(&self) -> Result<(), VtkError> {
        let text = render_pvd(&self.entries);
        write_atomic(&self.path, |w| w.write_all(text.as_bytes()).map_err(io_err(&self.path)))
    }
}

/// The `.pvd` text. Times use Rust's shortest round-trip formatting (`{:?}`), so they parse back
/// to the same f64.
fn render_pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        s.push_str(&format!("    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{}\"/>\n", xml_escape(file)));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

fn xml_unescape(s: &str) -> Result<String, String> {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let end = rest.find(';').ok_or_else(|| format!("unterminated entity in {s:?}"))?;
        let ent = &rest[1..end];
        let c = match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(h) = ent.strip_prefix("#x") {
                    u32::from_str_radix(h, 16).ok()
                } else if let Some(d) = ent.strip_prefix('#') {
                    d.parse().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32).ok_or_else(|| format!("unknown entity &{ent}; in {s:?}"))?
            }
        };
        out.push(c);
        rest = &rest[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Parses the attributes of one start tag body (`name="v" name2='v2' ...`, no tag name).
fn parse_attrs(body: &str) -> Result<Vec<(String, String)>, String> {
    let mut attrs = Vec::new();
    let mut rest = body.trim_start();
    while !rest.is_empty() {
        let eq = rest.find('=').ok_or_else(|| format!("attribute without value near {rest:?}"))?;
        let name = rest[..eq].trim();
        if name.is_empty() || name.contains(char::is_whitespace) {
            return Err(format!("bad attribute name near {rest:?}"));
        }
        let after = rest[eq + 1..].trim_start();
        let quote = after.chars().next().filter(|&c| c == '"' || c == '\'');
        let quote = quote.ok_or_else(|| format!("unquoted value for attribute {name}"))?;
        let close = after[1..].find(quote).ok_or_else(|| format!("unterminated value for attribute {name}"))?;
        attrs.push((name.to_owned(), xml_unescape(&after[1..1 + close])?));
        rest = after[close + 2..].trim_start();
    }
    Ok(attrs)
}

/// Reads the `(timestep, file)` of every `<DataSet .../>` of a `.pvd`, sorted by time (stable).
fn parse_pvd(text: &str) -> Result<Vec<(f64, String)>, String> {
    if !text.contains("<VTKFile") || !text.contains("Collection") {
        return Err("no <VTKFile type=\"Collection\"> element".into());
    }
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("<DataSet") {
        rest = &rest[i + "<DataSet".len()..];
        if !rest.starts_with(|c: char| c.is_whitespace() || c == '/' || c == '>') {
            continue;
        }
        let end = rest.find('>').ok_or("unterminated <DataSet> element")?;
        let body = rest[..end].trim_end();
        let body = body.strip_suffix('/').unwrap_or(body);
        let attrs = parse_attrs(body)?;
        let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
        let ts = get("timestep").unwrap_or("0");
        let t: f64 = ts.trim().parse().map_err(|_| format!("bad timestep {ts:?}"))?;
        let file = get("file").ok_or("<DataSet> without a file attribute")?;
        out.push((t, file.to_owned()));
        rest = &rest[end..];
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vtkio::model::Piece;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sphfsi-vtk-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn import_piece(path: &Path) -> UnstructuredGridPiece {
        let vtk = Vtk::import(path).unwrap();
        let DataSet::UnstructuredGrid { mut pieces, .. } = vtk.data else { panic!("not an UnstructuredGrid") };
        assert_eq!(pieces.len(), 1);
        match pieces.remove(0) {
            Piece::Inline(p) => *p,
            _ => panic!("piece not inline"),
        }
    }

    fn array<'a>(piece: &'a UnstructuredGridPiece, name: &str) -> &'a vtkio::model::DataArray {
        piece
            .data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => Some(d),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no array {name}"))
    }

    #[test]
    fn vtu_round_trip_through_vtkio() {
        let dir = tmp_dir("vtu");
        let n = 5;
        let xyz: Vec<f64> = (0..3 * n).map(|i| i as f64 * 0.1 - 0.3).collect();
        let rho: Vec<f64> = (0..n).map(|i| 1000.0 + i as f64 / 3.0).collect();
        let vel: Vec<f64> = (0..3 * n).map(|i| if i % 3 == 2 { 0.0 } else { -(i as f64) * 1e-300 }).collect();
        let mat: Vec<u32> = (0..n as u32).map(|i| i % 2 + 7).collect();
        let p = dir.join("particles_00001.vtu");
        write_vtu(
            &p,
            &xyz,
            &[
                PointData { name: "density", components: 1, data: &rho },
                PointData { name: "velocity", components: 3, data: &vel },
            ],
            &[("material", &mat)],
        )
        .unwrap();
        assert!(!tmp_path(&p).exists());
        let piece = import_piece(&p);
        assert_eq!(piece.num_points(), n);
        assert_eq!(piece.cells.num_cells(), n);
        assert!(piece.cells.types.iter().all(|&t| t == CellType::Vertex));
        assert_eq!(piece.points.cast_into::<f64>().unwrap(), xyz);
        let d = array(&piece, "density");
        assert_eq!(d.elem.num_comp(), 1);
        assert_eq!(d.data.cast_into::<f64>().unwrap(), rho);
        let v = array(&piece, "velocity");
        assert_eq!(v.elem.num_comp(), 3);
        assert_eq!(v.data.cast_into::<f64>().unwrap(), vel);
        let m = array(&piece, "material");
        assert!(matches!(m.data, IOBuffer::U32(_)));
        assert_eq!(m.data.cast_into::<u32>().unwrap(), mat);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(&format!("NumberOfPoints=\"{n}\"")) && text.contains(&format!("NumberOfCells=\"{n}\"")));

        // Shape errors.
        let bad = |xyz: &[f64], pd: &[PointData], u: &[(&str, &[u32])]| write_vtu(&p, xyz, pd, u).unwrap_err();
        assert!(matches!(bad(&xyz[..4], &[], &[]), VtkError::Shape { .. }));
        assert!(matches!(
            bad(&xyz, &[PointData { name: "r", components: 1, data: &rho[..2] }], &[]),
            VtkError::Shape { .. }
        ));
        assert!(matches!(
            bad(&xyz, &[PointData { name: "r", components: 2, data: &vel }], &[]),
            VtkError::Shape { .. }
        ));
        assert!(matches!(bad(&xyz, &[], &[("m", &mat[..1])]), VtkError::Shape { .. }));
        let e = bad(&xyz, &[PointData { name: "material", components: 1, data: &rho }], &[("material", &mat)]);
        assert!(e.to_string().contains("used twice"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn empty_frame_is_written_with_zero_counts() {
        let dir = tmp_dir("empty");
        let p = dir.join("empty.vtu");
        write_vtu(&p, &[], &[PointData { name: "density", components: 1, data: &[] }], &[("material", &[])]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("NumberOfPoints=\"0\"") && text.contains("NumberOfCells=\"0\""), "{text}");
        assert_eq!(text.matches("NumberOfPoints").count(), 1);
        let piece = import_piece(&p);
        assert_eq!(piece.num_points(), 0);
        assert_eq!(piece.cells.num_cells(), 0);
        assert!(array(&piece, "density").data.is_empty());
        // The patch is idempotent on a piece that already has its counts.
        let s = "<a><Piece NumberOfPoints=\"0\" NumberOfCells=\"0\"><b/></Piece></a>";
        assert_eq!(patch_empty_piece(s).unwrap(), s);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn pvd_append_restart_rewind() {
        let dir = tmp_dir("pvd");
        let mut s = PvdSeries::open(&dir, "particles").unwrap();
        assert!(s.entries().is_empty() && !s.path().exists());
        let times = [0.0, 0.1, 0.2 + 0.1, 1.0 / 3.0, 1e-310, 12345.678901234567];
        let mut sorted = times.to_vec();
        sorted.sort_by(f64::total_cmp);
        for (i, &t) in sorted.iter().enumerate() {
            s.add(t, &format!("particles_{i:05}.vtu")).unwrap();
        }
        assert!(!tmp_path(s.path()).exists());
        // Restart: a new series object sees the same entries, bit for bit.
        let s2 = PvdSeries::open(&dir, "particles").unwrap();
        assert_eq!(s2.entries().len(), sorted.len());
        for ((t, f), (i, &t0)) in s2.entries().iter().zip(sorted.iter().enumerate()) {
            assert_eq!(t.to_bits(), t0.to_bits());
            assert_eq!(f, &format!("particles_{i:05}.vtu"));
        }
        // Appending continues the series.
        let mut s3 = PvdSeries::open(&dir, "particles").unwrap();
        s3.add(20000.0, "particles_00006.vtu").unwrap();
        assert_eq!(PvdSeries::open(&dir, "particles").unwrap().entries().len(), 7);
        // A rewound restart replaces everything at or after its time: no duplicates.
        let mut s4 = PvdSeries::open(&dir, "particles").unwrap();
        s4.add(0.1, "particles_00002b.vtu").unwrap();
        let e = PvdSeries::open(&dir, "particles").unwrap().entries().to_vec();
        assert_eq!(e.len(), 3);
        assert_eq!(e[2], (0.1, "particles_00002b.vtu".to_string()));
        s4.add(0.1, "again.vtu").unwrap();
        assert_eq!(s4.entries().len(), 3);
        s4.truncate_after(0.0).unwrap();
        assert_eq!(PvdSeries::open(&dir, "particles").unwrap().entries().len(), 1);
        assert!(s4.add(f64::NAN, "x.vtu").is_err());

        // The file is the documented Collection, and a quoted, escaped file name survives.
        s4.add(0.5, "a&b \"q\" <c>.vtu").unwrap();
        let text = std::fs::read_to_string(s4.path()).unwrap();
        assert!(text.contains("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"));
        assert!(text.contains(
            "<DataSet timestep=\"0.5\" group=\"\" part=\"0\" file=\"a&amp;b &quot;q&quot; &lt;c&gt;.vtu\"/>"
        ));
        assert_eq!(PvdSeries::open(&dir, "particles").unwrap().entries()[1].1, "a&b \"q\" <c>.vtu");

        // Hand-written pvd (single quotes, other attribute order, unsorted) parses.
        let hand = "<?xml version=\"1.0\"?><VTKFile type='Collection'><Collection>\n\
                    <DataSet file='b.vtu' timestep='2'/><DataSet part=\"0\" timestep=\"1e-3\" file=\"a.vtu\" />\n\
                    </Collection></VTKFile>";
        assert_eq!(parse_pvd(hand).unwrap(), vec![(1e-3, "a.vtu".to_string()), (2.0, "b.vtu".to_string())]);
        std::fs::write(s4.path(), "<VTKFile type=\"Collection\"><Collection><DataSet timestep=\"x\" file=\"a\"/>")
            .unwrap();
        assert!(matches!(PvdSeries::open(&dir, "particles"), Err(VtkError::Pvd { .. })));
        std::fs::write(s4.path(), "garbage").unwrap();
        assert!(matches!(PvdSeries::open(&dir, "particles"), Err(VtkError::Pvd { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
