//! Checkpoints: the whole restartable state as one rkyv archive behind a fixed 64-byte prefix.
//!
//! File layout (all integers little-endian):
//!
//! | offset | size | field                                      |
//! |--------|------|--------------------------------------------|
//! | 0      | 8    | magic `b"SPHFSICK"`                        |
//! | 8      | 4    | format version ([`FORMAT_VERSION`])        |
//! | 12     | 4    | reserved (0)                               |
//! | 16     | 8    | payload length in bytes                    |
//! | 24     | 8    | XXH3-64 of the payload                     |
//! | 32     | 8    | case hash                                  |
//! | 40     | 8    | step                                       |
//! | 48     | 8    | t (f64 bits)                               |
//! | 56     | 8    | zero padding                               |
//! | 64     | ...  | rkyv archive of [`Snapshot`]               |
//!
//! The prefix repeats case hash, step and t so that [`inspect`] and the newest-valid scan can show
//! them without touching the payload. [`read`] checks that they agree with the archive.
//!
//! Writes go to `checkpoint_{step:012}.sphck.tmp`, are fsynced, renamed over the final name and the
//! directory is fsynced: a reader sees either the old set of files or the new one, never half a file
//! under a final name. One writer per directory is assumed.

use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use rkyv::rancor::BoxedError;

/// Bump whenever [`Snapshot`] or the prefix layout changes: an rkyv archive carries no schema.
pub const FORMAT_VERSION: u32 = 1;
/// First 8 bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"SPHFSICK";
/// Size of the plain prefix in front of the archive. A multiple of 16, so the payload keeps the
/// alignment of the page-aligned mmap (the archive needs 8, for f64/u64).
pub const PREFIX_LEN: usize = 64;
/// Extension of checkpoint files.
pub const EXTENSION: &str = "sphck";

const FILE_PREFIX: &str = "checkpoint_";
const TMP_SUFFIX: &str = ".tmp";

/// A named `f64` array (one value per particle, or any other length).
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, PartialEq)]
pub struct NamedF64 {
    pub name: String,
    pub data: Vec<f64>,
}

/// A named `u32` array.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, PartialEq)]
pub struct NamedU32 {
    pub name: String,
    pub data: Vec<u32>,
}

/// Everything a restart needs, as named arrays and scalars.
///
/// `PartialEq` compares floats by value (NaN != NaN); compare bit patterns when that matters.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Snapshot {
    pub case_name: String,
    /// Computed by the engine from the case-file text.
    pub case_hash: u64,
    /// The case file as read.
    pub case_text: String,
    pub t: f64,
    pub step: u64,
    pub f64_arrays: Vec<NamedF64>,
    pub u32_arrays: Vec<NamedU32>,
    /// e.g. the next output time.
    pub f64_scalars: Vec<(String, f64)>,
    /// e.g. output counters, solver state.
    pub u64_scalars: Vec<(String, u64)>,
}

impl Snapshot {
    /// The first `f64` array called `name`.
    pub fn f64_array(&self, name: &str) -> Option<&[f64]> {
        self.f64_arrays.iter().find(|a| a.name == name).map(|a| a.data.as_slice())
    }

    /// The first `u32` array called `name`.
    pub fn u32_array(&self, name: &str) -> Option<&[u32]> {
        self.u32_arrays.iter().find(|a| a.name == name).map(|a| a.data.as_slice())
    }

    /// The first `f64` scalar called `name`.
    pub fn f64_scalar(&self, name: &str) -> Option<f64> {
        self.f64_scalars.iter().find(|(n, _)| n == name).map(|&(_, v)| v)
    }

    /// The first `u64` scalar called `name`.
    pub fn u64_scalar(&self, name: &str) -> Option<u64> {
        self.u64_scalars.iter().find(|(n, _)| n == name).map(|&(_, v)| v)
    }

    /// Appends an `f64` array.
    pub fn push_f64(&mut self, name: impl Into<String>, data: Vec<f64>) {
        self.f64_arrays.push(NamedF64 { name: name.into(), data });
    }

    /// Appends a `u32` array.
    pub fn push_u32(&mut self, name: impl Into<String>, data: Vec<u32>) {
        self.u32_arrays.push(NamedU32 { name: name.into(), data });
    }
}

/// The plain prefix of a checkpoint file, as returned by [`inspect`].
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub format_version: u32,
    pub payload_len: u64,
    pub checksum: u64,
    pub case_hash: u64,
    pub step: u64,
    pub t: f64,
    /// Length of the whole file.
    pub file_len: u64,
    /// The payload is complete (`file_len == 64 + payload_len`) and its checksum matches.
    pub checksum_ok: bool,
}

/// What went wrong with a checkpoint file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: truncated checkpoint: {found} bytes, expected {expected}")]
    Truncated { path: PathBuf, found: u64, expected: u64 },
    #[error("{path}: not a sphfsi checkpoint (bad magic)")]
    BadMagic { path: PathBuf },
    #[error("{path}: checkpoint format version {found}, this build reads version {expected}")]
    Version { path: PathBuf, found: u32, expected: u32 },
    #[error("{path}: {extra} unexpected bytes after the payload")]
    TrailingData { path: PathBuf, extra: u64 },
    #[error("{path}: checksum mismatch, the checkpoint is corrupted (stored {stored:016x}, computed {computed:016x})")]
    Checksum { path: PathBuf, stored: u64, computed: u64 },
    #[error("{path}: invalid archive: {msg}")]
    Archive { path: PathBuf, msg: String },
    #[error("{path}: prefix says {what} = {prefix}, archive says {archive}")]
    HeaderMismatch { path: PathBuf, what: &'static str, prefix: String, archive: String },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io { path: path.to_path_buf(), source }
}

/// XXH3-64 of the payload: pure Rust, dependency-free, tens of GB/s, and a 64-bit value fills the
/// prefix slot (a widened CRC32 would only have 32 bits of strength).
fn checksum(payload: &[u8]) -> u64 {
    xxhash_rust::xxh3::xxh3_64(payload)
}

/// The file name of the checkpoint of `step`.
pub fn file_name(step: u64) -> String {
    format!("{FILE_PREFIX}{step:012}.{EXTENSION}")
}

/// The step encoded in a checkpoint file name, or `None` for any other file.
fn parse_step(name: &str) -> Option<u64> {
    let digits = name.strip_prefix(FILE_PREFIX)?.strip_suffix(EXTENSION)?.strip_suffix('.')?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// A leftover temporary file of ours: `checkpoint_<digits>.sphck.tmp`.
fn is_our_tmp(name: &str) -> bool {
    name.strip_suffix(TMP_SUFFIX).and_then(parse_step).is_some()
}

fn encode_prefix(payload: &[u8], snap: &Snapshot) -> [u8; PREFIX_LEN] {
    let mut p = [0u8; PREFIX_LEN];
    p[0..8].copy_from_slice(&MAGIC);
    p[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    // 12..16 reserved, zero.
    p[16..24].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    p[24..32].copy_from_slice(&checksum(payload).to_le_bytes());
    p[32..40].copy_from_slice(&snap.case_hash.to_le_bytes());
    p[40..48].copy_from_slice(&snap.step.to_le_bytes());
    p[48..56].copy_from_slice(&snap.t.to_bits().to_le_bytes());
    // 56..64 zero padding.
    p
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Decoded prefix, before any check of the payload.
struct Prefix {
    version: u32,
    payload_len: u64,
    checksum: u64,
    case_hash: u64,
    step: u64,
    t: f64,
}

/// Checks magic and version. `bytes` must hold the first `PREFIX_LEN` bytes; `file_len` is the length
/// of the whole file. A file shorter than the prefix is `BadMagic` if what is there is not our magic,
/// `Truncated` otherwise.
fn decode_prefix(path: &Path, bytes: &[u8], file_len: u64) -> Result<Prefix, CheckpointError> {
    let have = bytes.len().min(MAGIC.len());
    if bytes[..have] != MAGIC[..have] {
        return Err(CheckpointError::BadMagic { path: path.to_path_buf() });
    }
    if bytes.len() < PREFIX_LEN {
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            found: file_len,
            expected: PREFIX_LEN as u64,
        });
    }
    let version = u32_at(bytes, 8);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version { path: path.to_path_buf(), found: version, expected: FORMAT_VERSION });
    }
    Ok(Prefix {
        version,
        payload_len: u64_at(bytes, 16),
        checksum: u64_at(bytes, 24),
        case_hash: u64_at(bytes, 32),
        step: u64_at(bytes, 40),
        t: f64::from_bits(u64_at(bytes, 48)),
    })
}

/// Checks the payload length against the file length.
fn check_len(path: &Path, pre: &Prefix, file_len: u64) -> Result<(), CheckpointError> {
    let expected = PREFIX_LEN as u64 + pre.payload_len;
    if file_len < expected {
        return Err(CheckpointError::Truncated { path: path.to_path_buf(), found: file_len, expected });
    }
    if file_len > expected {
        return Err(CheckpointError::TrailingData { path: path.to_path_buf(), extra: file_len - expected });
    }
    Ok(())
}

/// Reads at most the first `PREFIX_LEN` bytes of `file`.
fn read_prefix_bytes(path: &Path, file: &mut File) -> Result<Vec<u8>, CheckpointError> {
    let mut buf = Vec::with_capacity(PREFIX_LEN);
    Read::by_ref(file).take(PREFIX_LEN as u64).read_to_end(&mut buf).map_err(io_err(path))?;
    Ok(buf)
}

/// Opens `path` and maps it read-only, after checking that it is at least a prefix long.
fn open_and_map(path: &Path) -> Result<(Prefix, memmap2::Mmap), CheckpointError> {
    let mut file = File::open(path).map_err(io_err(path))?;
    let file_len = file.metadata().map_err(io_err(path))?.len();
    let head = read_prefix_bytes(path, &mut file)?;
    let pre = decode_prefix(path, &head, file_len)?;
    check_len(path, &pre, file_len)?;
    // SAFETY: the map is read-only and we only ever read it through `&[u8]`. Mapping is undefined
    // behaviour only if another process modifies or truncates the file while it is mapped. Our writer
    // never touches a checkpoint after the rename that publishes it (new checkpoints are new inodes
    // written under a `.tmp` name), and rotation only unlinks files, which keeps the mapped inode
    // alive. A foreign process truncating the file is outside what this crate can guard against, as
    // with any mmap-based reader. The map is dropped before `read`/`inspect` return, so no reference
    // into it escapes.
    let mmap = unsafe { memmap2::Mmap::map(&file) }.map_err(io_err(path))?;
    // The file could have changed between `metadata` and `map`; re-check with the mapped length.
    check_len(path, &pre, mmap.len() as u64)?;
    Ok((pre, mmap))
}

/// Reads and fully validates a checkpoint: length, magic, version, payload length, checksum, rkyv
/// validation (bytecheck), and agreement of the prefix with the archive.
pub fn read(path: &Path) -> Result<Snapshot, CheckpointError> {
    let (pre, mmap) = open_and_map(path)?;
    let payload = &mmap[PREFIX_LEN..];
    let computed = checksum(payload);
    if computed != pre.checksum {
        return Err(CheckpointError::Checksum { path: path.to_path_buf(), stored: pre.checksum, computed });
    }
    // Alignment: the mmap starts on a page boundary and PREFIX_LEN = 64, so `payload` is 64-byte
    // aligned, more than the 8 bytes the archived f64/u64 need (`access` checks this too).
    let archived = rkyv::access::<ArchivedSnapshot, BoxedError>(payload)
        .map_err(|e| CheckpointError::Archive { path: path.to_path_buf(), msg: e.to_string() })?;
    let mismatch = |what, prefix: String, archive: String| CheckpointError::HeaderMismatch {
        path: path.to_path_buf(),
        what,
        prefix,
        archive,
    };
    let (a_hash, a_step, a_t) = (archived.case_hash.to_native(), archived.step.to_native(), archived.t.to_native());
    if a_hash != pre.case_hash {
        return Err(mismatch("case_hash", format!("{:016x}", pre.case_hash), format!("{a_hash:016x}")));
    }
    if a_step != pre.step {
        return Err(mismatch("step", pre.step.to_string(), a_step.to_string()));
    }
    if a_t.to_bits() != pre.t.to_bits() {
        return Err(mismatch("t", format!("{:?}", pre.t), format!("{a_t:?}")));
    }
    rkyv::deserialize::<Snapshot, BoxedError>(archived)
        .map_err(|e| CheckpointError::Archive { path: path.to_path_buf(), msg: e.to_string() })
}

/// The prefix of a checkpoint and whether the payload checksum verifies (it reads the payload for
/// that, but does not validate or deserialize the archive). Errors on a file that is not a
/// checkpoint, is shorter than the prefix, or has another format version.
pub fn inspect(path: &Path) -> Result<Header, CheckpointError> {
    let mut file = File::open(path).map_err(io_err(path))?;
    let file_len = file.metadata().map_err(io_err(path))?.len();
    let head = read_prefix_bytes(path, &mut file)?;
    let pre = decode_prefix(path, &head, file_len)?;
    let checksum_ok = match open_and_map(path) {
        Ok((_, mmap)) => checksum(&mmap[PREFIX_LEN..]) == pre.checksum,
        Err(CheckpointError::Io { path, source }) => return Err(CheckpointError::Io { path, source }),
        Err(_) => false,
    };
    Ok(Header {
        format_version: pre.version,
        payload_len: pre.payload_len,
        checksum: pre.checksum,
        case_hash: pre.case_hash,
        step: pre.step,
        t: pre.t,
        file_len,
        checksum_ok,
    })
}

/// What [`scan`] finds in a directory.
#[derive(Default)]
struct Scan {
    /// Checkpoint files with their step, sorted by step ascending.
    cks: Vec<(u64, PathBuf)>,
    /// Leftover temporary files of ours.
    tmps: Vec<PathBuf>,
}

/// Checkpoint and leftover tmp files in `dir`. A missing directory has none.
fn scan(dir: &Path) -> Result<Scan, CheckpointError> {
    let mut cks = Vec::new();
    let mut tmps = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Scan::default()),
        Err(e) => return Err(CheckpointError::Io { path: dir.to_path_buf(), source: e }),
    };
    for entry in entries {
        let entry = entry.map_err(io_err(dir))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if let Some(step) = parse_step(name) {
            if entry.file_type().map(|t| t.is_file()).unwrap_or(false) {
                cks.push((step, entry.path()));
            }
        } else if is_our_tmp(name) {
            tmps.push(entry.path());
        }
    }
    cks.sort();
    Ok(Scan { cks, tmps })
}

/// Checkpoint files in `dir` (by name: `checkpoint_<step>.sphck`), sorted by step ascending. Files
/// are not opened. An unreadable or missing directory gives an empty list.
pub fn list(dir: &Path) -> Vec<PathBuf> {
    scan(dir).map(|s| s.cks.into_iter().map(|(_, p)| p).collect()).unwrap_or_default()
}

fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    File::open(dir).and_then(|d| d.sync_all()).map_err(io_err(dir))
}

/// Writes `snap` atomically as `dir/checkpoint_{step:012}.sphck` and returns its path.
///
/// Sequence: serialize, write prefix + payload to `<name>.tmp`, `sync_all`, rename, fsync `dir`.
/// Then rotation: among the checkpoints whose step is ≤ `snap.step`, the newest `keep` (at least 1:
/// the one just written) are kept and the older ones deleted; leftover `.tmp` files of ours (from a
/// writer that was killed) are deleted. Checkpoints with a *greater* step than `snap.step` (a run
/// restarted from an older checkpoint) are left alone, neither counted nor deleted. Files that are not
/// ours are never touched. Rotation errors are returned, but the new checkpoint is durable by then.
pub fn write(dir: &Path, snap: &Snapshot, keep: usize) -> Result<PathBuf, CheckpointError> {
    let name = file_name(snap.step);
    let path = dir.join(&name);
    let tmp = dir.join(format!("{name}{TMP_SUFFIX}"));
    let payload = rkyv::to_bytes::<BoxedError>(snap)
        .map_err(|e| CheckpointError::Archive { path: path.clone(), msg: e.to_string() })?;
    let prefix = encode_prefix(&payload, snap);
    {
        let mut f = File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(&prefix).map_err(io_err(&tmp))?;
        f.write_all(&payload).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    drop(payload);
    std::fs::rename(&tmp, &path).map_err(io_err(&path))?;
    sync_dir(dir)?;

    let Scan { cks, tmps } = scan(dir)?;
    let older: Vec<&PathBuf> = cks.iter().filter(|(s, _)| *s <= snap.step).map(|(_, p)| p).collect();
    let n_delete = older.len().saturating_sub(keep.max(1));
    let mut removed = false;
    for p in older.into_iter().take(n_delete).chain(tmps.iter()) {
        if *p == path {
            continue; // never the one just written (cannot happen: it has the largest step ≤ step)
        }
        match std::fs::remove_file(p) {
            Ok(()) => removed = true,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(CheckpointError::Io { path: p.clone(), source: e }),
        }
    }
    if removed {
        sync_dir(dir)?;
    }
    Ok(path)
}

/// The result of [`newest_valid`]: the newest checkpoint that reads fully valid, and the newer ones
/// that were skipped, with why.
#[derive(Debug, Default)]
pub struct Recovery {
    pub newest: Option<(PathBuf, Snapshot)>,
    /// Newer checkpoints that failed to read, newest first.
    pub skipped: Vec<(PathBuf, CheckpointError)>,
}

/// Scans `dir` for checkpoints by step descending and returns the first that reads fully valid
/// ([`read`]). Corrupted or truncated ones are skipped and reported in [`Recovery::skipped`];
/// `.tmp` files and other files are ignored. A missing directory gives an empty `Recovery`; only an
/// unreadable directory is an error.
pub fn newest_valid(dir: &Path) -> Result<Recovery, CheckpointError> {
    let cks = scan(dir)?.cks;
    let mut rec = Recovery::default();
    for (_, path) in cks.into_iter().rev() {
        match read(&path) {
            Ok(snap) => {
                rec.newest = Some((path, snap));
                break;
            }
            Err(e) => rec.skipped.push((path, e)),
        }
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sphfsi-ck-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn small(step: u64) -> Snapshot {
        let mut s = Snapshot {
            case_name: "channel".into(),
            case_hash: 0xdead_beef_0123_4567,
            case_text: "[case]\nname = \"channel\"\n".into(),
            t: step as f64 * 1e-3,
            step,
            ..Default::default()
        };
        s.push_f64("x", (0..100).map(|i| i as f64 + step as f64).collect());
        s.push_u32("material", (0..100).map(|i| i % 3).collect());
        s.f64_scalars.push(("next_output".into(), 0.25));
        s.u64_scalars.push(("frames".into(), step / 10));
        s
    }

    fn bits(a: &[f64]) -> Vec<u64> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let dir = tmp_dir("rt");
        let special = vec![
            0.0,
            -0.0,
            f64::from_bits(0x7ff8_0000_dead_beef), // quiet NaN with payload
            f64::from_bits(0x7ff0_0000_0000_0001), // signalling NaN
            f64::from_bits(0xfff8_0000_0000_1234), // negative NaN with payload
            f64::MIN_POSITIVE / 3.0,               // subnormal
            -f64::from_bits(1),                    // smallest negative subnormal
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            1.0 / 3.0,
        ];
        let mut s = small(42);
        s.t = 0.1 + 0.2;
        s.push_f64("special", special.clone());
        s.push_f64("empty", vec![]);
        s.f64_scalars.push(("nan".into(), f64::from_bits(0x7ff8_0000_0000_0042)));
        let p = write(&dir, &s, 3).unwrap();
        assert_eq!(p.file_name().unwrap(), "checkpoint_000000000042.sphck");
        let back = read(&p).unwrap();
        assert_eq!(bits(back.f64_array("special").unwrap()), bits(&special));
        assert_eq!(back.f64_scalar("nan").unwrap().to_bits(), 0x7ff8_0000_0000_0042);
        assert_eq!(back.t.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(back.f64_array("x"), s.f64_array("x"));
        assert_eq!(back.u32_array("material"), s.u32_array("material"));
        assert_eq!(back.f64_array("empty"), Some(&[][..]));
        assert_eq!(back.u64_scalar("frames"), Some(4));
        assert_eq!(back.f64_array("nope"), None);
        assert_eq!((back.case_name.as_str(), back.case_hash, back.step), ("channel", s.case_hash, 42));
        assert_eq!(back.case_text, s.case_text);

        let h = inspect(&p).unwrap();
        assert!(h.checksum_ok);
        assert_eq!((h.format_version, h.step, h.case_hash), (FORMAT_VERSION, 42, s.case_hash));
        assert_eq!(h.t.to_bits(), s.t.to_bits());
        assert_eq!(h.file_len, PREFIX_LEN as u64 + h.payload_len);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncated_files_are_detected() {
        let dir = tmp_dir("trunc");
        let p = write(&dir, &small(7), 1).unwrap();
        let full = std::fs::read(&p).unwrap();
        let cut_at = [0, 1, 7, 8, 12, 40, 63, 64, 65, full.len() / 2, full.len() - 8, full.len() - 1];
        for &cut in &cut_at {
            std::fs::write(&p, &full[..cut]).unwrap();
            match read(&p) {
                Err(CheckpointError::Truncated { found, .. }) => assert_eq!(found, cut as u64),
                other => panic!("cut at {cut}: expected Truncated, got {other:?}"),
            }
            if cut < PREFIX_LEN {
                assert!(matches!(inspect(&p), Err(CheckpointError::Truncated { .. })));
            } else {
                assert!(!inspect(&p).unwrap().checksum_ok);
            }
        }
        let msg = read(&p).unwrap_err().to_string();
        assert!(msg.contains("checkpoint_000000000007.sphck") && msg.contains("truncated"), "{msg}");
        // Appended garbage.
        let mut longer = full.clone();
        longer.extend_from_slice(b"xx");
        std::fs::write(&p, &longer).unwrap();
        assert!(matches!(read(&p), Err(CheckpointError::TrailingData { extra: 2, .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn flipped_payload_byte_is_a_checksum_error() {
        let dir = tmp_dir("flip");
        let p = write(&dir, &small(3), 1).unwrap();
        let full = std::fs::read(&p).unwrap();
        for at in [PREFIX_LEN, PREFIX_LEN + 100, full.len() / 2, full.len() - 1] {
            let mut b = full.clone();
            b[at] ^= 0x10;
            std::fs::write(&p, &b).unwrap();
            let e = read(&p).unwrap_err();
            assert!(matches!(e, CheckpointError::Checksum { .. }), "byte {at}: {e:?}");
            assert!(e.to_string().contains("corrupted"));
            assert!(!inspect(&p).unwrap().checksum_ok);
        }
        // Prefix fields are checked against the archive.
        let mut b = full.clone();
        b[40] ^= 1; // step
        std::fs::write(&p, &b).unwrap();
        assert!(matches!(read(&p), Err(CheckpointError::HeaderMismatch { what: "step", .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wrong_version_and_magic() {
        let dir = tmp_dir("ver");
        let p = write(&dir, &small(5), 1).unwrap();
        let full = std::fs::read(&p).unwrap();
        let mut b = full.clone();
        b[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        std::fs::write(&p, &b).unwrap();
        match read(&p) {
            Err(CheckpointError::Version { found, expected, .. }) => {
                assert_eq!((found, expected), (FORMAT_VERSION + 1, FORMAT_VERSION))
            }
            other => panic!("expected Version, got {other:?}"),
        }
        assert!(matches!(inspect(&p), Err(CheckpointError::Version { .. })));
        let mut b = full.clone();
        b[0] = b'X';
        std::fs::write(&p, &b).unwrap();
        let e = read(&p).unwrap_err();
        assert!(matches!(e, CheckpointError::BadMagic { .. }));
        assert!(e.to_string().contains("not a sphfsi checkpoint"));
        std::fs::write(&p, b"hello").unwrap();
        assert!(matches!(read(&p), Err(CheckpointError::BadMagic { .. })));
        // A valid prefix followed by garbage of the right length and a matching checksum.
        let garbage = vec![0xabu8; 200];
        let mut b = encode_prefix(&garbage, &small(5)).to_vec();
        b.extend_from_slice(&garbage);
        std::fs::write(&p, &b).unwrap();
        assert!(matches!(read(&p), Err(CheckpointError::Archive { .. })), "{:?}", read(&p));
        assert!(!read(&p).unwrap_err().to_string().contains("without error information"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rotation_keeps_the_newest_k() {
        let dir = tmp_dir("rot");
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        std::fs::write(dir.join("checkpoint_000000000001.sphck.tmp"), "stale").unwrap();
        std::fs::write(dir.join("other.tmp"), "not ours").unwrap();
        for step in [10, 20, 30, 40, 50, 60] {
            write(&dir, &small(step), 3).unwrap();
        }
        let names: Vec<String> =
            list(&dir).iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names, [file_name(40), file_name(50), file_name(60)]);
        assert!(dir.join("notes.txt").exists() && dir.join("other.tmp").exists());
        assert!(!dir.join("checkpoint_000000000001.sphck.tmp").exists());
        // keep = 0 still keeps the one just written.
        write(&dir, &small(70), 0).unwrap();
        assert_eq!(list(&dir), [dir.join(file_name(70))]);
        // A rewound run: newer checkpoints are left alone and do not count.
        write(&dir, &small(65), 2).unwrap();
        write(&dir, &small(66), 2).unwrap();
        write(&dir, &small(67), 2).unwrap();
        assert_eq!(list(&dir), [dir.join(file_name(66)), dir.join(file_name(67)), dir.join(file_name(70))]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn newest_valid_skips_corrupted_and_ignores_tmp() {
        let dir = tmp_dir("newest");
        assert!(newest_valid(&dir.join("missing")).unwrap().newest.is_none());
        assert!(newest_valid(&dir).unwrap().newest.is_none());
        for step in [1, 2, 3] {
            write(&dir, &small(step), 5).unwrap();
        }
        // Corrupt the newest, truncate the one before.
        let p3 = dir.join(file_name(3));
        let mut b = std::fs::read(&p3).unwrap();
        let mid = b.len() / 2;
        b[mid] ^= 0xff;
        std::fs::write(&p3, &b).unwrap();
        let p2 = dir.join(file_name(2));
        let b = std::fs::read(&p2).unwrap();
        std::fs::write(&p2, &b[..b.len() - 10]).unwrap();
        // A leftover, newer tmp file (full of a valid checkpoint even) is ignored.
        std::fs::copy(dir.join(file_name(1)), dir.join(format!("{}.tmp", file_name(9)))).unwrap();
        let rec = newest_valid(&dir).unwrap();
        let (p, s) = rec.newest.unwrap();
        assert_eq!((p, s), (dir.join(file_name(1)), small(1)));
        assert_eq!(rec.skipped.len(), 2);
        assert_eq!(rec.skipped[0].0, p3);
        assert!(matches!(rec.skipped[0].1, CheckpointError::Checksum { .. }));
        assert_eq!(rec.skipped[1].0, p2);
        assert!(matches!(rec.skipped[1].1, CheckpointError::Truncated { .. }));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    // ---- crash safety: a child process writing checkpoints is SIGKILLed at random moments ----

    const CHILD_ENV: &str = "SPHFSI_CK_CHILD";
    /// 2.5e6 f64 = 20 MB of payload.
    const CRASH_N: usize = 2_500_000;

    /// Deterministic content of the snapshot of `step` (values derived from the step number).
    fn crash_snapshot(step: u64) -> Snapshot {
        let mut s = Snapshot {
            case_name: "crash".into(),
            case_hash: 0x5eed ^ step.wrapping_mul(0x9e37_79b9_7f4a_7c15),
            case_text: format!("step = {step}\n"),
            t: step as f64 * 0.5,
            step,
            ..Default::default()
        };
        let half = CRASH_N / 2;
        s.push_f64("a", (0..half).map(|i| (step * 1_000_003 + i as u64) as f64).collect());
        s.push_f64("b", (0..half).map(|i| -((step + i as u64) as f64)).collect());
        s.push_u32("id", (0..1000u32).map(|i| i ^ step as u32).collect());
        s.u64_scalars.push(("step_copy".into(), step));
        s
    }

    fn check_crash_snapshot(s: &Snapshot) {
        let e = crash_snapshot(s.step);
        assert_eq!(s.u64_scalar("step_copy"), Some(s.step));
        assert!(*s == e, "contents of step {} do not match", s.step);
    }

    /// Child body (runs only when spawned by `crash_safety_under_sigkill`): resumes from the newest
    /// valid checkpoint and writes the following steps until killed.
    #[test]
    fn crash_child() {
        let Some(dir) = std::env::var_os(CHILD_ENV) else { return };
        let dir = PathBuf::from(dir);
        let start = newest_valid(&dir).unwrap().newest.map(|(_, s)| s.step + 1).unwrap_or(0);
        // Bounded, so a child whose parent died cannot run forever.
        for step in start..start + 2000 {
            write(&dir, &crash_snapshot(step), 2).unwrap();
        }
    }

    #[test]
    fn crash_safety_under_sigkill() {
        if std::env::var_os(CHILD_ENV).is_some() {
            return;
        }
        let dir = tmp_dir("crash");
        write(&dir, &crash_snapshot(0), 2).unwrap();
        let exe = std::env::current_exe().unwrap();
        let mut rng: u64 = 0x2545_f491_4f6c_dd1d;
        let mut last_step = 0;
        let mut progressed = 0;
        let mut saw_tmp = 0;
        for i in 0..20 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let delay_ms = 30 + rng % 270;
            let mut child = std::process::Command::new(&exe)
                .args(["checkpoint::tests::crash_child", "--exact", "--nocapture", "--test-threads=1"])
                .env(CHILD_ENV, &dir)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(delay_ms));
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            if std::fs::read_dir(&dir).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp")) {
                saw_tmp += 1;
            }
            let rec = newest_valid(&dir).unwrap();
            let (path, snap) = rec.newest.unwrap_or_else(|| panic!("kill {i}: no valid checkpoint"));
            assert!(rec.skipped.is_empty(), "kill {i}: skipped {:?}", rec.skipped);
            assert_eq!(path, dir.join(file_name(snap.step)));
            check_crash_snapshot(&snap);
            assert!(snap.step >= last_step, "kill {i}: went back from {last_step} to {}", snap.step);
            if snap.step > last_step {
                progressed += 1;
            }
            last_step = snap.step;
        }
        eprintln!(
            "crash test: 20 kills, newest step {last_step}, {progressed} kills after progress, {saw_tmp} left a .tmp"
        );
        assert!(progressed > 0, "the child never completed a checkpoint");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
