# CyberShip II (Skjetne, Smogeli & Fossen 2004, 1:70 scale supply vessel, m = 23.8 kg,
# L = 1.255 m), linear damping only, with a bow tunnel and two aft azimuths laid out like the
# default vessel. Shows that a second vessel drops in without code changes (the MPC's force
# constants are fractions of f_max); the default scenario's geometry is far too large for it:
# config/scenario_cybership2.yaml is that mission scaled to this vessel (README, "CyberShip II").
name: cybership_ii
radius: 0.7
mass_matrix:
  - [25.8, 0.0, 0.0]
  - [0.0, 33.8, 1.0115]
  - [0.0, 1.0115, 2.76]
damping_matrix:
  - [0.72253, 0.0, 0.0]
  - [0.0, 0.88965, 7.25]
  - [0.0, 0.0313, 1.9]
thrusters:
  - {name: bow_tunnel, kind: tunnel, lx: 0.47, ly: 0.0, f_min: -0.8, f_max: 0.8,
     alpha: 1.5707963267948966}
  - {name: aft_starboard_azimuth, kind: azimuth, lx: -0.5, ly: 0.1, f_min: 0.0, f_max: 2.0,
     alpha: -1.5707963267948966, alpha_max: 2.9670597283903604}
  - {name: aft_port_azimuth, kind: azimuth, lx: -0.5, ly: -0.1, f_min: 0.0, f_max: 2.0,
     alpha: 1.5707963267948966, alpha_max: 2.9670597283903604}
