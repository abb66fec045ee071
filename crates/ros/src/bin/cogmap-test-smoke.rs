//! rostest node of `tests/smoke.test`: receives the smoke talker's ViewTemplate and
//! TopologicalAction over a real master and checks every field against [`cogmap_ros::smoke`].
//!
//! Parameters: `~expect_template_id` (default 7), `~timeout` seconds (default 20).
use cogmap_msgs::{cogmap, convert};
use cogmap_ros::{
    node, params,
    rostest::{self, Inbox, TestReport},
    smoke,
};
use std::sync::mpsc;
use std::time::Duration;

enum In {
    Template(cogmap::ViewTemplate),
    Action(cogmap::TopologicalAction),
}

#[derive(Default)]
struct Seen {
    template: Option<cogmap::ViewTemplate>,
    action: Option<cogmap::TopologicalAction>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Template(m) => self.template = Some(m),
            In::Action(m) => self.action = Some(m),
        }
    }
}

fn main() {
    rostest::main("smoke", run);
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    node::init("test_smoke");
    let topics = cogmap_ros::topics::from_param()?;
    let want_id: u32 = params::get_or("~expect_template_id", 7)?;
    let timeout: f64 = params::get_or("~timeout", 20.0)?;
    let (tx, rx) = mpsc::channel();
    let _t = node::forward(&topics.template(), &tx, In::Template)?;
    let _a = node::forward(&topics.action(), &tx, In::Action)?;
    let mut seen = Seen::default();
    rostest::receive_until(&rx, &mut seen, Duration::from_secs_f64(timeout), |s| {
        s.template.is_some() && s.action.is_some()
    });
    match seen.template {
        None => report
            .case("receives_view_template", Err(format!("no ViewTemplate on {} in {timeout} s", topics.template()))),
        Some(m) => {
            let got = convert::view_template(&m);
            let want = smoke::template(want_id);
            report.check("receives_view_template", got == want, || format!("got {got:?}, want {want:?}"));
        }
    }
    match seen.action {
        None => report.case(
            "receives_topological_action",
            Err(format!("no TopologicalAction on {} in {timeout} s", topics.action())),
        ),
        Some(m) => {
            let got = convert::action(&m);
            let want = Ok(smoke::action());
            report.check("receives_topological_action", got == want, || format!("got {got:?}, want {want:?}"));
        }
    }
    Ok(())
}
