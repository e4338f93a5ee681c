# CMU ballbot as used by A. Lotfiani, M. Keshmiri, M. Danesh, "Dynamic Analysis and Control
# Synthesis of a Spherical Wheeled Robot (Ballbot)". Every value is from Table 2 unless listed
# under `provenance`.
name: lotfiani-cmu-ballbot
source: "A. Lotfiani, M. Keshmiri, M. Danesh, Dynamic Analysis and Control Synthesis of a Spherical Wheeled Robot (Ballbot), IEEE RSI/ISM ICRoM 2013, Table 2"
notes: >-
  Inverse mouse-ball drive with two actuated rollers. Table 2 prints I_z = 37.187 kg m^2, which
  violates the triangle inequality with I_x = I_y = 12.5 and is almost certainly the X/Y inertia
  about the ball centre (12.5 + 51.663 * 0.69^2 = 37.10; errata C8). The yaw inertia used here is
  an estimate. The idler rollers' viscous coefficient c acts on the ball's rotation relative to
  the body (errata C3: a Rayleigh dissipation function).
gravity: 9.81
ball:
  mass: 2.473         # m_s [kg]
  radius: 0.1         # r [m]
  inertia: 0.018      # [kg m^2]
body:
  mass: 51.663        # m_c [kg]
  com_height: 0.69    # centre of mass of the cylinder [m]
  inertia: [12.5, 12.5, 1.0]    # I_x, I_y from Table 2; I_z estimated (see notes)
drive:
  kind: mouse-ball
  rollers: 2
  azimuths_deg: [0, 90]
  roller_radius: 0.0064   # r_r [m]
friction:
  ball_body_viscous: 0.1  # c [N m s/rad]
provenance:
  gravity: "not in Table 2: standard gravity"
  body.inertia: "I_z = 1.0 kg m^2 is an estimate (uniform cylinder of radius about 0.2 m, 1/2 m r^2 = 1.03); Table 2's 37.187 is rejected (errata C8)"
  drive.azimuths_deg: "rollers on body x and y; the paper's figure is not in the text"
