//! [`run_bag`]: bag messages → [`Item`]s (on worker threads or inline) → the pipeline, in bag order.
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread;

use cogmap_bag::check::clock_offset_s;
use cogmap_bag::{BagError, BagMessage, BagReader};
use cogmap_core::{Odometry, Pose2, Stamp, ViewTemplate};
use cogmap_msgs::{convert, geometry_msgs, nav_msgs, sensor_msgs};
use cogmap_pipeline::{Pipeline, PipelineError, RunResult, SlamParams, ViewStage};
use cogmap_view::{PreparedView, ViewError, ViewPreparer};

/// The three topics [`run_bag`] reads (absolute names, as stored in the bag).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopics {
    /// `sensor_msgs/CompressedImage` from the camera (default: `/irat_red/camera/image/compressed`).
    pub camera: String,
    /// `nav_msgs/Odometry` (default: `/irat_red/odom`).
    pub odom: String,
    /// `geometry_msgs/PoseStamped` ground truth, for evaluation only (default: `/overhead/pose`).
    pub ground_truth: String,
}

impl Default for BagTopics {
    fn default() -> Self {
        BagTopics {
            camera: cogmap_msgs::topics::IRAT_CAMERA.into(),
            odom: cogmap_msgs::topics::IRAT_ODOM.into(),
            ground_truth: cogmap_msgs::topics::OVERHEAD_POSE.into(),
        }
    }
}

/// How [`run_bag`] reads the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The topics (default: the iRat bag's, [`BagTopics::default`]).
    pub topics: BagTopics,
    /// Worker threads that decode messages and prepare views ahead of the pipeline; 0 does everything on the
    /// calling thread (default: the available cores, at most 4: the reader, the matcher and the pipeline
    /// wait often enough that on two cores two workers finish the 16-minute bag sooner than one).
    pub workers: usize,
    /// Messages in flight between the reader, the workers and the pipeline, at least one batch per worker
    /// (default: `64`).
    pub look_ahead: usize,
    /// Messages handed from one thread to the next at once: a batch costs one wake-up of the receiving
    /// thread instead of one per message (default: `16`; the run is the same for any batch size).
    pub batch: usize,
    /// With workers: match views on a thread of their own, between the workers and the pipeline, so that
    /// matching overlaps the attractor and map stages (the view stage's answers depend only on the images,
    /// in order: the run is the same either way) (default: `true`).
    pub match_thread: bool,
    /// A camera clock further than this from the odometry clock (header stamps, [`clock_offset_s`]) is an
    /// [`InputProblem`], seconds (default: `1.0`).
    pub max_clock_offset_s: f64,
    /// Images skipped, odometry rejected or header stamps going backwards on more than this fraction of a
    /// topic's messages is an [`InputProblem`] (fewer are only counted) (default: `0.01`).
    pub max_dropped_fraction: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        let cores = thread::available_parallelism().map_or(1, |n| n.get());
        RunOptions {
            topics: BagTopics::default(),
            workers: cores.clamp(1, 4),
            look_ahead: 64,
            batch: 16,
            match_thread: true,
            max_clock_offset_s: 1.0,
            max_dropped_fraction: 0.01,
        }
    }
}

/// Something wrong with a run's input that makes its map doubtful: a missing topic, a clock offset between
/// topics, unset or reversed stamps, many dropped messages. `cogmap run` prints each as a warning and exits
/// non-zero unless `--lenient`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputProblem(pub String);

impl std::fmt::Display for InputProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Header stamps of one topic, as the pipeline received them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StampStats {
    /// Messages.
    pub count: u64,
    /// Stamps equal to 0 (an unset clock).
    pub zero: u64,
    /// Stamps earlier than the one before.
    pub backwards: u64,
    /// First and last stamp in bag order.
    pub span: Option<(Stamp, Stamp)>,
    last: Option<Stamp>,
}

impl StampStats {
    fn push(&mut self, s: Stamp) {
        self.count += 1;
        self.zero += u64::from(s == Stamp(0));
        if self.last.is_some_and(|l| s < l) {
            self.backwards += 1;
        }
        self.last = Some(s);
        self.span = Some(self.span.map_or((s, s), |(a, _)| (a, s)));
    }
}

/// How far [`run_bag`] got: messages handed to the pipeline so far out of those on the three topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Messages handled.
    pub done: u64,
    /// Messages on the three topics in the bag (from its index).
    pub total: u64,
}

/// What [`run_bag`] returns: the run, the messages it had to skip, and what was wrong with the input.
#[derive(Debug)]
pub struct BagRun {
    /// The pipeline's result (of every message read, also when reading stopped at damage).
    pub result: RunResult,
    /// Messages that did not decode, and images the view stage refused.
    pub skipped: u64,
    /// The first of them, described with topic and stamp.
    pub first_skipped: Option<String>,
    /// The damage that ended reading early (a truncated or corrupt bag); the run holds what came before.
    pub read_error: Option<BagError>,
    /// Messages on the three topics read, and how many the bag's index (or scan) counts.
    pub progress: Progress,
    /// Header stamps of the camera topic.
    pub camera: StampStats,
    /// Header stamps of the odometry topic.
    pub odometry: StampStats,
    /// What is wrong with the input (see [`InputProblem`]); empty for a sound bag.
    pub problems: Vec<InputProblem>,
}

impl BagRun {
    /// How much of the bag was lost to [`BagRun::read_error`], in words: messages not read and the damage's
    /// place in the file; `None` when the bag was read whole.
    pub fn loss(&self, bag_size: u64) -> Option<String> {
        let e = self.read_error.as_ref()?;
        let Progress { done, total } = self.progress;
        let offset = match e {
            BagError::Truncated { offset, .. }
            | BagError::Corrupt { offset, .. }
            | BagError::Decompress { offset, .. }
            | BagError::UnknownCompression { offset, .. } => Some(*offset),
            _ => None,
        };
        let place = offset.filter(|_| bag_size > 0).map_or(String::new(), |o| {
            format!(
                ", damage at byte {o} of {bag_size} ({:.1} % of the file after it)",
                100.0 * (bag_size.saturating_sub(o)) as f64 / bag_size as f64
            )
        });
        let lost = if total > done {
            format!(
                "{} of {total} messages ({:.1} %) not read",
                total - done,
                100.0 * (total - done) as f64 / total as f64
            )
        } else {
            format!("{done} messages read, those after the damage lost")
        };
        Some(format!("{lost}{place}: {e}"))
    }
}

/// The [`InputProblem`]s of a finished run.
fn problems(topics: &BagTopics, options: &RunOptions, run: &BagRun) -> Vec<InputProblem> {
    let mut out = Vec::new();
    let frac = |n: u64, of: u64| of > 0 && n as f64 > options.max_dropped_fraction * of as f64;
    for (topic, kind, st) in [(&topics.camera, "camera", &run.camera), (&topics.odom, "odometry", &run.odometry)] {
        if st.count == 0 {
            out.push(InputProblem(format!("no {kind} messages: the bag has nothing on {topic}")));
            continue;
        }
        if st.zero > 0 {
            out.push(InputProblem(format!("{topic}: {} of {} header stamps are 0 (unset clock)", st.zero, st.count)));
        }
        if frac(st.backwards, st.count) {
            out.push(InputProblem(format!("{topic}: {} of {} header stamps go backwards", st.backwards, st.count)));
        }
    }
    if let (Some(c), Some(o)) = (run.camera.span, run.odometry.span) {
        let off = clock_offset_s(c, o);
        if off > options.max_clock_offset_s {
            let which = if c.0 > o.0 { "ahead of" } else { "behind" };
            out.push(InputProblem(format!(
                "the camera clock ({}) is {off:.3} s {which} the odometry clock ({}) (more than {} s): views and motion do not line up",
                topics.camera, topics.odom, options.max_clock_offset_s
            )));
        }
    }
    let s = &run.result.summary;
    let odo = s.attractor.odometry;
    if frac(odo.rejected, odo.received) {
        out.push(InputProblem(format!(
            "{}: {} of {} odometry samples rejected (stamps not increasing, NaN, a gap over max_odometry_gap_s, or faster than max_speed_mps / max_yaw_rate_rad_s)",
            topics.odom, odo.rejected, odo.received
        )));
    }
    if frac(s.counts.images_skipped, s.counts.images) {
        out.push(InputProblem(format!(
            "{}: {} of {} images not used (first: {})",
            topics.camera,
            s.counts.images_skipped,
            s.counts.images,
            run.first_skipped.as_deref().unwrap_or("-")
        )));
    }
    out
}

/// Why [`run_bag`] failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The bag cannot be opened, or is damaged.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag.
        path: PathBuf,
        /// The reader's error.
        source: BagError,
    },
    /// The pipeline refused its parameters.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A reader, worker or matcher thread stopped without handing over all its messages (it panicked).
    #[error("bag {path}: the {thread} thread stopped early ({received} of {sent} messages reached the pipeline)")]
    Thread {
        /// The bag.
        path: PathBuf,
        /// `reader`, `worker` or `matcher`.
        thread: &'static str,
        /// Messages the reader dealt out.
        sent: u64,
        /// Messages the pipeline received.
        received: u64,
    },
}

/// One bag message, decoded and (for images) prepared: what the pipeline is fed.
enum Item {
    Image(Stamp, Result<PreparedView, ViewError>),
    /// An image already matched by the view stage on the matcher thread.
    Matched(Stamp, Result<ViewTemplate, ViewError>),
    Odometry(Odometry),
    GroundTruth(Stamp, Pose2),
    /// A message that did not decode, described.
    Skipped(String),
    /// The bag reader's error: the run stops here.
    Failed(BagError),
    /// A message on none of the three topics (cannot happen: the reader asks for those only).
    Other,
}

/// Decodes one message and prepares its view: the part of the loop that needs no pipeline state.
fn prepare(topics: &BagTopics, preparer: &mut ViewPreparer, m: Result<BagMessage, BagError>) -> Item {
    let m = match m {
        Ok(m) => m,
        Err(e) => return Item::Failed(e),
    };
    let topic = &*m.topic;
    if topic == topics.camera {
        match m.decode::<sensor_msgs::CompressedImage>() {
            Ok(img) => {
                Item::Image(convert::stamp_from_ros(img.header.stamp), preparer.compressed(&img.format, &img.data))
            }
            Err(e) => Item::Skipped(e.to_string()),
        }
    } else if topic == topics.odom {
        match m.decode::<nav_msgs::Odometry>() {
            Ok(o) => Item::Odometry(convert::odometry(&o)),
            Err(e) => Item::Skipped(e.to_string()),
        }
    } else if topic == topics.ground_truth {
        match m.decode::<geometry_msgs::PoseStamped>() {
            Ok(p) => Item::GroundTruth(convert::stamp_from_ros(p.header.stamp), convert::pose_from_msg(&p.pose)),
            Err(e) => Item::Skipped(e.to_string()),
        }
    } else {
        Item::Other
    }
}

/// The pipeline and what it skipped: the part of the loop that runs in bag order.
struct Feeder<'a> {
    pipeline: Pipeline,
    camera: &'a str,
    skipped: u64,
    first_skipped: Option<String>,
    camera_stamps: StampStats,
    odometry_stamps: StampStats,
}

impl Feeder<'_> {
    fn skip(&mut self, why: String) {
        self.skipped += 1;
        self.first_skipped.get_or_insert(why);
    }

    /// Feeds one item; a bag error ends the run.
    fn feed(&mut self, item: Item) -> Result<(), BagError> {
        match item {
            Item::Image(stamp, prepared) => {
                self.camera_stamps.push(stamp);
                if let Err(e) = self.pipeline.push_prepared_image(stamp, prepared) {
                    self.skip(format!("{} at {stamp}: {e}", self.camera));
                }
            }
            Item::Matched(stamp, vt) => {
                self.camera_stamps.push(stamp);
                if let Err(e) = self.pipeline.push_view_template(stamp, vt) {
                    self.skip(format!("{} at {stamp}: {e}", self.camera));
                }
            }
            Item::Odometry(o) => {
                self.odometry_stamps.push(o.stamp);
                self.pipeline.push_odometry(o);
            }
            Item::GroundTruth(stamp, pose) => self.pipeline.push_ground_truth(stamp, pose),
            Item::Skipped(why) => self.skip(why),
            Item::Failed(e) => return Err(e),
            Item::Other => {}
        }
        Ok(())
    }
}

/// Runs the pipeline with `params` over the camera, odometry and ground-truth messages of `bag`, in bag
/// order, with views prepared ahead on [`RunOptions::workers`] threads (see the crate docs). Messages that do
/// not decode and images that give no template are counted and the first is described; they do not stop the
/// run. Damage in the bag (a truncated or corrupt chunk) ends reading there, and the run is finished with
/// every message read before it ([`BagRun::read_error`], [`BagRun::loss`]). What is wrong with the input is
/// listed in [`BagRun::problems`]. `progress` is called every 512 messages and once at the end.
///
/// # Errors
/// [`IoError::Bag`] if the bag cannot be opened; [`IoError::Pipeline`] for invalid parameters;
/// [`IoError::Thread`] if a thread died.
pub fn run_bag(
    bag: &Path,
    params: SlamParams,
    options: &RunOptions,
    mut progress: impl FnMut(Progress),
) -> Result<BagRun, IoError> {
    let bag_err = |source| IoError::Bag { path: bag.to_path_buf(), source };
    let reader = BagReader::open(bag).map_err(bag_err)?;
    let info = reader.info();
    let topics = &options.topics;
    let wanted = [topics.camera.as_str(), topics.odom.as_str(), topics.ground_truth.as_str()];
    let total = info.topics.iter().filter(|t| wanted.contains(&t.topic.as_str())).map(|t| t.count).sum();
    let pipeline = Pipeline::new(params)?.with_span(info.start, info.end);
    let mut preparer = pipeline.view_preparer();
    let mut feeder = Feeder {
        pipeline,
        camera: &topics.camera,
        skipped: 0,
        first_skipped: None,
        camera_stamps: StampStats::default(),
        odometry_stamps: StampStats::default(),
    };
    let mut read_error = None;
    let mut done = 0u64;
    let mut report = |done: u64| {
        if done & 511 == 0 {
            // every 512 messages
            progress(Progress { done, total });
        }
    };
    if options.workers == 0 {
        for m in reader.messages(&wanted) {
            if let Err(e) = feeder.feed(prepare(topics, &mut preparer, m)) {
                read_error = Some(e);
                break;
            }
            done += 1;
            report(done);
        }
    } else {
        read_error = feed_parallel(bag, &reader, &wanted, options, &preparer, &mut feeder, &mut done, &mut report)?;
    }
    progress(Progress { done, total });
    let Feeder { pipeline, skipped, first_skipped, camera_stamps, odometry_stamps, .. } = feeder;
    let mut run = BagRun {
        result: pipeline.finish(),
        skipped,
        first_skipped,
        read_error,
        progress: Progress { done, total },
        camera: camera_stamps,
        odometry: odometry_stamps,
        problems: Vec::new(),
    };
    run.problems = problems(topics, options, &run);
    Ok(run)
}

/// The bag through the pipeline with views prepared on [`RunOptions::workers`] threads (and matched on
/// their own thread with [`RunOptions::match_thread`]): a reader deals the messages, the workers
/// prepare them, and `feeder` takes them in bag order. Returns the bag error that ended reading, if any.
#[allow(clippy::too_many_arguments)] // the state of one run, shared with the serial path of `run_bag`
fn feed_parallel(
    bag: &Path,
    reader: &BagReader,
    wanted: &[&str; 3],
    options: &RunOptions,
    preparer: &ViewPreparer,
    feeder: &mut Feeder<'_>,
    done: &mut u64,
    report: &mut impl FnMut(u64),
) -> Result<Option<BagError>, IoError> {
    let topics = &options.topics;
    let mut read_error = None;
    let workers = options.workers;
    let batch = options.batch.max(1);
    let depth = (options.look_ahead / (2 * workers * batch)).max(1);
    let view =
        if options.match_thread { Some(feeder.pipeline.take_view_stage().map_err(PipelineError::from)?) } else { None };
    let view = thread::scope(|s| -> Result<Option<ViewStage>, IoError> {
        let (mut jobs, mut results) = (Vec::new(), Vec::new());
        let mut handles = Vec::new();
        for _ in 0..workers {
            let (job_tx, job_rx) = sync_channel::<Vec<Result<BagMessage, BagError>>>(depth);
            let (item_tx, item_rx) = sync_channel::<Vec<Item>>(depth);
            let mut preparer = preparer.clone();
            handles.push(s.spawn(move || work(topics, &mut preparer, job_rx, item_tx)));
            jobs.push(job_tx);
            results.push(item_rx);
        }
        let dealer = s.spawn(move || deal(reader.messages(wanted), jobs, batch));
        let (source, matcher) = match view {
            Some(view) => {
                let (matched_tx, matched) = sync_channel::<Vec<Item>>((options.look_ahead / batch).max(1));
                (Source::Matcher(matched), Some(s.spawn(move || match_views(view, results, matched_tx))))
            }
            None => (Source::Workers(results), None),
        };
        let outcome = collect(feeder, &source, done, report);
        // On an error, hang up first, so that the reader, the workers and the matcher stop instead of
        // blocking.
        drop(source);
        let view = matcher.map(|m| m.join()).transpose();
        let sent = dealer.join();
        // join every worker (no short circuit), then look at the outcomes
        let joined: Vec<bool> = handles.into_iter().map(|h| h.join().is_ok()).collect();
        let workers_ok = joined.iter().all(|&ok| ok);
        if let Err(e) = outcome {
            // the failed message was dealt and received but not fed
            read_error = Some(e);
            *done += 1;
        }
        let sent = sent.ok();
        let thread = match (sent, view) {
            (Some(sent), Ok(view)) if sent == *done && workers_ok => {
                *done -= u64::from(read_error.is_some());
                return Ok(view);
            }
            (Some(_), Ok(_)) => "worker",
            (Some(_), Err(_)) => "matcher",
            (None, _) => "reader",
        };
        Err(IoError::Thread { path: bag.to_path_buf(), thread, sent: sent.unwrap_or(0), received: *done })
    })?;
    if let Some(view) = view {
        feeder.pipeline.restore_view_stage(view);
    }
    Ok(read_error)
}

/// The reader thread: deals the messages in batches of `batch`, batch `k` to worker `k mod W`; returns how
/// many messages it dealt. Stops after an error (dealt like a message, last in its batch, so that it reaches
/// the pipeline in order) or when the pipeline hangs up.
fn deal(
    messages: impl Iterator<Item = Result<BagMessage, BagError>>,
    jobs: Vec<SyncSender<Vec<Result<BagMessage, BagError>>>>,
    batch: usize,
) -> u64 {
    let (mut sent, mut k) = (0u64, 0usize);
    let mut pending = Vec::with_capacity(batch);
    let mut messages = messages.peekable();
    while let Some(m) = messages.next() {
        let failed = m.is_err();
        pending.push(m);
        if pending.len() < batch && !failed && messages.peek().is_some() {
            continue;
        }
        let n = pending.len() as u64;
        if jobs[k % jobs.len()].send(std::mem::replace(&mut pending, Vec::with_capacity(batch))).is_err() {
            break;
        }
        (sent, k) = (sent + n, k + 1);
        if failed {
            break;
        }
    }
    sent
}

/// A worker thread: prepares the batches it is dealt, in the order dealt.
fn work(
    topics: &BagTopics,
    preparer: &mut ViewPreparer,
    jobs: Receiver<Vec<Result<BagMessage, BagError>>>,
    items: SyncSender<Vec<Item>>,
) {
    for batch in jobs {
        if items.send(batch.into_iter().map(|m| prepare(topics, preparer, m)).collect()).is_err() {
            return;
        }
    }
}

/// The matcher thread: batch `k` from worker `k mod W`, in order, until every worker has finished; images
/// are matched by `view` (the view stage's answers depend only on the images, in order, so this overlaps the
/// attractor and map stages without changing anything), the rest passed on. Returns the stage.
fn match_views(mut view: ViewStage, results: Vec<Receiver<Vec<Item>>>, matched: SyncSender<Vec<Item>>) -> ViewStage {
    for k in 0.. {
        let Ok(batch) = results[k % results.len()].recv() else { break };
        let batch = batch
            .into_iter()
            .map(|item| match item {
                Item::Image(stamp, prepared) => Item::Matched(stamp, view.handle_prepared(stamp, prepared)),
                other => other,
            })
            .collect();
        if matched.send(batch).is_err() {
            break;
        }
    }
    view
}

/// Where the calling thread takes its items from, in bag order.
enum Source {
    /// The matcher thread.
    Matcher(Receiver<Vec<Item>>),
    /// Batch `k` from worker `k mod W` (images still to be matched).
    Workers(Vec<Receiver<Vec<Item>>>),
}

/// The calling thread: the items, fed in order, until the threads have finished.
fn collect(
    feeder: &mut Feeder<'_>,
    source: &Source,
    done: &mut u64,
    report: &mut impl FnMut(u64),
) -> Result<(), BagError> {
    for k in 0.. {
        let batch = match source {
            Source::Matcher(m) => m.recv(),
            Source::Workers(w) => w[k % w.len()].recv(),
        };
        let Ok(batch) = batch else { break };
        for item in batch {
            feeder.feed(item)?;
            *done += 1;
            report(*done);
        }
    }
    Ok(())
}
