# Fitted twin, identified from the sim backend's pressure loop, run 20261221-121218_identify.
# Play bank and static map fitted by least squares: RMSE fitted 0.0514 deg, held out 0.0544 deg.
# Mechanical lag: natural frequency fitted (4.3 Hz), damping 0.8 held.
# Use it over a config: pneubend compare CONFIG --plant plant_fit.yaml
plant:
  hysteresis:
    band_fractions: [0.201294, 0.502335, 0.702223, 0.902801]
    band_saturation_pressure_kpa: 119.281
    weights: [0.349991, 0.200191, 0.199277, 0.250542]
    angle_gain_deg_per_kpa: 0.469673
    saturation_pressure_kpa: 400.847
    creep_fraction: 0.0
    creep_time_constant_s: 0.3
  sensors: {pressure_offset_kpa: 0.454616}
  mechanics: {natural_frequency_hz: 4.2988}
