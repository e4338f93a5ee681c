# Ballbot of Zhou Aiguo & Hong Jia, "Modeling and Control Design for a Ballbot",
# Mechatronics (机电一体化), 2012. Every value is from Table 1 unless listed under `provenance`.
name: zhou-hong-ballbot
source: "Zhou Aiguo, Hong Jia, Modeling and Control Design for a Ballbot, Mechatronics (Jidian Yitihua), 2012, Table 1"
notes: >-
  Table 1 prints T_xx, T_yy, T_zz, T_R and 'I = 0.6 m' (errata B11: I_xx, I_yy, I_zz, I_R, l).
  The body mass of 45 kg includes the omniwheels.
gravity: 9.81
ball:
  mass: 33.1          # m_b [kg]
  radius: 0.13        # r [m]
  inertia: 0.223756   # 2/5 m r^2, solid sphere (not in Table 1)
body:
  mass: 45.0          # m_B [kg], including the omniwheels
  com_height: 0.6     # l [m]
  inertia: [10.8, 10.8, 2.7]   # I_xx, I_yy, I_zz [kg m^2]
drive:
  kind: omniwheels
  wheels: 3
  zenith_angle_deg: 45.0        # 45 deg wheel axes
  azimuths_deg: [0, 120, 240]   # three wheels 120 deg apart
  wheel_radius: 0.06            # r_R [m]
  wheel_inertia: 0.0018         # I_R [kg m^2]
  wheel_mass: 0.5               # m_R [kg]
provenance:
  ball.inertia: "not in Table 1: solid sphere 2/5 m r^2 = 0.4 * 33.1 * 0.13^2"
  body.inertia: "Table 1 does not say about which point; taken about the body's centre of mass"
  drive.azimuths_deg: "from the text (120 deg apart); the first wheel's azimuth is a choice"
