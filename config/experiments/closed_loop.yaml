# Characterize, then control: a short differential yaw and offset pitch characterization builds
# the torque map; then the same torque steps with the model-only feedforward and with that map.
# The stand's fly: the `fig9` preset; the controller's prior: the paper's model (see default.yaml).
name: closed_loop
plant: {model_preset: fig9}
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 6, stroke_tol_rad: 0.0087, torque_tol_nm: 0.1e-6, max_strokes: 300}
measure_strokes: 30
sections:
  - name: yaw_differential
    sweep:
      differential_m: {from: -100.0e-6, to: 100.0e-6, steps: 9}
  - name: pitch_offset
    sweep:
      offset_m: {from: -50.0e-6, to: 50.0e-6, steps: 9}
  - name: steps_model
    measure_strokes: 20
    closed_loop:
      feedforward: model
      hold_strokes: 60
      steps: &steps
        - {yaw_nm: 0.0, pitch_nm: 0.0}
        - {yaw_nm: 1.0e-6, pitch_nm: 0.0}
        - {yaw_nm: -1.0e-6, pitch_nm: 0.0}
        - {yaw_nm: 0.0, pitch_nm: 0.3e-6}
        - {yaw_nm: 0.0, pitch_nm: -0.3e-6}
        - {yaw_nm: 0.0, pitch_nm: 0.0}
  - name: steps_measured
    measure_strokes: 20
    closed_loop:
      feedforward: measured
      hold_strokes: 60
      steps: *steps
