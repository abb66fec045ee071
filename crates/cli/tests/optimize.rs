//! `cogmap optimize` through the real binary: every loop closure's verdict in `--closures`.
use std::fmt::Write as _;
use std::process::Command;

/// A 40-pose circle of radius 2 m in g2o, odometry exact; loop closures `(from, to)`, each measured
/// as the true relative pose unless it is in `wrong`, which claims the two poses coincide.
fn circle_g2o(closures: &[(usize, usize)], wrong: &[(usize, usize)]) -> String {
    let n = 40;
    let pose = |k: usize| {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        (2.0 * a.sin(), 2.0 - 2.0 * a.cos(), a)
    };
    let relative = |i: usize, j: usize| {
        let ((xi, yi, ti), (xj, yj, tj)) = (pose(i), pose(j));
        let (dx, dy) = (xj - xi, yj - yi);
        (ti.cos() * dx + ti.sin() * dy, -ti.sin() * dx + ti.cos() * dy, (tj - ti).sin().atan2((tj - ti).cos()))
    };
    let mut g = String::new();
    for k in 0..n {
        let (x, y, t) = pose(k);
        writeln!(g, "VERTEX_SE2 {k} {x} {y} {t}").expect("writing to a String");
    }
    let edge = |g: &mut String, i: usize, j: usize, (dx, dy, dt): (f64, f64, f64)| {
        writeln!(g, "EDGE_SE2 {i} {j} {dx} {dy} {dt} 400 0 0 400 0 2500").expect("writing to a String");
    };
    for k in 1..n {
        edge(&mut g, k - 1, k, relative(k - 1, k));
    }
    for &(i, j) in closures {
        edge(&mut g, i, j, relative(i, j));
    }
    for &(i, j) in wrong {
        edge(&mut g, i, j, (0.0, 0.0, 0.0));
    }
    writeln!(g, "FIX 0").expect("writing to a String");
    g
}

#[test]
fn closures_csv_marks_the_wrong_closure_and_keeps_the_right_ones() {
    let dir = tempfile::tempdir().unwrap();
    let g2o = dir.path().join("circle.g2o");
    let csv = dir.path().join("closures.csv");
    let right = [(39, 0), (38, 1), (30, 2), (25, 5)];
    std::fs::write(&g2o, circle_g2o(&right, &[(10, 30)])).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_cogmap"))
        .args(["optimize", g2o.to_str().unwrap(), "--closures", csv.to_str().unwrap()])
        .output()
        .expect("the cogmap binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("1 of 5 loop closures rejected"), "{stdout}");

    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(text.lines().next(), Some("i,j,verdict,readmitted"));
    assert_eq!(rows.len(), 5, "{text}");
    for r in &rows {
        let claim = (r[0].parse::<usize>().unwrap(), r[1].parse::<usize>().unwrap());
        if claim == (10, 30) {
            // 4 m off on a graph whose odometry is exact: the χ² test against the odometry rejects it.
            assert_eq!(r[2], "chi2", "{text}");
        } else {
            assert!(right.contains(&claim), "{text}");
            assert_eq!(r[2], "accepted", "{text}");
        }
        assert_eq!(r[3], "0", "{text}");
    }
}
