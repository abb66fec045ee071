//! Ground truth for standalone pose graphs: `id,x,y` position files (ATE after the best SE(2)
//! alignment) and loop-closure labels (`i,j,…,label` with `label` = `correct` or anything else), and
//! the precision/recall of the closures a robust solve rejected.
use crate::error::MapError;
use crate::graph::{aligned_rmse, PoseGraph};
use cogmap_core::Pose2;
use std::collections::HashMap;
use std::io::BufRead;

fn csv_error(line: usize, reason: String) -> MapError {
    MapError::G2o { line, reason }
}

/// The non-blank lines of a CSV file: `(1-based line number, trimmed fields)`.
fn rows(r: impl BufRead) -> impl Iterator<Item = Result<(usize, Vec<String>), MapError>> {
    r.lines().enumerate().filter_map(|(k, line)| match line {
        Err(e) => Some(Err(csv_error(k + 1, e.to_string()))),
        Ok(l) if l.trim().is_empty() => None,
        Ok(l) => Some(Ok((k + 1, l.trim().split(',').map(|f| f.trim().to_owned()).collect()))),
    })
}

fn vertex_id(line: usize, s: &str) -> Result<u32, MapError> {
    s.parse().map_err(|_| csv_error(line, format!("{s:?} is not a vertex id")))
}

/// Reads `id,x,y` lines (a header line that does not start with a number is skipped).
///
/// # Errors
/// [`MapError::G2o`] naming the line of a malformed or non-finite entry.
pub fn read_positions(r: impl BufRead) -> Result<Vec<(u32, f64, f64)>, MapError> {
    let mut out = Vec::new();
    for row in rows(r) {
        let (line, f) = row?;
        if line == 1 && f[0].parse::<u32>().is_err() {
            continue; // a header
        }
        if f.len() < 3 {
            return Err(csv_error(line, format!("expected id,x,y, found {:?}", f.join(","))));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| csv_error(line, format!("{s:?} is not a finite number")))
        };
        out.push((vertex_id(line, &f[0])?, num(&f[1])?, num(&f[2])?));
    }
    Ok(out)
}

/// ATE: position RMSE of `graph`'s poses against `truth` (`id,x,y`) over the ids both have, after the
/// least-squares SE(2) alignment; with the number of poses matched. `None` when no id matches.
pub fn ate(graph: &PoseGraph, truth: &[(u32, f64, f64)]) -> Option<(f64, usize)> {
    let index: HashMap<u32, usize> = (0..graph.poses.len()).map(|k| (graph.id(k), k)).collect();
    let (est, gt): (Vec<Pose2>, Vec<Pose2>) =
        truth.iter().filter_map(|&(id, x, y)| index.get(&id).map(|&k| (graph.poses[k], Pose2::new(x, y, 0.0)))).unzip();
    (!est.is_empty()).then(|| (aligned_rmse(&est, &gt), est.len()))
}

/// A labelled loop closure: `((i, j), correct)` by vertex ids.
pub type ClosureLabel = ((u32, u32), bool);

/// Reads loop-closure labels: CSV with a header naming columns `i`, `j` and `label`; a closure is
/// correct when its label is `correct`. Returns `((i, j), correct)` per line.
///
/// # Errors
/// [`MapError::G2o`] for a missing column or a malformed line.
pub fn read_closure_labels(r: impl BufRead) -> Result<Vec<ClosureLabel>, MapError> {
    let mut rows = rows(r);
    let Some(header) = rows.next() else { return Ok(Vec::new()) };
    let (header_line, cols) = header?;
    let col = |name: &str| {
        cols.iter()
            .position(|c| c == name)
            .ok_or_else(|| csv_error(header_line, format!("no column {name:?} in {:?}", cols.join(","))))
    };
    let (ci, cj, cl) = (col("i")?, col("j")?, col("label")?);
    let mut out = Vec::new();
    for row in rows {
        let (line, f) = row?;
        let get = |c: usize| {
            f.get(c).map(String::as_str).ok_or_else(|| csv_error(line, format!("too few columns: {:?}", f.join(","))))
        };
        out.push(((vertex_id(line, get(ci)?)?, vertex_id(line, get(cj)?)?), get(cl)? == "correct"));
    }
    Ok(out)
}

/// How well the rejected closures match the labels: positives are the wrong closures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosureScore {
    /// Labelled closures found in the graph.
    pub labelled: usize,
    /// Of them, labelled wrong.
    pub wrong: usize,
    /// Rejected and wrong.
    pub true_positives: usize,
    /// Rejected but correct.
    pub false_positives: usize,
    /// Accepted but wrong.
    pub false_negatives: usize,
}

impl ClosureScore {
    /// Scores `rejected` (per edge of `graph`) against `labels` (by vertex ids, either direction).
    pub fn new(graph: &PoseGraph, rejected: &[bool], labels: &[ClosureLabel]) -> ClosureScore {
        let map: HashMap<(u32, u32), bool> =
            labels.iter().flat_map(|&((i, j), c)| [((i, j), c), ((j, i), c)]).collect();
        let mut s = ClosureScore { labelled: 0, wrong: 0, true_positives: 0, false_positives: 0, false_negatives: 0 };
        for (e, &rej) in graph.edges.iter().zip(rejected) {
            let Some(&correct) = map.get(&(graph.id(e.from), graph.id(e.to))) else { continue };
            s.labelled += 1;
            s.wrong += usize::from(!correct);
            match (rej, correct) {
                (true, false) => s.true_positives += 1,
                (true, true) => s.false_positives += 1,
                (false, false) => s.false_negatives += 1,
                (false, true) => {}
            }
        }
        s
    }

    /// Precision of the rejections (1 when nothing was rejected).
    pub fn precision(&self) -> f64 {
        let d = self.true_positives + self.false_positives;
        if d == 0 {
            1.0
        } else {
            self.true_positives as f64 / d as f64
        }
    }

    /// Recall of the wrong closures (1 when there are none).
    pub fn recall(&self) -> f64 {
        let d = self.true_positives + self.false_negatives;
        if d == 0 {
            1.0
        } else {
            self.true_positives as f64 / d as f64
        }
    }

    /// F1 of precision and recall.
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_and_labels_parse_and_score() {
        let p = read_positions("id,x,y\n1,0.5,2\n3,1,1\n".as_bytes()).expect("positions");
        assert_eq!(p, vec![(1, 0.5, 2.0), (3, 1.0, 1.0)]);
        assert!(read_positions("id,x,y\n1,a,2\n".as_bytes()).is_err());
        let l = read_closure_labels("i,j,label\n5,1,correct\n6,2,incorrect\n".as_bytes()).expect("labels");
        assert_eq!(l, vec![((5, 1), true), ((6, 2), false)]);
        let g = PoseGraph {
            poses: vec![Pose2::default(); 7],
            edges: vec![
                crate::Edge { from: 1, to: 5, delta: Pose2::default(), information: [[1.0; 3]; 3], offset: None },
                crate::Edge { from: 6, to: 2, delta: Pose2::default(), information: [[1.0; 3]; 3], offset: None },
            ],
            ..Default::default()
        };
        let s = ClosureScore::new(&g, &[false, true], &l);
        assert_eq!((s.labelled, s.wrong, s.true_positives, s.false_positives), (2, 1, 1, 0));
        assert_eq!(s.f1(), 1.0);
        let s = ClosureScore::new(&g, &[true, false], &l);
        assert_eq!(s.f1(), 0.0);
    }

    #[test]
    fn position_files_skip_a_header_and_blank_lines_and_name_the_bad_line() {
        let read = |t: &str| read_positions(t.as_bytes());
        assert_eq!(read("id,x,y\n10, 0.5, -1\n\n20,2,3\n").ok(), Some(vec![(10, 0.5, -1.0), (20, 2.0, 3.0)]));
        assert_eq!(read("10,0,0\n").ok(), Some(vec![(10, 0.0, 0.0)]));
        let err = |t: &str| read(t).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err("id,x,y\n10,0,0\n11,NaN,0\n").contains("line 3"), "{}", err("id,x,y\n10,0,0\n11,NaN,0\n"));
        assert!(err("id,x,y\n10,0\n").contains("expected id,x,y"));
        assert!(err("id,x,y\nten,0,0\n").contains("not a vertex id"));
    }

    #[test]
    fn closure_labels_are_found_by_column_name() {
        let t = "gt_dist,label,j,i\n1.0,correct,2,1\n\n9.0,incorrect,7,3\n";
        assert_eq!(read_closure_labels(t.as_bytes()).ok(), Some(vec![((1, 2), true), ((3, 7), false)]));
        assert_eq!(read_closure_labels("".as_bytes()).ok(), Some(vec![]));
        let err = read_closure_labels("i,j\n1,2\n".as_bytes()).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("no column \"label\""), "{err}");
        let err = read_closure_labels("i,j,label\n1,2\n".as_bytes()).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("line 2") && err.contains("too few columns"), "{err}");
    }
}
