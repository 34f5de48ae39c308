# The 1 Hz quasi-static run of Table IV: delta2 = +100 and -100 um.
name: quasi_static
drive: {frequency_hz: 1.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 2, stroke_tol_rad: 0.0087, torque_tol_nm: 0.2e-6, max_strokes: 12}
measure_strokes: 3
sections:
  - name: quasi_static
    sweep:
      delta2_m: [100.0e-6, -100.0e-6]
