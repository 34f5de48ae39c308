# flystand: the stand's ROS 2 parameters (ROS 2 parameter-file format; one file for all nodes).
#   flystand launch --params-file config/stand.yaml
#   target/debug/fly_drive --ros-args --params-file config/stand.yaml
# Sections: `/**` is read by every node (unknown names there are ignored); a bare node name
# (`fly_drive:`) is read by that node in any namespace (so `-r __ns:=/fly2` keeps working), and a
# name it does not declare there stops it at start-up. Every value is checked against its range at
# start-up; a bad one stops the node with a message naming the parameter, the value and the range.
# Parameters marked (live) can be changed while running: `ros2 param set /fly/<node> <name> <value>`.
# Units: SI throughout (m, s, Hz, N, N m, rad). Ranges are inclusive unless written (a, b].

/**:
  ros__parameters:
    # bool: follow /clock (stand time from fly_drive) instead of the wall clock for message stamps
    # and timers of the node. fly_drive is the clock and ignores it.
    use_sim_time: true

fly_drive:
  ros__parameters:
    # Hz, [100, 1e6]: drive sample rate; stand time = sample index / sample_rate_hz.
    sample_rate_hz: 10000.0
    # samples, [1, 100000]: samples per drive/samples message (100 = one block per 10 ms).
    block_samples: 100
    # -, [0.01, 100] (live): stand seconds per wall second; blocks are paced at
    # block_samples / sample_rate_hz / real_time_factor of wall time.
    real_time_factor: 1.0
    # s, [0.01, 60]: when pacing lags more than this, the schedule restarts instead of catching up.
    max_lag_s: 1.0
    # Hz of stand time, [0.1, 1000]: drive/state rate (also sent on every IDLE/RUNNING/SAFE change).
    state_rate_hz: 20.0
    # m, [1e-9, 415e-6]: largest |delta1| = amplitude + |offset| (Table I: +-415 um; cannot be widened).
    power_limit_m: 415.0e-6
    # m, [0, 110e-6]: largest |delta2|, |delta3| (Table I: +-110 um; the paper drove +-100 um).
    control_limit_m: 100.0e-6
    # Hz, [0.1, 1000]: lowest power drive frequency accepted (commands are clamped to it).
    frequency_min_hz: 1.0
    # Hz, [0.1, 1000] and <= sample_rate_hz / 10: highest power drive frequency.
    frequency_max_hz: 200.0
    # Hz/s, [1e-3, 1e5]: power frequency ramp rate (no steps).
    frequency_rate_hz_per_s: 200.0
    # m/s, [1e-9, 1]: power amplitude ramp rate (0 -> 300 um in 0.3 s).
    amplitude_rate_m_per_s: 1.0e-3
    # m/s, [1e-9, 1]: power DC offset ramp rate.
    offset_rate_m_per_s: 10.0e-3
    # m/s, [1e-9, 1]: control actuator (delta2, delta3) slew-rate limit.
    control_slew_m_per_s: 20.0e-3
    # s of stand time, [1e-3, 3600]: no accepted drive/command for longer -> SAFE (controls to
    # neutral, amplitude ramped to zero), left only on a new command.
    watchdog_timeout_s: 0.25
    # Hz, [frequency_min_hz, frequency_max_hz] (live): power frequency at start-up; a live set is an
    # operator command.
    power_frequency_hz: 80.0
    # m, [0, 415e-6] (live): power amplitude; non-zero at start-up or a live set is an operator
    # command (it arms the watchdog). 0: the drive waits idle for the controller.
    power_amplitude_m: 0.0
    # m, [-415e-6, 415e-6] (live): power DC offset; like power_amplitude_m.
    power_offset_m: 0.0

fly_plant:
  ros__parameters:
    # Hz, [1, 100000]: rate of wing_angle and wing_forces on the drive's stand clock (above the
    # paper's 1600 fps camera).
    publish_rate_hz: 2000.0
    # rad, [0, 0.5]: std of Gaussian noise added to the reported wing angles (video tracking).
    tracking_noise_rad: 0.0
    # -, [0, 2^63-1]: seed of the tracking noise.
    noise_seed: 0
    # paper | fig9 | test_device: fly_model preset; the model.* parameters default to its values.
    model_preset: paper
    # model.<name>: any fly_model parameter overrides the preset, e.g. (units in the name):
    #   model.step_s (s, (0, 1e-3], RK4 step), model.l1_m .. model.l4_m (m, (0, 0.01], eq. 1),
    #   model.power_stiffness_n_per_m (N/m, Table I), model.power_damping_n_s_per_m (N s/m, eq. 7),
    #   model.wing_j_yy_kg_m2, model.wing_j_zz_kg_m2 (kg m^2, eq. 10), model.wing_r_cp_m (m, eq. 17),
    #   model.aero_a, model.aero_b (-, eqs. 12-13), model.aero_c_kg_m (kg m, eqs. 14-15),
    #   model.operating_power_max_m, model.operating_control_max_m (m), model.body_wing_base_*_m (m).
    # The full list with ranges: docs/nodes.md (fly_plant).

fly_torque_sensor:
  ros__parameters:
    # Hz, [1, 1e6]: body_torque rate (stand time).
    sample_rate_hz: 1000.0
    # Hz, [1, 1e6]: natural frequency of the sensor's second-order dynamics (bandwidth ~1 kHz).
    natural_frequency_hz: 1000.0
    # -, [0.05, 10]: damping ratio of the sensor dynamics.
    damping_ratio: 0.7
    # N m, [1e-9, 1]: torque range +- (readings saturate there; flagged in status).
    torque_range_nm: 130.0e-6
    # N m, [1e-15, torque_range_nm]: torque quantization step (~4.5 nN m).
    torque_resolution_nm: 4.5e-9
    # N m, [0, torque_range_nm]: torque white-noise std per sample.
    torque_noise_std_nm: 10.0e-9
    # N m/sqrt(s), [0, torque_range_nm]: torque bias random walk.
    torque_bias_walk_nm_per_sqrt_s: 2.0e-9
    # N, [1e-9, 10]: lift range +-.
    lift_range_n: 5.0e-3
    # N, [1e-15, lift_range_n]: lift quantization step.
    lift_resolution_n: 0.1e-6
    # N, [0, lift_range_n]: lift white-noise std per sample.
    lift_noise_std_n: 0.5e-6
    # N/sqrt(s), [0, lift_range_n]: lift bias random walk.
    lift_bias_walk_n_per_sqrt_s: 0.05e-6
    # N m, [-torque_range_nm, torque_range_nm]: yaw bias at start-up (tare removes it).
    initial_bias_yaw_nm: 0.0
    # N m, [-torque_range_nm, torque_range_nm]: pitch bias at start-up.
    initial_bias_pitch_nm: 0.0
    # N, [-lift_range_n, lift_range_n]: lift bias at start-up.
    initial_bias_lift_n: 0.0
    # samples, [1, 1e6]: raw readings one tare averages.
    tare_samples: 100
    # -, [0, 2^63-1]: seed of the noise and the bias walk.
    seed: 1
    # bool: each reading is the mean of the sensor's output over its sample period (what an
    # oversampling DAQ delivers: its anti-alias filter nulls multiples of sample_rate_hz, so the
    # ~1 kHz bandwidth does not fold onto stroke means); false: the output at the instant.
    average_over_period: true
    # Hz of wall time, [0.1, 1000]: torque_sensor/status rate.
    status_rate_hz: 10.0
    # integer (live): set to a new value to tare (same as a message on torque_sensor/tare).
    tare_request: 0

fly_estimator:
  ros__parameters:
    # Hz, [10, 1e6]: nominal wing_angle rate (= fly_plant publish_rate_hz), for samples_missing.
    wing_sample_rate_hz: 2000.0
    # left | right: wing whose upward crossings of its mean define the stroke cycles.
    reference_wing: left
    # rad, [0, 1]: smallest hysteresis below the centre before a crossing counts (noise immunity).
    hysteresis_min_rad: 0.05
    # -, [0, 0.9]: hysteresis as a fraction of the half stroke.
    hysteresis_fraction: 0.3
    # -, [0.01, 0.2]: half-width of the parabola fit at max and min, as a fraction of a period.
    extremum_window_fraction: 0.1
    # samples, [1, 10]: samples each side of a crossing in its line fit.
    crossing_fit_samples: 3
    # Hz, [0.01, frequency_max_hz]: slower cycles are flagged invalid. A stand override of the
    # node's 5 Hz (which suits a flapping fly alone): below the drive's 1 Hz for Table IV's
    # quasi-static runs, where with 5 Hz no 1 Hz cycle was ever closed (the estimator starts
    # over after 1/frequency_min_hz without a crossing).
    frequency_min_hz: 0.5
    # Hz, [0.1, wing_sample_rate_hz / 4]: faster cycles are flagged invalid.
    frequency_max_hz: 500.0
    # -, [0, 1]: largest fraction of missing wing samples in a valid cycle.
    max_missing_fraction: 0.2
    # samples, [0, 1000]: reorder buffer for out-of-order stamps (adds this much latency).
    reorder_depth: 4
    # s of stand time, [0, 10]: longest wait for body_torque to cover a cycle before it is sent.
    torque_wait_s: 0.1
    # bool: also read drive/samples so that the wing phase is relative to the power drive.
    phase_from_drive: true

fly_controller:
  ros__parameters:
    # closed_loop | open_loop | feedforward_only (live): closed_loop = torque map feedforward + PI
    # feedback on the cycle-averaged torque of /fly/stroke; open_loop forwards actuator_setpoint.
    mode: closed_loop
    # Gains for the stand's two-stroke loop delay: gain margin 4.9 (fly_controller::core docs,
    # LoopModel); the former 0.2 / 40 had 1.95 and overshot a step by 60 %.
    # -, [0, 10] (live): proportional gain, yaw (torque per torque error).
    kp_yaw: 0.1
    # 1/s, [0, 1e4] (live): integral gain, yaw.
    ki_yaw_per_s: 15.0
    # -, [0, 10] (live): proportional gain, pitch.
    kp_pitch: 0.1
    # 1/s, [0, 1e4] (live): integral gain, pitch.
    ki_pitch_per_s: 15.0
    # N m, [0, 1e-3] (live): largest |yaw setpoint| accepted; larger ones are rejected and counted.
    max_torque_yaw_nm: 5.0e-6
    # N m, [0, 1e-3] (live): largest |pitch setpoint| accepted.
    max_torque_pitch_nm: 5.0e-6
    # m, [0, 110e-6]: largest |delta2|, |delta3| the controller commands.
    control_limit_m: 100.0e-6
    # m, [0, 415e-6]: largest |power offset| the controller commands.
    offset_limit_m: 115.0e-6
    # N m, [0, 1e-3] (live): anti-windup bound on the integral's torque |ki I|.
    integral_limit_nm: 2.0e-6
    # s, [1e-4, 10]: longest measurement interval integrated (longer gaps count as this long).
    max_dt_s: 0.05
    # strokes, [0, 100] (live): measurements after a setpoint change on which the feedback waits
    # at least (no P, no I): the stand's loop delay is two strokes, and integrating the delay's
    # error overshot a step by ~50 % even with an exact map.
    step_hold_strokes: 2
    # strokes, [step_hold_strokes, 1000] (live): the feedback also waits for the first stroke that
    # started after the drive handled a command sent after the change (the stroke's
    # last_command_stamp says), however late a loaded stand delivers it; at most this many.
    step_hold_max_strokes: 25
    # Hz of wall time, [1, 1000]: drive/command rate (also the drive's watchdog keep-alive).
    command_rate_hz: 100.0
    # path: JSON torque map (format in cores/src/controller/torque_map.rs); "" = compute it
    # from fly_model at start-up with the map_* parameters below.
    torque_map_file: ""
    # paper | fig9: fly_model preset of the computed map.
    map_model_preset: paper
    # antisymmetric (delta3 = -delta2) | one_sided (delta3 = 0): yaw control of the computed map.
    map_differential: antisymmetric
    # Hz, [1, 200]: power frequency of the computed map (sent to the drive in closed loop).
    map_frequency_hz: 80.0
    # m, [1e-6, 415e-6]: power amplitude of the computed map (sent to the drive in closed loop).
    map_amplitude_m: 300.0e-6
    # m, [0, 110e-6]: control span +- of the computed map.
    map_control_max_m: 100.0e-6
    # points, [3, 1001] (odd): grid points on the control axis.
    map_control_points: 21
    # m, [0, 415e-6]: offset span +- of the computed map.
    map_offset_max_m: 100.0e-6
    # points, [3, 1001] (odd): grid points on the offset axis.
    map_offset_points: 21

fly_state_publisher:
  ros__parameters:
    # path: URDF published on /robot_description and walked for /tf; "" = config/urdf/fly.urdf
    # (built into the node).
    robot_description_file: ""
    # Hz of stand time, [0, 1e6]: /tf for the first wing_angle at or after each tick (6 per
    # stroke at 80 Hz, for a 3D view played slowly); 0 = every wing_angle (robot_state_publisher).
    tf_rate_hz: 500.0
