//! [`simulate`]: world → trajectory → clock → rendered, encoded frames → a ROS 1 bag.
use crate::config::{BagCompression, SimConfig};
use crate::odometry::OdometryModel;
use crate::render::{apply_sensor, overhead_background, render, render_overhead, Camera, SensorDraw};
use crate::trajectory::{load_trajectory, Trajectory};
use crate::world::World;
use crate::SimError;
use cogmap_bag::{BagSummary, BagWriter, Compression, ConnId};
use cogmap_core::{Pose2, Stamp};
use cogmap_msgs::{convert, geometry_msgs, nav_msgs, sensor_msgs};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Onboard camera topic (as in the real iRat bag).
pub const CAMERA_TOPIC: &str = cogmap_msgs::topics::IRAT_CAMERA;
/// Wheel odometry topic.
pub const ODOM_TOPIC: &str = cogmap_msgs::topics::IRAT_ODOM;
/// Overhead-tracker ground truth topic.
pub const POSE_TOPIC: &str = cogmap_msgs::topics::OVERHEAD_POSE;
/// Optional top-view camera topic.
pub const OVERHEAD_IMAGE_TOPIC: &str = cogmap_msgs::topics::OVERHEAD_IMAGE;
/// `frame_id` of the onboard camera images (the real bag's is unknown).
pub const CAMERA_FRAME: &str = cogmap_msgs::topics::CAMERA_FRAME;
/// `format` of the JPEG images, as `image_transport`'s compressed plugin writes it.
pub const JPEG_FORMAT: &str = "bgr8; jpeg compressed bgr8";
/// Rate of the overhead images, Hz.
const OVERHEAD_HZ: f64 = 2.0;
/// Size and JPEG quality of the overhead images.
const OVERHEAD_SIZE: (u32, u32) = (320, 240);
const OVERHEAD_QUALITY: u8 = 80;
/// Frames rendered per parallel batch (bounded memory, ordered output).
const BATCH: usize = 64;

/// What [`simulate`] wrote.
#[derive(Debug, Clone)]
pub struct SimSummary {
    /// The bag.
    pub bag: BagSummary,
    /// The exact ground-truth side file (`time,x,y,yaw` per camera frame).
    pub ground_truth_csv: PathBuf,
    /// Seconds simulated.
    pub duration_s: f64,
    /// Distance driven, metres.
    pub distance_m: f64,
    /// Camera frames written (after drops).
    pub camera_frames: usize,
    /// Odometry messages written.
    pub odometry_messages: usize,
    /// `/overhead/pose` messages written.
    pub pose_messages: usize,
    /// Overhead images written.
    pub overhead_images: usize,
    /// The run's drawn yaw-rate scale `k_ω`.
    pub k_omega: f64,
    /// The yaw-rate bias `b_ω` at the end, rad/s.
    pub final_bias: f64,
    /// Distinct wall textures / textured wall pieces.
    pub textures: (usize, usize),
}

/// The side file next to a bag: `<out>.gt.csv` (e.g. `bags/irat_synth.bag.gt.csv`).
pub fn ground_truth_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".gt.csv");
    PathBuf::from(s)
}

/// One 20 Hz tick, everything random about it drawn in advance.
#[derive(Debug, Clone, Copy)]
struct Tick {
    /// Odometry stamp, seconds since the start.
    t_odom: f64,
    /// Camera / ground-truth stamp, `None` if the frame is dropped.
    t_cam: Option<f64>,
    sensor: SensorDraw,
    /// Ground-truth noise draws (x, y, yaw), standard normal.
    gt_noise: [f64; 3],
}

/// The world and the motion a configuration describes (no rendering, no bag).
///
/// # Errors
/// Those of [`load_trajectory`] and [`SimConfig::validate`]; [`SimError::LeftMaze`] if the motion
/// comes closer than 4 cm (half the robot's width) to a wall.
pub fn scene(config: &SimConfig) -> Result<(World, Trajectory), SimError> {
    config.validate()?;
    let (world, traj) = match &config.trajectory {
        Some(p) => {
            let (traj, line) = load_trajectory(p, config.duration_s)?;
            (World::along_path(&line, &config.world, config.seed), traj)
        }
        None => {
            let world = World::irat_maze(&config.world, config.seed);
            let mut rng = stream(config.seed, 1);
            let traj = match world.roads() {
                Some(r) => Trajectory::generate(r, &config.motion, config.duration_s, &mut rng),
                None => unreachable_roads()?,
            };
            (world, traj)
        }
    };
    let limit = config.world.corridor_width / 2.0 - 0.04;
    let mut t = 0.0;
    while t <= traj.duration() {
        let p = traj.pose_at(t);
        let d = world.distance_to_roads([p.x, p.y]);
        if d > limit {
            return Err(SimError::LeftMaze { t, x: p.x, y: p.y, distance: d });
        }
        t += 0.05;
    }
    Ok((world, traj))
}

/// Draws every tick's randomness in tick order: odometry and camera stamp jitter, camera drops,
/// sensor gain and noise offset, ground-truth noise.
fn draw_ticks(config: &SimConfig, duration: f64) -> Vec<Tick> {
    let tm = &config.timing;
    let period = 1.0 / tm.rate_hz;
    let n_ticks = (duration / period).floor() as usize + 1;
    let mut r_time = stream(config.seed, 2);
    let mut r_gt = stream(config.seed, 3);
    let mut r_sensor = stream(config.seed, 4);
    let cam_p = &config.camera;
    (0..n_ticks)
        .map(|k| {
            let base = k as f64 * period;
            let jit =
                |r: &mut ChaCha8Rng| if tm.jitter_s > 0.0 { r.gen_range(-tm.jitter_s..=tm.jitter_s) } else { 0.0 };
            let t_odom = (base + jit(&mut r_time)).clamp(0.0, duration);
            let dropped = r_time.gen::<f64>() < tm.drop_probability;
            let t_cam = (base + jit(&mut r_time)).clamp(0.0, duration);
            let gain = 1.0 + cam_p.gain_spread * (2.0 * r_sensor.gen::<f64>() - 1.0);
            let sensor = SensorDraw { gain: gain as f32, sigma: cam_p.pixel_noise as f32, offset: r_sensor.gen() };
            let gt_noise = [r_gt.sample(StandardNormal), r_gt.sample(StandardNormal), r_gt.sample(StandardNormal)];
            Tick { t_odom, t_cam: (!dropped).then_some(t_cam), sensor, gt_noise }
        })
        .collect()
}

/// One `/irat_red/odom` message and the truth behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometrySample {
    /// Seconds since the start (the header stamp minus the start time).
    pub t: f64,
    /// Seconds since the previous sample (0 for the first).
    pub dt: f64,
    /// True forward speed over the interval, m/s.
    pub v_true: f64,
    /// True yaw rate over the interval, rad/s.
    pub omega_true: f64,
    /// Reported forward speed `v_odo`, m/s.
    pub v: f64,
    /// Reported yaw rate `ω_odo`, rad/s.
    pub omega: f64,
    /// Yaw-rate bias `b_ω` when this sample was made, rad/s.
    pub bias: f64,
    /// Integrated odometry pose in the `odom` frame (what `pose.pose` carries).
    pub pose: Pose2,
}

/// The odometry messages of a run (what [`simulate`] writes to [`ODOM_TOPIC`]), without rendering:
/// one per tick, the twist of each interval between consecutive stamps measured through
/// [`OdometryModel`]. Returns the samples and the model (for its `k_ω` and final bias).
pub fn odometry_samples(config: &SimConfig, traj: &Trajectory) -> (Vec<OdometrySample>, OdometryModel) {
    let duration = config.duration_s.min(traj.duration());
    let ticks = draw_ticks(config, duration);
    let mut odo = OdometryModel::new(&config.odometry, stream(config.seed, 5));
    let period = 1.0 / config.timing.rate_hz;
    let mut prev: Option<f64> = None;
    let samples = ticks
        .iter()
        .map(|tick| {
            let t = tick.t_odom;
            let (v, w, dt) = match prev {
                Some(p) if t > p => {
                    let (v, w) = traj.twist_between(p, t);
                    (v, w, t - p)
                }
                _ => {
                    let (v, w) = traj.twist_between(t, (t + period).min(duration));
                    (v, w, 0.0)
                }
            };
            prev = Some(t);
            let (vo, wo) = odo.measure(v, w, dt);
            OdometrySample { t, dt, v_true: v, omega_true: w, v: vo, omega: wo, bias: odo.bias(), pose: odo.pose() }
        })
        .collect();
    (samples, odo)
}

fn unreachable_roads() -> Result<Trajectory, SimError> {
    Err(SimError::InvalidOption { option: "world", reason: "the default maze has no road graph".into() })
}

/// A ChaCha stream of the run: one stream per component, so changing one never shifts another.
fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(id);
    r
}

/// Renders and writes the whole recording to `out` (a ROS 1 bag) and `<out>.gt.csv`.
///
/// Topics: [`CAMERA_TOPIC`] (JPEG [`JPEG_FORMAT`], `frame_id` [`CAMERA_FRAME`]), [`ODOM_TOPIC`]
/// (`odom` → `base_link`, twist with the configured drift, pose = integrated twist), [`POSE_TOPIC`]
/// (frame_id "", noisy ground truth at the camera stamps) and, if `overhead_image`,
/// [`OVERHEAD_IMAGE_TOPIC`]. Receive time = header stamp. Frames render in parallel (rayon) from
/// per-frame draws made in advance, so the bag is the same byte for byte for a seed.
/// `progress(done, total)` is called after each batch of camera frames.
///
/// # Errors
/// Those of [`scene`], [`SimError::Output`] if a file cannot be written, [`SimError::Encode`].
pub fn simulate(
    config: &SimConfig,
    out: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Result<SimSummary, SimError> {
    let (world, traj) = scene(config)?;
    let duration = config.duration_s.min(traj.duration());
    let ticks = draw_ticks(config, duration);
    let (odometry, odo) = odometry_samples(config, &traj);
    let camera = FrameRenderer {
        world: &world,
        traj: &traj,
        camera: Camera::from(&config.camera),
        quality: config.camera.jpeg_quality,
    };
    let mut writer = Recording::create(config, out, &world)?;
    let total_frames = ticks.iter().filter(|t| t.t_cam.is_some()).count();
    let mut done = 0;
    progress(0, total_frames);
    // The frames of one batch render in parallel while the batch before is written (odometry, poses,
    // chunk compression), so no core waits for the writer. Order and bytes do not depend on it.
    let batches: Vec<&[Tick]> = ticks.chunks(BATCH).collect();
    let mut pending = batches.first().map(|batch| camera.render_batch(0, batch));
    for (b, batch) in batches.iter().enumerate() {
        let encoded = pending.take().unwrap_or_default();
        let (next, written) = rayon::join(
            || batches.get(b + 1).map(|n| camera.render_batch(b + 1, n)),
            || writer.write_batch(b * BATCH, batch, &odometry[b * BATCH..], encoded, &traj),
        );
        written?;
        pending = next;
        done += batch.iter().filter(|t| t.t_cam.is_some()).count();
        progress(done, total_frames);
    }
    let (bag, counts) = writer.finish()?;
    Ok(SimSummary {
        bag,
        ground_truth_csv: ground_truth_path(out),
        duration_s: duration,
        distance_m: traj.length_until(duration),
        camera_frames: counts.frames,
        odometry_messages: odometry.len(),
        pose_messages: counts.frames,
        overhead_images: counts.overhead,
        k_omega: odo.k_omega(),
        final_bias: odo.bias(),
        textures: world.texture_counts(),
    })
}

/// One rendered, sensor-noised, JPEG-encoded camera frame (`None`: dropped).
type EncodedFrame = Result<Option<Vec<u8>>, SimError>;

/// Renders the camera frames of a run: world, motion, camera and JPEG quality.
struct FrameRenderer<'a> {
    world: &'a World,
    traj: &'a Trajectory,
    camera: Camera,
    quality: u8,
}

impl FrameRenderer<'_> {
    /// The frames of batch `b` (ticks `b·BATCH…`), rendered in parallel, in tick order.
    fn render_batch(&self, b: usize, batch: &[Tick]) -> Vec<EncodedFrame> {
        batch
            .par_iter()
            .enumerate()
            .map(|(i, tick)| {
                let Some(t) = tick.t_cam else { return Ok(None) };
                let mut img = render(self.world, self.traj.pose_at(t), &self.camera);
                apply_sensor(&mut img, &tick.sensor);
                jpeg(&img, self.quality).map(Some).map_err(|source| SimError::Encode { frame: b * BATCH + i, source })
            })
            .collect()
    }
}

/// Messages of each kind written so far.
#[derive(Debug, Clone, Copy, Default)]
struct Counts {
    /// Camera frames (one `/overhead/pose` each).
    frames: usize,
    overhead: usize,
}

/// The bag being written, its connections, the ground-truth side file and the overhead view.
struct Recording<'a> {
    bag: BagWriter,
    out: PathBuf,
    cam: ConnId,
    odom: ConnId,
    pose: ConnId,
    /// The overhead image connection and its static background (if `overhead_image`).
    overhead: Option<(ConnId, RgbImage)>,
    world: &'a World,
    gt_csv: std::io::BufWriter<std::fs::File>,
    gt_path: PathBuf,
    start: Stamp,
    period: f64,
    duration: f64,
    over_every: usize,
    sigma_xy: f64,
    sigma_yaw: f64,
    counts: Counts,
}

impl<'a> Recording<'a> {
    /// Creates `out` (and its directory) with its connections, and `<out>.gt.csv`.
    fn create(config: &SimConfig, out: &Path, world: &'a World) -> Result<Self, SimError> {
        let io = |e: cogmap_bag::BagError| SimError::Output { path: out.to_path_buf(), source: Box::new(e) };
        let compression = match config.compression {
            BagCompression::None => Compression::None,
            BagCompression::Lz4 => Compression::Lz4,
            BagCompression::Bz2 => Compression::Bz2,
        };
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| SimError::Output { path: dir.into(), source: Box::new(e) })?;
        }
        let mut bag = BagWriter::create(out, compression).map_err(io)?;
        let cam = bag.add_connection::<sensor_msgs::CompressedImage>(CAMERA_TOPIC).map_err(io)?;
        let odom = bag.add_connection::<nav_msgs::Odometry>(ODOM_TOPIC).map_err(io)?;
        let pose = bag.add_connection::<geometry_msgs::PoseStamped>(POSE_TOPIC).map_err(io)?;
        let overhead = if config.overhead_image {
            let c = bag.add_connection::<sensor_msgs::CompressedImage>(OVERHEAD_IMAGE_TOPIC).map_err(io)?;
            Some((c, overhead_background(world, OVERHEAD_SIZE.0, OVERHEAD_SIZE.1)))
        } else {
            None
        };
        let gt_path = ground_truth_path(out);
        let gt_err = |e: std::io::Error| SimError::Output { path: gt_path.clone(), source: Box::new(e) };
        let mut gt_csv = std::io::BufWriter::new(std::fs::File::create(&gt_path).map_err(gt_err)?);
        writeln!(gt_csv, "time,x,y,yaw").map_err(gt_err)?;
        let tm = &config.timing;
        Ok(Recording {
            bag,
            out: out.to_path_buf(),
            cam,
            odom,
            pose,
            overhead,
            world,
            gt_csv,
            gt_path,
            start: Stamp::from_secs_f64(tm.start_time_s),
            period: 1.0 / tm.rate_hz,
            duration: config.duration_s,
            over_every: ((tm.rate_hz / OVERHEAD_HZ).round() as usize).max(1),
            sigma_xy: config.ground_truth.sigma_xy,
            sigma_yaw: config.ground_truth.sigma_yaw_deg.to_radians(),
            counts: Counts::default(),
        })
    }

    fn stamp(&self, t: f64) -> Stamp {
        Stamp(self.start.0 + Stamp::from_secs_f64(t).0)
    }

    fn bag_err(&self) -> impl Fn(cogmap_bag::BagError) -> SimError + '_ {
        |e| SimError::Output { path: self.out.clone(), source: Box::new(e) }
    }

    fn gt_err(&self) -> impl Fn(std::io::Error) -> SimError + '_ {
        |e| SimError::Output { path: self.gt_path.clone(), source: Box::new(e) }
    }

    /// Writes the ticks `first…` of one batch: per tick the odometry, and the camera frame with its
    /// ground truth (side file and noisy `/overhead/pose`) and the overhead image when due, in
    /// stamp order.
    fn write_batch(
        &mut self,
        first: usize,
        batch: &[Tick],
        odometry: &[OdometrySample],
        encoded: Vec<EncodedFrame>,
        traj: &Trajectory,
    ) -> Result<(), SimError> {
        for (i, ((tick, jpg), o)) in batch.iter().zip(encoded).zip(odometry).enumerate() {
            let s = self.stamp(o.t);
            let mut msgs: Vec<(Stamp, Msg)> = vec![(s, Msg::Odom(Box::new(odom_msg(s, o.pose, o.v, o.omega))))];
            if let (Some(tc), Some(data)) = (tick.t_cam, jpg?) {
                let s = self.stamp(tc);
                let p = traj.pose_at(tc);
                writeln!(self.gt_csv, "{},{:.6},{:.6},{:.6}", s, p.x, p.y, p.theta).map_err(self.gt_err())?;
                let noisy = Pose2::new(
                    p.x + self.sigma_xy * tick.gt_noise[0],
                    p.y + self.sigma_xy * tick.gt_noise[1],
                    cogmap_core::angle::wrap_pi(p.theta + self.sigma_yaw * tick.gt_noise[2]),
                );
                msgs.push((s, Msg::Image(image_msg(s, CAMERA_FRAME, data))));
                let pose =
                    geometry_msgs::PoseStamped { header: convert::header(s, ""), pose: convert::pose_msg(&noisy) };
                msgs.push((s, Msg::Pose(pose)));
                self.counts.frames += 1;
            }
            let k = first + i;
            if let Some((c, bg)) = self.overhead.as_ref().filter(|_| k.is_multiple_of(self.over_every)) {
                let tb = (k as f64 * self.period).min(self.duration.min(traj.duration()));
                let img = render_overhead(self.world, bg, traj.pose_at(tb));
                let data = jpeg(&img, OVERHEAD_QUALITY).map_err(|source| SimError::Encode { frame: k, source })?;
                let s = self.stamp(tb);
                msgs.push((s, Msg::Over(*c, image_msg(s, "overhead_camera", data))));
                self.counts.overhead += 1;
            }
            msgs.sort_by_key(|m| m.0);
            for (s, m) in msgs {
                match m {
                    Msg::Odom(o) => self.bag.write(self.odom, s, &*o),
                    Msg::Image(im) => self.bag.write(self.cam, s, &im),
                    Msg::Pose(p) => self.bag.write(self.pose, s, &p),
                    Msg::Over(c, im) => self.bag.write(c, s, &im),
                }
                .map_err(self.bag_err())?;
            }
        }
        Ok(())
    }

    /// Flushes the side file and closes the bag (chunk index, connection records).
    fn finish(mut self) -> Result<(BagSummary, Counts), SimError> {
        self.gt_csv.flush().map_err(self.gt_err())?;
        let counts = self.counts;
        let io = |e| SimError::Output { path: self.out.clone(), source: Box::new(e) };
        Ok((self.bag.finish().map_err(io)?, counts))
    }
}

enum Msg {
    Odom(Box<nav_msgs::Odometry>),
    Image(sensor_msgs::CompressedImage),
    Pose(geometry_msgs::PoseStamped),
    Over(ConnId, sensor_msgs::CompressedImage),
}

/// JPEG-encodes an RGB frame (colour, `quality` 1–100).
///
/// # Errors
/// The encoder's error.
pub fn jpeg(img: &RgbImage, quality: u8) -> Result<Vec<u8>, image::ImageError> {
    let mut buf = Vec::with_capacity(16 * 1024);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality).encode_image(img)?;
    Ok(buf)
}

fn image_msg(s: Stamp, frame: &str, data: Vec<u8>) -> sensor_msgs::CompressedImage {
    sensor_msgs::CompressedImage { header: convert::header(s, frame), format: JPEG_FORMAT.into(), data }
}

fn odom_msg(s: Stamp, pose: Pose2, v: f64, w: f64) -> nav_msgs::Odometry {
    let mut m = nav_msgs::Odometry {
        header: convert::header(s, "odom"),
        child_frame_id: "base_link".into(),
        ..Default::default()
    };
    m.pose.pose = convert::pose_msg(&pose);
    m.twist.twist.linear.x = v;
    m.twist.twist.angular.z = w;
    m
}
