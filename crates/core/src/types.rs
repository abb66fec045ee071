use crate::Stamp;
use serde::{Deserialize, Serialize};

/// A planar pose: position in metres, heading `θ` in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading θ, radians.
    pub theta: f64,
}

impl Pose2 {
    /// A pose `(x, y, θ)`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// `other` in the frame of `self`, `self⁻¹ ⊕ other`:
    /// `(R(−θ)·(p_other − p_self), wrap(θ_other − θ_self))`.
    ///
    /// ```
    /// use cogmap_core::Pose2;
    /// let a = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    /// let d = a.between(&Pose2::new(1.0, 3.0, std::f64::consts::PI));
    /// assert!((d.x - 1.0).abs() < 1e-12 && d.y.abs() < 1e-12);
    /// assert!((d.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// ```
    pub fn between(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        Pose2::new(c * dx + s * dy, -s * dx + c * dy, crate::angle::wrap_pi(other.theta - self.theta))
    }

    /// The pose `d` (given in the frame of `self`) in the world, `self ⊕ d`: the inverse of
    /// [`Pose2::between`], `a.compose(&a.between(&b)) == b` up to rounding and the wrap of `θ`.
    ///
    /// ```
    /// use cogmap_core::Pose2;
    /// let (a, b) = (Pose2::new(0.5, -1.0, 2.0), Pose2::new(-0.3, 0.7, -2.5));
    /// let back = a.compose(&a.between(&b));
    /// assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12 && (back.theta - b.theta).abs() < 1e-12);
    /// ```
    pub fn compose(&self, d: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(self.x + c * d.x - s * d.y, self.y + s * d.x + c * d.y, crate::angle::wrap_pi(self.theta + d.theta))
    }
}

/// The local view cells' answer for one image: the contents of `ViewTemplate.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ViewTemplate {
    /// The image's header stamp.
    pub stamp: Stamp,
    /// Template id (0, 1, 2, … in order of creation).
    pub id: u32,
    /// Rotation of the current view relative to the template, radians in `(−π, π]` (0 unless panoramic).
    pub relative_rad: f64,
}

/// The kind of a [`TopologicalAction`] (OpenRatSLAM's constants, same numbers on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ActionKind {
    /// `CREATE_NODE = 1`: a new experience `dest_id`, linked from `src_id`.
    CreateNode,
    /// `CREATE_EDGE = 2`: a link `src_id → dest_id` to an existing experience (a loop closure).
    CreateEdge,
    /// `SET_NODE = 3`: switch to `dest_id` without a link (OpenRatSLAM never emits it).
    SetNode,
}

impl ActionKind {
    /// The wire value of `TopologicalAction.action`.
    pub fn code(self) -> u32 {
        match self {
            ActionKind::CreateNode => 1,
            ActionKind::CreateEdge => 2,
            ActionKind::SetNode => 3,
        }
    }
    /// The kind for a wire value, `None` for 0 (`NO_ACTION`) or an unknown value.
    pub fn from_code(code: u32) -> Option<Self> {
        match code {
            1 => Some(ActionKind::CreateNode),
            2 => Some(ActionKind::CreateEdge),
            3 => Some(ActionKind::SetNode),
            _ => None,
        }
    }
}

/// A decision of the attractor network about the experience map: the contents of
/// `TopologicalAction.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TopologicalAction {
    /// Stamp of the view template that caused it.
    pub stamp: Stamp,
    /// What to do.
    pub kind: ActionKind,
    /// The experience the robot leaves.
    pub src_id: u32,
    /// The experience the robot is now at (new for CREATE_NODE).
    pub dest_id: u32,
    /// The view's relative rotation, radians (added to the link's facing).
    pub relative_rad: f64,
}

/// One experience's pose before and after an optimisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CorrectionEntry {
    /// Experience id.
    pub id: u32,
    /// The pose the experience had when it was created (`p_org`, `θ_org` in the paper).
    pub created: Pose2,
    /// The pose after the latest optimisation (`p_opt`, `θ_opt`).
    pub optimised: Pose2,
}

/// What the experience map sends the attractor after every optimisation: the contents of
/// `MapCorrection.msg`. The attractor rewrites every stored phase from it (Zeng et al., §2.3).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MapCorrection {
    /// Stamp of the action (loop closure) that triggered the optimisation.
    pub stamp: Stamp,
    /// One entry per experience, in id order.
    pub entries: Vec<CorrectionEntry>,
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn action_codes_round_trip() {
        for k in [ActionKind::CreateNode, ActionKind::CreateEdge, ActionKind::SetNode] {
            assert_eq!(ActionKind::from_code(k.code()), Some(k));
        }
        assert_eq!(ActionKind::from_code(0), None);
        assert_eq!(ActionKind::CreateEdge.code(), 2);
    }
}
