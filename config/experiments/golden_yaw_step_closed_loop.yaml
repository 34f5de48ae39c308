# Golden bag bags/yaw_step_closed_loop (bags/golden.yaml): a yaw torque step in closed loop with
# the controller's own model-built torque map (feedforward: model), at 80 Hz, +-300 um.
name: golden_yaw_step_closed_loop
description: golden bag - closed-loop yaw torque step 0 -> 0.3 uN m (model feedforward + PI)
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 4, stroke_tol_rad: 0.02, torque_tol_nm: 0.2e-6, max_strokes: 60}
measure_strokes: 10
sections:
  - name: yaw_step
    closed_loop:
      feedforward: model
      hold_strokes: 40
      steps:
        - {yaw_nm: 0.0, pitch_nm: 0.0}
        - {yaw_nm: 0.3e-6, pitch_nm: 0.0}
