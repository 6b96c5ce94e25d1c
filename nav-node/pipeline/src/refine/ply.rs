//! The PLY reader of the target model's file: binary little-endian or ASCII, vertex x, y, z
//! as any scalar type, faces as lists of vertex indices (polygons split into fans).

use nalgebra::Vector3;

/// Most faces a target model may have (the refinement's buffers are sized from the model).
pub const MAX_FACES: usize = 200_000;

#[derive(Clone, Copy)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn read(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
        }
    }
}

enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

/// Values of one element, read from the binary body or an ASCII line.
trait Values {
    fn scalar(&mut self, t: Scalar) -> Result<f64, String>;
}

struct Binary<'a> {
    body: &'a [u8],
    pos: usize,
}

impl Values for Binary<'_> {
    fn scalar(&mut self, t: Scalar) -> Result<f64, String> {
        let b = self
            .body
            .get(self.pos..self.pos + t.size())
            .ok_or_else(|| format!("the body ends at byte {} of {}", self.pos, self.body.len()))?;
        self.pos += t.size();
        Ok(t.read(b))
    }
}

struct Ascii<'a> {
    words: std::str::SplitAsciiWhitespace<'a>,
}

impl Values for Ascii<'_> {
    fn scalar(&mut self, _: Scalar) -> Result<f64, String> {
        let w = self.words.next().ok_or("the body ends early")?;
        w.parse().map_err(|_| format!("`{w}` is not a number"))
    }
}

pub(super) type Mesh = (Vec<Vector3<f64>>, Vec<[u32; 3]>);

pub(super) fn parse_ply(bytes: &[u8]) -> Result<Mesh, String> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or("no `end_header` line: not a PLY file")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "the header is not text")?;
    let body = &bytes[end + 11..];
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err("does not start with `ply`".into());
    }
    let mut binary = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", "binary_little_endian", _] => binary = Some(true),
            ["format", "ascii", _] => binary = Some(false),
            ["format", f, _] => {
                return Err(format!(
                    "format `{f}` is not read here (binary_little_endian or ascii)"
                ));
            }
            ["element", name, n] => elements.push(Element {
                name: name.to_string(),
                count: n
                    .parse()
                    .map_err(|_| format!("element {name} count `{n}`"))?,
                props: Vec::new(),
            }),
            ["property", "list", c, t, name] => {
                let e = elements.last_mut().ok_or("a property before any element")?;
                let (c, t) = (Scalar::parse(c), Scalar::parse(t));
                let (Some(c), Some(t)) = (c, t) else {
                    return Err(format!("list property `{line}`: unknown type"));
                };
                e.props.push(Property::List(name.to_string(), c, t));
            }
            ["property", t, name] => {
                let e = elements.last_mut().ok_or("a property before any element")?;
                let t =
                    Scalar::parse(t).ok_or_else(|| format!("property `{line}`: unknown type"))?;
                e.props.push(Property::Scalar(name.to_string(), t));
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            _ => return Err(format!("header line `{line}` is not PLY")),
        }
    }
    let binary = binary.ok_or("no `format` line")?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    let text = if binary {
        ""
    } else {
        std::str::from_utf8(body).map_err(|_| "the ASCII body is not text")?
    };
    let mut bin = Binary { body, pos: 0 };
    let mut asc = Ascii {
        words: text.split_ascii_whitespace(),
    };
    let src: &mut dyn Values = if binary { &mut bin } else { &mut asc };
    for e in &elements {
        if e.name == "face" && e.count > MAX_FACES * 4 {
            return Err(format!(
                "{} faces, the node takes at most {MAX_FACES}",
                e.count
            ));
        }
        if e.name == "vertex" && e.count > MAX_FACES * 3 {
            return Err(format!(
                "{} vertices, too many for {MAX_FACES} faces",
                e.count
            ));
        }
        for i in 0..e.count {
            let mut xyz = [f64::NAN; 3];
            let mut polygon: Vec<u32> = Vec::new();
            for p in &e.props {
                match p {
                    Property::Scalar(name, t) => {
                        let v = src.scalar(*t)?;
                        if let Some(k) = ["x", "y", "z"].iter().position(|n| n == name) {
                            xyz[k] = v;
                        }
                    }
                    Property::List(name, c, t) => {
                        let n = src.scalar(*c)? as usize;
                        if n > 64 {
                            return Err(format!("{} {i}: a list of {n} entries", e.name));
                        }
                        for _ in 0..n {
                            let v = src.scalar(*t)?;
                            if name == "vertex_indices" || name == "vertex_index" {
                                if !(v >= 0.0 && v <= u32::MAX as f64) {
                                    return Err(format!("face {i}: vertex index {v}"));
                                }
                                polygon.push(v as u32);
                            }
                        }
                    }
                }
            }
            match e.name.as_str() {
                "vertex" => vertices.push(Vector3::from(xyz)),
                "face" => {
                    for k in 1..polygon.len().saturating_sub(1) {
                        faces.push([polygon[0], polygon[k], polygon[k + 1]]);
                    }
                }
                _ => {}
            }
        }
    }
    if vertices.iter().any(|v| v.iter().any(|c| c.is_nan())) {
        return Err("a vertex lacks x, y or z".into());
    }
    Ok((vertices, faces))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::refine::model::TargetModel;

    #[test]
    fn the_binary_writer_format_reads_back() {
        // the layout sim-feeder's `target-model` writes: float xyz + normals, uchar/uint faces
        let tri = [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]];
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for v in tri {
            for c in v.iter().chain(&[0f32, 0., 1.]) {
                b.extend(c.to_le_bytes());
            }
        }
        b.push(3);
        for i in 0u32..3 {
            b.extend(i.to_le_bytes());
        }
        let (v, f) = parse_ply(&b).unwrap();
        assert_eq!((v.len(), &f[..], v[1]), (3, &[[0, 1, 2]][..], Vector3::x()));
        let m = TargetModel::from_mesh(&v, &f, 20.0).unwrap();
        assert_eq!(m.normals[0], Vector3::z());
        // a border triangle: all three edges are borders, hence creases
        assert!(m.edges.iter().all(|e| e.crease && e.faces[1] == u32::MAX));
        assert_eq!(
            m.closed,
            [false],
            "a single triangle is seen from both sides"
        );
        assert!(
            parse_ply(&b[..b.len() - 2])
                .unwrap_err()
                .contains("body ends")
        );
        // the same triangle double-sided: two faces on each edge, a front and its back
        let m = TargetModel::from_mesh(&v, &[[0, 1, 2], [0, 2, 1]], 20.0).unwrap();
        assert!(
            m.edges
                .iter()
                .all(|e| e.faces == [0, 1] && e.backs == [u32::MAX; 2])
        );
    }
}
