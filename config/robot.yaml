# The Modular Pipe Climber-III (Kumar et al.) as the PyBullet model builds it. SI units: m, kg, N, s.
# Values the paper gives: L_R = 200 mm, sprocket diameter D_s = 80 mm, 3 rollers per track (its Adams model),
# max module compression 16 mm. The paper's 1.25 mm preload compression is NOT kept: see the spring below.
# Derived or chosen values say why. Total mass 1.6 + 3 x 0.2 = 2.2 kg.
robot:
  name: mpc3
  body:
    length: 0.200            # L_R (paper)
    width: 0.100             # chosen: clears the wall by 38 mm at the corners of the square section
    mass: 1.6                # kg: frame, motor, 3-OOD gear train
  module:
    carriage_mass: 0.02      # kg: sliding linkages between the springs and the tilt pivot
    frame_mass: 0.02         # kg: track side plates
    # Track surface 142.9 mm from the axis when fully extended: 5 mm preload travel in the 137.9 mm pipe.
    # In horizontal pipe the 1.6 kg body sags until the spring-force difference carries it: 1.5 k d = W, about
    # 1.9 mm at 5.6 N/mm. With the paper's 1.25 mm (and 2.8 N/mm) the upper module reached its extended stop,
    # lost the wall (N = 0, measured at mu = 60) and spun free (+15 %); 12 N/mm springs with 1.25 mm wedged at
    # the elbow entry.
    extended_contact_radius: 0.1429
    spring:
      # Traction: 2.2 kg climbing a vertical pipe needs 3 mu N > m g, N > 8.0 N per track at mu = 0.9.
      # Springs mounted with a pre-tension: N = F0 + k x = 2 + 5600 x 0.005 = 30 N per track (3.7x margin);
      # the upper track keeps about 16 N in horizontal pipe (measured, mu = 60); 91.6 N at the 16 mm stop.
      # k = 5.6 N/mm, not softer: the sag moves every track's contact round the pipe off its module's angle,
      # 3.7 mm (1.5 deg) at 2.8 N/mm, and with it the bend speeds (docs/model.md, "Springs and preload"). Not much
      # stiffer: a stiff spring amplifies the contact-force error (pybullet-notes: 20 N/mm gave 8 %).
      stiffness: 5600.0
      pretension: 2.0
      damping: 20.0          # N s/m: about 0.3 of critical for a 0.2 kg module on 5.6 N/mm
      max_compression: 0.016 # paper; tilt limit derived from it: atan(16 mm / 160 mm roller span) = 5.71 deg
      tilt_damping: 0.1      # N m s/rad
      # N m: a plain pivot under the module's 30-50 N, mu r N = 0.25 x 10 mm x 40 N (docs/model.md, "Tilt friction")
      tilt_friction: 0.1
    track:
      roller_count: 3        # the paper's Adams simplification (10 contact regions reduced to 3)
      roller_radius: 0.040   # = D_s / 2, so roller surface speed = track speed
      roller_spacing: 0.080  # roller centres at -80 / 0 / +80 mm along the axis
      roller_mass: 0.04      # + 10 g caster fork = the 50 g per roller of the mass budget
      roller_inertia: 5.0e-4 # kg m^2: the track belt's inertia reflected to a roller (3e-5 misbehaves)
      sprocket_radius: 0.040 # D_s / 2 (paper); the middle roller (at the tilt pivot) is the sprocket, so = roller_radius
      sprocket_mass: 0.01    # kg, carried by the middle roller's link
      sprocket_inertia: 1.0e-3
      friction: 0.9          # rubber track pad; Bullet multiplies it by the wall's
      # Friction across the track (along the roller axle): a rubber track's cornering force, C_alpha x slip
      # angle up to its grip (mpc3_sim/cornering.py, docs/model.md "Cornering friction"). A fixed ratio
      # instead (cornering: null, lateral_friction_ratio: 0.3, optional middle_lateral_friction_ratio) lets the
      # robot roll about its axis in the bends.
      cornering:
        stiffness: 12.0      # 1/rad: C_alpha = 12 x friction x N, i.e. 0.19 N per N of load and degree
        max_ratio: 0.7       # grip across at full slip (3.3 deg and more), over the grip along the track
        min_ratio: 0.02      # what a roller rolling straight resists a sideways creep with
        time_constant: 0.02  # s: the limit follows the slip angle over about 5 physics steps
        min_speed: 0.01      # m/s: below it the slip angle is taken against this speed (start, stall)
      # Caster rollers: a real track bends sideways (lateral link play / belt bending) to follow the curved path
      # the wall turns under it in a bend (front and rear rollers up to +-11 deg in the paper's bends). The front
      # and rear rollers yaw about the radial axis, coupled front = -rear; the middle one sits at the tilt pivot.
      roller_yaw:
        # N m/rad per roller: the belt's lateral bending, 3.8 N sideways at 11 deg. With 0.05 the mu = 60 elbow's
        # out-of-plane yaw snapped; 0.25 / 0.3 missed the mu = 30 U-bend more often (docs/model.md, "Bend compliance")
        stiffness: 0.2
        damping: 0.005       # N m s/rad: about 0.35 of critical on the roller's 2.5e-4 kg m^2
        limit_deg: 15.0      # above the 11 deg the bends need
        trail: 0.010         # m, pivot ahead of the roller centre: the sideways force steers the roller
        fork_mass: 0.01      # kg
        # Where the sideways force acts: `foot`, under the roller centre (every lever = trail, as on a belt:
        # mpc3_sim/caster_lever.py); `contact`, at the sphere's contact, which slides +-5.7 mm along an end
        # roller on a bend's outer wall (the front's lever 3.9 mm, the rear's 16 mm: unequal, they steer the
        # body out of the bend plane; docs/model.md, "Caster lever")
        lever: foot
  wall_friction: 1.0         # steel pipe wall outside the network's friction patches
