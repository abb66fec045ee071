//! TUM trajectory files (`timestamp x y z qx qy qz qw`), the format evo and the TUM RGB-D tools read.
use cogmap_core::{Pose2, Stamp};
use std::fmt::Write as _;

/// One line per pose: stamp in seconds with nanosecond digits, `z = 0`, the yaw as a quaternion
/// about z.
pub fn to_tum(poses: &[(Stamp, Pose2)]) -> String {
    let mut s = String::from("# timestamp x y z qx qy qz qw\n");
    for (t, p) in poses {
        let (qz, qw) = (p.theta / 2.0).sin_cos();
        // `{:e}`-free fixed notation with 17 significant digits keeps the numbers exact for evo.
        let _ = writeln!(s, "{t} {:.17} {:.17} 0 0 0 {:.17} {:.17}", p.x, p.y, qz, qw);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_header_and_one_line_per_pose() {
        let t = to_tum(&[(Stamp(1_500_000_000), Pose2::new(1.0, -2.0, std::f64::consts::PI))]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 2);
        let f: Vec<f64> = lines[1].split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(f.len(), 8);
        assert_eq!((f[0], f[1], f[2], f[3]), (1.5, 1.0, -2.0, 0.0));
        assert!((f[6] - 1.0).abs() < 1e-12 && f[7].abs() < 1e-12);
    }
}
