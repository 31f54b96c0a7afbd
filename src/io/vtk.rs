//! ParaView particle frames: one VTK XML unstructured-grid file (.vtu) per frame, with points
//! as vertex cells and per-particle arrays (radius, velocity, angular velocity, force, id,
//! material), plus a .pvd collection that lists the frames with their times. Data are inline
//! base64 binary, which every ParaView version reads. A run adds frames to its collection
//! through a [`PvdWriter`], which writes one line per frame however many came before.

use super::write_atomic;
use crate::dem::particles::Particles;
use crate::dem::Vec3;
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write as _};
use std::path::{Path, PathBuf};

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(B64[(n >> 18) as usize & 63] as char);
        out.push(B64[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            B64[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            B64[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

/// A binary DataArray block: a UInt32 byte count followed by the data, base64-encoded.
fn data_array(out: &mut String, name: &str, kind: &str, components: usize, raw: Vec<u8>) {
    let mut block = (raw.len() as u32).to_le_bytes().to_vec();
    block.extend_from_slice(&raw);
    let _ = writeln!(
        out,
        "<DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"binary\">{}</DataArray>",
        base64(&block)
    );
}

fn vectors(v: &[Vec3]) -> Vec<u8> {
    v.iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .flat_map(f64::to_le_bytes)
        .collect()
}

/// Writes the particles as a .vtu file.
pub fn write_vtu(path: &Path, particles: &Particles) -> Result<(), String> {
    write_atomic(path, vtu_text(particles).as_bytes())
}

/// Writes the particles as one frame of a series: a .vtu file replaced atomically but not
/// synced ([`super::atomic::write_atomic_unsynced`]), so that a frame costs its bytes only.
pub fn write_vtu_frame(path: &Path, particles: &Particles) -> Result<(), String> {
    super::atomic::write_atomic_unsynced(path, vtu_text(particles).as_bytes())
}

fn vtu_text(particles: &Particles) -> String {
    let n = particles.len();
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\">\n<UnstructuredGrid>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    data_array(
        &mut s,
        "radius",
        "Float64",
        1,
        particles
            .radius
            .iter()
            .flat_map(|r| r.to_le_bytes())
            .collect(),
    );
    data_array(
        &mut s,
        "velocity",
        "Float64",
        3,
        vectors(&particles.velocity),
    );
    data_array(
        &mut s,
        "angular_velocity",
        "Float64",
        3,
        vectors(&particles.omega),
    );
    data_array(&mut s, "force", "Float64", 3, vectors(&particles.force));
    data_array(
        &mut s,
        "id",
        "UInt32",
        1,
        particles.id.iter().flat_map(|i| i.to_le_bytes()).collect(),
    );
    data_array(
        &mut s,
        "material",
        "UInt32",
        1,
        particles
            .material
            .iter()
            .flat_map(|&m| (m as u32).to_le_bytes())
            .collect(),
    );
    s.push_str("</PointData>\n<Points>\n");
    data_array(&mut s, "points", "Float64", 3, vectors(&particles.position));
    s.push_str("</Points>\n<Cells>\n");
    data_array(
        &mut s,
        "connectivity",
        "Int32",
        1,
        (0..n as i32).flat_map(i32::to_le_bytes).collect(),
    );
    data_array(
        &mut s,
        "offsets",
        "Int32",
        1,
        (1..=n as i32).flat_map(i32::to_le_bytes).collect(),
    );
    data_array(&mut s, "types", "UInt8", 1, vec![1u8; n]);
    s.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// Writes triangles (a mechanism's surfaces, say) as a .vtu file, with one `link` number per
/// triangle as cell data.
pub fn write_triangles_vtu(
    path: &Path,
    points: &[Vec3],
    triangles: &[[u32; 3]],
    link: &[u32],
) -> Result<(), String> {
    let (n, m) = (points.len(), triangles.len());
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\">\n<UnstructuredGrid>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{m}\">");
    s.push_str("<CellData Scalars=\"link\">\n");
    data_array(
        &mut s,
        "link",
        "UInt32",
        1,
        link.iter().flat_map(|l| l.to_le_bytes()).collect(),
    );
    s.push_str("</CellData>\n<Points>\n");
    data_array(&mut s, "points", "Float64", 3, vectors(points));
    s.push_str("</Points>\n<Cells>\n");
    data_array(
        &mut s,
        "connectivity",
        "Int32",
        1,
        triangles
            .iter()
            .flatten()
            .flat_map(|&i| (i as i32).to_le_bytes())
            .collect(),
    );
    data_array(
        &mut s,
        "offsets",
        "Int32",
        1,
        (1..=m as i32).flat_map(|k| (3 * k).to_le_bytes()).collect(),
    );
    data_array(&mut s, "types", "UInt8", 1, vec![5u8; m]);
    s.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
}

/// What precedes the frames of a .pvd collection.
const PVD_HEADER: &str =
    "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
/// What follows the frames of a .pvd collection.
const PVD_TRAILER: &str = "</Collection>\n</VTKFile>\n";

/// The collection's line for one frame.
fn pvd_dataset(time: f64, file: &str) -> String {
    format!("<DataSet timestep=\"{time:.9}\" group=\"\" part=\"0\" file=\"{file}\"/>\n")
}

/// The whole text of a .pvd collection listing `(time, file name)` frames.
fn pvd_text(frames: &[(f64, String)]) -> String {
    let mut s = String::from(PVD_HEADER);
    for (t, file) in frames {
        s.push_str(&pvd_dataset(*t, file));
    }
    s.push_str(PVD_TRAILER);
    s
}

/// Writes a .pvd collection listing `(time, file name)` frames (atomically).
pub fn write_pvd(path: &Path, frames: &[(f64, String)]) -> Result<(), String> {
    write_atomic(path, pvd_text(frames).as_bytes())
}

/// A .pvd collection that grows one frame at a time, at a cost independent of how many
/// frames it already lists.
///
/// [`PvdWriter::open`] writes the whole collection once, atomically, from the frames listed
/// so far (none for a new run; the checkpoint's list for a resumed one). Each
/// [`PvdWriter::append`] then writes the new `<DataSet>` line followed by the closing
/// trailer over the old trailer, in one write at a known offset, and syncs it. Before and
/// after an append the file is the complete collection [`write_pvd`] writes for the same
/// frames, byte for byte: a reader opening it mid-run sees every frame appended so far, and
/// a run that stops between two appends (interrupt, crash, power loss) leaves a complete
/// file, never one cut before its trailer. The only window is inside one write call of a
/// hundred bytes (the system may apply a write that crosses a page boundary in two parts);
/// a resumed run rewrites the whole file from its list in any case.
pub struct PvdWriter {
    path: PathBuf,
    file: File,
    /// Where the trailer starts: the next frame's line goes there.
    trailer_at: u64,
    frames: usize,
    bytes_written: u64,
    sync: bool,
}

impl PvdWriter {
    /// Writes `path` listing `frames` (atomically) and opens it for appending.
    pub fn open(path: &Path, frames: &[(f64, String)]) -> Result<Self, String> {
        let text = pvd_text(frames);
        write_atomic(path, text.as_bytes())?;
        // Not in append mode: positioned writes must land on the trailer, not after it.
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| format!("{}: cannot open: {e}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            trailer_at: (text.len() - PVD_TRAILER.len()) as u64,
            frames: frames.len(),
            bytes_written: text.len() as u64,
            sync: true,
        })
    }

    /// Whether each append waits for its data to reach the disk (the default). Without it an
    /// append is one write to the system's cache, still complete for readers and for a
    /// process that dies, but the last frames of a collection may be lost, or its end torn,
    /// if the machine itself goes down; a resumed run rewrites it from its list.
    pub fn with_sync(mut self, sync: bool) -> Self {
        self.sync = sync;
        self
    }

    /// Adds the frame `file` (relative to the collection) at `time`, and syncs the data
    /// unless told not to ([`PvdWriter::with_sync`]).
    pub fn append(&mut self, time: f64, file: &str) -> Result<(), String> {
        let mut bytes = pvd_dataset(time, file);
        bytes.push_str(PVD_TRAILER);
        let written = self
            .file
            .seek(SeekFrom::Start(self.trailer_at))
            .and_then(|_| self.file.write_all(bytes.as_bytes()))
            .and_then(|_| {
                if self.sync {
                    self.file.sync_data()
                } else {
                    Ok(())
                }
            });
        if let Err(e) = written {
            // Put the trailer back over a partly written line (its bytes are in place
            // already, so this needs no new space), leaving the frames before.
            let _ = self
                .file
                .seek(SeekFrom::Start(self.trailer_at))
                .and_then(|_| self.file.write_all(PVD_TRAILER.as_bytes()))
                .and_then(|_| {
                    self.file
                        .set_len(self.trailer_at + PVD_TRAILER.len() as u64)
                });
            return Err(format!("{}: cannot write: {e}", self.path.display()));
        }
        self.trailer_at += (bytes.len() - PVD_TRAILER.len()) as u64;
        self.frames += 1;
        self.bytes_written += bytes.len() as u64;
        Ok(())
    }

    /// Frames listed.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// True when no frame is listed.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// The collection's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes written to the file since [`PvdWriter::open`], the whole first text included.
    pub fn bytes_written(&self) -> u64 {
        self.bytes_written
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dibble-vtk-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Frame k of a run (times and names of one width up to k = 9999).
    fn frame(k: usize) -> (f64, String) {
        (100.0 + k as f64 * 0.01, format!("frames/frame_{k:06}.vtu"))
    }

    #[test]
    fn the_collection_is_complete_after_every_append_and_ends_as_write_pvd_writes_it() {
        let dir = temp_dir("append");
        let (grown, whole) = (dir.join("grown.pvd"), dir.join("whole.pvd"));
        let mut writer = PvdWriter::open(&grown, &[]).unwrap();
        assert_eq!(std::fs::read_to_string(&grown).unwrap(), pvd_text(&[]));
        let mut frames = Vec::new();
        for k in 0..50 {
            let (t, file) = frame(k);
            writer.append(t, &file).unwrap();
            frames.push((t, file));
            // What a reader opening the file now gets: the whole collection so far.
            write_pvd(&whole, &frames).unwrap();
            assert_eq!(
                std::fs::read(&grown).unwrap(),
                std::fs::read(&whole).unwrap(),
                "after frame {k}"
            );
        }
        assert_eq!(writer.len(), 50);
        let text = std::fs::read_to_string(&grown).unwrap();
        assert!(text.starts_with(PVD_HEADER) && text.ends_with("</Collection>\n</VTKFile>\n"));
        assert_eq!(text.matches("<DataSet ").count(), 50);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_append_writes_one_line_whatever_came_before() {
        let dir = temp_dir("cost");
        let path = dir.join("particles.pvd");
        // Unsynced: the bytes are what is counted, and 3000 syncs would take seconds.
        let mut writer = PvdWriter::open(&path, &[]).unwrap().with_sync(false);
        let inode = std::fs::metadata(&path).unwrap().ino();
        let mut per_frame = Vec::new();
        for k in 0..3000 {
            let before = writer.bytes_written();
            let (t, file) = frame(k);
            writer.append(t, &file).unwrap();
            per_frame.push(writer.bytes_written() - before);
        }
        // Every frame name and time has the same width here: each append writes its line
        // and the trailer, the same bytes for the first frame as for the 3000th.
        let line = (pvd_dataset(frame(0).0, &frame(0).1).len() + PVD_TRAILER.len()) as u64;
        let other = per_frame.iter().position(|&b| b != line);
        assert_eq!(other, None, "frame {other:?} wrote other than {line} bytes");
        // The file was written in place, never replaced by a rewritten copy.
        let meta = std::fs::metadata(&path).unwrap();
        assert_eq!(meta.ino(), inode);
        assert_eq!(
            meta.len(),
            writer.bytes_written() - 3000 * PVD_TRAILER.len() as u64
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_resumed_collection_is_rewritten_once_from_its_list_then_grows() {
        let dir = temp_dir("resume");
        let path = dir.join("particles.pvd");
        let frames: Vec<(f64, String)> = (0..5).map(frame).collect();
        let mut writer = PvdWriter::open(&path, &frames[..3]).unwrap();
        writer.append(frames[3].0, &frames[3].1).unwrap();
        // Interrupted after frame 3; the checkpoint kept frames 0 to 2 only.
        drop(writer);
        let mut writer = PvdWriter::open(&path, &frames[..3]).unwrap();
        assert_eq!(writer.len(), 3);
        for (t, file) in &frames[3..] {
            writer.append(*t, file).unwrap();
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), pvd_text(&frames));
        let whole = dir.join("whole.pvd");
        write_pvd(&whole, &frames).unwrap();
        assert_eq!(
            std::fs::read(&path).unwrap(),
            std::fs::read(&whole).unwrap()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
