# Gaze controller configuration (read once at start-up; see docs/CONFIG.md).
# Every key is optional: a missing key takes the default shown here. A key
# with the wrong type or out of its [range] fails start-up with the file,
# key and range; an unknown key fails too (catches typos).

timing:
  control_period_s: 0.030        # T [s], [0.001, 1]; paper: 30 ms

model:
  urdf: armar3_head_6dof.urdf    # path, relative to this file
  base_link: head_base           # frame B of the paper
  camera_link: camera            # frame E; its x axis is the pointing direction n
  # second_camera_link: eye_right_camera  # two-eye head only (models.7dof below); default "": one camera
  # f_i^W of eq. (22) [-], [1, 1000], one per joint in chain order.
  # Paper Sect. IV (with the f3 -> f4 erratum): neck 4, 4, 4, upper pitch 3, eyes 1, 1.
  priority: [4, 4, 4, 3, 1, 1]
  # Acceleration limits [rad/s^2], [0.1, 1000], one per joint: used by the
  # simulated head, the stopping-distance guard and (unless
  # servo_gateway.accel_max_radps2 says otherwise) the servo gateway.
  # Simox gives 10 rad/s^2 for every joint; the eyes are light: 40 rad/s^2.
  accel_max_radps2: [10, 10, 10, 15, 40, 40]
  # q_initial_rad: [0, 0, 0, 0, 0, 0]   # simulated start posture [rad]; default: range centres

estimator:                       # adaptive Kalman filter, Sect. III-B
  sigma_r_m: [0.0156, 0.0088, 0.0050]  # sigma_R per axis x, y, z [m], [1e-5, 1]; paper values
  adaptive: true                 # eq. (10) on; false: sigma_Q = b_sigma_q
  # Eq. (10): sigma_Q,i = a |dp_i| + b (dp: new estimate minus its prediction),
  # clamped to [b, sigma_q_max]. Fig. 6 shows an affine rise from a floor.
  # b = 8 m/s^2.5 is the white-jerk density that fits a hand moving at 1-2 m/s
  # with direction changes every ~0.5 s (the tuning sweep in docs/PAPER_RESULTS.md);
  # a = 400 1/s^2.5 doubles sigma_Q for a 2 cm correction, i.e. when the target
  # leaves the constant-acceleration model (a reversal), so the filter follows it.
  a_sigma_q: 400.0               # [1/s^2.5], [0, 1e6]
  b_sigma_q: 8.0                 # [m/s^2.5], [1e-3, 1e4]
  deadband_m: 0.0                # corrections below this do not raise sigma_Q [m], [0, 1] (beyond the paper; 0 = paper)
  # Beyond the paper: while the estimated target speed is below rest_speed_mps
  # the floor of sigma_Q is rest_b_sigma_q instead of b, so that a target at
  # rest is not followed with the noise a 2 m/s target needs (the a |dp| term
  # still opens the filter at once when it moves off). Sweep in
  # docs/PAPER_RESULTS.md: without the IMM, 0.5 / 0.5 m/s takes the rms at
  # rest from 1.38 to 0.97 deg; with it, it still helps at reversals.
  rest_b_sigma_q: 0.5            # [m/s^2.5], [0, 1e4]; 0 = off (the paper's law)
  rest_speed_mps: 0.5            # [m/s], [0, 10] (the speed estimate of a resting target is noisy: ~0.1-0.4 m/s)
  sigma_q_max: 40.0              # [m/s^2.5], [1e-3, 1e5], >= b_sigma_q (beyond the paper: bounds one outlier's effect)
  # Beyond the paper: an IMM filter of a static model (the target at rest:
  # position random walk, no velocity) and the paper's adaptive model above,
  # mixed at each fusion and weighted by their likelihoods (docs/CORE.md).
  # Measured (docs/PAPER_RESULTS.md, seeds 1-6): pointing error at rest
  # 0.89 -> 0.21 deg rms, max 2.4 -> 0.75 deg; overall rms 1.98 -> 1.88 deg;
  # at reversals 3.75 -> 3.79 deg; no overshoot after a step.
  imm: true                      # true: IMM; false: the paper's single adaptive filter
  imm_steady_sigma_q: 0.005      # random walk of the resting target [m/sqrt(s)], [1e-4, 10]
  imm_stay_steady: 0.95          # P(steady -> steady) per fusion [-], [0.5, 0.9999]
  imm_stay_manoeuvre: 0.95       # P(manoeuvring -> manoeuvring) per fusion [-], [0.5, 0.9999]
  fuse_at_capture: true          # fuse at the capture time (true) or at arrival (false, the paper)
  max_age_s: 0.5                 # older observations are rejected [s], [0.01, 10]
  max_future_s: 0.005            # capture times later than now + this are rejected [s], [0, 1]
  init_sigma_v_mps: 1.0          # initial velocity std-dev [m/s], [1e-3, 100]
  init_sigma_a_mps2: 5.0         # initial acceleration std-dev [m/s^2], [1e-3, 1000]

control:                         # control law, Sect. III-C
  gain_mode: adaptive            # constant | adaptive (eq. 13)
  kp_constant: 5.0               # K_p in constant mode [1/s], [0.01, 100]; paper baseline 5
  # Eq. (13) with |dtheta| (erratum): K_p = a dtheta^2 + b |dtheta| + c, capped at kp_max.
  # Fig. 7: a gain that rises with the error. c = 5 keeps the paper's gain when
  # on the target (noise is not amplified); at 10 deg error K_p = 9.4, so a
  # large error is caught up faster; the cap keeps K_p T = 0.36. Higher gains
  # (100, 100, cap 20) track better in-process but worse in the distributed
  # system with network delay and stalls: docs/PAPER_RESULTS.md.
  a_kp: 30.0                     # [1/(s rad^2)], [0, 1e4]
  b_kp: 20.0                     # [1/(s rad)], [0, 1e4]
  c_kp: 5.0                      # [1/s], [0.01, 100]
  kp_max: 12.0                   # [1/s], [0.01, 0.9/T]
  ff_mode: adaptive              # off | unit (K_ff = 1) | adaptive (Fig. 8)
  # Fig. 8 weighting, per pan/tilt component, smooth (C1) transitions:
  # K_ff = max(S(v; slow_lo, slow_hi), S(|dtheta|; err_lo, err_hi)) * (1 - S(v; max_lo, max_hi))
  # with v = |theta_dot^f(k+1)| the predicted task speed. Off when slow AND on
  # target (the feedback suffices; feedforward would only add noise); off when
  # v is above what the head can follow (4-6 rad/s: a target at 1.1 m moving
  # at 2 m/s gives 1.8 rad/s, so faster predictions are estimation errors).
  ff_slow_speed_lo_radps: 0.05   # [rad/s], [0, 10]
  ff_slow_speed_hi_radps: 0.15   # [rad/s], [0, 10]
  ff_small_err_lo_rad: 0.005     # [rad], [0, 1] (0.3 deg)
  ff_small_err_hi_rad: 0.015     # [rad], [0, 1] (0.9 deg)
  ff_max_speed_lo_radps: 4.0     # [rad/s], [0, 100]
  ff_max_speed_hi_radps: 6.0     # [rad/s], [0, 100]

full_controller:                 # beyond the paper, the full controller only (docs/QUALITY.md)
  # false: the full controller is the paper's (the stages above with self-motion);
  # the variants feedback ... weighted of gaze_sim are always the paper's.
  beyond_paper: true             # false: the paper's full controller (gaze_sim --beyond-paper off)
  # The estimate handed to the control law is extrapolated from the last fusion
  # over this fraction of the time since it (latency + time since the frame,
  # 40-90 ms): the constant-acceleration extrapolation of a noisy velocity and
  # acceleration costs more than the lag it removes; the feedback closes the
  # rest. Sweep in docs/QUALITY.md (1.0, 0.8, 0.7, 0.6, 0.5). 1 = the paper.
  extrapolation_fraction: 0.6    # [-], [0.05, 1]
  # Eq. (13) for the full controller when tracking, stronger than control.*
  # (the paper rung's 30, 20, 5, 12): paper trajectory 1.35 against 1.55 deg
  # rms with the other additions (docs/QUALITY.md). The delay cap below keeps
  # them stable on a slow network; 100, 100, 10, 25 ran the distributed system
  # 5-15 % worse than in process.
  a_kp: 60.0                     # [1/(s rad^2)], [0, 1e4]
  b_kp: 60.0                     # [1/(s rad)], [0, 1e4]
  c_kp: 7.5                      # [1/s], [0.01, 100]
  kp_max: 18.0                   # [1/s], [0.01, 0.9/T]
  # K_p <= margin / (T/2 + ik.stop_lag_s + network delay): the network delay is
  # twice the joint state's transit above its fastest, low-passed over 1 s (measured by the controller). The
  # phase lag at the gain crossover stays below this [rad]. 0.54 allows K_p 21.6
  # in process (10 ms servo lag: kp_max binds), 12 (the paper gains' cap) with
  # 10 ms more each way (gaze_sim --command-delay 0.02: docs/QUALITY.md); 0 = off.
  kp_delay_margin_rad: 0.54      # [rad], [0, 1.5]
  # K_ff stays on for a slow target on target (Fig. 8 turns it off when slow
  # AND the error is small): a slow drift is followed without the feedback's
  # lag (ideal sensing on the drift class: 0.21 -> 0.02 deg rms).
  feedforward_at_low_speed: true
  # An observation whose normalised innovation squared against the prediction
  # is above this, and at least 0.15 m from it (a timing glitch of a fast
  # target is no jump), is a jump (a target re-detected elsewhere): the filter starts
  # afresh there instead of turning it into a huge velocity and overshooting.
  # Smooth motion stays below 30 (suite maximum 26); the step class's jumps
  # give 140-3400. 0 = off.
  jump_reset_nis: 100.0          # [-], [0, 1e6]
  # Smooth IMM models (with estimator.imm): constant-acceleration models at
  # these fixed, low white-jerk densities, between the steady and the
  # manoeuvring model, for slow, steady motion (a face drifting at 0.1 m/s,
  # a slow approach): the steady model holds it back and the manoeuvring one
  # follows it with the noise a 2 m/s hand needs. docs/QUALITY.md: drift
  # 0.58 -> 0.33, elevation 1.30 -> 1.07, depth 1.04 -> 0.82 deg rms; paper
  # +2 %, figure8 +4 %. [] = the two-model IMM.
  imm_smooth_sigma_q: [0.03, 2.0] # up to 3 models, each [m/s^2.5] in [1e-3, 1e4]; [] = off
  imm_stay_smooth: 0.99          # P(smooth -> smooth) per fusion [-], [0.5, 0.9999]
  # P(steady -> smooth) = P(manoeuvring -> smooth) per fusion: 0 = the smooth
  # model is entered only when its likelihood lifts it from its floor of 1e-6;
  # a prior of 0.001-0.02 helps the depth class and costs the fast ones.
  imm_enter_smooth: 0.0          # [-], [0, 0.1], below 1 - estimator.imm_stay_*

ik:                              # inverse differential kinematics, Sect. III-D
  damping: 0.1                   # lambda of the damped SVD [-], [0, 10]; paper 0.1
  singular_region: 0.1           # singular values below this are damped [-], [0, 10]
  weighted: true                 # weighted pseudoinverse eqs. (17)-(22); false: W = I
  limit_margin_rad: 0.01         # kept from each position limit [rad], [0, 0.5]
  # Toward a limit a joint may run only as fast as lets it hold that speed for
  # one period plus stop_lag_s and then brake (model.accel_max_radps2) to a stop
  # at the margin. stop_lag_s: the servos' velocity lag (sim_head.time_constant_s).
  stop_lag_s: 0.010              # [s], [0, 0.2]
  velocity_margin: 0.98          # eq. (20) evaluated at most at this fraction of qd_max [-], [0.5, 0.999]
  # Beyond the paper: eq. (21) low-pass filtered, W_vel += s (eq. 21 - W_vel)
  # per cycle. As printed (s = 1) a joint at its velocity limit is nearly
  # stopped by its weight in the next cycle and released in the one after: a
  # two-cycle chatter of the joint velocities in fast motions.
  velocity_weight_smoothing: 0.3 # s [-], [0.01, 1]; 1 = eq. (21) as printed
  self_motion: true              # eq. (24) on
  # Beyond the paper: project W^-1 grad H0 (a descent direction of H0 in the
  # metric W) instead of grad H0; eq. (24) as printed lets the weighted
  # projector cancel the eyes' recentring (docs/PAPER_RESULTS.md has both).
  self_motion_metric_w: true     # true: W^-1 grad H0 (beyond the paper); false: eq. (24) as printed
  # Eq. (25): k0 = a v^3 + b v^2 + c v + d for v = ||qd_W|| < v0, else 0, with
  # d = k0_at_rest, a = 2d/v0^3, b = -3d/v0^2, c = 0 (Fig. 9: large at rest,
  # falling smoothly to zero when the head moves fast). d = 30 with v0 = 1 rad/s:
  # the sweep in docs/PAPER_RESULTS.md (10: -34 %, 30: -42 %, 100: -34 % of H0
  # within 2 s of the stop; larger values disturb tracking).
  k0_at_rest: 30.0               # [rad^2/s], [0, 1000]
  k0_zero_speed_radps: 1.0       # v0 [rad/s], [1e-3, 100]

supervisor:
  stale_after_s: 0.12            # observation age beyond which the status is COASTING [s], [0, 10]
  coast_s: 0.30                  # ... beyond which the target is lost and the gaze held [s], [0, 10], >= stale_after_s

stereo:                          # the stereo front end (docs/VISION.md): calibration, detection, rendered camera
  calibration: ""                # calibration file, relative to this file ("": built in, 640x480, f 500 px,
                                 # baseline 0.093 m); also LOOK_AT_PIXEL's camera
  calibration_second: ""         # extrinsics.yml of OpenCV's sample, or the right camera_info of a ROS pair
  wide: false                    # a wide-angle pair too (ARMAR-III's peripheral cameras): acquire there what the
                                 # narrow pair does not see, then track in the narrow pair (docs/VISION.md)
  wide_calibration: ""           # its calibration ("": built in, 640x480, f 260 px, k1 -0.15 k2 0.02, 118 x 94 deg)
  wide_calibration_second: ""
  wide_offset_m: [0.0, 0.0, 0.03]  # wide left camera from the narrow left camera, in E (x fwd, y left, z up) [m]
  target_hsv: [170, 10, 120, 255, 70, 255,   # target 0, red (hue wraps): h_lo h_hi s_lo s_hi v_lo v_hi
               45, 75, 120, 255, 70, 255]    # target 1, green
  open_px: 1                     # opening radius [px], [0, 10]
  close_px: 2                    # closing radius [px], [0, 10]
  min_area_px: 12                # [px^2]
  max_area_px: 60000             # [px^2]
  min_circularity: 0.55          # 4 pi A / P^2 [-], [0, 1]
  max_epipolar_px: 3.0           # [px], [0.1, 100]
  min_disparity_px: 1.0          # [px]
  max_disparity_px: 400          # [px]
  pixel_sigma_px: 0.3            # centroid noise, propagated to each point's covariance [px], [0.01, 20]
  roi_half_px: 60                # region of interest half-size [px], [8, 1000]
  lost_after_frames: 2           # then the full-frame search, [1, 1000]
  ball_radius_m: 0.03            # render: balls [m], [0.005, 0.5]
  ball_bgr: [30, 30, 220,  40, 190, 40]  # render: B G R per target id (red, green)
  exposure_s: 0.008              # render: exposure, motion blur over it [s], [0, 0.05]
  blur_samples: 4                # render: instants over the exposure, [1, 8]
  noise_sigma_dn: 2.0            # render: pixel noise [grey levels], [0, 50]
  wall_distance_m: 3.0           # render: background plane [m], [0.5, 100]
  left_source: ""                # camera: /dev/videoN | video file | folder of images
  right_source: ""               # camera: the same for the right camera ("" with side_by_side)
  side_by_side: false            # camera: one source with left | right in each frame
  wide_left_source: ""           # camera, with wide: the wide pair's cameras, the same kinds
  wide_right_source: ""
  wide_side_by_side: false
  frame_rate_hz: 20              # camera: folders/videos played at this rate; devices asked for it [Hz]
  exposure_offset_s: 0.0         # camera, devices: exposure midpoint = driver stamp - this [s]
  joint_state_max_gap_s: 0.05    # camera, render: the joint state (every 5 ms) must bracket the exposure
                                 # within this [s], [0.001, 1]; else the frame is refused (counted)

goals:                           # application goals, saccades, several targets (docs/GOALS.md)
  tolerance_rad: 0.01            # default reached tolerance [rad], [1e-4, 0.2] (0.57 deg: a quarter of the paper's rest error budget)
  dwell_s: 0.15                  # error within tolerance this long -> MOTION_DONE [s], [0, 10] (5 cycles)
  min_distance_m: 0.15           # goal points closer to the camera are refused [m], [0.01, 10]
  max_distance_m: 5.0            # ... farther [m], [0.1, 100] (the vision gateway's max range)
  default_depth_m: 1.0           # fixation depth of angle goals and HOLD without a point [m], [0.05, 100]
  home_distance_m: 1.5           # HOME looks straight ahead at this distance [m], [0.1, 100]
  home_gain_per_s: 4.0           # HOME joint-space gain [1/s], [0.1, 30]
  home_speed_fraction: 0.5       # HOME joint speeds <= this x their limits [-], [0.01, 1]
  home_joint_tolerance_rad: 0.01 # HOME reached when every unlocked joint is this close [rad], [1e-4, 0.2]
  route_handover_rad: 0.05       # a goal the gaze law would not reach from here (stuck at a joint limit) goes in
                                 # joint space to the posture found at validation until this close [rad], [0.001, 0.5]
  onset_error_rad: 0.005         # a goal starting with more error than this sends MOTION_ONSET [rad], [0, 0.2]
  max_targets: 4                 # estimators, one per recently seen target id, fixed at start-up, [1, 8]
  target_memory_s: 2.0           # an id unseen this long is forgotten (TRACK_TARGET refused) [s], [0.1, 600]
  # Saccades (beyond the paper): a goal error above the threshold is closed by a
  # minimum-jerk movement of the pointing angles at the eyes' speed and
  # acceleration (eyes: 4 rad/s, 40 rad/s^2; 90 % of each), with the neck made
  # expensive (saccade_priority) so that the eyes lead; the self-motion
  # re-centres them afterwards. iCub and human vision use several degrees.
  saccades: true                 # default for goals that do not say (the default goal, no application: never)
  saccade_threshold_rad: 0.0873  # 5 deg [rad], [0.005, 1.5]
  saccade_peak_speed_radps: 3.6  # [rad/s], [0.1, 20]
  saccade_peak_accel_radps2: 36.0  # [rad/s^2], [0.1, 1000]
  saccade_inhibition_s: 0.3      # no new saccade this soon after one [s], [0, 10]
  saccade_gain_per_s: 8.0        # feedback on the planned profile [1/s], [0, 30]
  saccade_lead_s: 0.04           # feed-forward asks for the profile's speed at t + lead [s], [0, 0.2]: the eyes
                                 # reach a new speed only at 40 rad/s^2 within the 30 ms period (the sweep in docs/GOALS.md)
  saccade_settle_s: 0.1          # that feedback goes on this long after the profile's end [s], [0, 2]
  saccade_priority: [20, 20, 20, 15, 1, 1]  # f_i^W during a saccade [-], [1, 1000], one per joint

sim_head:                        # simulated head (gaze_sim's 1 kHz servo loop; the servo gateway's is servo_gateway.period_s)
  servo_period_s: 0.001          # [s], [1e-4, 0.01]
  time_constant_s: 0.010         # first-order velocity lag of the servos [s], [0, 1]

camera:                          # simulated stereo camera
  period_s: 0.050                # [s], [0.001, 1]; paper: 50 ms
  phase_s: 0.007                 # first capture [s], [0, 1]: not locked to the 30 ms control
  latency_s: 0.040               # capture -> delivery [s], [0, 0.4]
  sigma_m: [0.0156, 0.0088, 0.0050]  # noise per axis [m], [0, 1]
  dropout_probability: 0.0       # chance of a lost frame [-], [0, 0.99]
  seed: 1                        # noise seed, [0, 2e9]

paper_trajectory:                # the experiment of Sect. IV (Fig. 10)
  plane_x_m: 1.10                # distance of the motion plane [m], [0.3, 5]
  centre_y_m: 0.0                # [m], [-2, 2]
  centre_z_m: 0.15               # [m], [-2, 2] (about the camera height)
  ellipse_a_m: 0.40              # major half-axis, along y [m], [0.01, 2]
  ellipse_b_m: 0.25              # minor half-axis, along z [m], [0.01, 2]
  ellipse_turns: 3               # [0, 20]
  segment_length_m: 1.15         # [m], [0, 4]
  segment_angle_rad: 0.35        # inclination of the segment in the (y, z) plane [rad], [-3.2, 3.2]
  segment_passes: 4              # single passes, [0, 40]
  peak_speed_mps: 2.0            # [m/s], [0.01, 10]
  rest_s: 5.0                    # at rest at the end [s], [0, 60]

sim:
  start_s: 0.0                   # first control instant [s], [0, 10]
  settle_s: 1.5                  # target held at its start for this long first; errors counted after it [s], [0, 60]
  command_delay_s: 0.0           # commands reach the simulated servos this much later (a network) [s], [0, 0.2]

egomotion:                       # compensation of the head base's own motion (docs/CORE.md "Egomotion compensation")
  compensation: true             # use base-motion samples when they come; without any, the paper's controller
  max_age_s: 0.05                # no sample accepted for this long (since its arrival): fall back to no compensation [s], [0.002, 1]
  max_rate_rad_s: 10.0           # |omega| above this is absurd: sample rejected [rad/s], [0.1, 100]
  max_speed_mps: 5.0             # |v| of the base above this is absurd: sample rejected [m/s], [0.01, 100]
  max_future_s: 0.005            # a stamp later than its arrival plus this: rejected [s], [0, 1]
  orthonormal_tolerance: 1.0e-6  # max |R^T R - I| of an accepted orientation [-], [1e-12, 0.1]
  lead_loop_delay: true          # the base's feedforward taken T/2 + ik.stop_lag_s + network delay ahead (false: at t_k)

sim_imu:                         # the simulated IMU on the base (gaze_sim --base-motion)
  period_s: 0.005                # sample period [s], [0.001, 0.1] (200 Hz)
  delay_s: 0.005                 # sampling -> delivery to the controller [s], [0, 0.5]
  gyro_noise_radps: 0.0          # white noise on the angular velocity, per axis [rad/s], [0, 1]
  orientation_noise_rad: 0.0     # white noise on the orientation, per axis [rad], [0, 0.1]
  velocity_noise_mps: 0.0        # white noise on the base velocity, per axis [m/s], [0, 1]
  position_noise_m: 0.0          # white noise on the base position, per axis [m], [0, 0.1]
  seed: 7                        # noise seed, [0, 2e9]

# ---- The distributed system (docs/TOPICS.md, docs/DEPLOY.md) ----
system:
  # This robot's head: the DDS partition of every reader and writer of every
  # service ("gaze.<robot_id>"), so that two robots on one network, or two
  # runs on one machine, never see each other even on one domain. 1-31 of
  # [A-Za-z0-9_-]; the environment variable GAZE_ROBOT_ID (deploy/gaze.env,
  # launch.sh --robot-id) overrides it.
  robot_id: head0

dds:
  domain_id: 0                   # [0, 230]; the environment variable GAZE_DDS_DOMAIN overrides it
  # Deadline of every periodic topic = deadline_margin x its period (30 ms
  # command/joint state, 50 ms observations). 1.0 gives false alarms on a
  # loaded machine (PLATFORM_NOTES: 13 in 100); 1.5 gave none.
  deadline_margin: 1.5           # [-], [1.05, 10]
  liveliness_lease_s: 0.100      # command and joint-state writers, MANUAL_BY_TOPIC [s], [0.01, 10]
  command_lifespan_s: 0.045      # a command older than this is never delivered [s], [1.05 T, 1]
  joint_state_period_s: 0.005    # servo_gateway joint-state period [s], [0.001, T]
  truth_period_s: 0.010          # simulated source: true-target period for the monitor [s], [0.001, 1]
  require_config_uri: true       # refuse to start without CYCLONEDDS_URI (never the default multicast)
  # Start-up check (docs/FAULTS.md "A second system for the same head"): the
  # vision source, controller and servo gateway look this long for a live
  # writer of their own role for this robot id before writing anything.
  start_check_s: 0.3             # [s], [0.05, 5]
  start_check_secure_s: 2.0      # the same on DDS Security, when longer [s], [0.05, 10]

vision_gateway:
  source: sim                    # sim | udp | replay | camera | render (docs/VISION.md)
  udp_address: 127.0.0.1         # udp source: bind address (docs/WIRE_FORMATS.md)
  udp_port: 47100                # [1, 65535]
  replay_file: ""                # replay source: CSV of observations (docs/WIRE_FORMATS.md)
  max_range_m: 5.0               # observations farther from B are rejected [m], [0.1, 100]
  max_clock_skew_s: 0.5          # capture time this far from now is rejected [s], [0.001, 60]
  wait_for_readers_s: 10.0       # sim/replay: wait for the controller before starting [s], [0, 600]

controller_service:
  controller_id: 1               # [1, 1e6]; in every command and status
  ownership_strength: 100        # strength of the gaze/joint_command writer [0, 1e6]; standby: lower (the servo gateway lets the strongest own the head)
  sched_fifo_priority: 80        # [0, 99]; 0: stay SCHED_OTHER
  lock_memory: true              # mlockall
  joint_state_max_age_s: 0.045   # older joint state: no motion [s], [0.001, 1]
  # The cycle is steered so that its command waits this long at the servo for
  # the next regular 1 ms tick (from the servo's apply records, tick_wait_ns);
  # a random phase waits 0.5 ms on average, up to 1 ms, or makes the servo
  # apply it between ticks (servo_gateway.apply_on_arrival). 0 = off. [s], [0, 0.001]
  servo_phase_target_s: 0.0001
  joint_state_carry_max_s: 0.010 # the joint state carried to the cycle instant with its velocity, at most this far [s], [0, 0.1]
  # An observation's capture instant on this computer: its arrival minus the
  # vision computer's capture -> publish time (refused outside [0, this]) minus
  # the network transit above its floor (counted at most observation_max_transit_s).
  observation_max_capture_to_publish_s: 1.0   # [s], [0.001, 10]
  observation_max_transit_s: 0.100            # [s], [0, 1]
  # The transit floor of observations (taken once a cycle: wider tolerances
  # than the servo gateway's): later than excess_max above it is refused; a
  # floor lower by less than step_min is a new floor; two off-floor samples
  # within agree of each other confirm a clock step. [s], [0.001, 1] each
  observation_transit_excess_max_s: 0.100
  observation_transit_step_min_s: 0.060
  observation_transit_agree_s: 0.040
  intrusion_exit_after_s: 0.5    # a second servo gateway or vision source: exit with status 4 this long after [s], [0, 10]

servo_gateway:
  backend: sim                   # sim (the core's simulated head) | udp (servo boards, docs/WIRE_FORMATS.md)
  # The real servo loop's timing and limits (sim_head configures only the simulated head):
  period_s: 0.001                # servo tick [s], [1e-4, 0.01] (the simulated backend is stepped on it)
  servo_lag_s: 0.010             # the servos' velocity lag, kept as extra room before each position limit [s], [0, 1]
  # accel_max_radps2: [10, 10, 10, 15, 40, 40]  # the safety layer's ramp, one per joint [rad/s^2], [0.1, 1000];
                                 # default: model.accel_max_radps2 (of the model variant run)
  board_address: 127.0.0.1       # udp backend: the servo board (IPv4); its joint state is taken from board_address:board_port only
  board_port: 47200              # [1, 65535]
  local_address: auto            # udp backend: the state socket's address: auto (the interface toward board_address) or IPv4
  local_port: 47201              # udp backend: joint state from the board arrives here [1, 65535]
  command_max_age_s: 0.045       # no newer command for this long (monotonic, from receipt): controlled stop [s], [0.001, 1]
  handover_after_s: 0.036        # the owner silent this long: a standby's newest command is applied [s], [0.001, 1],
                                 # below command_max_age_s (the standby takes over before the stop begins)
  command_max_transit_excess_s: 0.045  # a command arriving this much later than its writer's transit floor is stale [s], [0.001, 1]
  apply_on_arrival: true         # a command that would wait longer than apply_on_arrival_min_wait_s for the next 1 ms tick
                                 # is applied at its arrival, between two ticks, within the same limits; false: at the tick
  apply_on_arrival_min_wait_s: 0.00015  # shorter waits are left to the tick [s], [0, 0.0009]
  intrusion_exit_after_s: 0.5    # a second controller: stop, then exit with status 4 once at rest and this long after [s], [0, 10]
  sched_fifo_priority: 90        # [0, 99]
  lock_memory: true

monitor:
  prometheus_address: 127.0.0.1:9464  # "" = no exporter
  web_address: 127.0.0.1:9470    # the live web view, HOST:PORT (0: a free port); "" or off = none (docs/RECORDING.md);
                                 # not 9465: the port docs/DEPLOY.md gives a second launcher's exporter
  web_history_s: 60              # the web view's charts: the owner's last cycles [s], [5, 600]
  batch_cycles: 33               # cycles per SQLite transaction (~1 s) [1, 1e5]
  status_period_s: 1.0           # live status line [s], [0.1, 60]
  # Retention (docs/RECORDING.md): the recording is split into segments of a
  # quarter of each limit; the oldest are deleted to stay within both.
  # About 0.25 GB per hour with every joint state (an estimated 0.1 GB with 1 in 10),
  # and about 0.22 GB more for the MCAP file (mcap below; counted in the limit too).
  recording_max_mb: 1000         # disk use of one recording [MB]; 0 = no limit, else [1, 1e7]
  recording_max_age_s: 0         # oldest data kept [s]; 0 = no limit, else [60, 1e8]
  recording_joint_state_every_n: 1  # record 1 in N joint states and base motions (200 Hz / N) [1, 1000]
  # MCAP beside the SQLite file (DIR/recording.mcap; docs/MONITORING.md "MCAP recordings"):
  # zstd chunks, finished on size or age; a kill -9 loses at most the open chunk.
  mcap: true
  mcap_chunk_bytes: 1048576      # [bytes], [4096, 67108864]
  mcap_chunk_s: 1.0              # [s], [0.05, 60]

# Model variants (gaze_sim --model NAME): each replaces the keys it names in
# the sections above. 6dof: the sections as written (the paper's 6-joint
# chain to one camera). 7dof: the ARMAR-III head with both eyes
# (docs/CORE.md "Two eyes"): joints 0-3 neck, 4 eye tilt, 5 left pan (the
# main axis), 6 right pan; the right pan gets the eyes' priority,
# acceleration and saccade weight. Editing the sections above to the same
# values selects the two-eye head without --model.
models:
  6dof: {}
  7dof:
    model:
      urdf: armar3_head_7dof.urdf
      camera_link: eye_left_camera
      second_camera_link: eye_right_camera
      priority: [4, 4, 4, 3, 1, 1, 1]
      accel_max_radps2: [10, 10, 10, 15, 40, 40, 40]
    goals:
      saccade_priority: [20, 20, 20, 15, 1, 1, 1]
