//! The g2o text format for 2-D pose graphs, as g2o and Ceres' `pose_graph_2d` example read it:
//!
//! ```text
//! VERTEX_SE2 id x y θ
//! EDGE_SE2 i j dx dy dθ I11 I12 I13 I22 I23 I33
//! FIX id
//! ```
//!
//! `(dx, dy, dθ)` is pose `j` in the frame of pose `i`; the six numbers are the upper triangle of the
//! information matrix, row by row.
use crate::error::MapError;
use crate::graph::{Edge, PoseGraph};
use crate::map::ExperienceMap;
use cogmap_core::Pose2;
use std::collections::HashMap;
use std::io::{BufRead, Write};

/// Writes `graph` as g2o text (vertices, edges, `FIX` of the fixed pose). Numbers are written with
/// Rust's shortest round-trip formatting, so [`read`] gives back the same values.
///
/// # Errors
/// The writer's I/O error.
pub fn write(graph: &PoseGraph, mut w: impl Write) -> std::io::Result<()> {
    for (k, p) in graph.poses.iter().enumerate() {
        writeln!(w, "VERTEX_SE2 {} {} {} {}", graph.id(k), p.x, p.y, p.theta)?;
    }
    for e in &graph.edges {
        let o = &e.information;
        writeln!(
            w,
            "EDGE_SE2 {} {} {} {} {} {} {} {} {} {} {}",
            graph.id(e.from),
            graph.id(e.to),
            e.delta.x,
            e.delta.y,
            e.delta.theta,
            o[0][0],
            o[0][1],
            o[0][2],
            o[1][1],
            o[1][2],
            o[2][2]
        )?;
    }
    if !graph.poses.is_empty() {
        writeln!(w, "FIX {}", graph.id(graph.fixed))?;
    }
    Ok(())
}

/// Writes an experience map's graph (current poses, links with `Ω = diag(w_xy, w_xy, w_θ)`).
///
/// # Errors
/// The writer's I/O error.
pub fn write_map(map: &ExperienceMap, w: impl Write) -> std::io::Result<()> {
    write(&map.pose_graph(), w)
}

fn numbers<const N: usize>(fields: &[&str], line: usize) -> Result<[f64; N], MapError> {
    if fields.len() != N {
        return Err(MapError::G2o { line, reason: format!("expected {N} numbers, found {}", fields.len()) });
    }
    let mut out = [0.0f64; N];
    for (o, f) in out.iter_mut().zip(fields) {
        *o = f.parse().map_err(|_| MapError::G2o { line, reason: format!("{f:?} is not a number") })?;
        if !o.is_finite() {
            return Err(MapError::G2o { line, reason: format!("{f:?} is not finite") });
        }
    }
    Ok(out)
}

/// Checks that a symmetric 3×3 information matrix is positive definite (Sylvester: every leading principal
/// minor `> 0`), as a least-squares weight must be: a negative or singular one makes the cost unbounded
/// below or the normal equations singular.
fn check_information(o: &[[f64; 3]; 3]) -> Result<(), String> {
    let m1 = o[0][0];
    let m2 = o[0][0] * o[1][1] - o[0][1] * o[1][0];
    let m3 = o[0][0] * (o[1][1] * o[2][2] - o[1][2] * o[2][1]) - o[0][1] * (o[1][0] * o[2][2] - o[1][2] * o[2][0])
        + o[0][2] * (o[1][0] * o[2][1] - o[1][1] * o[2][0]);
    for (k, m) in [(1, m1), (2, m2), (3, m3)] {
        if !(m > 0.0 && m.is_finite()) {
            return Err(format!("is not positive definite (leading {k}×{k} minor = {m})"));
        }
    }
    Ok(())
}

fn vertex_id(field: &str, line: usize) -> Result<u32, MapError> {
    field.parse().map_err(|_| MapError::G2o { line, reason: format!("{field:?} is not a vertex id") })
}

/// Reads a g2o 2-D pose graph. Poses are ordered by vertex id; edges keep file order; `FIX` selects the
/// fixed pose (default: the lowest id). Empty lines and `#` comments are skipped; any other tag is an
/// error, as in Ceres' reader.
///
/// # Errors
/// [`MapError::G2o`] with the line number for a malformed line, an unknown tag, a duplicate vertex or
/// an edge to a missing vertex; [`MapError::Io`] (path `<g2o input>`) for a read error.
pub fn read(r: impl BufRead) -> Result<PoseGraph, MapError> {
    let mut vertices: Vec<(u32, Pose2, usize)> = Vec::new();
    let mut raw_edges: Vec<(u32, u32, [f64; 9], usize)> = Vec::new();
    let mut fix: Option<(u32, usize)> = None;
    for (k, line) in r.lines().enumerate() {
        let lineno = k + 1;
        let line = line.map_err(|e| MapError::Io { path: "<g2o input>".into(), source: e })?;
        let fields: Vec<&str> = line.split_whitespace().collect();
        let Some((&tag, rest)) = fields.split_first() else { continue };
        if tag.starts_with('#') {
            continue;
        }
        match tag {
            "VERTEX_SE2" => {
                let Some((id, rest)) = rest.split_first() else {
                    return Err(MapError::G2o { line: lineno, reason: "VERTEX_SE2 without an id".into() });
                };
                let [x, y, th] = numbers::<3>(rest, lineno)?;
                vertices.push((vertex_id(id, lineno)?, Pose2::new(x, y, th), lineno));
            }
            "EDGE_SE2" => {
                if rest.len() < 2 {
                    return Err(MapError::G2o { line: lineno, reason: "EDGE_SE2 without two vertex ids".into() });
                }
                let (i, j) = (vertex_id(rest[0], lineno)?, vertex_id(rest[1], lineno)?);
                raw_edges.push((i, j, numbers::<9>(&rest[2..], lineno)?, lineno));
            }
            "FIX" => {
                let Some(id) = rest.first() else {
                    return Err(MapError::G2o { line: lineno, reason: "FIX without an id".into() });
                };
                fix = Some((vertex_id(id, lineno)?, lineno));
            }
            other => return Err(MapError::G2o { line: lineno, reason: format!("unknown tag {other:?}") }),
        }
    }
    vertices.sort_by_key(|v| v.0);
    for w in vertices.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(MapError::G2o { line: w[1].2.max(w[0].2), reason: format!("vertex {} defined twice", w[0].0) });
        }
    }
    let index: HashMap<u32, usize> = vertices.iter().enumerate().map(|(k, v)| (v.0, k)).collect();
    let find = |id: u32, line: usize| {
        index.get(&id).copied().ok_or(MapError::G2o { line, reason: format!("vertex {id} is not defined") })
    };
    let mut edges = Vec::with_capacity(raw_edges.len());
    for (i, j, v, line) in raw_edges {
        let information = [[v[3], v[4], v[5]], [v[4], v[6], v[7]], [v[5], v[7], v[8]]];
        check_information(&information).map_err(|reason| MapError::G2o {
            line,
            reason: format!("EDGE_SE2 {i} {j}: information matrix {reason}"),
        })?;
        edges.push(Edge {
            from: find(i, line)?,
            to: find(j, line)?,
            delta: Pose2::new(v[0], v[1], v[2]),
            information,
            offset: None,
        });
    }
    let fixed = match fix {
        Some((id, line)) => find(id, line)?,
        None => 0,
    };
    Ok(PoseGraph {
        ids: vertices.iter().map(|v| v.0).collect(),
        poses: vertices.into_iter().map(|v| v.1).collect(),
        edges,
        fixed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let g = PoseGraph {
            poses: vec![Pose2::new(0.1, -0.2, 0.3), Pose2::new(1.0 / 3.0, 2.5e-17, -3.0), Pose2::new(7.0, 8.0, 1.0)],
            ids: vec![4, 7, 9],
            edges: vec![
                Edge {
                    from: 0,
                    to: 1,
                    delta: Pose2::new(0.25, 0.1, 0.7),
                    information: [[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 5.0]],
                    offset: None,
                },
                Edge {
                    from: 2,
                    to: 0,
                    delta: Pose2::new(-1.0, 0.0, std::f64::consts::PI),
                    information: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                    offset: None,
                },
            ],
            fixed: 1,
        };
        let mut buf = Vec::new();
        write(&g, &mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(text.starts_with("VERTEX_SE2 4 0.1 -0.2 0.3\n"), "{text}");
        assert!(text.contains("EDGE_SE2 4 7 0.25 0.1 0.7 2 0.1 0 3 0.2 5\n"), "{text}");
        assert!(text.ends_with("FIX 7\n"), "{text}");
        assert_eq!(read(buf.as_slice()).unwrap(), g);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n".as_bytes()).unwrap_err().to_string();
        assert_eq!(e, "g2o line 2: vertex 1 is not defined");
        let e = read("# c\n\nVERTEX_XY 0 0 0\n".as_bytes()).unwrap_err().to_string();
        assert_eq!(e, "g2o line 3: unknown tag \"VERTEX_XY\"");
        let e = read("VERTEX_SE2 0 0 zero 0\n".as_bytes()).unwrap_err().to_string();
        assert_eq!(e, "g2o line 1: \"zero\" is not a number");
    }

    #[test]
    fn an_information_matrix_that_is_not_positive_definite_is_refused() {
        let graph = |info: &str| format!("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\n# c\nEDGE_SE2 0 1 1 0 0 {info}\n");
        assert!(read(graph("1 0 0 1 0 1").as_bytes()).is_ok());
        let e = read(graph("-1 0 0 -1 0 -1").as_bytes()).unwrap_err().to_string();
        assert_eq!(e, "g2o line 4: EDGE_SE2 0 1: information matrix is not positive definite (leading 1×1 minor = -1)");
        // positive diagonal, indefinite: minors 1, 1 − 4 = −3
        let e = read(graph("1 2 0 1 0 1").as_bytes()).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("2×2 minor = -3"), "{e}");
        // singular in θ
        let e = read(graph("1 0 0 1 0 0").as_bytes()).unwrap_err().to_string();
        assert!(e.contains("3×3 minor = 0"), "{e}");
    }
}
