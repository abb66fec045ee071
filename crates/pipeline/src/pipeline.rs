//! [`Pipeline`]: the offline run, the three stages wired exactly as the ROS nodes are.
use crate::record::{Experience, GroundTruthSample, Link, NeuralFrame, PhaseRecord, RunRecord, Snapshot};
use crate::stage::{AttractorStage, MapStage, StageCounts, ViewCounts, ViewStage};
use crate::{ConfigError, SlamParams};
use cogmap_core::{ActionKind, Odometry, Pose2, Stamp, TopologicalAction};
use cogmap_expmap::SolveReport;
use cogmap_view::{Image, PreparedView, ViewError, ViewPreparer};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Wall-clock seconds per stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Preparing views: decoding compressed images and building their templates. Summed over the worker
    /// threads when views are prepared ahead ([`Pipeline::push_prepared_image`]), so then it overlaps the
    /// other stages and is not part of `total_s`'s critical path.
    pub decode_s: f64,
    /// Local view matching (on the pipeline's thread).
    pub view_s: f64,
    /// The attractor stage (path integration, injection, decisions, phase corrections).
    pub attractor_s: f64,
    /// The map stage (links, optimisations).
    pub map_s: f64,
    /// From [`Pipeline::new`] to [`Pipeline::finish`], including the caller's bag reading.
    pub total_s: f64,
}

/// The run's counts.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RunCounts {
    /// Images handed in.
    pub images: u64,
    /// Images that gave no template.
    pub images_skipped: u64,
    /// Distinct view templates (local view cells).
    pub templates: u64,
    /// Odometry samples.
    pub odometry: u64,
    /// Ground-truth samples.
    pub ground_truth: u64,
    /// Experiences.
    pub experiences: u64,
    /// Links.
    pub links: u64,
    /// CREATE_EDGE actions (loop closures).
    pub loop_closures: u64,
    /// Map corrections sent to the attractor.
    pub corrections: u64,
}

/// `summary.json`: what the run did, how fast, with which parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Counts.
    pub counts: RunCounts,
    /// The view stage's counts.
    pub view: ViewCounts,
    /// The attractor stage's counts.
    pub attractor: StageCounts,
    /// The map stage's counts.
    pub map: StageCounts,
    /// Seconds per stage.
    pub timings: Timings,
    /// Bag time covered, seconds.
    pub bag_duration_s: f64,
    /// `bag_duration_s / timings.total_s`.
    pub real_time_factor: f64,
    /// The last optimisation.
    pub last_solve: Option<SolveReport>,
    /// The experience map's arrival test of loop closures: tested, rejected, taken back, its cost.
    #[serde(default)]
    pub closure_arrival: cogmap_expmap::ArrivalCounts,
    /// Loop closures the experience map closed the other way round than their wrapped heading said (a
    /// first long loop whose odometry turned by more than π; `ExperienceMap::closure_windings`).
    #[serde(default)]
    pub closure_windings: usize,
    /// The grid frame the phases are in.
    pub neural: NeuralFrame,
    /// The frames of the further grid modules (`attractor.grid_modules`), in order.
    #[serde(default)]
    pub grid_modules: Vec<NeuralFrame>,
    /// Every parameter.
    pub params: SlamParams,
}

/// Everything a finished run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Map, phases, actions and ground truth.
    pub record: RunRecord,
    /// The map and phases at each quarter of the run's bag time (empty without
    /// [`Pipeline::with_span`]), the last one at the end.
    pub snapshots: Vec<Snapshot>,
    /// Counts, timings, parameters.
    pub summary: Summary,
    /// The final map as g2o text.
    pub g2o: String,
}

/// Why a pipeline could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A parameter is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The local view cells refused their parameters.
    #[error(transparent)]
    View(#[from] ViewError),
}

/// The offline pipeline: [`ViewStage`] → [`AttractorStage`] → [`MapStage`] → corrections back to the
/// attractor, in-process. Push the bag's messages in bag order; after each push every stage is polled
/// until quiet, as the nodes' callbacks do, and [`Pipeline::finish`] flushes and collects the result.
///
/// ```
/// use cogmap_core::{Odometry, Stamp};
/// use cogmap_pipeline::{Pipeline, SlamParams};
/// use cogmap_view::{Channels, Image};
/// let mut p = Pipeline::new(SlamParams::default())?;
/// for k in 0..40u32 {
///     let t = Stamp::from_secs_f64(f64::from(k) * 0.1);
///     p.push_odometry(Odometry::new(t, 0.2, 0.0));
///     let bright = (k * 6 % 250) as u8;
///     let img = Image::new(416, 240, Channels::Mono, vec![bright; 416 * 240])?;
///     p.push_image(t, &img).expect("the crop fits");
/// }
/// let run = p.finish();
/// assert_eq!(run.summary.counts.images, 40);
/// assert!(run.record.experiences.len() > 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Pipeline {
    params: SlamParams,
    view: ViewStage,
    attractor: AttractorStage,
    map: MapStage,
    actions: Vec<TopologicalAction>,
    ground_truth: Vec<GroundTruthSample>,
    corrections: u64,
    timings: Timings,
    started: Instant,
    span: Option<(Stamp, Stamp)>,
    seen: Option<(Stamp, Stamp)>,
    snapshots: Vec<Snapshot>,
}

impl Pipeline {
    /// A pipeline with `params` (checked first).
    ///
    /// # Errors
    /// [`PipelineError::Config`] naming the bad key.
    pub fn new(params: SlamParams) -> Result<Self, PipelineError> {
        params.validate().map_err(|(key, reason)| ConfigError::Invalid {
            path: Path::new("<params>").into(),
            key,
            reason,
        })?;
        Ok(Pipeline {
            view: ViewStage::new(params.view.clone())?,
            attractor: AttractorStage::new(params.attractor.clone(), params.odometry.clone()),
            map: MapStage::new(params.expmap.clone(), params.odometry.clone()),
            params,
            actions: Vec::new(),
            ground_truth: Vec::new(),
            corrections: 0,
            timings: Timings::default(),
            started: Instant::now(),
            span: None,
            seen: None,
            snapshots: Vec::new(),
        })
    }

    /// The bag time the run covers: snapshots are taken when the input passes each quarter of it.
    pub fn with_span(mut self, start: Stamp, end: Stamp) -> Self {
        self.span = (end > start).then_some((start, end));
        self
    }

    /// One `sensor_msgs/CompressedImage`.
    ///
    /// # Errors
    /// The view stage's error for an image that gave no template (counted as skipped; the run goes on).
    pub fn push_compressed_image(&mut self, stamp: Stamp, format: &str, data: &[u8]) -> Result<(), ViewError> {
        self.before(stamp);
        let vt = self.view.handle_compressed(stamp, format, data);
        self.template(vt)
    }

    /// One image whose view was prepared ahead, possibly on another thread, by [`Pipeline::view_preparer`]'s
    /// [`ViewPreparer::compressed`] (or the error that gave). Pushed in the same order, prepared views give
    /// exactly the run of [`Pipeline::push_compressed_image`].
    ///
    /// # Errors
    /// As [`Pipeline::push_compressed_image`].
    pub fn push_prepared_image(
        &mut self,
        stamp: Stamp,
        prepared: Result<PreparedView, ViewError>,
    ) -> Result<(), ViewError> {
        self.before(stamp);
        let vt = self.view.handle_prepared(stamp, prepared);
        self.template(vt)
    }

    /// Moves the view stage out, for matching on another thread (its sequence depends only on the images, in
    /// order, never on the attractor or the map); the pipeline keeps a fresh one until
    /// [`Pipeline::restore_view_stage`]. Feed its templates with [`Pipeline::push_view_template`] in image
    /// order: the run is exactly that of [`Pipeline::push_prepared_image`].
    pub fn take_view_stage(&mut self) -> Result<ViewStage, ViewError> {
        let fresh = ViewStage::new(self.params.view.clone())?;
        Ok(std::mem::replace(&mut self.view, fresh))
    }

    /// Puts back the view stage taken by [`Pipeline::take_view_stage`] (its counts, timings and templates go
    /// into the result).
    pub fn restore_view_stage(&mut self, stage: ViewStage) {
        self.view = stage;
    }

    /// One image's answer from a view stage taken out with [`Pipeline::take_view_stage`] (or the error the
    /// stage gave for it, which is returned).
    ///
    /// # Errors
    /// The view stage's error, passed through.
    pub fn push_view_template(
        &mut self,
        stamp: Stamp,
        vt: Result<cogmap_core::ViewTemplate, ViewError>,
    ) -> Result<(), ViewError> {
        self.before(stamp);
        self.template(vt)
    }

    /// A [`ViewPreparer`] for this pipeline's view parameters (one per worker thread).
    pub fn view_preparer(&self) -> ViewPreparer {
        self.view.preparer()
    }

    /// One decoded image.
    ///
    /// # Errors
    /// As [`Pipeline::push_compressed_image`].
    pub fn push_image(&mut self, stamp: Stamp, image: &Image) -> Result<(), ViewError> {
        self.before(stamp);
        let vt = self.view.handle_image(stamp, image);
        self.template(vt)
    }

    fn template(&mut self, vt: Result<cogmap_core::ViewTemplate, ViewError>) -> Result<(), ViewError> {
        let vt = vt?;
        self.attractor.push_template(vt);
        self.settle();
        Ok(())
    }

    /// One odometry sample (to the attractor and the map, as both nodes subscribe to it).
    pub fn push_odometry(&mut self, o: Odometry) {
        self.before(o.stamp);
        self.attractor.push_odometry(o);
        self.map.push_odometry(o);
        self.settle();
    }

    /// One ground-truth pose (evaluation only; the algorithm never sees it).
    pub fn push_ground_truth(&mut self, stamp: Stamp, pose: Pose2) {
        self.ground_truth.push(GroundTruthSample { stamp, pose });
    }

    /// The stages, for inspection.
    pub fn stages(&self) -> (&ViewStage, &AttractorStage, &MapStage) {
        (&self.view, &self.attractor, &self.map)
    }

    /// Every action so far.
    pub fn actions(&self) -> &[TopologicalAction] {
        &self.actions
    }

    fn before(&mut self, stamp: Stamp) {
        self.seen = Some(match self.seen {
            None => (stamp, stamp),
            Some((a, b)) => (a.min(stamp), b.max(stamp)),
        });
        let Some((start, end)) = self.span else { return };
        // Quarters 1–3 when the input passes them; the fourth is the end of the run.
        while self.snapshots.len() < 3 {
            let k = self.snapshots.len() as i64 + 1;
            let boundary = Stamp(start.0 + (end.0 - start.0) * k / 4);
            if stamp < boundary {
                break;
            }
            let s = self.snapshot(boundary, k as f64 / 4.0);
            self.snapshots.push(s);
        }
    }

    /// Polls attractor and map until neither has anything to do.
    fn settle(&mut self) {
        while !self.round(false) {}
    }

    /// Flushes every stage until quiet, as the nodes do at shutdown.
    fn drain(&mut self) {
        while !(self.round(true) && self.attractor.waiting_for_correction().is_none()) {}
    }

    /// One round trip attractor → map → corrections back to the attractor, with `poll` (only inputs whose turn
    /// has come) or, when `flush`, with `flush` (also what still waits for later input). Returns whether the
    /// round was quiet (no action and no correction).
    fn round(&mut self, flush: bool) -> bool {
        let t0 = Instant::now();
        let actions = if flush { self.attractor.flush() } else { self.attractor.poll() };
        let t1 = Instant::now();
        // Offline, every action is new: `push_action` only answers replays with a correction.
        let replayed: Vec<_> = actions.iter().filter_map(|a| self.map.push_action(*a)).collect();
        let mut corrections = if flush { self.map.flush() } else { self.map.poll() };
        corrections.extend(replayed);
        self.timings.attractor_s += (t1 - t0).as_secs_f64();
        self.timings.map_s += t1.elapsed().as_secs_f64();
        let quiet = actions.is_empty() && corrections.is_empty();
        self.actions.extend(actions);
        self.corrections += corrections.len() as u64;
        for c in corrections {
            self.attractor.push_correction(c);
        }
        quiet
    }

    fn experiences(&self) -> Vec<Experience> {
        self.map.map().experiences().to_vec()
    }

    fn phases(&self) -> Vec<PhaseRecord> {
        let a = self.attractor.attractor();
        a.experiences()
            .iter()
            .map(|e| PhaseRecord {
                id: e.id,
                hd_created: e.created.hd,
                grid_created: e.created.grid,
                hd_corrected: e.corrected.hd,
                grid_corrected: e.corrected.grid,
                modules: a.module_phases(e.id).map_or_else(Vec::new, |m| m.into_iter().skip(1).collect()),
            })
            .collect()
    }

    fn snapshot(&self, stamp: Stamp, fraction: f64) -> Snapshot {
        Snapshot { stamp, fraction, experiences: self.experiences(), phases: self.phases() }
    }

    /// The grid frame of the attractor's phases.
    pub fn neural_frame(&self) -> NeuralFrame {
        NeuralFrame::of_params(&self.params.attractor)[0]
    }

    /// Flushes the stages (end of input) and returns everything the run produced.
    pub fn finish(mut self) -> RunResult {
        self.drain();
        // the loop closures the map deferred, solved for now that no more will come
        let t0 = Instant::now();
        self.map.solve_deferred();
        self.timings.map_s += t0.elapsed().as_secs_f64();
        if let Some((_, end)) = self.span {
            while self.snapshots.len() < 3 {
                let k = self.snapshots.len() as f64 + 1.0;
                let s = self.snapshot(end, k / 4.0);
                self.snapshots.push(s);
            }
            let last = self.snapshot(end, 1.0);
            self.snapshots.push(last);
        }
        let vt = self.view.timings();
        self.timings.decode_s = vt.decode_s;
        self.timings.view_s = vt.match_s;
        self.timings.total_s = self.started.elapsed().as_secs_f64();
        let map = self.map.map();
        let links: Vec<Link> = map.links().to_vec();
        let mut g2o = Vec::new();
        // Writing into a Vec cannot fail.
        let _ = cogmap_expmap::g2o::write_map(map, &mut g2o);
        let neural = self.neural_frame();
        let grid_modules: Vec<NeuralFrame> = NeuralFrame::of_params(&self.params.attractor)[1..].to_vec();
        let record = RunRecord {
            experiences: self.experiences(),
            links,
            phases: self.phases(),
            actions: self.actions.clone(),
            ground_truth: self.ground_truth.clone(),
            neural: Some(neural),
            grid_modules: grid_modules.clone(),
            closure_checks: self.attractor.attractor().closure_checks().to_vec(),
        };
        let bag_duration_s = self.span.or(self.seen).map_or(0.0, |(a, b)| b.seconds_since(a));
        let view = *self.view.counts();
        let counts = RunCounts {
            images: view.images,
            images_skipped: view.skipped,
            templates: self.view.cells().template_count() as u64,
            odometry: self.attractor.counts().odometry.received,
            ground_truth: self.ground_truth.len() as u64,
            experiences: record.experiences.len() as u64,
            links: record.links.len() as u64,
            loop_closures: self.actions.iter().filter(|a| a.kind == ActionKind::CreateEdge).count() as u64,
            corrections: self.corrections,
        };
        let summary = Summary {
            counts,
            view,
            attractor: *self.attractor.counts(),
            map: *self.map.counts(),
            timings: self.timings,
            bag_duration_s,
            real_time_factor: if self.timings.total_s > 0.0 { bag_duration_s / self.timings.total_s } else { 0.0 },
            last_solve: map.last_solve().copied(),
            closure_arrival: map.arrival_counts(),
            closure_windings: map.closure_windings(),
            neural,
            grid_modules,
            params: self.params.clone(),
        };
        RunResult { record, snapshots: self.snapshots, summary, g2o: String::from_utf8_lossy(&g2o).into_owned() }
    }
}
