//! The known messages of the smoke test (`nodes/smoke_talker` → `tests/smoke.test`).
use cogmap_core::{ActionKind, Stamp, TopologicalAction, ViewTemplate};

/// The stamp every smoke message carries (the iRat bag's first second).
pub const STAMP: Stamp = Stamp(1_322_458_898_250_000_000);

/// The smoke ViewTemplate: template `id`, relative_rad 0.25.
pub fn template(id: u32) -> ViewTemplate {
    ViewTemplate { stamp: STAMP, id, relative_rad: 0.25 }
}

/// The smoke TopologicalAction: a CREATE_EDGE 3 → 1 with relative_rad −0.5.
pub fn action() -> TopologicalAction {
    TopologicalAction { stamp: STAMP, kind: ActionKind::CreateEdge, src_id: 3, dest_id: 1, relative_rad: -0.5 }
}
