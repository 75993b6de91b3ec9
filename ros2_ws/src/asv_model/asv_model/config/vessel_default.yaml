# Default vessel: Fossen, Sagatun & Sorensen 1996 supply vessel ("Northern Clipper",
# L = 76.2 m, m = 6000 t) in non-dimensional (bis) form, Froude-scaled by lambda = 10 to
# m = 6000 kg, L = 7.62 m (the model Martinsen, Lekkas & Gros 2019 use). See docs/design.md §1.
name: northern_clipper_scaled_10
radius: 1.0            # r0 (m)
mass: 6000.0           # kg
length: 7.62           # m
gravity: 9.8           # m/s^2
mass_matrix_nondim:
  - [1.1274, 0.0, 0.0]
  - [0.0, 1.8902, -0.0744]
  - [0.0, -0.0744, 0.1278]
damping_matrix_nondim:
  - [0.0358, 0.0, 0.0]
  - [0.0, 0.1183, -0.0124]
  - [0.0, -0.0041, 0.0308]
thrusters:
  - {name: bow_tunnel, kind: tunnel, lx: 3.5, ly: 0.0, f_min: -100.0, f_max: 100.0,
     alpha: 1.5707963267948966}
  # |alpha2 + pi/2| <= 17 pi / 18
  - {name: aft_starboard_azimuth, kind: azimuth, lx: -3.5, ly: 0.7, f_min: 0.0, f_max: 200.0,
     alpha: -1.5707963267948966, alpha_max: 2.9670597283903604}
  # |alpha3 - pi/2| <= 17 pi / 18
  - {name: aft_port_azimuth, kind: azimuth, lx: -3.5, ly: -0.7, f_min: 0.0, f_max: 200.0,
     alpha: 1.5707963267948966, alpha_max: 2.9670597283903604}
