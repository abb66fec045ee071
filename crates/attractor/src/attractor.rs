//! The attractor: HD ring + grid torus, views, experiences, and phase correction.
use crate::correction::phase_offset;
use crate::module::{ClosureCheck, ModulePhases};
use crate::{CorrectionReport, Experience, GridModule, Network, Params, ParamsError, Phases, TemplateLink};
use cogmap_core::angle::{signed_delta, wrap_2pi};
use cogmap_core::{
    ActionKind, MapCorrection, OdomStep, Odometry, OdometryClock, OdometryParams, OdometryRejection, TopologicalAction,
    ViewTemplate,
};
use std::collections::BTreeMap;

/// The Bayesian attractor network of Zeng et al. with OpenRatSLAM's experience decisions on its phases.
///
/// Feed it odometry ([`Attractor::on_odometry`]) and view templates ([`Attractor::on_view_template`]) in
/// stamp order (odometry up to a template's stamp, then the template), and the experience map's
/// corrections ([`Attractor::apply_correction`]) when they arrive.
///
/// It serializes whole (serde), so a node can save its state and continue after a restart.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Attractor {
    params: Params,
    odometry: OdometryParams,
    v_scale: f64,
    theta_0: f64,
    hd_cell_rad: f64,
    clock: OdometryClock,
    hd: Network,
    /// Every grid module; `modules[0]` is the paper's torus (its phases are `Phases::grid`).
    modules: Vec<GridModule>,
    experiences: Vec<Experience>,
    /// The phases of modules `1..` of every experience, `[experience id][module − 1]`.
    module_experiences: Vec<Vec<ModulePhases>>,
    templates: BTreeMap<u32, TemplateLink>,
    /// The phases of modules `1..` each view is linked to, `[template id][module − 1]`.
    module_templates: BTreeMap<u32, Vec<ModulePhases>>,
    closure_checks: Vec<ClosureCheck>,
    current_exp: Option<u32>,
    current_vt: Option<u32>,
    /// The experience the network was last set onto (created there, or recalibrated onto it), which
    /// it follows through map corrections.
    followed_exp: Option<u32>,
    /// The phases by path integration alone since the network was set onto `followed_exp`: where the
    /// experience map, counting odometry from that experience, puts the robot.
    dead_reckoned: Phases,
    /// The dead-reckoned phases of modules `1..`, `[module − 1]`: each module follows the same
    /// closure model as the first.
    module_dead_reckoned: Vec<[f64; 2]>,
    /// The robot's displacement from `followed_exp` by the same path integration, in map metres (not
    /// wrapped): what turns with that experience when a correction rotates it.
    followed_displacement_m: [f64; 2],
}

impl Attractor {
    /// A network at the initial phases of `params`, reading odometry as `odometry` says.
    ///
    /// # Panics
    /// If `params` fails [`Params::validate`] or `odometry` [`OdometryParams::validate`]; use
    /// [`Attractor::try_new`] for parameters from outside.
    pub fn new(params: Params, odometry: OdometryParams) -> Attractor {
        match Attractor::try_new(params, odometry) {
            Ok(a) => a,
            Err(e) => panic!("{e}"),
        }
    }

    /// A network at the initial phases of `params`, reading odometry as `odometry` says.
    ///
    /// # Errors
    /// [`ParamsError`] naming the first invalid parameter.
    pub fn try_new(params: Params, odometry: OdometryParams) -> Result<Attractor, ParamsError> {
        params.validate()?;
        odometry.validate().map_err(|e| ParamsError::OutOfRange { key: e.key, value: e.value, expected: e.bound })?;
        let net = |phase| Network::new(phase, params.energy, params.weight_floor);
        let modules = params
            .module_specs()
            .into_iter()
            .map(|spec| {
                GridModule::new(
                    params.grid_lattice,
                    spec,
                    params.initial_grid_phase_rad,
                    params.energy,
                    params.weight_floor,
                )
            })
            .collect();
        Ok(Attractor {
            v_scale: params.v_scale(),
            theta_0: params.theta_0(&odometry),
            hd_cell_rad: params.hd_cell_size_deg.to_radians(),
            clock: odometry.clock(),
            hd: net(params.initial_hd_phase_rad),
            modules,
            experiences: Vec::new(),
            module_experiences: Vec::new(),
            templates: BTreeMap::new(),
            module_templates: BTreeMap::new(),
            closure_checks: Vec::new(),
            current_exp: None,
            current_vt: None,
            followed_exp: None,
            dead_reckoned: Phases {
                hd: wrap_2pi(params.initial_hd_phase_rad),
                grid: params.initial_grid_phase_rad.map(wrap_2pi),
            },
            module_dead_reckoned: vec![params.initial_grid_phase_rad.map(wrap_2pi); params.grid_modules.len()],
            followed_displacement_m: [0.0; 2],
            params,
            odometry,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// How it reads odometry.
    pub fn odometry_params(&self) -> &OdometryParams {
        &self.odometry
    }

    /// One odometry sample: global and mutual inhibition, path integration and phase estimation (Eqs. (2), (3), (4), (6)), on the HD ring and on both grid axes:
    /// global inhibition (Eq. (2) of Zeng et al.), mutual inhibition (Eq. (3)), path integration
    /// (Eq. (4)) and the phase estimate with the familiarity decision (Eq. (6); one decision for ring and
    /// torus with [`Params::familiarity_joint`], the evidence absorbed with
    /// [`Params::familiar_absorbs_calibration`]).
    ///
    /// HD integrates `ω·Δt`. The grid integrates the velocity along the HD estimate `θ̂ = μ_inte` (after
    /// this step's rotation, as the experience map does), turned into the map heading by `θ_0`:
    /// ```text
    /// Δφ = v_scale·R(θ_rot)·v·Δt·(cos(θ̂ + θ_0), sin(θ̂ + θ_0))
    /// ```
    /// `Δt` comes from the stamps ([`OdometryClock`]). Rejected samples (the first, stamps not
    /// increasing, NaN/Inf twist, gaps above [`OdometryParams::max_odometry_gap_s`], or a motion so large that
    /// a phase step would not be finite) change nothing and are returned for logging.
    pub fn on_odometry(&mut self, odo: &Odometry) -> OdomStep {
        let step = self.clock.step(odo);
        let OdomStep::Move { dt, v, omega } = step else {
            return step;
        };
        let d_hd = omega * dt;
        let heading = wrap_2pi(self.hd.integrator.mu + d_hd) + self.theta_0;
        let d_grid: Vec<[f64; 2]> = self.modules.iter().map(|m| m.step_of(v * dt, heading)).collect();
        if !(d_hd.is_finite() && d_grid.iter().flatten().all(|d| d.is_finite())) {
            return OdomStep::Rejected(OdometryRejection::NonFinite);
        }
        let p = &self.params;
        self.hd.global_inhibition(p.energy);
        self.hd.mutual_inhibition(p.delta_inte, p.delta_cali, p.weight_floor);
        self.hd.path_integrate(d_hd);
        for (m, delta) in self.modules.iter_mut().zip(d_grid) {
            m.integrate(delta, p.energy, p.delta_inte, p.delta_cali, p.weight_floor);
        }
        let dr_heading = wrap_2pi(self.dead_reckoned.hd + d_hd) + self.theta_0;
        let dr_grid = self.modules[0].step_of(v * dt, dr_heading);
        let (s, c) = dr_heading.sin_cos();
        self.followed_displacement_m[0] += v * dt * c;
        self.followed_displacement_m[1] += v * dt * s;
        self.dead_reckoned = self.dead_reckoned.shifted(&Phases { hd: d_hd, grid: dr_grid });
        for (dr, m) in self.module_dead_reckoned.iter_mut().zip(&self.modules[1..]) {
            let d = m.step_of(v * dt, dr_heading);
            *dr = m.lattice.wrap([dr[0] + d[0], dr[1] + d[1]]);
        }
        self.calibrate();
        step
    }

    /// One view template (call it after all odometry with stamp ≤ `vt.stamp`): OpenRatSLAM's
    /// `on_view_template` and `get_action` on the attractor's phases.
    ///
    /// 1. A new view is linked to the current phases. A familiar one, unless among the
    ///    [`Params::vt_inject_min_age`] newest, injects (Eq. (5) of Zeng et al.) its linked (corrected)
    ///    phases, HD plus `relative_rad`, with OpenRatSLAM's decay law
    ///    `w = inject_weight·(30 − e^{1.2·decay})/30` (`decay += vt_active_decay` while the view stays
    ///    current; every view's decay then relaxes by `pc_vt_restore` down to `vt_active_decay`).
    /// 2. Phase estimate and familiarity decision (Eq. (6)).
    /// 3. The experience decision: CREATE_NODE when the view has no experience, or when the phase
    ///    distance `δ` to the current experience exceeds [`Params::exp_delta_pc_threshold`] (or the view
    ///    changed) and no other experience of the view is within it; CREATE_EDGE (a loop closure) to the
    ///    nearest experience of the view within it, and then (with [`Params::recalibrate_on_closure`])
    ///    the network is set onto that experience's corrected phases. `δ` uses the current (corrected)
    ///    phases:
    ///    ```text
    ///    δ² = (d_grid/(v_scale·pc_cell_x_size))² + (d_HD/hd_cell_size)²
    ///    ```
    ///
    /// Returns the action (stamp = `vt.stamp`; for the very first experience `src_id = dest_id = 0`), or
    /// `None`. With [`Params::closed_loop`] off there is neither injection nor CREATE_EDGE.
    ///
    /// OpenRatSLAM decides after the next odometry sample following a template; deciding here, on the
    /// template, ties each action to the template's stamp and makes the result independent of the
    /// interleaving.
    pub fn on_view_template(&mut self, vt: &ViewTemplate) -> Option<TopologicalAction> {
        let rel = if vt.relative_rad.is_finite() { vt.relative_rad } else { 0.0 };
        let phases = self.phases();
        let n_templates = self.templates.last_key_value().map_or(0, |(k, _)| u64::from(*k) + 1);
        let p = &self.params;
        match self.templates.get_mut(&vt.id) {
            None => {
                let link = TemplateLink {
                    template_id: vt.id,
                    experience_id: None,
                    created: phases,
                    corrected: phases,
                    decay: p.vt_active_decay,
                    experiences: Vec::new(),
                };
                self.templates.insert(vt.id, link);
                let extra = self.modules[1..].iter().map(|m| ModulePhases::at(m.phase())).collect();
                self.module_templates.insert(vt.id, extra);
            }
            Some(link) => {
                if p.closed_loop && u64::from(vt.id) + u64::from(p.vt_inject_min_age) < n_templates {
                    if self.current_vt == Some(vt.id) {
                        link.decay += p.vt_active_decay;
                    }
                    let w = p.inject_weight * (30.0 - (1.2 * link.decay).exp()) / 30.0;
                    if w > 0.0 {
                        let target = link.corrected;
                        self.hd.inject(wrap_2pi(target.hd + rel), w);
                        self.modules[0].inject(target.grid, w);
                        let extra = self.module_templates.get(&vt.id).map_or(&[][..], |v| &v[..]);
                        for (m, t) in self.modules[1..].iter_mut().zip(extra) {
                            m.inject(t.corrected, w);
                        }
                    }
                }
            }
        }
        for link in self.templates.values_mut() {
            link.decay = (link.decay - p.pc_vt_restore).max(p.vt_active_decay);
        }
        let prev_vt = self.current_vt.replace(vt.id);
        self.calibrate();
        self.decide(vt, rel, prev_vt)
    }

    /// Step 5: the phase estimate and familiarity decision of Eq. (6), on the ring and on the torus;
    /// with [`Params::familiarity_joint`] the place is familiar only if it is for both (the ring and
    /// the first module; a further module takes its `μ_cc` when it is familiar itself and, joint, the
    /// ring and the first module are too). The torus distance is the lattice's ([`crate::Lattice`]).
    fn calibrate(&mut self) {
        let threshold = self.params.familiarity_threshold_rad;
        let hd = self.hd.familiar(threshold);
        let grids: Vec<Option<[f64; 2]>> = self.modules.iter().map(|m| m.familiar(threshold)).collect();
        let accept = !self.params.familiarity_joint || (hd.is_some() && grids[0].is_some());
        let (absorb, floor) = (self.params.familiar_absorbs_calibration, self.params.weight_floor);
        if let (Some(mu_cc), true) = (hd, accept) {
            self.hd.accept(mu_cc, absorb, floor);
        }
        for (m, grid) in self.modules.iter_mut().zip(grids) {
            if let (Some(mu_cc), true) = (grid, accept) {
                m.accept(mu_cc, absorb, floor);
            }
        }
    }

    /// OpenRatSLAM's `PosecellNetwork::get_action` on the attractor's phases.
    fn decide(&mut self, vt: &ViewTemplate, rel: f64, prev_vt: Option<u32>) -> Option<TopologicalAction> {
        let now = self.phases();
        let view_exps = self.templates.get(&vt.id).map_or(&[][..], |l| &l.experiences[..]);
        let Some(current) = self.current_exp.filter(|_| !view_exps.is_empty()) else {
            return Some(self.create_experience(vt, now, rel));
        };
        let threshold = self.params.exp_delta_pc_threshold;
        let delta_current = self.delta_pc(&now, rel, current);
        if !(delta_current > threshold || prev_vt != Some(vt.id)) {
            return None;
        }
        let nearest = view_exps
            .iter()
            .filter(|&&id| id != current)
            .map(|&id| (self.delta_pc(&now, rel, id), id))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match nearest {
            Some((delta, id)) if self.params.closed_loop && delta < threshold => {
                self.check_closure(vt, current, id);
                self.current_exp = Some(id);
                if self.odometry.closure_keeps_odometry {
                    self.set_dead_reckoned();
                } else {
                    self.followed_exp = Some(id);
                    if self.params.recalibrate_on_closure {
                        self.recalibrate_to(id, rel);
                    }
                }
                Some(TopologicalAction {
                    stamp: vt.stamp,
                    kind: ActionKind::CreateEdge,
                    src_id: current,
                    dest_id: id,
                    relative_rad: rel,
                })
            }
            // OpenRatSLAM: no experience of the view is close enough (or closed_loop is off)
            _ => Some(self.create_experience(vt, now, rel)),
        }
    }

    /// Records how far every grid module is from experience `dest`'s corrected phases
    /// ([`Attractor::closure_checks`]).
    fn check_closure(&mut self, vt: &ViewTemplate, src: u32, dest: u32) {
        let Some(phases) = self.module_phases(dest) else {
            return;
        };
        let disagreement_m = self
            .modules
            .iter()
            .zip(&phases)
            .map(|(m, p)| m.lattice.distance(m.phase(), p.corrected) / m.v_scale())
            .collect();
        self.closure_checks.push(ClosureCheck { stamp: vt.stamp, src_id: src, dest_id: dest, disagreement_m });
    }

    /// Every loop closure's module check, in order ([`ClosureCheck`]).
    pub fn closure_checks(&self) -> &[ClosureCheck] {
        &self.closure_checks
    }

    /// Sets both cells of every network to experience `id`'s corrected phases (HD plus `rel`), as the
    /// experience map sets the robot onto the experience on a loop closure.
    fn recalibrate_to(&mut self, id: u32, rel: f64) {
        let Some(target) = self.experiences.get(id as usize).map(|e| e.corrected) else {
            return;
        };
        let extra: Vec<[f64; 2]> =
            self.module_experiences.get(id as usize).map_or_else(Vec::new, |v| v.iter().map(|t| t.corrected).collect());
        self.set_phases(Phases { hd: wrap_2pi(target.hd + rel), ..target }, &extra);
        self.dead_reckoned = self.phases();
        self.module_dead_reckoned = self.modules[1..].iter().map(GridModule::phase).collect();
        self.followed_displacement_m = [0.0; 2];
    }

    /// Sets every network onto its dead-reckoned phases (every module onto its own).
    fn set_dead_reckoned(&mut self) {
        let extra = self.module_dead_reckoned.clone();
        self.set_phases(self.dead_reckoned, &extra);
    }

    /// Shifts both cells of every network so that the phase estimate is `target` (the HD ring and the
    /// first module) and module `k ≥ 1`'s phase is `extra[k − 1]`.
    fn set_phases(&mut self, target: Phases, extra: &[[f64; 2]]) {
        let shift = self.phases().delta_to(&target);
        self.hd.shift(shift.hd);
        self.modules[0].shift(shift.grid);
        for (m, t) in self.modules[1..].iter_mut().zip(extra) {
            m.shift(m.lattice.delta(m.phase(), *t));
        }
    }

    /// The phase distance `δ` (in cells) from the current phases (HD minus `rel`) to experience `id`'s
    /// corrected phases.
    fn delta_pc(&self, now: &Phases, rel: f64, id: u32) -> f64 {
        let Some(exp) = self.experiences.get(id as usize) else {
            return f64::INFINITY;
        };
        let d_hd = signed_delta(rel, signed_delta(exp.corrected.hd, now.hd)) / self.hd_cell_rad;
        let d_grid = self.modules[0].lattice.distance(exp.corrected.grid, now.grid)
            / (self.v_scale * self.params.pc_cell_x_size);
        d_grid.hypot(d_hd)
    }

    /// A new experience at `now`; with [`OdometryParams::closure_keeps_odometry`] at the dead-reckoned phases
    /// instead (the network is set there), where the experience map puts it: its created phases then
    /// differ from its created pose's by the same offset as those of the experience it follows, so
    /// recalls' pulls do not accumulate along the chain of experiences.
    fn create_experience(&mut self, vt: &ViewTemplate, now: Phases, rel: f64) -> TopologicalAction {
        let (now, extra) = if self.odometry.closure_keeps_odometry && self.followed_exp.is_some() {
            self.set_dead_reckoned();
            (self.dead_reckoned, self.module_dead_reckoned.clone())
        } else {
            (now, self.modules[1..].iter().map(GridModule::phase).collect())
        };
        let id = self.experiences.len() as u32;
        self.experiences.push(Experience { id, template_id: vt.id, stamp: vt.stamp, created: now, corrected: now });
        self.module_experiences.push(extra.iter().copied().map(ModulePhases::at).collect());
        if let Some(link) = self.templates.get_mut(&vt.id) {
            link.experiences.push(id);
            link.experience_id.get_or_insert(id);
        }
        let src = self.current_exp.replace(id).unwrap_or(id);
        self.followed_exp = Some(id);
        self.dead_reckoned = now;
        self.module_dead_reckoned = extra;
        self.followed_displacement_m = [0.0; 2];
        TopologicalAction { stamp: vt.stamp, kind: ActionKind::CreateNode, src_id: src, dest_id: id, relative_rad: rel }
    }

    /// Rewrites every stored phase from the experience map's optimisation, with the HD and grid
    /// correction equations (Eqs. (10), (11) of Zeng et al.; see [`crate::phase_offset`]):
    /// ```text
    /// θ_n = θ'_n + mod(θ_opt − θ_org, 2π),   φ_n = φ'_n + mod(v_scale·R(θ_rot)·(p_opt − p_org), 2π)
    /// ```
    /// always from the creation-time phases `θ'_n`, `φ'_n`, so applying a correction twice changes
    /// nothing. Each view's linked phases take the offset of the experience created with it, so later
    /// recalls inject corrected phases. Entries with unknown ids or non-finite poses are skipped and
    /// counted.
    ///
    /// The network's current state: with [`Params::recalibrate_on_correction`] (default) both cells of
    /// every network shift by the change of the followed experience's corrected phases. The experience
    /// map carries the robot along with that experience when it optimises, so this keeps the network
    /// where the map says the robot is, and experiences created before the next recall get phases
    /// coherent with their (corrected) map positions. With [`OdometryParams::closure_keeps_odometry`] the
    /// map moves the robot as a rigid body with the experience its odometry counts from: when that
    /// experience turns by `Δθ`, the robot's displacement `Δp` from it (path integration since the network
    /// was set there) turns too, and the grid shifts by `v_scale·R(θ_rot)·(R(Δθ)·Δp − Δp)` more than the
    /// experience's own `Δφ`. Without that term the phase-to-map offset of every new experience walks
    /// away from its predecessor's by the turn of each correction, and the stored phases lose their
    /// coherence with the map along the run. The shift is the change since the last correction, so it
    /// is idempotent too.
    pub fn apply_correction(&mut self, c: &MapCorrection) -> CorrectionReport {
        let mut report = CorrectionReport::default();
        let followed = self.followed_exp.and_then(|id| self.experiences.get(id as usize));
        let before = followed.map(|e| e.corrected);
        let before_extra = self.followed_module_phases();
        for entry in &c.entries {
            let Some(exp) = self.experiences.get_mut(entry.id as usize) else {
                report.unknown_ids += 1;
                continue;
            };
            let Some(offset) = phase_offset(entry, &self.modules[0]) else {
                report.non_finite += 1;
                continue;
            };
            exp.corrected = exp.created.shifted(&offset);
            report.applied += 1;
            let (dx, dy) = (entry.optimised.x - entry.created.x, entry.optimised.y - entry.created.y);
            if let Some(extra) = self.module_experiences.get_mut(entry.id as usize) {
                for (m, e) in self.modules[1..].iter().zip(extra.iter_mut()) {
                    e.correct(m.lattice.wrap(m.phase_of(dx, dy)));
                }
            }
        }
        for link in self.templates.values_mut() {
            if let Some(exp) = link.experience_id.and_then(|id| self.experiences.get(id as usize)) {
                link.corrected = link.created.shifted(&exp.created.delta_to(&exp.corrected));
            }
        }
        for (t, extra) in self.module_templates.iter_mut() {
            let exp = self.templates.get(t).and_then(|l| l.experience_id);
            if let Some(exp_extra) = exp.and_then(|id| self.module_experiences.get(id as usize)) {
                for (e, x) in extra.iter_mut().zip(exp_extra) {
                    e.correct(x.offset());
                }
            }
        }
        let after = self.followed_exp.and_then(|id| self.experiences.get(id as usize)).map(|e| e.corrected);
        if let (Some(before), Some(after), true) = (before, after, self.params.recalibrate_on_correction) {
            let mut shift = before.delta_to(&after);
            // With closure_keeps_odometry the map moves the robot rigidly with the followed experience.
            let turned = if self.odometry.closure_keeps_odometry { self.turn_displacement(shift.hd) } else { [0.0; 2] };
            let turn = self.modules[0].phase_of(turned[0], turned[1]);
            shift.grid = [shift.grid[0] + turn[0], shift.grid[1] + turn[1]];
            self.hd.shift(shift.hd);
            self.modules[0].shift(shift.grid);
            self.dead_reckoned = self.dead_reckoned.shifted(&shift);
            report.network_shift = shift;
            let after_extra = self.followed_module_phases();
            let moves = self.modules[1..].iter_mut().zip(&mut self.module_dead_reckoned).zip(before_extra);
            for (((m, dr), b), a) in moves.zip(after_extra) {
                let turn = m.phase_of(turned[0], turned[1]);
                let d = [signed_delta(b[0], a[0]) + turn[0], signed_delta(b[1], a[1]) + turn[1]];
                m.shift(d);
                *dr = m.lattice.wrap([dr[0] + d[0], dr[1] + d[1]]);
            }
        }
        report
    }

    /// Turns the robot's displacement from the followed experience by `dtheta` (the experience's heading
    /// change in a correction) and returns the change `R(dtheta)·Δp − Δp` (m): the experience map carries
    /// the robot with that experience as a rigid body, so the robot moves by the experience's own shift
    /// plus this.
    fn turn_displacement(&mut self, dtheta: f64) -> [f64; 2] {
        let [x, y] = self.followed_displacement_m;
        let (s, c) = dtheta.sin_cos();
        self.followed_displacement_m = [c * x - s * y, s * x + c * y];
        [self.followed_displacement_m[0] - x, self.followed_displacement_m[1] - y]
    }

    /// The corrected phases of modules `1..` of the followed experience (empty if none).
    fn followed_module_phases(&self) -> Vec<[f64; 2]> {
        let extra = self.followed_exp.and_then(|id| self.module_experiences.get(id as usize));
        extra.map_or_else(Vec::new, |v| v.iter().map(|e| e.corrected).collect())
    }

    /// The phases of every grid module of experience `id` (module 0 is `Experience::created.grid` /
    /// `corrected.grid`); `None` for an unknown id.
    pub fn module_phases(&self, id: u32) -> Option<Vec<ModulePhases>> {
        let e = self.experiences.get(id as usize)?;
        let first = ModulePhases { created: e.created.grid, corrected: e.corrected.grid };
        let extra = self.module_experiences.get(id as usize).map_or(&[][..], |v| &v[..]);
        Some(std::iter::once(first).chain(extra.iter().copied()).collect())
    }

    /// Every grid module; `modules()[0]` is the one [`Attractor::grid`] and [`Phases::grid`] show.
    pub fn modules(&self) -> &[GridModule] {
        &self.modules
    }

    /// Every experience, indexed by id.
    pub fn experiences(&self) -> &[Experience] {
        &self.experiences
    }

    /// The experience the robot is at.
    pub fn current_experience(&self) -> Option<u32> {
        self.current_exp
    }

    /// What view template `id` is linked to, if it has been seen.
    pub fn template(&self, id: u32) -> Option<&TemplateLink> {
        self.templates.get(&id)
    }

    /// Number of view templates seen.
    pub fn template_count(&self) -> usize {
        self.templates.len()
    }

    /// The HD ring.
    pub fn hd(&self) -> &Network {
        &self.hd
    }

    /// The first grid module's torus, one ring per axis `[x, y]`.
    pub fn grid(&self) -> [&Network; 2] {
        [&self.modules[0].net[0], &self.modules[0].net[1]]
    }

    /// The current phase estimate: the integrator means, which carry the familiarity decision of
    /// Eq. (6) (`μ_inte ← μ_cc` in a familiar place) and are robust to a conflicting cue (the
    /// integrator cells "represent the head direction and position of the robot", Zeng et al. §2.1).
    /// [`Network::estimate`] gives `μ_cc` itself.
    pub fn phases(&self) -> Phases {
        Phases { hd: self.hd.integrator.mu, grid: self.modules[0].phase() }
    }

    /// Ring activity image for viewers: `2×n` grey values, row 0 the integrator and row 1 the
    /// calibration cell, cell `k` at phase `2πk/n`; see [`crate::activity`].
    pub fn hd_activity(&self, n: usize) -> Vec<u8> {
        crate::activity::ring_image(&self.hd, n)
    }

    /// Torus activity image for viewers: `n×n` grey values, row `j` = `φy = 2πj/n`, column `i` =
    /// `φx = 2πi/n`, each the larger of the integrator and calibration bumps; see [`crate::activity`].
    pub fn grid_activity(&self, n: usize) -> Vec<u8> {
        crate::activity::torus_image(&self.modules[0].net, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Lattice;
    use cogmap_core::{CorrectionEntry, Pose2, Stamp};
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn odo(t: f64, v: f64, omega: f64) -> Odometry {
        Odometry::new(Stamp::from_secs_f64(t), v, omega)
    }
    fn vt(t: f64, id: u32) -> ViewTemplate {
        ViewTemplate { stamp: Stamp::from_secs_f64(t), id, relative_rad: 0.0 }
    }
    fn close(a: f64, b: f64, tol: f64) -> bool {
        signed_delta(a, b).abs() < tol
    }

    #[test]
    fn pure_path_integration_on_ring_and_torus_across_the_wrap() {
        let params = Params { theta_rot_rad: 0.3, initial_grid_phase_rad: [6.0, 0.5], ..Params::default() };
        let mut a = Attractor::new(params, OdometryParams::default());
        // 1 s turning at π/2 rad/s (20 Hz), then 1.3 m straight at 0.13 m/s for 10 s
        let mut t = 0.0;
        a.on_odometry(&odo(t, 0.0, 0.0));
        for _ in 0..20 {
            t += 0.05;
            assert!(matches!(a.on_odometry(&odo(t, 0.0, FRAC_PI_2)), OdomStep::Move { .. }));
        }
        assert!(close(a.phases().hd, FRAC_PI_2, 1e-9), "{:?}", a.phases());
        for _ in 0..200 {
            t += 0.05;
            a.on_odometry(&odo(t, 0.13, 0.0));
        }
        // map heading 140° + 90°; v_scale = 4π; neural = R(0.3)·p
        let h = 140f64.to_radians() + FRAC_PI_2;
        let (px, py) = (1.3 * h.cos(), 1.3 * h.sin());
        let (s, c) = 0.3f64.sin_cos();
        let k = 4.0 * PI;
        let expect = [6.0 + k * (c * px - s * py), 0.5 + k * (s * px + c * py)];
        let got = a.phases();
        assert!(close(got.grid[0], expect[0], 1e-9) && close(got.grid[1], expect[1], 1e-9), "{got:?} {expect:?}");
        assert!((0.0..TAU).contains(&got.grid[0]) && (0.0..TAU).contains(&got.grid[1]));
        // both cells moved together, the network is at rest: energy E
        for net in [a.hd(), a.grid()[0], a.grid()[1]] {
            assert!(close(net.integrator.mu, net.calibration.mu, 1e-9));
            assert!((net.integrator.w + net.calibration.w - 100.0).abs() < 0.5);
        }
        // the ring wraps too: 7 s at 1 rad/s is 7 rad ≡ 7 − 2π
        let mut a = Attractor::new(Params::default(), OdometryParams::default());
        a.on_odometry(&odo(0.0, 0.0, 0.0));
        for i in 1..=140 {
            a.on_odometry(&odo(i as f64 * 0.05, 0.0, 1.0));
        }
        assert!((a.phases().hd - (7.0 - TAU)).abs() < 1e-9, "{}", a.phases().hd);
    }

    #[test]
    fn bad_odometry_never_makes_a_nan_phase() {
        let mut a = Attractor::new(Params::default(), OdometryParams::default());
        assert_eq!(a.on_odometry(&odo(1.0, 0.1, 0.1)), OdomStep::First);
        a.on_odometry(&odo(1.05, 0.1, 0.1));
        let before = a.phases();
        let bad = [
            odo(1.04, 0.1, 0.1),           // backwards
            odo(1.10, f64::NAN, 0.1),      // NaN
            odo(1.15, 0.1, f64::INFINITY), // Inf
            odo(9.00, 0.1, 0.1),           // gap of 7.85 s
        ];
        for o in bad {
            assert!(matches!(a.on_odometry(&o), OdomStep::Rejected(_)), "{o:?}");
            assert_eq!(a.phases(), before);
        }
        assert!(matches!(a.on_odometry(&odo(9.10, 0.1, 0.1)), OdomStep::Move { .. }));
        let mut v = vt(9.1, 0);
        v.relative_rad = f64::NAN;
        a.on_view_template(&v);
        let p = a.phases();
        assert!(p.hd.is_finite() && p.grid.iter().all(|g| g.is_finite()));
        assert!((p.hd - before.hd - 0.01).abs() < 1e-9); // Δt = 9.10 − 9.00 s (the gap advanced the clock)
                                                         // finite inputs whose phase step overflows (an absurd grid spacing) are rejected too
                                                         // (at a speed within max_speed_mps: faster odometry is TooFast before any phase step)
        let mut a = Attractor::new(Params { grid_spacing_m: 1e-307, ..Params::default() }, OdometryParams::default());
        a.on_odometry(&odo(0.0, 0.0, 0.0));
        let r = a.on_odometry(&odo(1.0, 4.0, 0.0)); // 4 m/s · 1 s · 2π/1e-307 overflows
        assert_eq!(r, OdomStep::Rejected(OdometryRejection::NonFinite));
        assert!(a.phases().grid.iter().all(|g| g.is_finite()));
    }

    /// Views 0..=11 along a straight line, `spacing_m` apart, at 0.2 m/s (20 Hz odometry); returns the
    /// attractor and view 0's linked phases.
    fn walk(params: Params, odometry: OdometryParams, spacing_m: f64) -> (Attractor, Phases) {
        let mut a = Attractor::new(params, odometry);
        let mut t = 0.0;
        a.on_odometry(&odo(t, 0.0, 0.0));
        let steps = (spacing_m / 0.2 / 0.05).round() as usize;
        for id in 0..12 {
            a.on_view_template(&vt(t, id));
            for _ in 0..steps {
                t += 0.05;
                a.on_odometry(&odo(t, 0.2, 0.0));
            }
        }
        let start = a.template(0).map(|l| l.created).unwrap_or_default();
        (a, start)
    }

    fn walk_and_return() -> (Attractor, Phases) {
        walk(Params::default(), OdometryParams::default(), 0.1)
    }

    #[test]
    fn injection_pulls_calibration_by_the_weighted_amount() {
        // Eq. (5) alone: per-network decisions, no absorption
        let params = Params { familiarity_joint: false, familiar_absorbs_calibration: false, ..Params::default() };
        let (mut a, start) = walk(params, OdometryParams::default(), 0.1);
        assert_eq!(a.template_count(), 12);
        let before = *a.grid()[0];
        // id 0 < 12 − 10 injects with decay 1: w = inject_weight·(30 − e^1.2)/30
        let w = a.params().inject_weight * (30.0 - 1.2f64.exp()) / 30.0;
        a.on_view_template(&vt(6.0, 0));
        let after = a.grid()[0];
        assert!((after.calibration.w - (before.calibration.w + w)).abs() < 1e-9);
        let expected_mu = cogmap_core::angle::fuse(before.calibration.mu, before.calibration.w, start.grid[0], w);
        assert!((after.calibration.mu - expected_mu).abs() < 1e-12);
        // 2.4 m away the x gap is 2.03 rad: μ_cc ends 2.03·w_inte/(w_inte + w_cali) from μ_cali, more
        // than the threshold: a cue conflict, the integrator stays
        let mu_cc = after.estimate();
        assert!(signed_delta(mu_cc, after.calibration.mu).abs() > 0.5);
        assert_eq!(after.integrator.mu, before.integrator.mu);
        // view 2 (= 12 − 10) is among the 10 newest: no injection
        let hd = *a.hd();
        a.on_view_template(&vt(6.1, 2));
        assert_eq!(a.hd().calibration.w, hd.calibration.w);
    }

    #[test]
    fn familiar_recall_moves_the_integrator_and_is_absorbed() {
        // views 0.5 m apart = one grid spacing along the map's x axis (initial heading 0): back at view
        // 0's grid phase, then 12 mm further
        let params = Params { recalibrate_on_closure: false, ..Params::default() };
        let east = OdometryParams { exp_initial_em_deg: 0.0, ..OdometryParams::openratslam() };
        let (mut a, start) = walk(params.clone(), east.clone(), 0.5);
        let (mut snapping, _) = walk(Params { recalibrate_on_closure: true, ..params }, east, 0.5);
        let t = 12.0 * 0.5 / 0.2;
        a.on_odometry(&odo(t + 0.06, 0.2, 0.0));
        let before = a.grid().map(|n| *n);
        let gap = [0, 1].map(|i| signed_delta(before[i].integrator.mu, start.grid[i]));
        assert!((gap[0].hypot(gap[1]) - 0.012 * 4.0 * PI).abs() < 1e-6, "{gap:?}");
        let act = a.on_view_template(&vt(t + 0.06, 0));
        // the pull leaves 0.4 cells to experience 0: a loop closure
        assert_eq!(act.map(|a| (a.kind, a.dest_id)), Some((ActionKind::CreateEdge, 0)));
        let w = a.params().inject_weight * (30.0 - 1.2f64.exp()) / 30.0;
        let floor = a.params().weight_floor;
        for (i, net) in a.grid().iter().enumerate() {
            // the calibration cell took the recall (Eq. (5)), μ_cc (Eq. (6)) is within the threshold,
            // so the integrator takes μ_cc and the calibration cell's evidence
            let w_cali = before[i].calibration.w + w;
            let mu_cali = cogmap_core::angle::fuse(before[i].calibration.mu, before[i].calibration.w, start.grid[i], w);
            let mu_cc = cogmap_core::angle::fuse(before[i].integrator.mu, before[i].integrator.w, mu_cali, w_cali);
            assert!((net.integrator.mu - mu_cc).abs() < 1e-12);
            assert!((net.integrator.w - (before[i].integrator.w + w_cali - floor)).abs() < 1e-9);
            assert_eq!(net.calibration.w, floor);
        }
        // x (the only axis with a gap) is pulled w/(w_inte + w) of the way back (≈ 0.47)
        let pulled = signed_delta(before[0].integrator.mu, a.grid()[0].integrator.mu) / gap[0];
        assert!((pulled - w / (before[0].integrator.w + w)).abs() < 0.01, "{pulled}");
        {}
        // with recalibrate_on_closure the network is then set onto experience 0
        snapping.on_odometry(&odo(t + 0.06, 0.2, 0.0));
        snapping.on_view_template(&vt(t + 0.06, 0));
        assert_eq!(snapping.current_experience(), Some(0));
        let d = snapping.experiences()[0].corrected.delta_to(&snapping.phases());
        assert!(d.hd.abs() < 1e-12 && d.grid[0].abs() < 1e-12 && d.grid[1].abs() < 1e-12, "{d:?}");
        // the next odometry step's global inhibition restores w_inte + w_cali = E
        a.on_odometry(&odo(t + 0.11, 0.0, 0.0));
        assert!((a.grid()[0].integrator.w + a.grid()[0].calibration.w - 100.0).abs() < 0.5);
    }

    #[test]
    fn every_module_follows_the_closure_model() {
        // three modules: the first (0.5 m), a copy of it (0.5 m) and 1.0 m; views 0.5 m apart along x,
        // back at view 0 after 6.012 m: a loop closure that keeps odometry (the default)
        let spec = |spacing_m| crate::ModuleSpec { spacing_m, theta_rot_rad: 0.0 };
        let params = Params { grid_modules: vec![spec(0.5), spec(1.0)], ..Params::default() };
        let east = OdometryParams { exp_initial_em_deg: 0.0, ..OdometryParams::default() };
        assert!(east.closure_keeps_odometry);
        let (mut a, _) = walk(params, east, 0.5);
        let t = 12.0 * 0.5 / 0.2;
        a.on_odometry(&odo(t + 0.06, 0.2, 0.0));
        let act = a.on_view_template(&vt(t + 0.06, 0));
        assert_eq!(act.map(|a| (a.kind, a.dest_id)), Some((ActionKind::CreateEdge, 0)));
        // the recall pulled every module; each is set back onto its own dead-reckoned phase, path
        // integration alone: 6.012 m is 2π·6.012/λ of φx
        let m = a.modules();
        for (k, lambda) in [(0, 0.5), (1, 0.5), (2, 1.0)] {
            let expect = wrap_2pi(TAU * 6.012 / lambda);
            assert!(close(m[k].phase()[0], expect, 1e-9) && close(m[k].phase()[1], 0.0, 1e-9), "{k} {:?}", m[k]);
        }
        // a correction moves every experience by (+0.1 m, 0): each module follows the followed
        // experience by its own 2π·0.1/λ
        let n = a.experiences().len() as u32;
        let entries = (0..n)
            .map(|id| CorrectionEntry { id, created: Pose2::default(), optimised: Pose2::new(0.1, 0.0, 0.0) })
            .collect();
        let before: Vec<[f64; 2]> = a.modules().iter().map(GridModule::phase).collect();
        a.apply_correction(&MapCorrection { stamp: Stamp::default(), entries });
        for (k, lambda) in [(0, 0.5), (1, 0.5), (2, 1.0)] {
            let moved = signed_delta(before[k][0], a.modules()[k].phase()[0]);
            assert!((moved - TAU * 0.1 / lambda).abs() < 1e-9, "{k} {moved}");
        }
        // a new view 0.3 m on: a new experience at the dead-reckoned phases of every module; the copy of
        // the first module stores exactly the first module's phases, created and corrected
        for i in 1..=30 {
            a.on_odometry(&odo(t + 0.06 + 0.05 * f64::from(i), 0.2, 0.0));
        }
        let act = a.on_view_template(&vt(t + 1.6, 12));
        assert_eq!(act.map(|a| a.kind), Some(ActionKind::CreateNode));
        for e in a.experiences() {
            let p = a.module_phases(e.id).unwrap_or_default();
            assert_eq!(p.len(), 3);
            for set in [|x: &ModulePhases| x.created, |x: &ModulePhases| x.corrected] {
                let (a0, a1) = (set(&p[0]), set(&p[1]));
                assert!(close(a0[0], a1[0], 1e-9) && close(a0[1], a1[1], 1e-9), "{}: {p:?}", e.id);
            }
        }
        let last = a.module_phases(n).unwrap_or_default();
        let expect = wrap_2pi(TAU * (6.012 + 0.3 + 0.1));
        assert!(close(last[2].created[0], expect, 1e-9), "{last:?}");
    }

    #[test]
    fn decay_law_stops_a_lingering_view() {
        let (mut a, _) = walk_and_return();
        let mut weights = Vec::new();
        for k in 0..4 {
            let w0 = a.hd().calibration.w;
            a.on_view_template(&vt(6.0 + 0.01 * k as f64, 0));
            weights.push(a.hd().calibration.w - w0);
        }
        // decay 1 (restored to its floor 1 afterwards), then 1 + 1 = 2 (restored to 1.95), then 2.95:
        // e^{1.2·2.95} = 34.5 > 30, no injection, and so on
        let inject = a.params().inject_weight;
        let law = |d: f64| inject * (30.0 - (1.2 * d).exp()) / 30.0;
        assert!((weights[0] - law(1.0)).abs() < 1e-9, "{weights:?}");
        assert!((weights[1] - law(2.0)).abs() < 1e-9, "{weights:?}");
        assert_eq!(weights[2], 0.0);
        assert_eq!(weights[3], 0.0);
    }

    #[test]
    fn correction_is_idempotent_and_moves_templates_and_network() {
        let (mut a, _) = walk_and_return();
        let n = a.experiences().len();
        assert!(n >= 12);
        let current = a.current_experience().unwrap_or(0);
        // the map moves every experience by (+0.1 m, 0) and turns it by −0.2 rad
        let entries: Vec<CorrectionEntry> = (0..n as u32 + 2)
            .map(|id| CorrectionEntry { id, created: Pose2::new(0.0, 0.0, 0.1), optimised: Pose2::new(0.1, 0.0, -0.1) })
            .collect();
        let c = MapCorrection { stamp: Stamp::default(), entries };
        let before = a.phases();
        let r1 = a.apply_correction(&c);
        assert_eq!((r1.applied, r1.unknown_ids), (n, 2));
        let once: Vec<Experience> = a.experiences().to_vec();
        for e in &once {
            let d = e.created.delta_to(&e.corrected);
            assert!((d.hd + 0.2).abs() < 1e-9 && (d.grid[0] - 0.4 * PI).abs() < 1e-9 && d.grid[1].abs() < 1e-9);
        }
        // the network follows its current experience as a rigid body, as the experience map moves the
        // robot with it: the robot's phase displacement from it (0.1 m of travel) turns by −0.2 rad
        let moved = before.delta_to(&a.phases());
        assert!((moved.hd + 0.2).abs() < 1e-9, "{moved:?}");
        let reported = r1.network_shift.delta_to(&moved);
        assert!(reported.hd.abs() < 1e-12 && reported.grid.iter().all(|g| g.abs() < 1e-12), "{r1:?}");
        let lattice = a.modules()[0].lattice;
        let followed = once[current as usize];
        let d0 = lattice.metric_delta(followed.created.grid, before.grid);
        let d1 = lattice.metric_delta(followed.corrected.grid, a.phases().grid);
        assert!((d0[0].hypot(d0[1]) - 0.1 * TAU / 0.5).abs() < 1e-6, "{d0:?}");
        let (sin, cos) = (-0.2f64).sin_cos();
        let turned = [cos * d0[0] - sin * d0[1], sin * d0[0] + cos * d0[1]];
        assert!((d1[0] - turned[0]).abs() < 1e-9 && (d1[1] - turned[1]).abs() < 1e-9, "{d1:?} vs {turned:?}");
        // so the network moved by the experience's shift (0.4π along φx) plus the turn of d0
        assert!((moved.grid[0] - 0.4 * PI - (turned[0] - d0[0])).abs() < 1e-9, "{moved:?}");
        // the view linked to an experience injects its corrected phases
        let link = a.template(0).cloned().unwrap_or_else(|| unreachable!());
        let e0 = once[link.experience_id.unwrap_or(0) as usize];
        assert_eq!(link.corrected, link.created.shifted(&e0.created.delta_to(&e0.corrected)));
        // twice: nothing changes, not even the network
        let state = a.phases();
        let r2 = a.apply_correction(&c);
        assert_eq!(a.experiences(), &once[..]);
        assert_eq!(a.phases(), state);
        assert_eq!(r2.network_shift, Phases::default());
        // a second, different correction replaces the first (from the created phases, no accumulation)
        let back = MapCorrection {
            stamp: Stamp::default(),
            entries: vec![CorrectionEntry { id: current, created: Pose2::default(), optimised: Pose2::default() }],
        };
        a.apply_correction(&back);
        let e = a.experiences()[current as usize];
        assert_eq!(e.corrected, e.created);
        assert!(close(a.phases().grid[0], before.grid[0], 1e-9));
    }

    #[test]
    fn both_lattices_correct_the_same_metric_displacement() {
        // the same walk, views and correction on a square and a hexagonal torus: every experience's
        // correction (Eq. (11) in the lattice's basis) and the network's rigid-body move are the same
        // displacement along the neural frame's axes, so the two codes stay equally coherent
        let mut moves = Vec::new();
        for grid_lattice in [Lattice::Square, Lattice::Hexagonal] {
            let params = Params { grid_lattice, theta_rot_rad: 0.4, ..Params::default() };
            let (mut a, _) = walk(params, OdometryParams::default(), 0.1);
            let n = a.experiences().len() as u32;
            let entries: Vec<CorrectionEntry> = (0..n)
                .map(|id| {
                    let f = f64::from(id) / f64::from(n);
                    let created = Pose2::new(0.1 * f64::from(id), 0.0, 0.1);
                    CorrectionEntry { id, created, optimised: Pose2::new(created.x + 0.06 * f, -0.04, 0.1 - 0.3 * f) }
                })
                .collect();
            let before = a.phases();
            a.apply_correction(&MapCorrection { stamp: Stamp::default(), entries });
            let lattice = a.modules()[0].lattice;
            let mut m = vec![lattice.metric_delta(before.grid, a.phases().grid)];
            m.extend(a.experiences().iter().map(|e| lattice.metric_delta(e.created.grid, e.corrected.grid)));
            moves.push((a.experiences().len(), m));
        }
        let (square, hex) = (&moves[0], &moves[1]);
        assert_eq!(square.0, hex.0, "the same decisions");
        assert!(square.1[0][0].hypot(square.1[0][1]) > 0.3, "the network moved: {:?}", square.1[0]);
        for (s, h) in square.1.iter().zip(&hex.1) {
            assert!((s[0] - h[0]).abs() < 1e-9 && (s[1] - h[1]).abs() < 1e-9, "{s:?} vs {h:?}");
        }
    }

    #[test]
    fn activity_images_have_the_documented_sizes() {
        let a = Attractor::new(Params::default(), OdometryParams::default());
        assert_eq!(a.hd_activity(36).len(), 72);
        assert_eq!(a.grid_activity(24).len(), 576);
        assert_eq!(a.hd_activity(36)[0], 255); // integrator at phase 0 = cell 0
    }

    #[test]
    fn try_new_rejects_invalid_params() {
        let e = Attractor::try_new(Params { pc_cell_x_size: -1.0, ..Params::default() }, OdometryParams::default());
        assert!(matches!(e, Err(ParamsError::OutOfRange { key: "pc_cell_x_size", .. })));
    }
}
