//! rostest node of `tests/attractor.test`: drives the `attractor` node with still odometry and the
//! view sequence 0, 1, 0, 2 and checks that it publishes CREATE_NODE 0, CREATE_NODE 0→1 and the
//! loop closure CREATE_EDGE 1→0; that it holds view 2 back until the experience map's correction
//! for that edge arrives; and that the correction rewrites the stored phases (experience 0 moved by
//! half a grid spacing → its grid phase by π; experience 1 unmoved → unchanged).
use cogmap_core::{angle::signed_delta, ActionKind, CorrectionEntry, MapCorrection, Pose2, Stamp, TopologicalAction};
use cogmap_msgs::{cogmap, convert, nav_msgs};
use cogmap_ros::{
    node,
    rostest::{self, Inbox, TestReport},
};
use std::sync::mpsc;
use std::time::Duration;

enum In {
    Action(cogmap::TopologicalAction),
    Phases(cogmap::ExperiencePhases),
}

#[derive(Default)]
struct Seen {
    actions: Vec<TopologicalAction>,
    phases: Vec<cogmap::ExperiencePhases>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Action(a) => self.actions.extend(convert::action(&a).ok()),
            In::Phases(p) => self.phases.push(p),
        }
    }
}

fn main() {
    rostest::main("attractor", run);
}

fn t(s: f64) -> Stamp {
    Stamp::from_secs_f64(1000.0 + s)
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    node::init("test_attractor");
    let topics = cogmap_ros::topics::from_param()?;
    let odom = node::publisher::<nav_msgs::Odometry>(&topics.odom())?;
    let templates = node::publisher::<cogmap::ViewTemplate>(&topics.template())?;
    let corrections = node::publisher::<cogmap::MapCorrection>(&topics.correction())?;
    let (tx, rx) = mpsc::channel();
    let actions_in = node::forward(&topics.action(), &tx, In::Action)?;
    let _phases_in = node::forward(&topics.phases(), &tx, In::Phases)?;
    let linked = node::wait_until(Duration::from_secs(30), || {
        odom.subscriber_count() > 0
            && templates.subscriber_count() > 0
            && corrections.subscriber_count() > 0
            && actions_in.publisher_count() > 0
    });
    report.check("attractor_connects", linked == Some(true), || "attractor did not connect within 30 s".into());

    for k in 0..=60 {
        let m = nav_msgs::Odometry { header: convert::header(t(0.05 * k as f64), "odom"), ..Default::default() };
        node::send(&odom, &topics.odom(), m);
    }
    for (s, id) in [(0.5, 0u32), (1.0, 1), (1.5, 0), (2.0, 2)] {
        let vt = cogmap_core::ViewTemplate { stamp: t(s), id, relative_rad: 0.0 };
        node::send(&templates, &topics.template(), convert::view_template_msg(&vt));
    }
    let mut seen = Seen::default();
    rostest::receive_until(&rx, &mut seen, Duration::from_secs(10), |s| s.actions.len() >= 3);
    // View 2 must wait for the correction of the edge: give it time to (wrongly) come through.
    node::wait_until(Duration::from_secs(1), || false);
    rostest::drain(&rx, &mut seen);
    let act =
        |s: f64, kind, src_id, dest_id| TopologicalAction { stamp: t(s), kind, src_id, dest_id, relative_rad: 0.0 };
    let want = vec![
        act(0.5, ActionKind::CreateNode, 0, 0),
        act(1.0, ActionKind::CreateNode, 0, 1),
        act(1.5, ActionKind::CreateEdge, 1, 0),
    ];
    let actions = &seen.actions;
    report
        .check("creates_nodes_and_closes_the_loop", *actions == want, || format!("actions {actions:?}, want {want:?}"));

    let h = 0.3;
    let entry = |id, created: Pose2, optimised| CorrectionEntry { id, created, optimised };
    let c = MapCorrection {
        stamp: t(1.5),
        entries: vec![
            entry(0, Pose2::new(0.0, 0.0, h), Pose2::new(0.25, 0.0, h)),
            entry(1, Pose2::new(0.0, 0.0, h), Pose2::new(0.0, 0.0, h)),
        ],
    };
    node::send(&corrections, &topics.correction(), convert::correction_msg(&c));
    rostest::receive_until(&rx, &mut seen, Duration::from_secs(10), |s| s.actions.len() >= 4 && !s.phases.is_empty());
    let (actions, phases) = (&seen.actions, &seen.phases);
    let next = actions.get(3).copied();
    let want_next = act(2.0, ActionKind::CreateNode, 0, 2);
    report.check("resumes_after_the_correction", next == Some(want_next), || {
        format!("4th action {next:?}, want {want_next:?} (all: {actions:?})")
    });
    let p = phases.last();
    let moved = |p: &cogmap::ExperiencePhases, k: usize| {
        signed_delta(p.grid_x_created[k], p.grid_x_corrected[k])
            .hypot(signed_delta(p.grid_y_created[k], p.grid_y_corrected[k]))
    };
    let ok =
        p.is_some_and(|p| p.id.len() >= 2 && (moved(p, 0) - std::f64::consts::PI).abs() < 1e-6 && moved(p, 1) < 1e-9);
    report.check("correction_rewrites_stored_phases", ok, || match p {
        None => "no Attractor/Phases after the correction".into(),
        Some(p) if p.id.len() < 2 => format!("Phases for {} experiences", p.id.len()),
        Some(p) => format!("grid phase moved by {:.6} and {:.6} rad, want π and 0", moved(p, 0), moved(p, 1)),
    });
    Ok(())
}
