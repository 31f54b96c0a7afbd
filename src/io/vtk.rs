//! ParaView particle frames: one VTK XML unstructured-grid file (.vtu) per frame, with points
//! as vertex cells and per-particle arrays (radius, velocity, angular velocity, force, id,
//! material), plus a .pvd collection that lists the frames with their times. Data are inline
//! base64 binary, which every ParaView version reads.

use super::write_atomic;
use crate::dem::particles::Particles;
use crate::dem::Vec3;
use std::fmt::Write as _;
use std::path::Path;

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
    write_atomic(path, s.as_bytes())
}

/// Writes a .pvd collection listing `(time, file name)` frames.
pub fn write_pvd(path: &Path, frames: &[(f64, String)]) -> Result<(), String> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, file) in frames {
        let _ = writeln!(
            s,
            "<DataSet timestep=\"{t:.9}\" group=\"\" part=\"0\" file=\"{file}\"/>"
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
}
