# Yaw characterization alone (Figs. 8, 10, 14): delta2, then delta3, then both differentially,
# at 80 Hz and +-300 um.
name: yaw
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 6, stroke_tol_rad: 0.0087, torque_tol_nm: 0.1e-6, max_strokes: 300}
measure_strokes: 40
sections:
  - name: yaw_delta2
    sweep:
      delta2_m: {from: -100.0e-6, to: 100.0e-6, steps: 11}
  - name: yaw_delta3
    sweep:
      delta3_m: {from: -100.0e-6, to: 100.0e-6, steps: 11}
  - name: yaw_differential
    sweep:
      differential_m: {from: -100.0e-6, to: 100.0e-6, steps: 11}
