# Frequency response (Fig. 9): drive frequency 20-140 Hz for five delta2 values.
name: frequency
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 6, stroke_tol_rad: 0.0087, torque_tol_nm: 0.1e-6, max_strokes: 300}
measure_strokes: 20
sections:
  - name: frequency
    sweep:
      frequency_hz: {from: 20.0, to: 140.0, steps: 13}
      delta2_m: [-100.0e-6, -50.0e-6, 0.0, 50.0e-6, 100.0e-6]
