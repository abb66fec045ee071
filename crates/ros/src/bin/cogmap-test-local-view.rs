//! rostest node of `tests/local_view.test`: publishes PNG-compressed test cards (A B A C A) to the
//! `local_view` node and checks one ViewTemplate per image, with the image's stamp and the ids the
//! local view cells must give (A = 0, B = 1, A again = 0, C = 2), and that a TemplateImage comes.
use cogmap_core::Stamp;
use cogmap_msgs::{cogmap, convert, sensor_msgs};
use cogmap_ros::{
    node,
    rostest::{self, Inbox, TestReport},
};
use std::sync::mpsc;
use std::time::Duration;

/// A 416×240 bgr8 test card, PNG-encoded: `kind` 0 = bars, 1 = uniform bright, 2 = wide bars.
fn card(kind: u32) -> anyhow::Result<Vec<u8>> {
    let (w, h) = (416u32, 240u32);
    let img = image::RgbImage::from_fn(w, h, |x, _| {
        let v = match kind {
            0 => ((x / 13) * 37 % 256) as u8,
            1 => 230,
            _ => ((x / 29) * 71 % 256) as u8,
        };
        image::Rgb([v, v, v])
    });
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
    Ok(png)
}

fn main() {
    rostest::main("local_view", run);
}

enum In {
    Template(cogmap::ViewTemplate),
    Picture(sensor_msgs::Image),
}

#[derive(Default)]
struct Seen {
    templates: Vec<cogmap_core::ViewTemplate>,
    pictures: Vec<sensor_msgs::Image>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Template(t) => self.templates.push(convert::view_template(&t)),
            In::Picture(p) => self.pictures.push(p),
        }
    }
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    node::init("test_local_view");
    let topics = cogmap_ros::topics::from_param()?;
    let cards = [card(0)?, card(1)?, card(2)?];
    let script = [0usize, 1, 0, 2, 0];
    let want_ids = [0u32, 1, 0, 2, 0];
    let images = node::publisher::<sensor_msgs::CompressedImage>(&topics.camera_compressed())?;
    let (tx, rx) = mpsc::channel();
    let _t = node::forward(&topics.template(), &tx, In::Template)?;
    let _p = node::forward(&topics.template_image(), &tx, In::Picture)?;
    let linked =
        node::wait_until(Duration::from_secs(30), || images.subscriber_count() > 0 && _t.publisher_count() > 0);
    report.check("local_view_connects", linked == Some(true), || "local_view did not connect within 30 s".into());
    let stamps: Vec<Stamp> = (0..script.len()).map(|k| Stamp::from_secs_f64(1000.0 + 0.1 * k as f64)).collect();
    for (k, &c) in script.iter().enumerate() {
        let msg = sensor_msgs::CompressedImage {
            header: convert::header(stamps[k], "camera"),
            format: "bgr8; png compressed bgr8".into(),
            data: cards[c].clone(),
        };
        node::send(&images, &topics.camera_compressed(), msg);
    }
    let mut seen = Seen::default();
    rostest::receive_until(&rx, &mut seen, Duration::from_secs(20), |s| {
        s.templates.len() >= script.len() && !s.pictures.is_empty()
    });
    let Seen { templates: got, pictures } = seen;
    report.check("one_template_per_image", got.len() == script.len(), || {
        format!("{} templates for {} images", got.len(), script.len())
    });
    let got_stamps: Vec<Stamp> = got.iter().map(|t| t.stamp).collect();
    report.check("template_stamp_is_image_stamp", got_stamps == stamps, || {
        format!("stamps {got_stamps:?}, want {stamps:?}")
    });
    let ids: Vec<u32> = got.iter().map(|t| t.id).collect();
    report.check("ids_recognise_a_seen_view", ids == want_ids, || format!("ids {ids:?}, want {want_ids:?}"));
    let picture_ok = pictures.first().is_some_and(|p| {
        p.width > 0 && p.data.len() == (p.step * p.height) as usize && (p.encoding == "bgr8" || p.encoding == "mono8")
    });
    report.check("publishes_template_image", picture_ok, || format!("{} TemplateImage messages", pictures.len()));
    Ok(())
}
