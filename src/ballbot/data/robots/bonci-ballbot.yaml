# Ballbot of A. Bonci, "New dynamic model for a Ballbot system" (IEEE conference paper).
# Every value is from Table I unless listed under `provenance`.
name: bonci-ballbot
source: "A. Bonci, New dynamic model for a Ballbot system, IEEE/ASME MESA 2016, Table I"
notes: >-
  Table I gives one body inertia (0.47 kg m^2), used for the x and y axes (I_px = I_py = I_p).
  The yaw inertia I_pz and the wheel inertia are not given anywhere in the paper (errata A13):
  both are estimated below. Motors: Pololu 1446, 102.083:1 gearbox, 6533 counts per output
  revolution; no electrical constants are given, so no motor block.
gravity: 9.81
ball:
  mass: 0.65          # m_b [kg]
  radius: 0.12        # R_b [m]
  inertia: 0.005      # I_b [kg m^2]
body:
  mass: 5.045         # m_p [kg]
  com_height: 0.41    # l [m], height of the centre of mass
  inertia: [0.47, 0.47, 0.0494]   # I_px = I_py = I_p; I_pz estimated
drive:
  kind: omniwheels
  wheels: 3
  zenith_angle_deg: 40.0        # alpha
  azimuths_deg: [0, 120, 240]   # beta = 0, beta +- 2 pi/3 (errata A1)
  wheel_radius: 0.053           # R_w [m]
  wheel_inertia: 0.00015        # estimated
  wheel_mass: 0.107             # 107 g
sensors:
  encoder_counts_per_rev: 6533
provenance:
  gravity: "not in Table I: standard gravity"
  body.inertia: "I_pz = 0.0494 kg m^2 is not in the paper: uniform cylinder of radius 0.14 m (the body radius of Table I), 1/2 * 5.045 * 0.14^2"
  drive.wheel_inertia: "not in the paper: uniform disc, 1/2 * 0.107 kg * (0.053 m)^2 = 1.5e-4 kg m^2"
  drive.azimuths_deg: "beta = 0 for the first wheel is a choice; the text gives 120 deg spacing"
  sensors.encoder_counts_per_rev: "from the text (6533 counts per gearbox output revolution)"
