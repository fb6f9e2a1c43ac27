# A first experiment on the paper's rig (backend: daq). Everything not written here is
# the paper's setup (configs/paper.yaml has every key with its default and unit).
#
# Before the first run:   pneubend check-daq configs/rig_example.yaml
#   opens both boards, prints each sensor's volts and scaled value, keeps the valve at vent.
# To rehearse without the rig, in one shell:   pneubend emulate-rig configs/rig_example.yaml
#   and in another, the command it prints (the same run, against the twin at real time).
backend: daq

daq:
  library_path: libcaio.so         # CONTEC's CAIO driver for Linux
  input:
    device: AIO000                 # AI-1616L-LPE
    angle: {channel: 0, zero_v: 1.0, deg_per_v: 20.0}      # calibrate: volts at 0 deg, deg per volt
    pressure: {channel: 1, zero_v: 1.0, kpa_per_v: 250.0}  # SMC PSE540, 1-5 V for 0-1 MPa
  output:
    device: AIO001                 # AO-1608L-LPE
    valve_channel: 0
    vent_v: 0.0
  limits:
    pressure_max_kpa: 200.0        # gentler than the default for a first run
    angle_max_deg: 70.0

controller:
  method: pid

references:
  - name: gentle_sine              # 0-40 deg, one cycle every 10 s, starting at rest at 0 deg
    kind: sine
    duration_s: 30
    offset_deg: 20
    amplitude_deg: 20
    frequency_hz: 0.1
