# cogmap: every parameter of the SLAM pipeline with its default, the iRat 2011 Australia values.
#
# Generated from the code by `cogmap params` (do not edit by hand: a test fails when this file and the code
# differ; to run with other values, copy it and pass the copy with --config or rosparam load). Read by
# `cogmap run --config`, `cogmap figures` and the ROS nodes. One section per algorithm; a missing key takes
# its default, an unknown key is an error that names it.

view:
  # Local view cells.
  # First image column of the crop, pixels (default: 0).
  image_crop_x_min: 0
  # One past the last image column of the crop, pixels; -1 means the image width (default: -1).
  image_crop_x_max: -1
  # First image row of the crop, pixels (default: 0).
  image_crop_y_min: 0
  # One past the last image row of the crop, pixels; -1 means the image height (default: 150).
  image_crop_y_max: 150
  # Template width X, template pixels (blocks); X·Y at most 32 768 (default: 60).
  template_x_size: 60
  # Template height Y, template pixels (blocks); X·Y at most 32 768 (default: 20).
  template_y_size: 20
  # Largest horizontal shift tried when matching, template pixels; non-panoramic only (default: 4).
  vt_shift_match: 4
  # Step between the shifts (offsets) tried, template pixels (default: 1).
  vt_step_match: 1
  # Largest mean absolute difference (grey levels in [0, 1]) at which a view still matches a stored template; above it
  # a new template is made (default: 0.03).
  vt_match_threshold: 0.03
  # Global normalisation target mean: if > 0, every template pixel becomes clip(v·vt_normalisation/mean(v), 0, 1); 0
  # is off (default: 0).
  vt_normalisation: 0.0
  # Patch normalisation half-width k, template pixels: if > 0, each pixel is normalised by the mean and standard
  # deviation of its (2k+1)² neighbourhood; 0 is off (default: 0).
  vt_patch_normalise: 0
  # Smallest patch standard deviation (grey levels in [0, 1]) that is normalised; flatter patches become 0.5 (default:
  # 0).
  vt_min_patch_normalisation_std: 0.0
  # Panoramic images: match over all circular offsets and report the offset as relative_rad (default: false).
  vt_panoramic: false
  # Hysteresis (cogmap; not an OpenRatSLAM key): while the previous view's template still matches the new view (error
  # ≤ vt_match_threshold) it stays the answer, and only a view that no longer matches it is compared with every
  # template. OpenRatSLAM (false) always answers with the best template.
  #
  # Why: a template is learned where the previous one stopped matching, but on a revisit the best template changes
  # halfway between the two places where they were learned, before the robot reaches the second. Every switch then
  # puts the robot on an experience it has not reached yet, and the experience map, which resets the robot onto that
  # experience, shrinks. Keeping the match until it fails moves the switch back to where the template was learned. On
  # the 16-minute synthetic iRat bag (3 267 templates either way) the map's ATE drops from 0.278 to 0.190 m with Huber
  # LM and from 0.273 to 0.180 m with OpenRatSLAM's relaxation, and the number of CREATE_EDGE actions from 3 215 to 1
  # 918. It also skips the full search for most frames (default: true).
  vt_keep_match: true
  # How JPEG images are decoded (cogmap; not an OpenRatSLAM key). auto: sized to the template — the crop's block
  # sums are computed straight from the DCT coefficients (no inverse DCT, no colour conversion) and entropy decoding
  # stops after the crop's last MCU row; progressive, arithmetic and other variants it does not take fall back to the
  # full decode. full: decode every pixel, then take block means (OpenRatSLAM). The two differ by the decoders'
  # rounding, clipping and chroma interpolation (template pixels move by about 1e-3 on average;
  # tests/template_decode.rs) (default: auto).
  decode_scale: auto

odometry:
  # How the attractor network and the experience map both read the odometry.
  # The experience map's heading at the first odometry sample (OpenRatSLAM exp_initial_em_deg): the experience map's
  # accumulator starts facing it, and the grid integrates along θ̂ + θ_0 with θ_0 = exp_initial_em_deg −
  # initial_hd_phase, i.e. along the experience-map heading. Unit: degrees (default: 140.0, the iRat value;
  # OpenRatSLAM's code default is 90).
  exp_initial_em_deg: 140.0
  # Longest odometry interval integrated as one step; longer gaps are skipped (OdometryRejection::Gap). Unit: s
  # (default: 2.0).
  max_odometry_gap_s: 2.0
  # Largest plausible forward speed |v|; faster odometry is rejected as corrupt (OdometryRejection::TooFast) and
  # counted. Unit: m/s (default: 5.0, over ten times the iRat's top speed).
  max_speed_mps: 5.0
  # Largest plausible yaw rate |ω|; faster odometry is rejected as corrupt and counted. Unit: rad/s (default: 20.0).
  max_yaw_rate_rad_s: 20.0
  # The odometry's distance calibration: every forward speed is multiplied by it before the attractor and the
  # experience map integrate it (a wheel-diameter correction). Wheel odometry misreads distance by a constant factor
  # (the real iRat by 5–12 %, the synthetic irat preset reads 8 % short), which no loop closure can observe, so the
  # map comes out uniformly scaled and the grid phases do not tile the real space. Measure it once with ground truth:
  # the Sim(2) scale cogmap evaluate --truth prints, times the value the run used (with the first 218 s of the
  # synthetic bag's truth, as much as the real bag's overhead camera covers: 1.085). Within [0.5, 2] (default: 1.0:
  # odometry as it is, as OpenRatSLAM).
  distance_scale: 1.0
  # A loop closure keeps the robot where odometry puts it instead of moving it onto the matched experience (default:
  # true; OpenRatSLAM: false). OpenRatSLAM restarts the odometry *at* the matched experience, which asserts that the
  # robot stands exactly there; it stands wherever the view first matched, so that error enters both the closure link
  # and the next link. With this on, the experience map's closure link runs from the experience the odometry counts
  # from (the last one created, where the robot was exactly) to the matched one, and the odometry goes on counting
  # from there; the attractor sets the network onto the phases of path integration alone since it was last set onto an
  # experience (where the map puts the robot) instead of onto the matched experience's, and follows that experience
  # through map corrections. It takes precedence over the attractor's recalibrate_on_closure; the experience map's
  # closure_weight_xy then does not apply (its closure_offset_along_m and closure_sigma_* do).
  closure_keeps_odometry: true

attractor:
  # Bayesian attractor network.
  # Total neural activity energy E of global inhibition (Eq. (2) of Zeng et al.): after every step w_inte + w_cali =
  # E. It sets the integrator's weight against which an injection competes; only the ratio inject_weight/energy
  # matters. Unit: 1/rad² (default: 100.0).
  energy: 100.0
  # Mutual inhibition of the integrator by the calibration cell, Δ_inte (Eq. (3)): per odometry step w_inte ←
  # w_inte − Δ_inte·w_cali. Small, so that a strong cue barely weakens the integrator (default: 0.002).
  delta_inte: 0.002
  # Mutual inhibition of the calibration cell by the integrator, Δ_cali (Eq. (3)): per odometry step w_cali ←
  # w_cali − Δ_cali·w_inte. It sets how fast a cue fades once the view stops injecting: with E = 100 a rejected
  # cue of weight 100 decays to the floor in about 10 steps (~0.5 s of iRat odometry) (default: 0.2).
  delta_cali: 0.2
  # Smallest weight either cell keeps after mutual inhibition, so that no weight reaches zero and every weighted mean
  # stays defined. Unit: 1/rad² (default: 0.001).
  weight_floor: 0.001
  # Injected weight 1/σ²_inject of a familiar view before OpenRatSLAM's decay law (Eq. (5); the analogue of
  # pc_vt_inject_energy): w = inject_weight·(30 − e^{1.2·decay})/30. Equal to energy, a fresh recall pulls the
  # estimate about halfway (w/(E + w) ≈ 0.47) and is accepted for conflicts up to threshold·(1 + w/E) ≈ 0.94 rad.
  # The small model started from 400: as coherent without false recalls, but with 2 % of views recalled at a wrong
  # place one recall then pulls the network close enough to the wrong experience for a false loop closure (18 per run
  # on the loop, 56–62 on the iRat path, against none with 100). Unit: 1/rad² (default: 100.0).
  inject_weight: 100.0
  # Familiarity threshold of the phase estimate (Eq. (6)): if |μ_cc − μ_cali| < threshold the robot is in a
  # familiar place and μ_inte ← μ_cc. Larger conflicts are ignored as cue conflicts; since |μ_cc − μ_cali| =
  # gap·w_inte/(w_inte + w_cali), a fresh recall is accepted for a gap up to threshold·(1 + inject_weight/energy)
  # (≈ 0.94 rad with the defaults; on the torus the gap is the torus distance). 0.3 does better with ideal views on
  # the iRat path (0.24 rad on x) but 4× worse in the simulated maze with real view cells (0.55 rad); 0.7 is as good
  # as 0.5 there. Unit: rad (default: 0.5).
  familiarity_threshold_rad: 0.5
  # One familiarity decision for the place: the integrators take μ_cc only when the HD ring and the grid torus both
  # pass the threshold, so that a view whose heading contradicts the ring cannot drag the torus to an aliased grid
  # phase (a 0.5 m grid repeats every 0.5 m) and vice versa. false decides per network, as the paper writes Eq. (6)
  # (default: true).
  familiarity_joint: true
  # In a familiar place the integrator absorbs the calibration cell's evidence along with its phase (see
  # Network::accept). Without it, Eqs. (2)–(3) have an absorbing state: once w_cali/w_inte exceeds
  # √(Δ_cali/Δ_inte) (10 with the defaults; two fresh recalls 0.1 s apart do it) the integrator is pinned at the
  # floor for good, every later view is "familiar" and the familiarity threshold never rejects a conflicting cue.
  # false is the paper's Eq. (6) as written (default: true).
  familiar_absorbs_calibration: true
  # Grid spacing λ: the distance that moves a grid phase once around its ring, so the velocity gain is v_scale =
  # 2π/λ. The paper shows 0.5, 1.0 and 1.5 m. Unit: m (default: 0.5).
  grid_spacing_m: 0.5
  # Rotation θ_rot from the experience-map frame to the grid's neural frame (the θ of the paper's grid correction).
  # Path integration and phase correction use the same value. Unit: rad (default: 0.0).
  theta_rot_rad: 0.0
  # The lattice of every grid module's torus: square (the paper's untwisted torus, square firing fields) or hexagonal
  # (the twisted torus: velocity integrated in a 60° basis, hexagonal fields; every phase comparison uses the
  # lattice's minimum-image distance, see Lattice) (default: square).
  grid_lattice: square
  # Further grid modules run alongside the first (grid_spacing_m, theta_rot_rad), each its own torus with its own
  # integrator and calibration cells, fed by the same HD ring and odometry, injected by the same views and corrected
  # from the same map (Eq. (11) with its own v_scale, θ_rot). The experience decisions use the first module. Each
  # entry: {spacing_m, theta_rot_rad} (m, rad) (default: [], one module as in the paper).
  grid_modules: []
  # HD phase at start, μ_inte = μ_cali. Unit: rad (default: 0.0).
  initial_hd_phase_rad: 0.0
  # Grid phases (φx, φy) at start: the grid cell at (0, 0) fires at the map origin, as in the paper's Fig. 5. Unit:
  # rad (default: [0.0, 0.0]).
  initial_grid_phase_rad: [0.0,0.0]
  # Experience threshold on the phase distance δ (OpenRatSLAM exp_delta_pc_threshold), in cells: a new experience
  # when δ to the current one exceeds it, a loop closure when an experience of the view is within it (default: 2.0).
  exp_delta_pc_threshold: 2.0
  # Size of one grid "cell" in the distance δ (OpenRatSLAM pc_cell_x_size): a grid-phase distance d counts
  # d/(v_scale·pc_cell_x_size) cells. Unit: m (default: 0.015).
  pc_cell_x_size: 0.015
  # Size of one HD "cell" in the distance δ (OpenRatSLAM's 36 θ cells). Unit: degrees (default: 10.0).
  hd_cell_size_deg: 10.0
  # Decay added to a view each time it is seen again while current (OpenRatSLAM vt_active_decay), and the floor of
  # every view's decay; a view stops injecting once decay ≥ ln 30/1.2 ≈ 2.83 (default: 1.0).
  vt_active_decay: 1.0
  # Decay removed from every view on every view template message (OpenRatSLAM pc_vt_restore) (default: 0.05).
  pc_vt_restore: 0.05
  # Number of newest view templates that never inject (OpenRatSLAM's hard-coded 10): a view injects only if id <
  # n_templates − vt_inject_min_age (default: 10).
  vt_inject_min_age: 10
  # false gives the paper's "no closed loop" runs: no energy injection and no CREATE_EDGE, only path integration and
  # CREATE_NODE (default: true).
  closed_loop: true
  # On a loop closure (CREATE_EDGE) set the network to the matched experience's corrected phases, as the experience
  # map sets the robot onto that experience. The stored phases are only coherent if φ'_n −
  # v_scale·R(θ_rot)·p_org,n is the same for every experience, i.e. if the network and the map move together; a
  # recall pulls the network only part of the way, so without this the two drift apart by the remainder at every
  # closure (default: true).
  recalibrate_on_closure: true
  # Shift the network's current state with the current experience when a MapCorrection moves it, so that the network
  # stays coherent with the robot's pose in the corrected map (see Attractor::apply_correction) (default: true).
  recalibrate_on_correction: true

expmap:
  # Experience map.
  # Which back end corrects the map (default: huber_lm).
  backend: huber_lm
  # Relaxation passes over every link per action, OpenRatSLAM's exp_loops (default: 20).
  exp_loops: 20
  # Fraction of a link's error each relaxation step removes at either end, OpenRatSLAM's exp_correction (default:
  # 0.5).
  exp_correction: 0.5
  # Huber δ of Ceres' HuberLoss on each link's weighted residual norm √(fᵀΩf), metres-equivalent; links whose
  # weighted error exceeds it pull with a bounded force. 0 or negative means plain least squares (default: 0.05).
  huber_delta: 0.05
  # Φ of the gross-outlier guard on loop-closure links: Dynamic Covariance Scaling (Agarwal et al., ICRA 2013) on top
  # of Huber. A loop closure whose Huber loss u = ρ(fᵀΩf) exceeds Φ is down-weighted by s² = (2Φ/(Φ + u))²:
  # its loss becomes the redescending ψ(u) = 4Φu/(Φ + u) − Φ (dcs, bounded by 3Φ; ψ = u up to Φ, so closures
  # that agree with the map are optimised exactly as in the paper's Huber problem). Odometry links (the spanning tree
  # of the links in creation order, PoseGraph::loop_closures) are never guarded. Unit: the loss's (m²-equivalent with
  # weight_xy = 1). With huber_delta = 0.05 and Φ = 0.1 the guard starts at a weighted residual norm of (Φ +
  # δ²)/(2δ) ≈ 1.0 m-equivalent, halves a closure's pull at ≈ 1.9 m (a 0.59 rad heading disagreement with
  # weight_theta = 10) and cuts it to a tenth at ≈ 5.3 m. What it trades: a smaller Φ rejects more wrong closures
  # but also doubts a correct one that ends a long drift — on the 16-minute synthetic iRat bag (all closures
  # correct, the largest residual at the optimum 0.41 m-equivalent) Φ = 0.02 or 0.01 leave loops open at their first
  # closure and the ATE goes from 0.28 m to 0.56 m / 0.63 m, while Φ = 0.1 leaves that run as it is. 0 or negative
  # turns the guard off (default: 0.1).
  dcs_phi: 0.1
  # Weight of the x and y residual terms, 1/m² (the information matrix diagonal) (default: 1.0).
  weight_xy: 1.0
  # Weight of the wrapped θ residual term, 1/rad² (default: 10.0: a link's heading is trusted more than its
  # position, which keeps a single wrong loop closure from folding a loop; see the crate tests).
  weight_theta: 10.0
  # Weight of the x and y residual terms of a loop-closure link (CREATE_EDGE), 1/m² (default: 0.03).
  #
  # A closure's position is only as good as place recognition: the robot is somewhere in the matched view's place
  # field, not on the experience itself. Measured on the 16-minute synthetic iRat bag, the robot is 2.0 cm (σ, along
  # its path) from the matched experience at a closure, against ~0.5 mm of odometry error over a typical 1.5 cm
  # odometry link; closures also come early (−5 mm on average), so at full weight they pull the map together. Their
  # heading keeps weight_theta: the view fixes it to a template column (~1°). On that bag the ATE is 0.190 m at 1.0
  # (every link alike), 0.162 m at 0.1, 0.152 m at 0.03 and 0.148 m at 0.01 (Sim(2) ATE best at 0.03: 0.058 m). The
  # relaxation back end does not weigh links.
  closure_weight_xy: 0.03
  # With closure_keeps_odometry: estimate the odometry's yaw-rate bias from the optimised map after every optimisation
  # and take it out of every link (facing + b·Δt; see the crate's calibration module). A constant yaw-rate error
  # grows a loop's heading error with its length, which no single link information fits. OpenRatSLAM's closure model
  # restarts the odometry at every closure and the attractor with it; there the map's turn away from the attractor's
  # stored headings made coherence worse (0.167 → 0.919 rad on the default bag), so it is not used (cogmap;
  # OpenRatSLAM has no such step) (default: true).
  calibrate_yaw_rate_bias: true
  # With closure_keeps_odometry: derive the links' information from the optimised map's own residuals
  # (variance-component estimation, the crate's noise module): the odometry links' along / across / heading and the
  # loop closures' position / heading information are the constants' below divided by variance factors re-estimated as
  # the loop closures grow. Off by default: on the five synthetic bags it made every map worse (ideal 0.018 → 0.029
  # m, default 0.088 → 0.155 m SE(2) ATE), because a traverse's closures err alike (the robot keeps to one side of
  # the road for the whole traverse) while the estimate assumes independent errors, so it finds the closures 2–4×
  # more exact than they are and the odometry less; see the README (default: false).
  estimate_link_noise: false
  # Weight of the constants in that estimate, in pseudo-observations (ν₀): a group's variance is (Σ w e² +
  # ν₀·σ²_constant)/(r + ν₀) with r its redundancy, so a group the data say little about stays near its
  # constant (default: 10.0).
  noise_prior_dof: 10.0
  # Mean position of the robot along its path relative to the matched experience at a loop closure, metres (negative:
  # short of it), with closure_keeps_odometry. Measured by cogmap evaluate (closure offsets against ground truth,
  # zero-offset model) on the five synthetic bags; see the README, "Loop closures that keep the robot where odometry
  # puts it" (default: -0.004).
  closure_offset_along_m: -0.004
  # σ of that offset along the robot's path, metres (measured as above) (default: 0.017).
  closure_sigma_along_m: 0.017
  # σ of the offset across the robot's path, metres (measured as above) (default: 0.017).
  closure_sigma_across_m: 0.017
  # σ of the heading of the matched experience relative to the robot at a closure, radians (measured as above)
  # (default: 0.05).
  closure_sigma_theta_rad: 0.05
  # Lag-one correlation ρ of the along-track error of consecutive loop closures of one revisit (the crate's revisit
  # module): a closure that continues a revisit keeps (1 − ρ)/(1 + ρ) of its along-track information, so the
  # revisit's closures tell the map what an AR(1) sequence of errors knows about their common offset. cogmap evaluate
  # measures it ("consecutive closures of one revisit"): 0.39–0.59 on the five synthetic bags (across 0.983–0.998,
  # heading 0.54–0.67). Off by default (0: every closure independent, as before): with the measured values the maps
  # were no better (16-minute bags within 1 mm of SE(2) ATE) and the ideal bag's worse (0.018 → 0.022 m, 0.019 with
  # the heading's left at 0); see the README (default: 0.0).
  closure_correlation_along: 0.0
  # The same for the across-track error (measured 0.983–0.998: the robot keeps to one side of the old path for the
  # whole traverse) (default: 0.0).
  closure_correlation_across: 0.0
  # The same for the heading (measured 0.54–0.67) (default: 0.0).
  closure_correlation_theta: 0.0
  # A per-revisit offset unknown (the crate's revisit module, Offset): every loop closure of one revisit (a run of
  # closures onto neighbouring old experiences, revisit::previous) is measured from e_j ⊕ o_r, the matched
  # experience displaced by the revisit's offset o_r (along, across, heading in the matched experience's frame), a
  # vertex of the map's graph with the prior o_r ~ N(0, diag(σ_c,along², σ_c,across², σ_c,θ²))
  # (closure_revisit_sigma_*); each closure then keeps its own σ_i² = σ_closure² − σ_c² per axis, so one
  # closure alone weighs as before and the N closures of a revisit have the covariance σ_i²·I + σ_c²·11ᵀ,
  # modelled exactly instead of as independent. Replaces the AR(1) scaling (closure_correlation_* are then not used).
  # With closure_keeps_odometry and the huber_lm back end only, and not together with estimate_link_noise or the
  # arrival test (closure_check_chi2), whose statistics know no offset vertex (then it is not used). Off by default:
  # see the README, issue #13 (default: false).
  closure_revisit_offset: false
  # σ_c of a revisit's common along-track offset, metres: the part of closure_sigma_along_m that the closures of one
  # revisit share. Measured with cogmap evaluate --truth ("revisits' variance components", a one-way random-effects
  # analysis of variance of the closure errors grouped by revisit) at the default parameters on the five synthetic
  # bags: 0.0071–0.0114, median 0.0083 (each closure's own σ_i 0.012–0.017); 0 holds the axis at zero (default:
  # 0.008).
  closure_revisit_sigma_along_m: 0.008
  # σ_c of a revisit's common across-track offset, metres (measured as above: 0.0127–0.0189, median 0.0145; σ_i
  # 0.003–0.005: the robot keeps to one side of the old path) (default: 0.014).
  closure_revisit_sigma_across_m: 0.014
  # σ_c of a revisit's common heading offset, radians (measured as above: 0.016–0.028, median 0.026; σ_i
  # 0.036–0.039) (default: 0.026).
  closure_revisit_sigma_theta_rad: 0.026
  # σ of an odometry link's position error, metres: the scale that weight_xy stands for, so that a closure's position
  # weight is weight_xy·(link_sigma_xy_m/σ)². Measured with cogmap evaluate --truth <bag>.gt.csv (odometry links
  # against the simulator's exact ground truth; the recorded overhead pose adds its own 2 mm of noise) on the default
  # irat bag: 2.9 mm along the path, 1.0 mm across (default: 0.002).
  link_sigma_xy_m: 0.002
  # σ of an odometry link's heading error, radians: the scale that weight_theta stands for (measured as above, 8
  # mrad; with calibrate_yaw_rate_bias the part of it that grows with a loop's length is taken out) (default: 0.008).
  link_sigma_theta_rad: 0.008
  # The arrival test of a loop closure (with closure_keeps_odometry and the huber_lm back end; the crate's arrival
  # module): a new closure whose χ² against the current map, in the whitened units of the measured σ above (3
  # degrees of freedom), exceeds this is rejected — kept in the map, marked Link::rejected, with no weight in the
  # optimisation — and comes back when a later estimate agrees with it or when two later rejected closures agree
  # with it and each other. 0 turns the test off. Off by default: on the five synthetic bags it rejected only correct
  # closures (all within 0.10 m of the truth), the first ones after a long exploration, where the map's estimate is
  # off by more than the measured σ allow (decimetres to metres, from the yaw-rate bias and distance scale), and on
  # the hard bag the delayed corrections broke the run (ATE 0.165 → 1.228 m); see the README, "The back end on the
  # field's pose graphs" (default: 0; CHI2_3_999 = 16.266 is the value measured).
  closure_check_chi2: 0.0
  # σ of the odometry's yaw-rate bias that the arrival test allows beyond what calibrate_yaw_rate_bias has taken out,
  # rad/s: a heading error δb·Δt shared by every link of a path (the crate's arrival module). Before the first loop
  # closures the calibration knows nothing, and the iRat-like odometry's bias is 0.01 rad/s (0.6°/s; the irat preset
  # of cogmap simulate, 0.02 for hard): without it, every first closure after more than a minute of exploration was
  # rejected (49 of 1 372 on seed 2, all right within 0.10 m), its heading residual ~1 rad where independent 8 mrad
  # link errors allow 0.17; with it 3 (default: 0.01).
  closure_check_yaw_rate_sigma_rad_s: 0.01
  # Most LM iterations per optimisation (default: 50).
  max_iterations: 50
  # Wall-clock safety net of one optimisation, seconds: results are decided by max_iterations and the tolerances, and
  # a solve that hits this limit reports Termination::TimeBudget (it must never trigger in normal runs; the largest
  # iRat solve takes milliseconds) (default: 30.0).
  max_solve_seconds: 30.0
  # Relative cost change that ends the optimisation, Ceres' function_tolerance (default: 1e-6).
  function_tolerance: 1.0e-6
  # A loop closure whose links add at most defer_tolerance · cost to the cost of the last optimised map (their
  # weighted squared residual at the current poses, a fraction of the whole objective) is not optimised for at once:
  # re-solving could lower the cost by no more than that (plus what the last solve left), so the map stays as it is
  # and the closure counts at the next optimisation, where it adds to the next closure's cost. The deferred cost never
  # exceeds this fraction of the objective: a number decides, never time. function_tolerance or below: every closure
  # is solved for (default: 3e-3).
  defer_tolerance: 0.003
  # Gradient max-norm that ends the optimisation, Ceres' gradient_tolerance (default: 1e-10).
  gradient_tolerance: 1.0e-10
  # Relative step size that ends the optimisation, Ceres' parameter_tolerance (default: 1e-8).
  parameter_tolerance: 1.0e-8
  # Initial LM trust-region radius, Ceres' initial_trust_region_radius (default: 1e4).
  initial_trust_region_radius: 10000.0
